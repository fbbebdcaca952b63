"""Grasp outcomes per lattice cell, shared by every search method.

The simulation is deterministic, so the outcome of a cell is computed once and cached. These
sources answer a cell, cheapest first:

1. ``collision``: the open hand intersects the object or the table (python-fcl) — the pose
   is rejected without physics;
2. ``prescreen``: the volume the fingers sweep while closing (with a safety margin) misses the
   object, so physics could only report no contact — the reward of a miss, without physics;
3. ``duplicate`` (only with `duplicates` set, a search for distinct grasps): the pose is the
   same grasp by GraspIt!'s rule as one found already — the reward of a grasp without force
   closure (``reward.no_closure``), so that the learners cut it off and move on, without
   physics;
4. ``physics``: the MuJoCo grasp executor closes the hand; its contacts feed the GWS reward.

`physics_evaluations` counts the last kind only (cache misses that ran MuJoCo).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from grasp_rl.collision.checker import HandCollisionChecker
from grasp_rl.graspset import (
    JOINT_NAMES,
    Contacts,
    Grasp,
    GraspItDuplicates,
    GraspSet,
    max_radius,
)
from grasp_rl.objects.model import GraspObject
from grasp_rl.search.grid import Cell, Grid
from grasp_rl.search.reward import TERMS, RewardConfig, grasp_reward
from grasp_rl.sim.executor import ExecutorSettings, GraspExecutor, GraspOutcome

Source = Literal["collision", "prescreen", "physics", "duplicate"]
_SOURCES: tuple[Source, ...] = ("collision", "prescreen", "physics", "duplicate")
"""In checkpoint order (an index per cached cell): new sources go last."""


@dataclass(frozen=True)
class Evaluation:
    """What one grasp at one cell gave."""

    cell: Cell
    source: Source
    reward: float
    terms: dict[str, float]
    epsilon: float
    volume: float
    n_contacts: int
    outcome: GraspOutcome | None = None
    """The executor's full report (physics only)."""

    @property
    def stable(self) -> bool:
        """A grasp the reward rule calls stable (outcome ``"closure"``: epsilon > 0 and the
        rule's minimums met, so its reward is its quality term): one the search is looking
        for. A ``"weak"`` grasp keeps its epsilon here but is not stable."""
        return self.epsilon > 0.0 and self.terms.get("quality", 0.0) > 0.0


