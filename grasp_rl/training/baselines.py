"""The sampling baselines as runs: what a user would pick instead of the learners.

Each is driven through the one loop like every method, one grasp trial per loop step (an
"episode", so that progress, checkpoints, Ctrl-C, resume and the Rerun log are the loop's),
and tries a grasp only where a search may (`GraspEvaluator.allowed`: free of collisions and,
with ``env.reachable_only``, within reach of the closing fingers): a pose that is not is
drawn again, counted in ``samples_rejected``, and costs no trial. Trials, physics
evaluations and grasps are counted as for the learners. A run ends when ``budget`` trials or
``episodes`` episodes are spent.

- `RandomRun` (``random``): cells of the lattice uniformly at random without replacement
  (grasp_rl.search.baselines.uniform); it also ends when every cell was drawn.
- `SurfaceRun` (``surface``): surface-normal samples, continuous poses
  (grasp_rl.search.baselines.surface, config ``[surface]``).
- `AnnealingRun` (``annealing``): GraspIt!'s simulated-annealing planner on the contact
  energy (grasp_rl.search.baselines.annealing, config ``[annealing]``); every annealing run's
  best list is tried in MuJoCo, best first, then a new annealing run starts.

The continuous searches record their grasps without a lattice state and report
``state_space_cells`` as None.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path
from typing import Any

import numpy as np

from grasp_rl.core.checkpoint import restore_rng, rng_state
from grasp_rl.graspset import GraspSet, load_h5, max_radius
from grasp_rl.objects.model import GraspObject
from grasp_rl.search.baselines.annealing import AnnealingCounts, PlannedGrasp, SearchSpace, anneal
from grasp_rl.search.baselines.energy import HandContacts, SurfaceDistance, contact_energy
from grasp_rl.search.baselines.surface import SurfaceSampler
from grasp_rl.search.baselines.uniform import CellIndex, CellSampler
from grasp_rl.search.evaluation import Evaluation, GraspCollector, GraspEvaluator, duplicate_rule
from grasp_rl.search.grid import Cell, Grid
from grasp_rl.search.pose_evaluation import PoseCollector, PoseEvaluator, PoseKey, PoseTable
from grasp_rl.training import rundir
from grasp_rl.training.config import TrainConfig
from grasp_rl.training.loop import EpisodeRecord
from grasp_rl.training.run import EpisodeHook, RunBase


def _seed(seed: int, *keys: int) -> np.random.Generator:
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence([seed, *keys])))


class _TrialRun(RunBase):
    """One grasp trial per episode: budget, episode cap, records and trial counter."""

    def __init__(
        self,
        config: TrainConfig,
        run_dir: Path,
        *,
        obj: GraspObject | None = None,
        on_episode: EpisodeHook | None = None,
    ) -> None:
        super().__init__(config, run_dir, obj=obj, on_episode=on_episode)
        self.grasp_trials = 0
        self.samples_rejected = 0
        """Poses drawn where no grasp may be tried (collision, or out of reach)."""

    def _spent(self) -> bool:
        budget = self.config.budget
        return self.episodes_done >= self.config.episodes or (
            budget is not None and self.grasp_trials >= budget
        )

    def _record(
        self, key: Cell | PoseKey, grid: Grid | PoseTable, evaluation: Evaluation, new: bool
    ) -> EpisodeRecord:
        """The loop's record of the trial just made at `key` of `grid`."""
        self._curve_point()
        return EpisodeRecord(
            episode=self.episodes_done,
            path=(key,),  # type: ignore[arg-type]  # one cell, or one pose key
            grid=grid,
            episode_return=float(evaluation.reward),
            new_grasp=new,
            evaluation=evaluation,
            trial=self.grasp_trials,
            exploration=0.0,
            cutoff=None,
            grasps=len(self.grasp_set),
            table_entries=0,
            outcome="grasp",
        )

    def progress_position(self) -> int:
        return self.grasp_trials

    def progress_total(self) -> tuple[int, str]:
        budget = self.config.budget
        return (budget if budget is not None else self.config.episodes), "trial"

    def _grasp_trials(self) -> int:
        return self.grasp_trials

    def _trial_state(self) -> dict[str, Any]:
        return {"grasp_trials": self.grasp_trials, "samples_rejected": self.samples_rejected}

    def _load_trial_state(self, state: dict[str, Any]) -> None:
        self.grasp_trials = int(state["grasp_trials"])
        self.samples_rejected = int(state["samples_rejected"])


