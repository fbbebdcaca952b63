"""A grasp in motion: the states of its verification, recorded on demand (no Rerun here).

`record_motion` runs `GraspVerifier.verify` with a `MotionRecorder` as the executor's
recorder: after every chunk of physics steps it keeps the palm and object poses, the finger
joints, the TorqueSwitch locks (a lock switches on at breakaway), the gravity and how many
parts of the hand touch the object. The verification's result is the same as without it
(`tests/viz/test_replay.py`); only the replay asks for it, so training stays as fast.

The motion a person sees (`GraspMotion`), on a clock of `TICK_STEPS` physics steps:

1. ``approach``: the open hand drawn moving in along its approach onto the grasp pose (the
   simulation itself places the hand there; nothing is simulated in this phase);
2. ``close`` and ``settle``: the TorqueSwitch closing, each finger's breakaway, the settling;
3. ``lift``: the lift test (the hand rises 10 cm and holds);
4. ``hold K`` for K = 0..5: the hold test along +x, -x, +y, -y, +z, -z, each from the closed
   grasp on the table, with the table taken away and gravity pulling that way.

The verifier closes the hand once; the lift and every hold direction start from that closed
state.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from grasp_rl import hand
from grasp_rl.graspset import HOLD_DIRECTIONS, JOINT_NAMES, Grasp
from grasp_rl.sim.contacts import hand_object_contacts
from grasp_rl.sim.executor import GraspExecutor
from grasp_rl.verify.verifier import GraspVerifier, Verification

TICK_STEPS = 10
"""Physics steps per tick of the motion clock (20 ms at 2 ms)."""
APPROACH_TICKS = 15
APPROACH_DISTANCE = 0.08
"""How far back along the approach (m) the drawn approach starts."""
GAP_TICKS = 10
"""Ticks between two phases that do not follow each other in time (the hold directions)."""


def _pose(pos: np.ndarray, mat: np.ndarray) -> np.ndarray:
    out = np.eye(4)
    out[:3, :3] = mat.reshape(3, 3)
    out[:3, 3] = pos
    return out


@dataclass
class MotionRecorder:
    """The executor's recorder: one frame of state per call (`GraspExecutor.recorder`)."""

    executor: GraspExecutor
    phases: list[str] = field(default_factory=list)
    steps: list[int] = field(default_factory=list)
    """Physics steps since the state was reset (MuJoCo's time over the timestep)."""
    palm: list[np.ndarray] = field(default_factory=list)
    object: list[np.ndarray] = field(default_factory=list)
    joints: list[np.ndarray] = field(default_factory=list)
    locks: list[np.ndarray] = field(default_factory=list)
    gravity: list[np.ndarray] = field(default_factory=list)
    parts: list[int] = field(default_factory=list)

    def __post_init__(self) -> None:
        idx = self.executor.index
        self._joints = [idx.joint_qpos[name] for name in JOINT_NAMES]
        self._locks = [idx.equalities[name] for name in hand.LOCK_EQUALITIES]

    def __call__(self, phase: str, data: mujoco.MjData) -> None:
        ex, idx = self.executor, self.executor.index
        self.phases.append(phase)
        self.steps.append(round(data.time / ex.model.opt.timestep))
        self.palm.append(_pose(data.xpos[idx.palm_body], data.xmat[idx.palm_body]))
        self.object.append(_pose(data.xpos[idx.object_body], data.xmat[idx.object_body]))
        self.joints.append(data.qpos[self._joints].copy())
        self.locks.append(data.eq_active[self._locks].astype(bool))
        self.gravity.append(ex.model.opt.gravity.copy())
        contacts = hand_object_contacts(
            ex.model, data, idx.hand_geoms, idx.object_geoms, idx.object_body
        )
        self.parts.append(len({c.finger for c in contacts}))