@dataclass
class GraspEvaluator:
    """Caches grasp outcomes per cell and counts what they cost."""

    obj: GraspObject
    grid: Grid
    reward_config: RewardConfig = field(default_factory=RewardConfig)
    executor_settings: ExecutorSettings | None = None
    prescreen: bool = True
    duplicates: GraspItDuplicates | None = None
    """The grasps found so far, when the search looks for distinct grasps only: a cell that
    duplicates one of them is answered without physics (source ``duplicate``)."""
    physics_evaluations: int = 0
    prescreen_answers: int = 0
    collision_answers: int = 0
    duplicate_answers: int = 0
    _cache: dict[Cell, Evaluation] = field(default_factory=dict, repr=False)
    _collides: dict[Cell, bool] = field(default_factory=dict, repr=False)
    _reaches: dict[Cell, bool] = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        self.checker = HandCollisionChecker.for_object(self.obj)
        self.executor = GraspExecutor(self.obj, settings=self.executor_settings)

    def collides(self, cell: Cell) -> bool:
        """True when the open hand at `cell` intersects the object or the table."""
        hit = self._collides.get(cell)
        if hit is None:
            hit = self.checker.collides(self.grid.pose(cell), self.grid.spread(cell))
            self._collides[cell] = hit
        return hit

    def reaches(self, cell: Cell) -> bool:
        """True when the open hand at `cell` is free and its closing fingers can touch the
        object (the grasp there is worth a physics run)."""
        hit = self._reaches.get(cell)
        if hit is None:
            hit = not self.collides(cell) and self.checker.closing_sweep_hits(
                self.grid.pose(cell), self.grid.spread(cell)
            )
            self._reaches[cell] = hit
        return hit

    def allowed(self, cell: Cell, *, reachable_only: bool) -> bool:
        """Where a search may put the open hand (and try a grasp): free of collisions, and
        with `reachable_only` where the closing fingers can touch the object. The one rule
        the env's masks, its start poses and the baselines share."""
        return self.reaches(cell) if reachable_only else not self.collides(cell)

    def evaluate(self, cell: Cell) -> Evaluation:
        """The grasp outcome at `cell` (from the cache when known)."""
        known = self._cache.get(cell)
        if known is not None:
            return known
        if self.collides(cell):
            evaluation = self._without_physics(cell, "collision")
            self.collision_answers += 1
        elif self.prescreen and not self.reaches(cell):
            evaluation = self._without_physics(cell, "prescreen")
            self.prescreen_answers += 1
        elif self._duplicate(cell):
            evaluation = duplicate_evaluation(cell, self.reward_config)
            self.duplicate_answers += 1
        else:
            return self.store(self._physics(cell))
        self._cache[cell] = evaluation
        return evaluation

    def needs_physics(self, cell: Cell) -> bool:
        """True when `evaluate(cell)` would run MuJoCo (not known, not answered without it):
        the evaluations worth handing to another process (grasp_rl.search.parallel)."""
        if cell in self._cache or self.collides(cell):
            return False
        return (not self.prescreen or self.reaches(cell)) and not self._duplicate(cell)

    def _duplicate(self, cell: Cell) -> bool:
        return self.duplicates is not None and self.duplicates.covers(self.grid.pose(cell))

    def store(self, evaluation: Evaluation) -> Evaluation:
        """Keep a physics evaluation made elsewhere (`physics_evaluation` in a worker) as if
        `evaluate` had made it; the one already known for its cell wins. With `duplicates`,
        a stable grasp that has become the same grasp as one found while it was simulated
        is kept as a ``duplicate`` answer (its physics run still counts)."""
        known = self._cache.get(evaluation.cell)
        if known is not None:
            return known
        self.physics_evaluations += 1
        if evaluation.stable and self._duplicate(evaluation.cell):
            evaluation = duplicate_evaluation(evaluation.cell, self.reward_config)
            self.duplicate_answers += 1
        self._cache[evaluation.cell] = evaluation
        return evaluation

    # -- checkpoints ----------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        """Counters and cached outcomes as arrays (the executor reports are not kept: the
        stable grasps they describe live in the grasp set)."""
        entries = list(self._cache.values())
        names = sorted({name for e in entries for name in e.terms})
        return {
            "physics_evaluations": self.physics_evaluations,
            "prescreen_answers": self.prescreen_answers,
            "collision_answers": self.collision_answers,
            "duplicate_answers": self.duplicate_answers,
            "term_names": names,
            "cells": np.array([e.cell for e in entries], dtype=np.int64).reshape(-1, 7),
            "source": np.array([_SOURCES.index(e.source) for e in entries], dtype=np.int8),
            "reward": np.array([e.reward for e in entries], dtype=float),
            "terms": np.array(
                [[e.terms.get(n, 0.0) for n in names] for e in entries], dtype=float
            ).reshape(len(entries), len(names)),
            "epsilon": np.array([e.epsilon for e in entries], dtype=float),
            "volume": np.array([e.volume for e in entries], dtype=float),
            "n_contacts": np.array([e.n_contacts for e in entries], dtype=np.int64),
        }

    def load_state_dict(self, data: dict[str, Any]) -> None:
        self.physics_evaluations = int(data["physics_evaluations"])
        self.prescreen_answers = int(data["prescreen_answers"])
        self.collision_answers = int(data["collision_answers"])
        self.duplicate_answers = int(data.get("duplicate_answers", 0))
        names = list(data["term_names"])
        self._cache = {}
        for row, cell in enumerate(np.asarray(data["cells"]).reshape(-1, 7)):
            key = tuple(int(v) for v in cell)
            self._cache[key] = Evaluation(
                key,
                _SOURCES[int(data["source"][row])],
                float(data["reward"][row]),
                {n: float(data["terms"][row][i]) for i, n in enumerate(names)},
                float(data["epsilon"][row]),
                float(data["volume"][row]),
                int(data["n_contacts"][row]),
            )

    def _without_physics(self, cell: Cell, source: Source) -> Evaluation:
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
        return Evaluation(cell, source, reward, _terms(info), 0.0, 0.0, 0)

    def _physics(self, cell: Cell) -> Evaluation:
        return physics_evaluation(
            self.executor,
            self.obj,
            self.reward_config,
            cell,
            self.grid.pose(cell),
            self.grid.spread(cell),
        )


def duplicate_rule(obj: GraspObject, grasps: Any) -> GraspItDuplicates:
    """GraspIt!'s duplicate test against the grasps found so far (`grasps`: a grasp set, or
    the run or env that holds it), at `obj`'s size (its largest centre-of-mass-to-vertex
    distance): what a search for distinct grasps sets as its evaluator's `duplicates`."""
    return GraspItDuplicates(grasps, max_radius(obj.mesh, obj.com))


