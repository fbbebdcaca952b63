"""Grasp outcomes at continuous palm poses, for the searches that are not on a lattice.

`GraspEvaluator` (grasp_rl.search.evaluation) answers lattice cells; `PoseEvaluator` is its
equivalent for a (4, 4) palm pose and a spread, with the same sources, cheapest first
(open hand in collision, closing sweep that misses, with `duplicates` set a pose that is the
same grasp as one found already, MuJoCo physics), the same collision
checker, executor and reward, and the same counters: `physics_evaluations` counts the MuJoCo
runs only. Nothing is cached across poses, as a continuous search never repeats one. Each
evaluated pose gets a key ``(index,)`` in a `PoseTable`, which plays the lattice's part for the
Rerun log and the episode records (``pose(key)``, ``spread(key)``); `PoseCollector` adds the
stable grasps to the grasp set, with no lattice state (``Grasp.state`` is None).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from grasp_rl.collision.checker import HandCollisionChecker
from grasp_rl.graspset import GraspItDuplicates, GraspSet
from grasp_rl.objects.model import GraspObject
from grasp_rl.search.evaluation import (
    Evaluation,
    Source,
    duplicate_evaluation,
    grasp_of,
    score_outcome,
)
from grasp_rl.search.reward import TERMS, RewardConfig, grasp_reward
from grasp_rl.sim.executor import ExecutorSettings, GraspExecutor

PoseKey = tuple[int]
"""``(index,)``: where an evaluated pose stands in its `PoseTable`."""


def snap_spread(spread: float, step_deg: float) -> float:
    """`spread` (radians) rounded to a multiple of `step_deg` degrees, within [0, pi].

    The collision checker builds the open and closing hand once per spread value and keeps
    about a hundred closing sweeps, so continuous searches take spreads at a fine, fixed
    resolution: the same prescreen then costs a lookup instead of ~15 ms per new value."""
    step = math.radians(step_deg)
    return float(min(max(round(spread / step) * step, 0.0), math.pi))


@dataclass
class PoseTable:
    """Every pose a continuous search evaluated, in order: ``pose(key)`` and ``spread(key)``
    as a lattice's `Grid` gives them for a cell."""

    transforms: list[np.ndarray] = field(default_factory=list)
    spreads: list[float] = field(default_factory=list)

    def add(self, transform: np.ndarray, spread: float) -> PoseKey:
        self.transforms.append(np.array(transform, dtype=float))
        self.spreads.append(float(spread))
        return (len(self.spreads) - 1,)

    def pose(self, key: PoseKey) -> np.ndarray:
        """(4, 4) palm frame in the object frame."""
        return self.transforms[key[0]].copy()

    def spread(self, key: PoseKey) -> float:
        """Spread angle, radians."""
        return self.spreads[key[0]]

    def __len__(self) -> int:
        return len(self.spreads)

    def arrays(self) -> dict[str, np.ndarray]:
        return {
            "transforms": np.array(self.transforms, dtype=float).reshape(-1, 4, 4),
            "spreads": np.array(self.spreads, dtype=float),
        }

    @classmethod
    def from_arrays(cls, data: dict[str, Any]) -> PoseTable:
        transforms = np.asarray(data["transforms"], dtype=float).reshape(-1, 4, 4)
        return cls(list(transforms), [float(s) for s in np.asarray(data["spreads"])])


