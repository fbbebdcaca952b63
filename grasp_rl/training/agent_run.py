"""A run of one agent in one env: the monolithic TD(λ) learner, and any `Agent` a method
registers with a factory (`grasp_rl.training.registry.Method.agent`)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from grasp_rl.agents.protocol import Agent, TableStats
from grasp_rl.agents.tabular import TabularAgent
from grasp_rl.env import GraspSearchEnv
from grasp_rl.graspset import GraspSet, load_h5
from grasp_rl.objects.model import GraspObject
from grasp_rl.search.baselines.uniform import CellIndex, CellSampler
from grasp_rl.search.evaluation import GraspEvaluator
from grasp_rl.search.grid import Cell
from grasp_rl.training import rundir
from grasp_rl.training.config import TrainConfig
from grasp_rl.training.loop import EpisodeRecord, agent_episode
from grasp_rl.training.run import EpisodeHook, RunBase


def tabular_agent(env: GraspSearchEnv, config: TrainConfig, seed: int) -> TabularAgent:
    """The ``td-lambda`` method's agent: TD(λ) over whole cells, cutoff on the grasp, with the
    remedies for large lattices of the config's ``tabular`` section (`TabularOptions`)."""
    options = config.tabular
    return TabularAgent(
        env.action_space.n, {env.grasp_action}, config.agent, seed=seed, options=options
    )


class AgentRun(RunBase):
    """Episodes of the method's agent in a `GraspSearchEnv` on ``config.grid``, until
    ``config.episodes`` episodes or ``config.budget`` grasp trials are spent."""

    CHECKPOINT_VERSION = 2

    def __init__(
        self,
        config: TrainConfig,
        run_dir: Path,
        *,
        obj: GraspObject | None = None,
        on_episode: EpisodeHook | None = None,
    ) -> None:
        super().__init__(config, run_dir, obj=obj, on_episode=on_episode)
        self.env = GraspSearchEnv(
            self.obj, config=config.env, grid_config=config.grid, reward_config=config.reward
        )
        self.agent: Agent = self.method.agent_factory()(self.env, config, config.seed)
        self._cells: CellIndex | None = None
        self._sampler: CellSampler | None = None

    @property
    def grasp_set(self) -> GraspSet:
        return self.env.grasp_set

    def run_episode(self) -> EpisodeRecord:
        env = self.env
        first = self.episodes_done == 0
        result = agent_episode(
            env, self.agent, seed=self.config.seed if first else None, options=self._options()
        )
        self.episodes_done += 1
        if result.evaluation is not None:
            self._curve_point()
        return EpisodeRecord(
            episode=self.episodes_done,
            path=tuple(result.path),
            grid=env.grid,
            episode_return=result.episode_return,
            new_grasp=result.new_grasp,
            evaluation=result.evaluation,
            trial=env.grasp_trials if result.evaluation is not None else None,
            exploration=self.agent.exploration,
            cutoff=self.agent.last_cutoff,
            grasps=len(self.grasp_set),
            table_entries=self.table_entries,
            outcome=result.outcome,
            series=self._series(),
        )

    def _options(self) -> dict[str, Any] | None:
        """The agent's optional ``episode_options(random_cell)`` for the env's reset (e.g. a
        start cell, `TabularAgent.episode_options`); None: an approach pose."""
        options = getattr(self.agent, "episode_options", None)
        return options(self._random_cell) if options is not None else None

    def _random_cell(self) -> Cell | None:
        """A uniformly random allowed cell of the lattice, without replacement (the random
        baseline's draw, its own stream from the seed); None once every cell was drawn."""
        if self._sampler is None:
            self._cells = CellIndex(self.env.grid)
            self._sampler = CellSampler(len(self._cells), self.config.seed)
        reachable_only = self.env.config.reachable_only
        while not self._sampler.exhausted:
            index = self._sampler.draw()
            assert index is not None
            cell = self._cells.cell(index)
            if self.env.evaluator.allowed(cell, reachable_only=reachable_only):
                return cell
        return None

    def _series(self) -> dict[str, float]:
        """The agent's optional ``episode_series()`` (`grasp_rl.agents.protocol`)."""
        series = getattr(self.agent, "episode_series", None)
        return dict(series()) if series is not None else {}

    def done(self) -> bool:
        if self.episodes_done >= self.config.episodes:
            return True
        budget = self.config.budget
        return budget is not None and self.env.grasp_trials >= budget

    def tables(self) -> dict[str, TableStats]:
        return self.agent.tables()

    def _evaluators(self) -> list[GraspEvaluator]:
        return [self.env.evaluator]

    def _grasp_trials(self) -> int:
        return self.env.grasp_trials

    def _counters(self) -> dict[str, Any]:
        return self.agent.counters()

    def _state(self) -> dict[str, Any]:
        state = {"agent": self.agent.state_dict(), "env": self.env.state_dict()}
        if self._sampler is not None:  # only runs with exploring starts have one
            state["random_starts"] = self._sampler.state_dict()
        return state

    def _load_state(self, state: dict[str, Any]) -> None:
        self.agent.load_state_dict(state["agent"])
        self.env.load_state_dict(state["env"], load_h5(self.run_dir / rundir.GRASPS))
        if "random_starts" in state:
            self._cells = CellIndex(self.env.grid)
            self._sampler = CellSampler(len(self._cells), self.config.seed)
            self._sampler.load_state_dict(state["random_starts"])
