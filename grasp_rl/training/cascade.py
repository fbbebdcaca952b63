"""The learner cascade as a run: n stages, coarse to fine, of cascaded learners.

`CascadeRun` has the outward interface of `grasp_rl.training.run.TrainingRun` (construct,
`run`, `summary`, `save`, `resume`) and writes the same run folder. Stage k of n
(`grasp_rl.training.stage`, lattices from `grasp_rl.training.stages`) has its own lattice,
`GraspSearchEnv`, evaluator and learners (a `CascadeAgent`, or with ``cascade.split =
false`` one `TDLambdaAgent`); all stages add to one grasp set, and trial and episode
numbers count over the whole run.

Budget: stage k runs until the run-wide episode count reaches its cumulative share of
`TrainConfig.episodes`, or the run-wide trial count its cumulative share of
`TrainConfig.budget` (`cascade.shares`, equal by default; what a stage leaves unused passes
on), or `cascade.patience` episodes in a row gave no grasp trial. Stage 1 starts at the
approach poses; stage k > 1 at the grasps stage k − 1 found (the approach poses when it
found none). A grasp found again at the same pose by a finer stage counts once.

Summary: the figures of `TrainingRun` summed over stages (``q_table_entries`` is the total
over learners and stages; ``state_space_cells`` that of the finest lattice), plus
``learners`` (table figures per learner, summed over stages) and ``stages`` (per stage:
lattice, start poses, episodes, trials, physics evaluations, grasps, tables).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from grasp_rl.agents import TDLambdaAgent
from grasp_rl.agents.cascade import CascadeAgent
from grasp_rl.core.configio import save_toml
from grasp_rl.core.errors import ConfigError
from grasp_rl.env import GraspSearchEnv
from grasp_rl.graspset import GraspSet, load_h5
from grasp_rl.objects.model import GraspObject
from grasp_rl.search.evaluation import GraspCollector
from grasp_rl.search.grid import Grid, GridConfig
from grasp_rl.training import rundir
from grasp_rl.training.config import TrainConfig
from grasp_rl.training.run import (
    CHECKPOINT_FORMAT,
    EpisodeHook,
    EpisodeRecord,
    RunResult,
    _Curve,
    _RunBase,
    open_checkpoint,
    write_checkpoint,
)
from grasp_rl.training.stage import Stage
from grasp_rl.training.stages import allotments, snapped_starts, stage_grids

CASCADE_CHECKPOINT_VERSION = 1


def _seed(seed: int, stage: int, what: int) -> int:
    return int(np.random.SeedSequence([seed, stage, what]).generate_state(1)[0])


class CascadeRun(_RunBase):
    """The n-stage learner cascade on one object (new, or resumed from a run folder)."""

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
        super().__init__(config, run_dir, obj)
        self.grasp_set = GraspSet.from_object(self.obj)
        self.on_episode = on_episode
        self.episodes_done = 0
        c = config.cascade
        self._episode_ends = allotments(config.episodes, c.stages, c.shares)
        self._trial_ends = (
            None if config.budget is None else allotments(config.budget, c.stages, c.shares)
        )
        self.stages: list[Stage] = []
        self._begin_stage()

    # -- stages ------------------------------------------------------------------------
    @property
    def stage(self) -> Stage:
        """The stage running now (the last one once the run is over)."""
        return self.stages[-1]

    @property
    def grasp_trials(self) -> int:
        return self.stage.env.grasp_trials

    @property
    def physics_evaluations(self) -> int:
        return sum(s.env.evaluator.physics_evaluations for s in self.stages)

    @property
    def q_table_entries(self) -> int:
        return sum(t.entries for s in self.stages for t in s.tables().values())

    def _new_stage(self, index: int) -> Stage:
        """Stage `index` as it begins: env (counters continuing the run's), learners."""
        c = self.config
        env = GraspSearchEnv(
            self.obj,
            config=c.env,
            grid_config=self.grids[index],
            reward_config=c.reward,
            grasp_set=self.grasp_set,
        )
        env.np_random = np.random.Generator(np.random.PCG64(_seed(c.seed, index, 0)))
        # A pose found by a coarser stage that lies on this lattice is not found again.
        seen = set()
        for g in self.grasp_set:
            cell = env.grid.nearest(g.transform, g.spread)
            same = np.allclose(env.grid.pose(cell), g.transform, atol=1e-9)
            if same and abs(env.grid.spread(cell) - g.spread) < 1e-9:
                seen.add(cell)
        env.collector = GraspCollector(env.grid, self.grasp_set, _seen=seen)
        env.episodes = self.episodes_done
        if self.stages:
            env.grasp_trials = self.stage.env.grasp_trials
        seed = _seed(c.seed, index, 1)
        if c.cascade.split:
            agent: CascadeAgent | TDLambdaAgent = CascadeAgent(
                c.agent,
                translation_steps=c.cascade.translation_steps,
                rotation_steps=c.cascade.rotation_steps,
                long_steps=c.cascade.long_steps,
                backstep_reward=c.cascade.backstep_reward,
                seed=seed,
            )
        else:
            agent = TDLambdaAgent(env.action_space.n, {env.grasp_action}, c.agent, seed=seed)
        return Stage(index, env, agent, None, env.grasp_trials)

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

    def _done(self) -> bool:
        """Move past finished stages; True when the last one is finished."""
        while True:
            stage = self.stage
            if not stage.finished and not self._stage_over(stage):
                return False
            stage.finished = True
            if stage.index + 1 >= len(self.grids):
                return True
            self._begin_stage()

    # -- the loop ----------------------------------------------------------------------
    def run_episode(self) -> EpisodeRecord:
        """One episode of the current stage."""
        stage = self.stage
        ep = stage.run_episode()
        self.episodes_done += 1
        env, evaluation = stage.env, None
        if ep.outcome == "grasp":
            evaluation = ep.info["evaluation"]
            physics = self.physics_evaluations
            self.curve.add(env.grasp_trials, physics, len(self.grasp_set), self.episodes_done)
        return EpisodeRecord(
            episode=self.episodes_done,
            path=tuple(ep.path),
            episode_return=ep.episode_return,
            new_grasp=bool(ep.info["new_grasp"]) if evaluation is not None else False,
            evaluation=evaluation,
            trial=env.grasp_trials if evaluation is not None else None,
            epsilon=stage.agent.epsilon,
            cutoff=ep.cutoff,
        )

    def run(self, *, progress: bool = True) -> RunResult:
        """Run every stage until its share is spent (see the module docstring), or Ctrl-C."""
        return self._episode_loop(progress=progress)

    def _trials(self) -> int:
        return self.grasp_trials

    def _progress(self) -> dict[str, int]:
        return {
            "stage": self.stage.index + 1,
            "grasps": len(self.grasp_set),
            "table": self.q_table_entries,
        }

    # -- outputs -------------------------------------------------------------------------
    def summary(self) -> dict[str, Any]:
        stages = [s.summary() for s in self.stages]
        evaluators = [s.env.evaluator for s in self.stages]
        finest = Grid.around(self.grids[-1], np.asarray(self.obj.mesh.bounds, dtype=float))
        learners: dict[str, dict[str, int]] = {}
        for st in stages:
            for name, figures in st["learners"].items():
                total = learners.setdefault(name, dict.fromkeys(figures, 0))
                for key, value in figures.items():
                    total[key] += value
        out = self._base_summary(self.stage.env.evaluator, self.grasp_trials)
        out.update(
            cutoff=bool(self.config.agent.cutoff),
            physics_evaluations=sum(e.physics_evaluations for e in evaluators),
            prescreen_answers=sum(e.prescreen_answers for e in evaluators),
            collision_answers=sum(e.collision_answers for e in evaluators),
            state_space_cells=finest.n_cells(),
            episodes=self.episodes_done,
            q_table_entries=sum(v["entries"] for v in learners.values()),
            q_table_states=sum(v["states"] for v in learners.values()),
            q_table_bytes=sum(v["bytes"] for v in learners.values()),
            cutoffs=sum(st["cutoffs"] for st in stages),
            learners=learners,
            stages=stages,
        )
        return out

    def save(self) -> None:
        """Write config, grasps, curve, checkpoint and summary (each atomically)."""
        save_toml(self.config, self.run_dir / rundir.CONFIG)
        self._save_grasps()
        rundir.write_curve(self.run_dir, self.curve.rows)
        state = {
            "format": CHECKPOINT_FORMAT,
            "version": CASCADE_CHECKPOINT_VERSION,
            "method": "cascade",
            "episodes_done": self.episodes_done,
            "wall_time_s": self.wall_time_s,
            "stages": [s.state_dict() for s in self.stages],
            "curve": self.curve.arrays(),
        }
        write_checkpoint(self.run_dir, state)
        rundir.write_summary(self.run_dir, self.summary())

    @classmethod
    def resume(
        cls,
        run_dir: Path,
        *,
        episodes: int | None = None,
        on_episode: EpisodeHook | None = None,
    ) -> CascadeRun:
        """Continue the cascade run in `run_dir` (optionally to a new total of `episodes`,
        which the stages then share anew)."""
        config, state = open_checkpoint(run_dir, "cascade", episodes)
        run = cls(config, run_dir, on_episode=on_episode)
        run.grasp_set = load_h5(run_dir / rundir.GRASPS)
        run.stages = []
        for data in state["stages"]:
            stage = run._new_stage(len(run.stages))
            stage.load_state_dict(data)
            run.stages.append(stage)
        run.episodes_done = int(state["episodes_done"])
        run.curve = _Curve.from_arrays(state["curve"])
        run.wall_time_s = float(state["wall_time_s"])
        # A larger total reopens the last stage if its new share is not spent yet.
        last = run.stages[-1]
        if last.finished and not run._stage_over(last):
            last.finished = False
        return run