@dataclass
class PoseEvaluator:
    """Grasp outcomes at continuous poses, with the lattice evaluator's sources and counters."""

    obj: GraspObject
    reward_config: RewardConfig = field(default_factory=RewardConfig)
    executor_settings: ExecutorSettings | None = None
    prescreen: bool = True
    duplicates: GraspItDuplicates | None = None
    """The grasps found so far, when the search looks for distinct grasps only
    (`GraspEvaluator.duplicates`)."""
    physics_evaluations: int = 0
    prescreen_answers: int = 0
    collision_answers: int = 0
    duplicate_answers: int = 0
    table: PoseTable = field(default_factory=PoseTable)
    _last: tuple[bytes, float, bool, bool | None] | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        self.checker = HandCollisionChecker.for_object(self.obj)
        self.executor = GraspExecutor(self.obj, settings=self.executor_settings)

    def _checks(self, pose: np.ndarray, spread: float, *, sweep: bool) -> tuple[bool, bool | None]:
        """(collides, reaches) of the last pose asked about, so that a search that checks a
        pose before it evaluates it pays for the closing sweep once."""
        key = (np.asarray(pose, dtype=float).tobytes(), float(spread))
        if self._last is None or self._last[:2] != key:
            self._last = (*key, self.checker.collides(pose, spread), None)
        collides, reaches = self._last[2], self._last[3]
        if sweep and reaches is None:
            reaches = not collides and self.checker.closing_sweep_hits(pose, spread)
            self._last = (*key, collides, reaches)
        return collides, reaches

    def collides(self, pose: np.ndarray, spread: float) -> bool:
        """True when the open hand at `pose` intersects the object or the table."""
        return self._checks(pose, spread, sweep=False)[0]

    def reaches(self, pose: np.ndarray, spread: float) -> bool:
        """True when the open hand at `pose` is free and its closing fingers can touch the
        object."""
        return bool(self._checks(pose, spread, sweep=True)[1])

    def allowed(self, pose: np.ndarray, spread: float, *, reachable_only: bool) -> bool:
        """The rule of `GraspEvaluator.allowed`: free of collisions, and with
        `reachable_only` within reach of the closing fingers."""
        return self.reaches(pose, spread) if reachable_only else not self.collides(pose, spread)

    def evaluate(self, pose: np.ndarray, spread: float) -> Evaluation:
        """The grasp outcome at `pose` and `spread`; its ``cell`` is the pose's key in
        `table`."""
        key = self.table.add(pose, spread)
        if self.collides(pose, spread):
            evaluation = self._without_physics(key, "collision")
            self.collision_answers += 1
        elif self.prescreen and not self.reaches(pose, spread):
            evaluation = self._without_physics(key, "prescreen")
            self.prescreen_answers += 1
        elif self.duplicates is not None and self.duplicates.covers(pose):
            evaluation = duplicate_evaluation(key, self.reward_config)
            self.duplicate_answers += 1
        else:
            outcome = self.executor.execute(pose, spread)
            reward, info = score_outcome(outcome, self.obj, self.reward_config)
            evaluation = Evaluation(
                key,  # type: ignore[arg-type]  # a pose key where the lattice has a cell
                "physics",
                reward,
                {name: float(info[name]) for name in TERMS},
                float(info["epsilon"]),
                float(info["volume"]),
                outcome.n_contacts,
                outcome,
            )
            self.physics_evaluations += 1
        return evaluation

    def _without_physics(self, key: PoseKey, source: Source) -> Evaluation:
        empty = np.zeros((0, 3))
        reward, info = grasp_reward(
            empty,
            empty,
            mu=self.obj.friction,
            center=self.obj.com,
            torque_scale=self.obj.torque_scale,
            collision=source == "collision",
            config=self.reward_config,
        )
        terms = {name: float(info[name]) for name in TERMS}
        return Evaluation(key, source, reward, terms, 0.0, 0.0, 0)  # type: ignore[arg-type]

    # -- checkpoints ----------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        """Counters and the evaluated poses (the stable grasps live in the grasp set)."""
        return {
            "physics_evaluations": self.physics_evaluations,
            "prescreen_answers": self.prescreen_answers,
            "collision_answers": self.collision_answers,
            "duplicate_answers": self.duplicate_answers,
            "table": self.table.arrays(),
        }

    def load_state_dict(self, data: dict[str, Any]) -> None:
        self.physics_evaluations = int(data["physics_evaluations"])
        self.prescreen_answers = int(data["prescreen_answers"])
        self.collision_answers = int(data["collision_answers"])
        self.duplicate_answers = int(data.get("duplicate_answers", 0))
        saved = PoseTable.from_arrays(data["table"])
        self.table.transforms[:], self.table.spreads[:] = saved.transforms, saved.spreads
        self._last = None


@dataclass
class PoseCollector:
    """Adds every stable grasp of a continuous search to the grasp set (no two poses of such
    a search are the same, so each stable one is new)."""

    table: PoseTable
    grasp_set: GraspSet

    def record(self, evaluation: Evaluation, *, episode: int, trial: int) -> bool:
        """Add the grasp if it is stable; returns True when it was added."""
        if not evaluation.stable:
            return False
        key: PoseKey = evaluation.cell  # type: ignore[assignment]
        self.grasp_set.add(
            grasp_of(
                evaluation,
                self.table.pose(key),
                self.table.spread(key),
                episode=episode,
                trial=trial,
                state=None,
            )
        )
        return True

    def __len__(self) -> int:
        return len(self.grasp_set)
