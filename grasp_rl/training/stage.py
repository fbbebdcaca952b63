"""One stage of the learner cascade while it runs: its env, its learners, its counters.

A `Stage` owns a `GraspSearchEnv` on its own lattice (with its own evaluator and cache)
and its agent (`grasp_rl.agents.protocol.Agent`): a `CascadeAgent`, or one `TabularAgent`
over whole cells when the stages wrap the monolithic learner. Its episodes start at
`starts` (drawn with the env's generator) or, when that is None, at the env's approach
poses. The env's episode and trial counters continue those of the stages before, so that
grasps carry run-wide numbers.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from grasp_rl.agents.protocol import Agent, TableStats
from grasp_rl.env import GraspSearchEnv
from grasp_rl.search.evaluation import Evaluation
from grasp_rl.search.grid import Cell
from grasp_rl.training.loop import (
    DeferredGrasp,
    EpisodeResult,
    Evaluations,
    agent_episode,
    can_defer,
    finish_deferred,
)


def _cells(data: Any) -> list[Cell]:
    return [tuple(int(v) for v in c) for c in np.asarray(data).reshape(-1, 7)]


def _array(cells: list[Cell]) -> np.ndarray:
    return np.array(cells, dtype=np.int64).reshape(-1, 7)  # (n, 7)


@dataclass
class Stage:
    """One stage of the cascade."""

    index: int
    """0-based."""
    env: GraspSearchEnv
    agent: Agent
    starts: list[Cell] | None
    """Where its episodes start (None: the env's approach poses)."""
    trials_before: int
    """Run-wide grasp trials when it began."""
    episodes: int = 0
    quiet: int = 0
    """Episodes in a row without a grasp trial."""
    finished: bool = False
    new_grasps: int = 0
    """Grasps it added to the run's grasp set."""
    found: list[Cell] = field(default_factory=list)
    """Its stable grasp cells, each once, in the order found (the next stage's starts)."""

    @property
    def grasp_trials(self) -> int:
        return self.env.grasp_trials - self.trials_before

    def tables(self) -> dict[str, TableStats]:
        return self.agent.tables()

    def run_episode(self, evaluations: Evaluations | None = None) -> EpisodeResult | DeferredGrasp:
        """Reset the env at a start and run one episode of the stage's agent (with
        `evaluations`: set aside at a grasp that needs physics, see `agent_episode`)."""
        env = self.env
        options = None
        if self.starts:
            options = {"start_cell": self.starts[int(env.np_random.integers(len(self.starts)))]}
        if evaluations is not None and not can_defer(self.agent):
            evaluations = None
        result = agent_episode(env, self.agent, options=options, evaluations=evaluations)
        self.episodes += 1
        if isinstance(result, DeferredGrasp):
            self.quiet = 0
        else:
            self._account(result)
        return result

    def finish(self, deferred: DeferredGrasp, evaluation: Evaluation) -> EpisodeResult:
        """End an episode `run_episode` set aside, with its grasp's evaluation."""
        result = finish_deferred(self.env, self.agent, deferred, evaluation)
        self._account(result, trial_counted=True)
        return result

    def _account(self, result: EpisodeResult, *, trial_counted: bool = False) -> None:
        if result.evaluation is not None:
            if not trial_counted:  # a set-aside episode's trial reset `quiet` when it began
                self.quiet = 0
            self.new_grasps += result.new_grasp
            if result.evaluation.stable and result.evaluation.cell not in self.found:
                self.found.append(result.evaluation.cell)
        else:
            self.quiet += 1

    # -- outputs -------------------------------------------------------------------------
    def summary(self) -> dict[str, Any]:
        grid, tables = self.env.grid, self.tables()
        out: dict[str, Any] = {
            "stage": self.index + 1,
            "position_step": grid.config.position_step,
            "angle_step_deg": grid.config.angle_step_deg,
            "state_space_cells": grid.n_cells(),
            "start_poses": "approach" if self.starts is None else len(self.starts),
            "episodes": self.episodes,
            "grasp_trials": self.grasp_trials,
            "physics_evaluations": self.env.evaluator.physics_evaluations,
            "stable_cells": len(self.found),
            "new_grasps": self.new_grasps,
            "q_table_entries": sum(t.entries for t in tables.values()),
            "learners": {name: t._asdict() for name, t in tables.items()},
            "finished": self.finished,
        }
        out.update(self.agent.counters())
        return out

    # -- checkpoints ---------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        return {
            "index": self.index,
            "starts": _array(self.starts or []),
            "approach": self.starts is None,
            "trials_before": self.trials_before,
            "episodes": self.episodes,
            "quiet": self.quiet,
            "finished": self.finished,
            "new_grasps": self.new_grasps,
            "found": _array(self.found),
            "agent": self.agent.state_dict(),
            "env": self.env.state_dict(),
        }

    def load_state_dict(self, data: dict[str, Any]) -> None:
        """Restore what `state_dict` saved into this stage (same index, env and agent built
        as when it began); the env keeps its grasp set (the run's)."""
        if int(data["index"]) != self.index:
            raise ValueError(f"checkpoint of stage {data['index']} loaded into {self.index}")
        self.env.load_state_dict(data["env"])
        self.agent.load_state_dict(data["agent"])
        self.starts = None if data["approach"] else _cells(data["starts"])
        self.trials_before = int(data["trials_before"])
        self.episodes = int(data["episodes"])
        self.quiet = int(data["quiet"])
        self.finished = bool(data["finished"])
        self.new_grasps = int(data["new_grasps"])
        self.found = _cells(data["found"])
