"""The brute-force baseline as a run: the grasp at every allowed cell, in the lattice's fixed
order, one cell per loop step (an "episode" of one grasp trial, so that progress, checkpoints,
Ctrl-C, resume and the Rerun log are the loop's, as for every method).

A cell is allowed as the env allows it (`grasp_rl.search.brute_force.allowed_cells`): free
of collisions, and with ``env.reachable_only`` within reach of the closing fingers. The run
ends when every cell was visited (``completed`` in the summary) or ``budget`` trials are
spent; ``episodes`` does not limit it.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

from grasp_rl.graspset import GraspSet, load_h5
from grasp_rl.objects.model import GraspObject
from grasp_rl.search.brute_force import allowed_cells
from grasp_rl.search.evaluation import GraspCollector, GraspEvaluator, duplicate_rule
from grasp_rl.search.grid import Cell, Grid
from grasp_rl.training import rundir
from grasp_rl.training.config import TrainConfig
from grasp_rl.training.loop import EpisodeRecord
from grasp_rl.training.run import EpisodeHook, RunBase


class BruteForceRun(RunBase):
    """Every allowed cell in the lattice's order (see the module docstring)."""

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
        self.grasp_trials = 0
        self.visited = 0
        """Cells of the lattice order passed so far (allowed or not)."""
        self.completed = False
        self._cells: Iterator[tuple[int, Cell]] | None = None
        self._next: Cell | None = None

    @property
    def grasp_set(self) -> GraspSet:
        return self.collector.grasp_set

    def _advance(self) -> Cell | None:
        """The next allowed cell (None when the lattice is exhausted)."""
        if self._next is None and not self.completed:
            if self._cells is None:
                self._cells = allowed_cells(
                    self.evaluator,
                    reachable_only=self.config.env.reachable_only,
                    start=self.visited,
                )
            found = next(self._cells, None)
            if found is None:
                self.completed = True
            else:
                self.visited, self._next = found[0] + 1, found[1]
        return self._next

    def done(self) -> bool:
        budget = self.config.budget
        if budget is not None and self.grasp_trials >= budget:
            return True
        return self._advance() is None

    def run_episode(self) -> EpisodeRecord:
        cell = self._advance()
        if cell is None:
            raise RuntimeError("the lattice is exhausted: check done() first")
        self._next = None
        self.grasp_trials += 1
        self.episodes_done += 1
        evaluation = self.evaluator.evaluate(cell)
        new = self.collector.record(evaluation, episode=self.episodes_done, trial=self.grasp_trials)
        self._curve_point()
        return EpisodeRecord(
            episode=self.episodes_done,
            path=(cell,),
            grid=self.evaluator.grid,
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

    def progress_total(self) -> tuple[int, str]:
        budget = self.config.budget
        return (budget if budget is not None else self.evaluator.grid.n_cells()), "trial"

    def progress_position(self) -> int:
        return self.grasp_trials

    def _evaluators(self) -> list[GraspEvaluator]:
        return [self.evaluator]

    def _grasp_trials(self) -> int:
        return self.grasp_trials

    def _counters(self) -> dict[str, Any]:
        return {"completed": self.completed, "cells_visited": self.visited}

    def _state(self) -> dict[str, Any]:
        return {
            "grasp_trials": self.grasp_trials,
            "visited": self.visited - (self._next is not None),  # the pending cell again
            "completed": self.completed,
            "evaluator": self.evaluator.state_dict(),
        }

    def _load_state(self, state: dict[str, Any]) -> None:
        self.grasp_trials = int(state["grasp_trials"])
        self.visited = int(state["visited"])
        self.completed = bool(state["completed"])
        self.evaluator.load_state_dict(state["evaluator"])
        grasps = load_h5(self.run_dir / rundir.GRASPS)
        known = {g.state for g in grasps if g.state is not None}
        self.collector = GraspCollector(self.evaluator.grid, grasps, known)