@dataclass(frozen=True, eq=False)
class GraspMotion:
    """The frames of one grasp's motion, in order; F frames."""

    phases: tuple[str, ...]
    """(F,) ``approach``, ``place``, ``close``, ``settle``, ``lift``, ``hold K``."""
    ticks: np.ndarray
    """(F,) int, strictly increasing: when each frame is shown (`TICK_STEPS` steps a tick)."""
    palm: np.ndarray
    """(F, 4, 4) the palm frame in the object's rest frame (the world)."""
    object: np.ndarray
    """(F, 4, 4) the object frame in the world."""
    joints: np.ndarray
    """(F, 8) joint angles in `JOINT_NAMES` order."""
    locks: np.ndarray
    """(F, 3) bool: F1, F2, F3 broken away (proximal locked)."""
    gravity: np.ndarray
    """(F, 3) gravity, m/s²."""
    parts: np.ndarray
    """(F,) int parts of the hand (f1 f2 f3 palm) touching the object."""
    verification: Verification

    def __len__(self) -> int:
        return len(self.phases)

    def segments(self) -> list[tuple[str, int, int]]:
        """(phase, first, end) index ranges of the runs of one phase, in order."""
        out: list[tuple[str, int, int]] = []
        for i, phase in enumerate(self.phases):
            if out and out[-1][0] == phase:
                out[-1] = (phase, out[-1][1], i + 1)
            else:
                out.append((phase, i, i + 1))
        return out

    def object_in_palm(self) -> np.ndarray:
        """(F, 3) the object's origin in the palm frame."""
        rel = self.object[:, :3, 3] - self.palm[:, :3, 3]
        return np.einsum("fji,fj->fi", self.palm[:, :3, :3], rel)


def _approach(grasp: Grasp, frames: int) -> dict[str, np.ndarray]:
    """The drawn approach: the open hand moving in along palm z onto the grasp pose."""
    t = np.linspace(0.0, 1.0, frames)
    ease = 3 * t**2 - 2 * t**3
    palm = np.repeat(grasp.transform[None], frames, axis=0)
    palm[:, :3, 3] -= ((1.0 - ease) * APPROACH_DISTANCE)[:, None] * grasp.transform[:3, 2]
    joints = np.zeros((frames, len(JOINT_NAMES)))
    for name in hand.SPREAD_JOINTS:
        joints[:, JOINT_NAMES.index(name)] = grasp.spread
    return {"palm": palm, "joints": joints}


def _ticks(phases: list[str], steps: list[int], first: int) -> np.ndarray:
    """When each recorded frame is shown: `TICK_STEPS` steps a tick within a run of the
    simulation, `GAP_TICKS` between runs that start from a copied state (the hold tests)."""
    ticks = np.empty(len(phases), dtype=np.int64)
    base, family = first - round(steps[0] / TICK_STEPS) if steps else first, None
    for i, (phase, step) in enumerate(zip(phases, steps, strict=True)):
        run = phase if phase.startswith("hold") else "grasp"
        if family is not None and run != family:
            base = int(ticks[i - 1]) + GAP_TICKS - round(step / TICK_STEPS)
        family = run
        ticks[i] = base + round(step / TICK_STEPS)
    return ticks


def record_motion(verifier: GraspVerifier, grasp: Grasp) -> GraspMotion:
    """Verify `grasp` once more, recording its states, and build its motion."""
    recorder = MotionRecorder(verifier.executor)
    verification = verifier.verify(grasp.transform, grasp.spread, recorder=recorder)
    n, r = APPROACH_TICKS, len(recorder.phases)
    approach = _approach(grasp, n)
    ticks = np.concatenate([np.arange(n), _ticks(recorder.phases, recorder.steps, n)])
    keep = np.append(ticks[1:] != ticks[:-1], True)  # of frames shown at one tick, the last
    gravity = verifier.executor.model.opt.gravity
    columns = {
        "palm": np.concatenate([approach["palm"], np.reshape(recorder.palm, (r, 4, 4))]),
        "object": np.concatenate(
            [np.repeat(np.eye(4)[None], n, 0), np.reshape(recorder.object, (r, 4, 4))]
        ),
        "joints": np.concatenate([approach["joints"], np.reshape(recorder.joints, (r, -1))]),
        "locks": np.concatenate([np.zeros((n, 3), bool), np.reshape(recorder.locks, (r, 3))]),
        "gravity": np.concatenate(
            [np.repeat(gravity[None], n, 0), np.reshape(recorder.gravity, (r, 3))]
        ),
        "parts": np.concatenate([np.zeros(n, np.int64), np.asarray(recorder.parts, np.int64)]),
    }
    phases = np.array(["approach"] * n + recorder.phases, dtype=object)
    return GraspMotion(
        phases=tuple(phases[keep]),
        ticks=ticks[keep],
        verification=verification,
        **{name: value[keep] for name, value in columns.items()},
    )


def hold_label(index: int) -> str:
    """``+x`` ... ``-z``: the pull direction of hold phase `index`."""
    return HOLD_DIRECTIONS[index]
