"""Holding against gravity: does a closed grasp keep the object when gravity pulls any way?

The test follows DexGraspNet's validation of grasps: with the hand closed on the object, gravity
is turned to each test direction in turn (here ``model.opt.gravity``), the table is taken away
(it would carry the object), and the scene runs for up to a fixed time with the finger servos
holding their targets. The object is *held* in a direction if, at every check, it had moved less
than `HoldSettings.tolerance` relative to the palm, and at the end at least `min_parts` parts of
the hand (fingers or palm) still touch it.

Every direction starts from the same closed state: the grasp is executed once
(`GraspExecutor.execute`, contacts read at rest on the table), the state is copied, and each
direction restores the copy, so the result for a direction does not depend on the others
(`hold_closed` starts from a state closed by the caller, `hold_test` closes it itself). The
model's gravity and the table's collision flags are restored afterwards, so the executor runs
grasps exactly as before. An executor's `recorder` sees each direction ``hold K`` (K its
index) from its start and after every check.

**Early stop** (`HoldSettings.early_stop`, on by default). A direction ends as soon as its
verdict is settled: lost at the first check past the tolerance (as always), held at the first
check where the object has come to rest in the hand. At rest means: over the last `rest_steps`
it moved slower than `rest_speed` relative to the palm between every two checks, moving on at
that speed for the rest of the `steps` would keep it within `rest_margin` × `tolerance` of
where it started, and `min_parts` parts touch it. Measured on 500 mug grasps of the default
run (`scripts/bench/bench_verify.py --compare-full`): three quarters of the held directions
are at rest after 0.2 s (the median creeps at 0.06 mm/s after 1 s); of the directions lost,
the slowest slip within 1 cm of its start moves at 4 mm/s, four times `rest_speed`. What the
early stop cannot see is an object that sits still for most of the second and then breaks
loose (2 of the 500 grasps, 4 of 3,000 directions); every other verdict is the one of the
full second. ``early_stop=False`` (`FULL_HOLD`) runs every held direction for all `steps`:
the full protocol.
"""

from __future__ import annotations

import contextlib
import copy
from collections import deque
from collections.abc import Iterator
from dataclasses import dataclass

import mujoco
import numpy as np
import numpy.typing as npt

from grasp_rl.sim.contacts import hand_object_contacts
from grasp_rl.sim.executor import GraspExecutor, GraspOutcome

__all__ = ["FULL_HOLD", "HoldResult", "HoldSettings", "hold_closed", "hold_test"]


