"""Barrett's TorqueSwitch, as a controller between chunks of physics steps.

The real finger has one motor: the distal link follows the proximal at 1/3 until the proximal
link is stopped; then a clutch breaks away and the distal link keeps closing alone while the
worm gear holds the proximal link where it stopped. Here each finger has two force-limited
position servos (no coupling equality, which the second servo would fight):

- ``closing``: the proximal target ramps toward 2.44 rad at `close_speed`; the distal target
  is 1/3 of the proximal angle, led by one chunk and by the servo's lag so that it keeps pace.
- The proximal link counts as stopped when its servo force exceeds `breakaway_fraction` of its
  limit while the joint no longer closes (speed below `stall_speed`, backwards included).
  Then the finger's lock equality (declared inactive in the MJCF) is switched on at the
  current angle and the finger enters ``breakaway``: the distal target ramps on toward
  0.84 rad alone.
- A finger is ``done`` when its distal link is stopped the same way (a distal link blocked
  before breakaway stalls the whole finger, as the motor would), or when its last moving
  target reached its limit and the joint stopped (a miss closes fully). A finger done after
  breakaway keeps its distal target at the limit: the servo goes on squeezing with its full
  force and follows the object if it shifts.

The controller writes `data.ctrl`, `data.eq_active` and the locks' `model.eq_data` (always set
before a lock is switched on, so nothing carries from one trial to the next).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from grasp_rl.hand import constants as c


@dataclass(frozen=True)
class TorqueSwitchSettings:
    """Controller parameters. Speeds in rad/s, forces as a share of the servo's limit."""

    chunk_steps: int = 10
    """Physics steps between two controller updates (20 ms at 2 ms)."""
    close_speed: float = 4.0
    """Ramp rate of the proximal targets, and of a distal target after breakaway."""
    breakaway_fraction: float = 0.9
    stall_speed: float = 0.05

    def __post_init__(self) -> None:
        if self.chunk_steps < 1:
            raise ValueError("chunk_steps must be >= 1")
        if not 0.0 < self.breakaway_fraction <= 1.0:
            raise ValueError("breakaway_fraction must be in (0, 1]")
        if self.close_speed <= 0 or self.stall_speed <= 0:
            raise ValueError("close_speed and stall_speed must be positive")