def duplicate_evaluation(key: Any, config: RewardConfig) -> Evaluation:
    """The answer at a pose that duplicates a grasp found already: a trial without force
    closure (``config.no_closure``), which neither ran physics nor is stable."""
    terms = dict.fromkeys(TERMS, 0.0)
    terms["no_closure"] = float(config.no_closure)
    return Evaluation(key, "duplicate", float(config.no_closure), terms, 0.0, 0.0, 0)


def physics_evaluation(
    executor: GraspExecutor,
    obj: GraspObject,
    reward_config: RewardConfig,
    cell: Cell,
    pose: np.ndarray,
    spread: float,
) -> Evaluation:
    """Close the hand at `pose` and `spread` in MuJoCo and score it with the method's reward:
    the evaluation of `cell` (the same in this process and in a worker)."""
    outcome = executor.execute(pose, spread)
    reward, info = score_outcome(outcome, obj, reward_config)
    return Evaluation(
        cell,
        "physics",
        reward,
        _terms(info),
        float(info["epsilon"]),
        float(info["volume"]),
        outcome.n_contacts,
        outcome,
    )


def score_outcome(
    outcome: GraspOutcome, obj: GraspObject, config: RewardConfig | None = None
) -> tuple[float, dict[str, Any]]:
    """The method's reward of an executed grasp, from its contacts and the object's centre of
    mass, torque scale and friction (see grasp_rl.search.reward for `info`)."""
    points = np.array([c.position for c in outcome.contacts]).reshape(-1, 3)
    normals = np.array([c.normal for c in outcome.contacts]).reshape(-1, 3)
    return grasp_reward(
        points,
        normals,
        mu=obj.friction,
        center=obj.com,
        torque_scale=obj.torque_scale,
        collision=outcome.collision,
        links=[c.link for c in outcome.contacts],
        config=config,
    )


def _terms(info: dict) -> dict[str, float]:
    return {name: float(info[name]) for name in TERMS}


@dataclass
class GraspCollector:
    """Keeps every stable grasp found, once per cell, with when it was found."""

    grid: Grid
    grasp_set: GraspSet
    known: set[Cell] = field(default_factory=set, repr=False)
    """Cells whose stable grasp is in the set (a grasp found again there is not new)."""

    def record(self, evaluation: Evaluation, *, episode: int, trial: int) -> bool:
        """Add the grasp if it is stable and new; returns True when it was added."""
        if not evaluation.stable or evaluation.cell in self.known:
            return False
        self.known.add(evaluation.cell)
        self.grasp_set.add(
            grasp_of(
                evaluation,
                self.grid.pose(evaluation.cell),
                self.grid.spread(evaluation.cell),
                episode=episode,
                trial=trial,
                state=evaluation.cell,
            )
        )
        return True

    def __len__(self) -> int:
        return len(self.known)


def grasp_of(
    evaluation: Evaluation,
    transform: np.ndarray,
    spread: float,
    *,
    episode: int,
    trial: int,
    state: tuple[int, ...] | None,
) -> Grasp:
    """The grasp-set entry of a stable grasp executed at `transform` and `spread` (the lattice
    and the continuous searches record their grasps alike)."""
    outcome = evaluation.outcome
    assert outcome is not None  # stable grasps come from physics
    contacts = outcome.contacts
    return Grasp(
        transform=transform,
        spread=spread,
        joint_positions=np.array([outcome.joint_positions[n] for n in JOINT_NAMES]),
        contacts=Contacts(
            positions=np.array([c.position for c in contacts]).reshape(-1, 3),
            normals=np.array([c.normal for c in contacts]).reshape(-1, 3),
            forces=np.array([c.force for c in contacts], dtype=float),
            links=tuple(c.link for c in contacts),
        ),
        epsilon=evaluation.epsilon,
        volume=evaluation.volume,
        reward=evaluation.reward,
        episode=episode,
        trial=trial,
        state=state,
    )