class RandomRun(_TrialRun):
    """Uniformly random allowed cells of the lattice, without replacement."""

    def __init__(
        self,
        config: TrainConfig,
        run_dir: Path,
        *,
        obj: GraspObject | None = None,
        on_episode: EpisodeHook | None = None,
    ) -> None:
        super().__init__(config, run_dir, obj=obj, on_episode=on_episode)
        grid = Grid.around(config.grid, self.obj.mesh.bounds)
        self.evaluator = GraspEvaluator(
            self.obj,
            grid,
            reward_config=config.reward,
            prescreen=config.env.prescreen,
            duplicates=duplicate_rule(self.obj, self) if config.env.distinct else None,
        )
        self.collector = GraspCollector(grid, GraspSet.from_object(self.obj))
        self.index = CellIndex(grid)
        self.sampler = CellSampler(len(self.index), config.seed)
        self._next: Cell | None = None

    @property
    def grasp_set(self) -> GraspSet:
        return self.collector.grasp_set

    @property
    def completed(self) -> bool:
        """Every cell of the lattice was drawn."""
        return self._next is None and self.sampler.exhausted

    def _advance(self) -> Cell | None:
        """The next allowed cell drawn (None once every cell was drawn)."""
        reachable_only = self.config.env.reachable_only
        while self._next is None and not self.sampler.exhausted:
            index = self.sampler.draw()
            assert index is not None
            cell = self.index.cell(index)
            if self.evaluator.allowed(cell, reachable_only=reachable_only):
                self._next = cell
            else:
                self.samples_rejected += 1
        return self._next

    def done(self) -> bool:
        return self._spent() or self._advance() is None

    def run_episode(self) -> EpisodeRecord:
        cell = self._advance()
        if cell is None:
            raise RuntimeError("every cell was drawn: check done() first")
        self._next = None
        self.grasp_trials += 1
        self.episodes_done += 1
        evaluation = self.evaluator.evaluate(cell)
        new = self.collector.record(evaluation, episode=self.episodes_done, trial=self.grasp_trials)
        return self._record(cell, self.evaluator.grid, evaluation, new)

    def _evaluators(self) -> list[GraspEvaluator]:
        return [self.evaluator]

    def _counters(self) -> dict[str, Any]:
        return {
            "completed": self.completed,
            "samples_drawn": self.sampler.drawn,
            "samples_rejected": self.samples_rejected,
        }

    def _state(self) -> dict[str, Any]:
        pending = [] if self._next is None else list(self._next)
        return {
            **self._trial_state(),
            "sampler": self.sampler.state_dict(),
            "pending": np.array(pending, dtype=np.int64),
            "evaluator": self.evaluator.state_dict(),
        }

    def _load_state(self, state: dict[str, Any]) -> None:
        self._load_trial_state(state)
        self.sampler.load_state_dict(state["sampler"])
        pending = np.asarray(state["pending"]).tolist()
        self._next = tuple(int(v) for v in pending) if pending else None  # type: ignore[assignment]
        self.evaluator.load_state_dict(state["evaluator"])
        grasps = load_h5(self.run_dir / rundir.GRASPS)
        known = {g.state for g in grasps if g.state is not None}
        self.collector = GraspCollector(self.evaluator.grid, grasps, known)  # type: ignore[arg-type]


class _PoseRun(_TrialRun):
    """A search in continuous poses: a `PoseEvaluator`, a `PoseCollector`, and where to try
    next (`_find`, which subclasses implement)."""

    def __init__(
        self,
        config: TrainConfig,
        run_dir: Path,
        *,
        obj: GraspObject | None = None,
        on_episode: EpisodeHook | None = None,
    ) -> None:
        super().__init__(config, run_dir, obj=obj, on_episode=on_episode)
        self.evaluator = PoseEvaluator(
            self.obj,
            reward_config=config.reward,
            prescreen=config.env.prescreen,
            duplicates=duplicate_rule(self.obj, self) if config.env.distinct else None,
        )
        self.collector = PoseCollector(self.evaluator.table, GraspSet.from_object(self.obj))

    @property
    def grasp_set(self) -> GraspSet:
        return self.collector.grasp_set

    def _allowed(self, pose: np.ndarray, spread: float) -> bool:
        return self.evaluator.allowed(pose, spread, reachable_only=self.config.env.reachable_only)

    def _find(self) -> tuple[np.ndarray, float]:
        """The next pose and spread where a grasp may be tried."""
        raise NotImplementedError

    def done(self) -> bool:
        return self._spent()

    def run_episode(self) -> EpisodeRecord:
        pose, spread = self._find()
        self.grasp_trials += 1
        self.episodes_done += 1
        evaluation = self.evaluator.evaluate(pose, spread)
        new = self.collector.record(evaluation, episode=self.episodes_done, trial=self.grasp_trials)
        key: PoseKey = evaluation.cell  # type: ignore[assignment]
        return self._record(key, self.evaluator.table, evaluation, new)

    def _evaluators(self) -> list[PoseEvaluator]:  # type: ignore[override]
        return [self.evaluator]

    def _state_space_cells(self) -> int | None:
        return None

    def _pose_state(self) -> dict[str, Any]:
        return {**self._trial_state(), "evaluator": self.evaluator.state_dict()}

    def _load_pose_state(self, state: dict[str, Any]) -> None:
        self._load_trial_state(state)
        self.evaluator.load_state_dict(state["evaluator"])
        self.collector.grasp_set = load_h5(self.run_dir / rundir.GRASPS)