class TorqueSwitch:
    """Closes the three fingers of the hand in any compiled model that carries it."""

    def __init__(self, model: mujoco.MjModel, settings: TorqueSwitchSettings | None = None):
        self.model = model
        self.settings = settings if settings is not None else TorqueSwitchSettings()

        def ids(kind: mujoco.mjtObj, names: tuple[str, ...]) -> list[int]:
            found = [mujoco.mj_name2id(model, kind, n) for n in names]
            missing = [n for n, i in zip(names, found, strict=True) if i < 0]
            if missing:
                raise ValueError(f"the model lacks the hand's {missing}")
            return found

        self._p_act = ids(mujoco.mjtObj.mjOBJ_ACTUATOR, c.PROXIMAL_ACTUATORS)
        self._d_act = ids(mujoco.mjtObj.mjOBJ_ACTUATOR, c.DISTAL_ACTUATORS)
        p_jnt = ids(mujoco.mjtObj.mjOBJ_JOINT, c.PROXIMAL_JOINTS)
        d_jnt = ids(mujoco.mjtObj.mjOBJ_JOINT, c.DISTAL_JOINTS)
        self._p_qpos = [int(model.jnt_qposadr[j]) for j in p_jnt]
        self._d_qpos = [int(model.jnt_qposadr[j]) for j in d_jnt]
        self._p_dof = [int(model.jnt_dofadr[j]) for j in p_jnt]
        self._d_dof = [int(model.jnt_dofadr[j]) for j in d_jnt]
        self._locks = ids(mujoco.mjtObj.mjOBJ_EQUALITY, c.LOCK_EQUALITIES)
        # A position servo trails a target moving at speed v by (kv + damping) v / kp: lead the
        # distal target by that time constant plus one chunk so that it keeps pace.
        self._d_lag = [
            (-float(model.actuator_biasprm[a, 2]) + float(model.dof_damping[dof]))
            / float(model.actuator_gainprm[a, 0])
            for a, dof in zip(self._d_act, self._d_dof, strict=True)
        ]
        self._p_limit = [float(model.actuator_forcerange[a, 1]) for a in self._p_act]
        self._d_limit = [float(model.actuator_forcerange[a, 1]) for a in self._d_act]
        self.modes: list[str] = []
        self.lock_angles: list[float | None] = []
        self._target_p: list[float] = []
        self._target_d: list[float] = []

    @property
    def done(self) -> bool:
        return all(mode == "done" for mode in self.modes)

    def reset(self, data: mujoco.MjData) -> None:
        """Open targets, locks off, every finger ``closing``."""
        n = len(c.FINGERS)
        self.modes = ["closing"] * n
        self.lock_angles = [None] * n
        self._target_p = [0.0] * n
        self._target_d = [0.0] * n
        for eq in self._locks:
            data.eq_active[eq] = 0

    def close(self, data: mujoco.MjData, max_steps: int) -> int:
        """Step until every finger is done or `max_steps` ran out; returns the steps taken."""
        steps = 0
        while steps < max_steps and not self.done:
            self.command(data)
            mujoco.mj_step(self.model, data, nstep=self.settings.chunk_steps)
            steps += self.settings.chunk_steps
            self.observe(data)
        return steps

    def command(self, data: mujoco.MjData) -> None:
        """Advance the targets by one chunk and write them to `data.ctrl`."""
        s = self.settings
        chunk_dt = s.chunk_steps * self.model.opt.timestep
        ramp = s.close_speed * chunk_dt
        p_hi, d_hi = c.PROXIMAL_RANGE[1], c.DISTAL_RANGE[1]
        for i, mode in enumerate(self.modes):
            if mode == "closing":
                self._target_p[i] = min(self._target_p[i] + ramp, p_hi)
                q, v = data.qpos[self._p_qpos[i]], data.qvel[self._p_dof[i]]
                lead = (q + v * (chunk_dt + self._d_lag[i])) * c.DISTAL_RATIO
                self._target_d[i] = float(np.clip(lead, 0.0, d_hi))
            elif mode == "breakaway":
                self._target_d[i] = min(self._target_d[i] + ramp, d_hi)
            data.ctrl[self._p_act[i]] = self._target_p[i]
            data.ctrl[self._d_act[i]] = self._target_d[i]

    def observe(self, data: mujoco.MjData) -> None:
        """Switch modes from the servo forces and joint speeds after a chunk."""
        p_hi, d_hi = c.PROXIMAL_RANGE[1], c.DISTAL_RANGE[1]
        for i, mode in enumerate(self.modes):
            if mode == "closing":
                if self._blocked(data, self._p_act[i], self._p_dof[i], self._p_limit[i]):
                    self._break_away(data, i)
                elif self._blocked(data, self._d_act[i], self._d_dof[i], self._d_limit[i]):
                    self.modes[i] = "done"
                elif self._target_p[i] == p_hi and self._stopped(data, self._p_dof[i]):
                    # Closed fully: the distal settles at exactly a third, without the lead.
                    q = float(data.qpos[self._p_qpos[i]])
                    self._target_d[i] = min(q * c.DISTAL_RATIO, d_hi)
                    self.modes[i] = "done"
            elif mode == "breakaway":
                if self._blocked(data, self._d_act[i], self._d_dof[i], self._d_limit[i]) or (
                    self._target_d[i] == d_hi and self._stopped(data, self._d_dof[i])
                ):
                    # Keep squeezing with the full servo force, so that the distal follows
                    # the object if it shifts later (settling, lifting).
                    self._target_d[i] = d_hi
                    data.ctrl[self._d_act[i]] = d_hi
                    self.modes[i] = "done"

    def _break_away(self, data: mujoco.MjData, i: int) -> None:
        angle = float(data.qpos[self._p_qpos[i]])
        eq = self._locks[i]
        self.model.eq_data[eq, :] = 0.0
        self.model.eq_data[eq, 0] = angle  # joint equality: q = polycoef[0]
        data.eq_active[eq] = 1
        # The worm gear holds: the servo no longer pushes, the lock carries the load.
        self._target_p[i] = angle
        # The distal ramps on from where it is (a jump to its limit would slam it into the
        # object).
        self._target_d[i] = float(data.qpos[self._d_qpos[i]])
        self.lock_angles[i] = angle
        self.modes[i] = "breakaway"

    def _blocked(self, data: mujoco.MjData, act: int, dof: int, limit: float) -> bool:
        s = self.settings
        force = data.actuator_force[act]
        return force >= s.breakaway_fraction * limit and data.qvel[dof] < s.stall_speed

    def _stopped(self, data: mujoco.MjData, dof: int) -> bool:
        return abs(data.qvel[dof]) < self.settings.stall_speed