@dataclass(frozen=True)
class HoldSettings:
    """How hard and how long each direction pulls, and what counts as held."""

    acceleration: float = 9.81
    """Magnitude of the turned gravity, m/s^2 (1 g, as DexGraspNet)."""
    steps: int = 500
    """Physics steps per direction at most (1 s at 2 ms)."""
    chunk_steps: int = 25
    """Steps between two checks; a direction stops at the first check past the tolerance (the
    object is lost)."""
    tolerance: float = 0.02
    """Largest object displacement relative to the palm, metres (DexGraspNet: 2 cm)."""
    min_parts: int = 2
    """Parts of the hand (``f1 f2 f3 palm``) that must still touch the object at the end."""
    early_stop: bool = True
    """Stop a held direction as soon as the object is at rest in the hand (the module's
    docstring); False: every held direction runs all `steps` (the full protocol)."""
    rest_steps: int = 50
    """The window over which the object must be at rest (0.1 s at 2 ms; a multiple of
    `chunk_steps` checks it exactly, more is rounded up to whole checks)."""
    rest_speed: float = 0.001
    """At rest: slower than this relative to the palm between every two checks of the window,
    m/s."""
    rest_margin: float = 0.5
    """At rest: moving on at the window's highest speed until `steps` would keep the object
    within this share of `tolerance`."""

    def __post_init__(self) -> None:
        if not self.acceleration > 0 or not self.tolerance > 0:
            raise ValueError("acceleration and tolerance must be positive")
        if self.steps < 1 or self.chunk_steps < 1:
            raise ValueError("steps and chunk_steps must be >= 1")
        if self.min_parts < 1:
            raise ValueError("min_parts must be >= 1")
        if self.rest_steps < 1 or not self.rest_speed > 0 or not 0 < self.rest_margin <= 1:
            raise ValueError("rest_steps must be >= 1, rest_speed > 0, rest_margin in (0, 1]")

    @property
    def rest_checks(self) -> int:
        """Checks in the rest window (at least one)."""
        return -(-self.rest_steps // self.chunk_steps)


FULL_HOLD = HoldSettings(early_stop=False)
"""The full protocol: every held direction is pulled for the whole second."""


@dataclass(frozen=True, eq=False)
class HoldResult:
    """The closing and, per test direction, whether the object stayed in the hand."""

    outcome: GraspOutcome
    """The grasp as closed before any direction was tried (no lift)."""
    held: np.ndarray
    """(k,) bool per direction."""
    displacement: np.ndarray
    """(k,) largest object displacement relative to the palm, metres (at the checks made; NaN
    where nothing was simulated: a collision or no contact)."""
    steps: int
    """Physics steps of the hold phases (not the closing)."""


def _unit_directions(directions: npt.ArrayLike) -> np.ndarray:
    d = np.asarray(directions, dtype=float)
    d = d.reshape(1, 3) if d.shape == (3,) else d
    if d.ndim != 2 or d.shape[1] != 3 or not np.all(np.isfinite(d)):
        raise ValueError(f"directions must be finite (k, 3) vectors, got shape {d.shape}")
    norm = np.linalg.norm(d, axis=1)
    if np.any(norm == 0):
        raise ValueError("a direction is the zero vector")
    return d / norm[:, None]  # (k, 3)


@contextlib.contextmanager
def _pulled(executor: GraspExecutor, gravity: np.ndarray) -> Iterator[None]:
    """Gravity set to `gravity` and the table out of collision, restored on exit."""
    m, table = executor.model, executor.index.table_geom
    saved = m.opt.gravity.copy(), int(m.geom_contype[table]), int(m.geom_conaffinity[table])
    try:
        m.opt.gravity[:] = gravity
        m.geom_contype[table] = 0
        m.geom_conaffinity[table] = 0
        yield
    finally:
        m.opt.gravity[:] = saved[0]
        m.geom_contype[table], m.geom_conaffinity[table] = saved[1], saved[2]


def _object_in_palm(executor: GraspExecutor) -> np.ndarray:
    d, idx = executor.data, executor.index
    rot = d.xmat[idx.palm_body].reshape(3, 3)
    return rot.T @ (d.xpos[idx.object_body] - d.xpos[idx.palm_body])  # (3,)


def _parts_touching(executor: GraspExecutor) -> int:
    m, d, idx = executor.model, executor.data, executor.index
    contacts = hand_object_contacts(m, d, idx.hand_geoms, idx.object_geoms, idx.object_body)
    return len({c.finger for c in contacts})


def _hold_one(executor: GraspExecutor, s: HoldSettings, phase: str) -> tuple[bool, float, int]:
    m, d, record = executor.model, executor.data, executor.recorder
    dt = float(m.opt.timestep)
    start = _object_in_palm(executor)
    previous = start
    speeds: deque[float] = deque(maxlen=s.rest_checks)
    worst, steps = 0.0, 0
    if record is not None:
        record(phase, d)
    while steps < s.steps:
        n = min(s.chunk_steps, s.steps - steps)
        mujoco.mj_step(m, d, nstep=n)
        steps += n
        if record is not None:
            record(phase, d)
        here = _object_in_palm(executor)
        moved = float(np.linalg.norm(here - start))
        worst = max(worst, moved)
        if worst >= s.tolerance:
            return False, worst, steps
        if not s.early_stop or steps >= s.steps:
            continue
        speeds.append(float(np.linalg.norm(here - previous)) / (n * dt))
        previous = here
        if len(speeds) < s.rest_checks:
            continue
        speed = max(speeds)
        reach = max(worst, moved + speed * (s.steps - steps) * dt)
        if (
            speed < s.rest_speed
            and reach < s.rest_margin * s.tolerance
            and _parts_touching(executor) >= s.min_parts
        ):
            return True, worst, steps
    return _parts_touching(executor) >= s.min_parts, worst, steps


def hold_closed(
    executor: GraspExecutor,
    outcome: GraspOutcome,
    directions: npt.ArrayLike,
    settings: HoldSettings | None = None,
) -> HoldResult:
    """Pull the object along each of `directions` ((k, 3), object frame; normalised here),
    each from the executor's current state: the grasp `outcome` as `GraspExecutor.execute`
    closed it (no lift), or that state restored (`mujoco.mj_copyData`). The executor's data
    is left at the end of the last direction.

    A grasp that collides or touches nothing holds in no direction (nothing is simulated).
    Deterministic: the result depends on the state and the inputs only, bit for bit.
    """
    s = settings if settings is not None else HoldSettings()
    dirs = _unit_directions(directions)
    k = dirs.shape[0]
    if outcome.collision or outcome.n_contacts == 0:
        return HoldResult(outcome, np.zeros(k, dtype=bool), np.full(k, np.nan), 0)

    # A full copy (derived quantities included), so every direction starts bit-identically.
    closed = copy.copy(executor.data)
    held, displacement, steps = np.zeros(k, dtype=bool), np.zeros(k), 0
    for i, direction in enumerate(dirs):
        mujoco.mj_copyData(executor.data, executor.model, closed)
        with _pulled(executor, s.acceleration * direction):
            held[i], displacement[i], n = _hold_one(executor, s, f"hold {i}")
        steps += n
    return HoldResult(outcome, held, displacement, steps)


def hold_test(
    executor: GraspExecutor,
    pose: npt.ArrayLike,
    spread: float,
    directions: npt.ArrayLike,
    settings: HoldSettings | None = None,
) -> HoldResult:
    """Close the grasp at `pose` ((4, 4) palm in object frame) with `spread` (radians), then
    pull the object along each of `directions` ((k, 3), object frame; normalised here):
    `hold_closed` after `GraspExecutor.execute`.

    A grasp that collides or touches nothing holds in no direction (nothing is simulated).
    Deterministic: the result depends on the inputs only, bit for bit.
    """
    return hold_closed(executor, executor.execute(pose, spread), directions, settings)
