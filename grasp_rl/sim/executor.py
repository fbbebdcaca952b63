"""Physical grasp execution in MuJoCo: place the open hand, close it, settle, optionally lift.

One `GraspExecutor` per object: it compiles the tabletop scene with the object once and reuses
it; every `execute` starts from `mj_resetData`, so an outcome depends on its inputs only (bit
for bit). The pose is the palm frame in the object frame (`grasp_rl.core.pose`); the object rests at
the world origin, so object frame == world frame when the hand is placed.

Closing imitates Barrett's TorqueSwitch (docs/design.md, The hand). Per finger, between chunks
of steps: the proximal servo target ramps toward its limit at `close_speed` and the distal target
follows at 1/3 of the proximal angle. When the proximal link is stopped (its servo force near the
limit while it no longer closes) the clutch "breaks away": a lock equality holds the proximal joint,
as the worm gear does, and the distal target ramps on alone until the distal link stalls or
reaches its limit; from then on its servo squeezes with its full force. A finger whose distal
link is stopped first stalls as a whole (`grasp_rl.hand.TorqueSwitch`). When every finger has
stopped, the hand settles until the object is at rest, and the contacts are read.

Lift test: with gravity on, the mocap body rises `lift_height` along world z on a smooth
(cubic) profile and holds. The grasp holds if the object left the table, rose at least half
the lift, is still touched by two parts of the hand, moved less than `lift_tolerance` relative
to the palm, and no longer slips (less than `creep_tolerance` over the second half of the
hold).

Recording: with `GraspExecutor.recorder` set (None by default, which costs nothing), every
phase steps in chunks and the recorder sees the data after each one (``place``, ``close``,
``settle``, ``lift``; `grasp_rl.sim.hold` adds ``hold K``): the replay draws a grasp in
motion from these states. The chunks are those of the controller, and MuJoCo steps alike in
one call or several, so an outcome is the same with and without a recorder.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal

import mujoco
import numpy as np
import numpy.typing as npt

from grasp_rl import hand
from grasp_rl.core.pose import is_rigid, pose_matrix, quat_wxyz
from grasp_rl.hand import TorqueSwitchSettings
from grasp_rl.objects.model import GraspObject
from grasp_rl.sim.contacts import (
    Contact,
    contact_regions,
    hand_object_contacts,
    max_penetration,
)
from grasp_rl.sim.scene import SceneIndex, build_model

__all__ = ["Contact", "ExecutorSettings", "GraspExecutor", "GraspOutcome", "pose_from_rpy"]

CollisionChecker = Callable[[np.ndarray, float], bool]
ContactModel = Literal["reported", "regions"]
FrameHook = Callable[[str, mujoco.MjData], None]
"""Called with the phase and the data after each chunk of physics steps (`recorder`)."""


@dataclass(frozen=True)
class ExecutorSettings:
    """How a grasp is closed and tested. Durations are physics steps of the model (2 ms)."""

    closing: TorqueSwitchSettings = field(default_factory=TorqueSwitchSettings)
    """The TorqueSwitch controller (chunk size, closing speed, breakaway thresholds)."""
    max_close_steps: int = 600
    """Give up closing after this many steps (a miss closes fully well within it)."""
    settle_steps: int = 40
    """Steps after every finger stopped, before contacts are read..."""
    max_settle_steps: int = 200
    """...and more, in chunks, up to this many in all while the object still moves."""
    rest_speed: float = 0.005
    """The object is at rest below this speed (m/s; rad/s times 0.1 m for its rotation)."""
    penetration_tolerance: float = 0.001
    """An initial hand-object or hand-table penetration deeper than this (m) is a collision."""
    noslip_iterations: int | None = None
    """Override the MJCF's noslip iterations (2). With 0 a step in contact is ~30 % cheaper
    but squeezed objects creep and grasps take longer to settle (assets/barrett_hand/README.md
    and scripts/bench/bench_grasp.py give the figures)."""
    contact_model: ContactModel = "reported"
    """Which contacts an outcome reports: ``reported``, the points MuJoCo's collision gives;
    ``regions``, each touching box's face region within `region_depth` of the object
    (`grasp_rl.sim.contacts.contact_regions`), which does not depend on which corners MuJoCo
    picks (docs/gws.md). The lift's "still touched" test reads MuJoCo's contacts either way."""
    region_depth: float = 5e-4
    """Depth (m) beyond a touching face within which the object's surface counts as touching."""
    region_samples: int = 9
    """Samples per side of a face for its region."""
    lift_height: float = 0.10
    lift_steps: int = 200
    """Steps of the lift motion (0.4 s at 2 ms)."""
    lift_chunk_steps: int = 2
    """Steps between two mocap updates while lifting (smaller is smoother)."""
    hold_steps: int = 80
    """Steps held at the top before the lift is judged."""
    lift_tolerance: float = 0.03
    """Largest object displacement relative to the palm (m) over the lift and hold. An object
    may re-seat in the hand by a centimetre or two when the table stops carrying it."""
    creep_tolerance: float = 0.002
    """Largest object displacement relative to the palm (m) over the second half of the hold:
    a grasp still slipping there fails."""

    def __post_init__(self) -> None:
        for name in ("max_close_steps", "lift_steps", "lift_chunk_steps"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1")
        for name in ("settle_steps", "hold_steps"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be >= 0")
        if self.max_settle_steps < self.settle_steps or self.rest_speed <= 0:
            raise ValueError("max_settle_steps must be >= settle_steps, rest_speed positive")
        if self.lift_tolerance <= 0 or self.creep_tolerance <= 0:
            raise ValueError("lift_tolerance and creep_tolerance must be positive")
        if self.penetration_tolerance < 0:
            raise ValueError("penetration_tolerance must be >= 0")
        if self.noslip_iterations is not None and self.noslip_iterations < 0:
            raise ValueError("noslip_iterations must be >= 0")
        if self.contact_model not in ("reported", "regions"):
            raise ValueError(
                f"contact_model must be 'reported' or 'regions', got {self.contact_model!r}"
            )
        if self.region_depth < 0 or self.region_samples < 2:
            raise ValueError("region_depth must be >= 0 and region_samples >= 2")


@dataclass(frozen=True)
class GraspOutcome:
    """What one grasp execution found. Contacts and joints are read after closing and settling,
    before any lift."""

    collision: bool
    """The open hand collided at the start (checker or initial penetration): nothing stepped."""
    contacts: tuple[Contact, ...] = ()
    joint_positions: dict[str, float] = field(default_factory=dict)
    """Finger joint angles (radians) by joint name."""
    lift_ok: bool | None = None
    """Lift test result, None when no lift was asked for (or on collision)."""
    lift_displacement: float | None = None
    """Object displacement relative to the palm during the lift, metres."""
    steps: int = 0
    """Physics steps used."""

    @property
    def n_contacts(self) -> int:
        return len(self.contacts)

    @property
    def fingers_in_contact(self) -> tuple[str, ...]:
        """Sorted parts of the hand that touch the object: any of ``f1 f2 f3 palm``."""
        return tuple(sorted({c.finger for c in self.contacts}))

    @property
    def n_fingers_in_contact(self) -> int:
        return sum(1 for f in self.fingers_in_contact if f in hand.FINGERS)

    def to_dict(self) -> dict[str, object]:
        """JSON-ready dict: metres, radians, newtons."""
        return {
            "collision": self.collision,
            "n_contacts": self.n_contacts,
            "fingers_in_contact": list(self.fingers_in_contact),
            "contacts": [c.to_dict() for c in self.contacts],
            "joint_positions": {k: float(v) for k, v in self.joint_positions.items()},
            "lift_ok": self.lift_ok,
            "lift_displacement": self.lift_displacement,
            "steps": self.steps,
        }


def pose_from_rpy(position: npt.ArrayLike, rpy: npt.ArrayLike) -> np.ndarray:
    """(4, 4) palm-in-object pose from a position (m) and roll/pitch/yaw (rad)."""
    return pose_matrix(position, rpy)


class GraspExecutor:
    """Executes grasps on one object; build once, call `execute` many times."""

    def __init__(
        self,
        obj: GraspObject,
        *,
        settings: ExecutorSettings | None = None,
        collision_checker: CollisionChecker | None = None,
    ) -> None:
        self.obj = obj
        self.settings = settings if settings is not None else ExecutorSettings()
        self.collision_checker = collision_checker
        self.model = build_model(obj)
        if self.settings.noslip_iterations is not None:
            self.model.opt.noslip_iterations = self.settings.noslip_iterations
        self.data = mujoco.MjData(self.model)
        self.index = SceneIndex.from_model(self.model)
        self._world_geoms = self.index.object_geoms | {self.index.table_geom}
        self.torqueswitch = hand.TorqueSwitch(self.model, self.settings.closing)
        self._spread_act = self.index.actuators[hand.SPREAD_ACTUATOR]
        self.recorder: FrameHook | None = None
        """Sees the state after every chunk of steps when set (off by default)."""

    def penetration(self, pose: npt.ArrayLike, spread: float) -> float:
        """Deepest penetration (m) of the open hand at `pose` into the object or the table,
        from MuJoCo's own collision pass (no physics step); 0 when clear."""
        return self._place_and_measure(self._checked(pose, spread), spread)

    def execute(self, pose: npt.ArrayLike, spread: float, *, lift: bool = False) -> GraspOutcome:
        """Run one grasp from `pose` ((4, 4) palm in object frame) with `spread` (radians)."""
        pose = self._checked(pose, spread)
        if self.collision_checker is not None and self.collision_checker(pose, float(spread)):
            return GraspOutcome(collision=True, joint_positions=self._open_joints(spread))

        m, d, s = self.model, self.data, self.settings
        if self._place_and_measure(pose, spread) > s.penetration_tolerance:
            return GraspOutcome(collision=True, joint_positions=self._open_joints(spread))

        self.torqueswitch.reset(d)
        steps = self._close()
        steps += self._settle()
        idx = self.index
        if s.contact_model == "regions":
            contacts = contact_regions(
                m, d, idx.hand_geoms, idx.object_geoms, idx.object_body,
                depth=s.region_depth, samples=s.region_samples,
            )  # fmt: skip
        else:
            contacts = hand_object_contacts(m, d, idx.hand_geoms, idx.object_geoms, idx.object_body)
        joints = {n: float(d.qpos[a]) for n, a in idx.joint_qpos.items()}
        lift_ok = displacement = None
        if lift:
            lift_ok, displacement, lift_steps = self._lift()
            steps += lift_steps
        return GraspOutcome(
            collision=False,
            contacts=contacts,
            joint_positions=joints,
            lift_ok=lift_ok,
            lift_displacement=displacement,
            steps=steps,
        )

    def lift(self) -> tuple[bool, float, int]:
        """The lift test from the current state: a grasp closed by `execute` without a lift,
        or that state restored (`mujoco.mj_copyData`). (held, object displacement relative to
        the palm in metres, physics steps): what `execute(..., lift=True)` adds to the same
        closing, bit for bit. A caller that keeps the closed state can start other tests
        (`grasp_rl.sim.hold.hold_closed`) from the same closing."""
        return self._lift()

    # -- phases -----------------------------------------------------------------------------

    @staticmethod
    def _checked(pose: npt.ArrayLike, spread: float) -> np.ndarray:
        pose = np.asarray(pose, dtype=float)
        if not is_rigid(pose):
            raise ValueError("pose must be a (4, 4) rigid transform")
        lo, hi = hand.SPREAD_RANGE
        if not lo <= spread <= hi:
            raise ValueError(f"spread {spread} rad is outside [{lo}, {hi:.4f}]")
        return pose

    def _place_and_measure(self, pose: np.ndarray, spread: float) -> float:
        self._place(pose, spread)
        return max_penetration(self.data, self.index.hand_geoms, self._world_geoms)

    def _place(self, pose: np.ndarray, spread: float) -> None:
        m, d, idx = self.model, self.data, self.index
        mujoco.mj_resetData(m, d)
        quat = quat_wxyz(pose)
        d.mocap_pos[idx.mocap_id] = pose[:3, 3]
        d.mocap_quat[idx.mocap_id] = quat
        d.qpos[idx.palm_qpos : idx.palm_qpos + 3] = pose[:3, 3]
        d.qpos[idx.palm_qpos + 3 : idx.palm_qpos + 7] = quat
        for joint in hand.SPREAD_JOINTS:
            d.qpos[idx.joint_qpos[joint]] = spread
        # The object rests in its stable pose at the origin: object frame == world frame.
        d.qpos[idx.object_qpos : idx.object_qpos + 7] = [0, 0, 0, 1, 0, 0, 0]
        d.ctrl[:] = 0.0
        d.ctrl[self._spread_act] = spread
        mujoco.mj_forward(m, d)

    def _close(self) -> int:
        ts, d, limit = self.torqueswitch, self.data, self.settings.max_close_steps
        if self.recorder is None:
            return ts.close(d, limit)
        self.recorder("place", d)
        steps = 0
        while steps < limit and not ts.done:  # one controller chunk per call, as close() does
            steps += ts.close(d, min(ts.settings.chunk_steps, limit - steps))
            self.recorder("close", d)
        return steps

    def _step(self, n: int, phase: str) -> None:
        """`n` steps; with a recorder in chunks of the controller's, recorded after each."""
        m, d = self.model, self.data
        if self.recorder is None:
            mujoco.mj_step(m, d, nstep=n)
            return
        chunk = self.settings.closing.chunk_steps
        for done in range(0, n, chunk):
            mujoco.mj_step(m, d, nstep=min(chunk, n - done))
            self.recorder(phase, d)

    def _settle(self) -> int:
        d, s = self.data, self.settings
        chunk = self.settings.closing.chunk_steps
        steps = 0
        if s.settle_steps:
            self._step(s.settle_steps, "settle")
            steps = s.settle_steps
        dof = self.index.object_dof
        while steps + chunk <= s.max_settle_steps:
            linear, angular = d.qvel[dof : dof + 3], d.qvel[dof + 3 : dof + 6]
            if max(np.linalg.norm(linear), 0.1 * np.linalg.norm(angular)) < s.rest_speed:
                break
            self._step(chunk, "settle")
            steps += chunk
        return steps

    def _lift(self) -> tuple[bool, float, int]:
        m, d, s, idx = self.model, self.data, self.settings, self.index
        start = d.mocap_pos[idx.mocap_id].copy()
        rel0 = self._object_in_palm()
        obj_z0 = float(d.xpos[idx.object_body, 2])
        n_chunks = -(-s.lift_steps // s.lift_chunk_steps)
        for k in range(1, n_chunks + 1):
            t = k / n_chunks
            d.mocap_pos[idx.mocap_id] = start + [0.0, 0.0, s.lift_height * (3 * t**2 - 2 * t**3)]
            mujoco.mj_step(m, d, nstep=s.lift_chunk_steps)
            if self.recorder is not None:
                self.recorder("lift", d)
        half = s.hold_steps // 2
        if half:
            self._step(half, "lift")
        rel_mid = self._object_in_palm()
        if s.hold_steps - half:
            self._step(s.hold_steps - half, "lift")
        rel_end = self._object_in_palm()
        displacement = float(np.linalg.norm(rel_end - rel0))
        creep = float(np.linalg.norm(rel_end - rel_mid))
        risen = float(d.xpos[idx.object_body, 2]) - obj_z0
        on_table = any(self._touches(i, idx.table_geom) for i in range(d.ncon))
        held = hand_object_contacts(m, d, idx.hand_geoms, idx.object_geoms, idx.object_body)
        ok = (
            displacement < s.lift_tolerance
            and creep < s.creep_tolerance
            and risen > 0.5 * s.lift_height
            and not on_table
            and len({c.finger for c in held}) >= 2
        )
        return ok, displacement, n_chunks * s.lift_chunk_steps + s.hold_steps

    # -- helpers ----------------------------------------------------------------------------

    def _touches(self, i: int, geom: int) -> bool:
        con = self.data.contact[i]
        g1, g2 = int(con.geom[0]), int(con.geom[1])
        objs = self.index.object_geoms
        return (g1 == geom and g2 in objs) or (g2 == geom and g1 in objs)

    def _object_in_palm(self) -> np.ndarray:
        d, idx = self.data, self.index
        rot = d.xmat[idx.palm_body].reshape(3, 3)
        return rot.T @ (d.xpos[idx.object_body] - d.xpos[idx.palm_body])  # (3,)

    def _open_joints(self, spread: float) -> dict[str, float]:
        joints = dict.fromkeys(hand.FINGER_JOINTS, 0.0)
        for joint in hand.SPREAD_JOINTS:
            joints[joint] = float(spread)
        return joints