class SurfaceRun(_PoseRun):
    """Surface-normal samples (grasp_rl.search.baselines.surface), each tried once."""

    def __init__(
        self,
        config: TrainConfig,
        run_dir: Path,
        *,
        obj: GraspObject | None = None,
        on_episode: EpisodeHook | None = None,
    ) -> None:
        super().__init__(config, run_dir, obj=obj, on_episode=on_episode)
        self.sampler = SurfaceSampler(self.obj.mesh, config.surface)
        self.rng = _seed(config.seed)
        self.samples_drawn = 0

    def _find(self) -> tuple[np.ndarray, float]:
        while True:
            sample = self.sampler.sample(self.rng)
            self.samples_drawn += 1
            if self._allowed(sample.pose, sample.spread):
                return sample.pose, sample.spread
            self.samples_rejected += 1

    def _counters(self) -> dict[str, Any]:
        return {"samples_drawn": self.samples_drawn, "samples_rejected": self.samples_rejected}

    def _state(self) -> dict[str, Any]:
        return {**self._pose_state(), "rng": rng_state(self.rng), "drawn": self.samples_drawn}

    def _load_state(self, state: dict[str, Any]) -> None:
        self._load_pose_state(state)
        self.rng = restore_rng(state["rng"])
        self.samples_drawn = int(state["drawn"])


class AnnealingRun(_PoseRun):
    """GraspIt!'s simulated annealing on the contact energy; each annealing run's best list is
    tried best first (grasp_rl.search.baselines.annealing)."""

    def __init__(
        self,
        config: TrainConfig,
        run_dir: Path,
        *,
        obj: GraspObject | None = None,
        on_episode: EpisodeHook | None = None,
    ) -> None:
        super().__init__(config, run_dir, obj=obj, on_episode=on_episode)
        c = config.annealing
        self.space = SearchSpace.around(self.obj.mesh.bounds, config.grid.workspace_margin, c)
        self.surface = SurfaceDistance(self.obj.mesh)
        self.contacts = HandContacts()
        self.radius = max_radius(self.obj.mesh, self.obj.com)
        self.planned: list[PlannedGrasp] = []
        """What is left of the last annealing run's best list, best first."""
        self.annealing_runs = 0
        self.totals = AnnealingCounts()
        self.annealing_time_s = 0.0

    def energy(self, pose: np.ndarray, spread: float) -> float:
        """The contact energy of the open hand at `pose` and `spread`."""
        points, normals = self.contacts.at(pose, spread)
        return contact_energy(
            points, normals, self.surface, self.config.annealing.misalignment_weight
        )

    def _anneal(self) -> None:
        """One annealing run, seeded by the run's seed and its index."""
        started = time.process_time()
        result = anneal(
            self.space,
            self.energy,
            self.evaluator.collides,
            self.config.annealing,
            _seed(self.config.seed, self.annealing_runs),
            self.radius,
        )
        self.annealing_time_s += time.process_time() - started
        self.annealing_runs += 1
        self.totals.add(result.counts)
        self.planned = list(result.best)

    def _find(self) -> tuple[np.ndarray, float]:
        while True:
            if not self.planned:
                self._anneal()
            state = self.planned.pop(0)
            if self._allowed(state.pose, state.spread):
                return state.pose, state.spread
            self.samples_rejected += 1

    def _counters(self) -> dict[str, Any]:
        t = self.totals
        return {
            "annealing_runs": self.annealing_runs,
            "annealing_steps": t.steps,
            "annealing_failed_steps": t.failed_steps,
            "energy_evaluations": t.energy_evaluations,
            "annealing_collision_checks": t.collision_checks,
            "annealing_cpu_s": round(self.annealing_time_s, 3),
            "samples_rejected": self.samples_rejected,
        }

    def _state(self) -> dict[str, Any]:
        t, planned = self.totals, self.planned
        return {
            **self._pose_state(),
            "annealing_runs": self.annealing_runs,
            "totals": dataclasses.asdict(t),
            "annealing_time_s": self.annealing_time_s,
            "planned": {
                "poses": np.array([s.pose for s in planned], dtype=float).reshape(-1, 4, 4),
                "spreads": np.array([s.spread for s in planned], dtype=float),
                "energies": np.array([s.energy for s in planned], dtype=float),
                "steps": np.array([s.step for s in planned], dtype=np.int64),
            },
        }

    def _load_state(self, state: dict[str, Any]) -> None:
        self._load_pose_state(state)
        self.annealing_runs = int(state["annealing_runs"])
        self.totals = AnnealingCounts(**{k: int(v) for k, v in state["totals"].items()})
        self.annealing_time_s = float(state["annealing_time_s"])
        p = state["planned"]
        self.planned = [
            PlannedGrasp(np.array(pose), float(spread), float(energy), int(step))
            for pose, spread, energy, step in zip(
                np.asarray(p["poses"]).reshape(-1, 4, 4),
                p["spreads"],
                p["energies"],
                p["steps"],
                strict=True,
            )
        ]
