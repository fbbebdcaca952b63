"""The learner cascade as a run: n stages, coarse to fine, of cascaded learners.

`CascadeRun` is a `grasp_rl.training.run.Run` and writes the same run folder as every run.
Stage k of n (`grasp_rl.training.stage`, lattices from `grasp_rl.training.stages`) has its
own lattice, `GraspSearchEnv`, evaluator and agent (a `CascadeAgent`, or with
``cascade.split = false`` one `TabularAgent`); all stages add to one grasp set, and trial and
episode numbers count over the whole run.

Budget: stage k runs until the run-wide episode count reaches its cumulative share of
`TrainConfig.episodes`, or the run-wide trial count its cumulative share of
`TrainConfig.budget` (`cascade.shares`, equal by default; what a stage leaves unused passes
on), or `cascade.patience` episodes in a row gave no grasp trial. Stage 1 starts at the
approach poses; stage k > 1 at the grasps stage k − 1 found (the approach poses when it
found none). A grasp found again at the same pose by a finer stage counts once.

Summary: the figures of every run summed over stages (``q_table_entries`` is the total
over learners and stages; ``state_space_cells`` that of the finest lattice), plus
``learners`` (table figures per learner, summed over stages) and ``stages`` (per stage:
lattice, start poses, episodes, trials, physics evaluations, grasps, tables).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np

from grasp_rl.agents.cascade import CascadeAgent
from grasp_rl.agents.protocol import Agent, TableStats
from grasp_rl.agents.tabular import TabularAgent
from grasp_rl.core.errors import ConfigError
from grasp_rl.env import GraspSearchEnv
from grasp_rl.graspset import GraspSet, load_h5
from grasp_rl.objects.model import GraspObject
from grasp_rl.search.evaluation import GraspEvaluator
from grasp_rl.search.grid import Grid, GridConfig
from grasp_rl.search.parallel import EvaluationPool
from grasp_rl.training import rundir
from grasp_rl.training.config import TrainConfig
from grasp_rl.training.inflight import InFlightGrasps
from grasp_rl.training.loop import DeferredGrasp, EpisodeRecord, EpisodeResult
from grasp_rl.training.run import EpisodeHook, RunBase
from grasp_rl.training.stage import Stage
from grasp_rl.training.stages import allotments, snapped_starts, stage_grids


def _seed(seed: int, stage: int, what: int) -> int:
    return int(np.random.SeedSequence([seed, stage, what]).generate_state(1)[0])


class CascadeRun(RunBase):
    """The n-stage learner cascade on one object (new, or resumed from a run folder)."""

    CHECKPOINT_VERSION = 2

    def __init__(
        self,
        config: TrainConfig,
        run_dir: Path,
        *,
        obj: GraspObject | None = None,
        on_episode: EpisodeHook | None = None,
    ) -> None:
        if config.method != "cascade":
            raise ConfigError(f"a cascade run needs method = 'cascade', got {config.method!r}")
        self.grids: list[GridConfig] = stage_grids(config.grid, config.cascade)
        super().__init__(config, run_dir, obj=obj, on_episode=on_episode)
        self.grasp_set = GraspSet.from_object(self.obj)
        c = config.cascade
        self._episode_ends = allotments(config.episodes, c.stages, c.shares)
        self._trial_ends = (
            None if config.budget is None else allotments(config.budget, c.stages, c.shares)
        )
        self.stages: list[Stage] = []
        self._inflight: InFlightGrasps | None = None  # with workers, from the first episode
        self._begin_stage()

    # -- stages ------------------------------------------------------------------------
    @property
    def stage(self) -> Stage:
        """The stage running now (the last one once the run is over)."""
        return self.stages[-1]

    @property
    def grasp_trials(self) -> int:
        return self.stage.env.grasp_trials

    def _new_stage(self, index: int) -> Stage:
        """Stage `index` as it begins: env (counters continuing the run's), agent."""
        c = self.config
        grid = Grid.around(self.grids[index], np.asarray(self.obj.mesh.bounds, dtype=float))
        # A pose found by a coarser stage that lies on this lattice is not found again.
        known = set()
        for g in self.grasp_set:
            cell = grid.nearest(g.transform, g.spread)
            same = np.allclose(grid.pose(cell), g.transform, atol=1e-9)
            if same and abs(grid.spread(cell) - g.spread) < 1e-9:
                known.add(cell)
        env_config = c.env
        if c.cascade.split:  # the cascade's own limits end its episodes, not the env's
            longest = c.cascade.long_steps * max(
                c.cascade.translation_steps, c.cascade.rotation_steps
            )
            env_config = dataclasses.replace(env_config, max_steps=max(c.env.max_steps, longest))
        trials = self.stage.env.grasp_trials if self.stages else 0
        env = GraspSearchEnv(
            self.obj,
            config=env_config,
            grid_config=self.grids[index],
            reward_config=c.reward,
            grasp_set=self.grasp_set,
            known_cells=known,
            rng_seed=_seed(c.seed, index, 0),
            counters_from=(self.episodes_done, trials),
        )
        seed = _seed(c.seed, index, 1)
        agent: Agent
        if c.cascade.split:
            agent = CascadeAgent(
                c.agent,
                translation_steps=c.cascade.translation_steps,
                rotation_steps=c.cascade.rotation_steps,
                long_steps=c.cascade.long_steps,
                backstep_reward=c.cascade.backstep_reward,
                seed=seed,
                world=env,
            )
        else:
            agent = TabularAgent(env.action_space.n, {env.grasp_action}, c.agent, seed=seed)
        return Stage(index, env, agent, None, trials)

    def _begin_stage(self) -> Stage:
        """Append the next stage, starting at the grasps of the one before (if any)."""
        stage = self._new_stage(len(self.stages))
        if self.stages:
            prev = self.stages[-1]
            grid = prev.env.grid
            poses = [(grid.pose(c), grid.spread(c)) for c in prev.found]
            coarse = prev.env.grid.config.position_step
            stage.starts = snapped_starts(stage.env, poses, coarse) or None
        self.stages.append(stage)
        return stage

    def _stage_over(self, stage: Stage) -> bool:
        k = stage.index
        if self.episodes_done >= self._episode_ends[k]:
            return True
        if self._trial_ends is not None and stage.env.grasp_trials >= self._trial_ends[k]:
            return True
        return stage.quiet >= self.config.cascade.patience

    def done(self) -> bool:
        """Move past finished stages; True when the last one is finished."""
        while True:
            stage = self.stage
            if not stage.finished and not self._stage_over(stage):
                return False
            if self._inflight:  # `advance` finishes them first: the next stage starts there
                return False
            stage.finished = True
            if stage.index + 1 >= len(self.grids):
                return True
            self._begin_stage()

    # -- the loop ----------------------------------------------------------------------
    def run_episode(self) -> EpisodeRecord:
        """One episode of the current stage, its grasp evaluated in this process."""
        stage = self.stage
        result = stage.run_episode()
        assert isinstance(result, EpisodeResult)
        self.episodes_done += 1
        if result.evaluation is not None:
            self._curve_point()
        trial = stage.env.grasp_trials if result.evaluation is not None else None
        return self._record(stage, result, self.episodes_done, trial)

    def run_episode_ended(self, stage: Stage, result: EpisodeResult) -> EpisodeRecord:
        """The record of an episode `advance` ran that ended at once, counted."""
        if result.evaluation is not None:
            self._curve_point()
        trial = stage.env.grasp_trials if result.evaluation is not None else None
        record = self._record(stage, result, self.episodes_done, trial)
        self.count_outcome(record)
        return record

    def advance(self) -> list[EpisodeRecord]:
        """The next episode; with workers (`TrainConfig.workers`), its grasp goes to them and
        the oldest grasps in flight finish once more than the queue's depth are
        (grasp_rl.training.inflight)."""
        inflight = self._evaluations()
        if inflight is None:
            return [self.run_episode()]
        stage = self.stage
        if inflight and (stage.finished or self._stage_over(stage)):
            return self.flush()
        result = stage.run_episode(inflight)
        self.episodes_done += 1
        records = []
        if isinstance(result, DeferredGrasp):
            inflight.add(stage, result, self.episodes_done)
        elif result.evaluation is not None and inflight:  # counted after the older trials
            record = self._record(stage, result, self.episodes_done, stage.env.grasp_trials)
            inflight.add_done(stage, self.episodes_done, record)
        else:
            records.append(self.run_episode_ended(stage, result))
        while inflight.full:
            records.append(self._finish_oldest(inflight))
        return records

    def flush(self) -> list[EpisodeRecord]:
        records = []
        while self._inflight:
            records.append(self._finish_oldest(self._inflight))
        return records

    def close(self) -> None:
        if self._inflight is not None:
            self._inflight.close()
            self._inflight = None

    def _evaluations(self) -> InFlightGrasps | None:
        workers = self.config.worker_count()
        if workers > 1 and self._inflight is None:
            evaluator = self.stage.env.evaluator
            pool = EvaluationPool(
                self.obj,
                workers,
                reward_config=evaluator.reward_config,
                executor_settings=evaluator.executor_settings,
            )
            self._inflight = InFlightGrasps(pool)
        return self._inflight

    def _finish_oldest(self, inflight: InFlightGrasps) -> EpisodeRecord:
        item, evaluation = inflight.pop_oldest()
        if item.deferred is None:  # answered at once, counted in its turn
            record = item.done
        else:
            assert evaluation is not None
            stage: Stage = item.owner
            result = stage.finish(item.deferred, evaluation)
            record = self._record(stage, result, item.episode, item.deferred.pending.trial)
        self._curve_point(record.trial, item.episode)
        self.count_outcome(record)
        return record

    def _record(
        self, stage: Stage, result: EpisodeResult, episode: int, trial: int | None
    ) -> EpisodeRecord:
        return EpisodeRecord(
            episode=episode,
            path=tuple(result.path),
            grid=stage.env.grid,
            episode_return=result.episode_return,
            new_grasp=result.new_grasp,
            evaluation=result.evaluation,
            trial=trial,
            exploration=stage.agent.exploration,
            cutoff=stage.agent.last_cutoff,
            grasps=len(self.grasp_set),
            table_entries=self.table_entries,
            stage=stage.index,
            outcome=result.outcome,
        )

    def progress_postfix(self) -> dict[str, int]:
        return {"stage": self.stage.index + 1, **super().progress_postfix()}

    def tables(self) -> dict[str, TableStats]:
        """Per learner, summed over stages."""
        out: dict[str, TableStats] = {}
        for s in self.stages:
            for name, t in s.tables().items():
                before = out.get(name, TableStats(0, 0, 0))
                out[name] = TableStats(*(a + b for a, b in zip(before, t, strict=True)))
        return out

    def _evaluators(self) -> list[GraspEvaluator]:
        return [s.env.evaluator for s in self.stages]

    def _grasp_trials(self) -> int:
        return self.grasp_trials

    # -- outputs -------------------------------------------------------------------------
    def summary(self) -> dict[str, Any]:
        out = super().summary()
        finest = Grid.around(self.grids[-1], np.asarray(self.obj.mesh.bounds, dtype=float))
        stages = [s.summary() for s in self.stages]
        out.update(
            state_space_cells=finest.n_cells(),
            cutoffs=sum(st["cutoffs"] for st in stages),
            stages=stages,
        )
        return out

    def _state(self) -> dict[str, Any]:
        return {"stages": [s.state_dict() for s in self.stages]}

    def _load_state(self, state: dict[str, Any]) -> None:
        self.grasp_set = load_h5(self.run_dir / rundir.GRASPS)
        self.stages = []
        for data in state["stages"]:
            stage = self._new_stage(len(self.stages))
            stage.load_state_dict(data)
            self.stages.append(stage)
        # A larger total reopens the last stage if its new share is not spent yet.
        last = self.stages[-1]
        if last.finished and not self._stage_over(last):
            last.finished = False
