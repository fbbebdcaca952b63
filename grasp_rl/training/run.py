"""Training and benchmark runs: the episode loop, checkpoints, resume, Ctrl-C.

`TrainingRun` drives a `TDLambdaAgent` through a `GraspSearchEnv`; `BruteForceRun` visits
every cell in order with the same evaluator and counters. Both write the run folder of
`grasp_rl.training.rundir`.
"""

from __future__ import annotations

import contextlib
import signal
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from grasp_rl.agents import CutoffEvent, TDLambdaAgent, load_state, save_state
from grasp_rl.core.atomic import atomic_write
from grasp_rl.core.configio import load_toml, save_toml
from grasp_rl.core.errors import RunDirError
from grasp_rl.env import GraspSearchEnv
from grasp_rl.graspset import GraspSet, export_grasp_set, load_h5, n_distinct
from grasp_rl.objects import load_object
from grasp_rl.objects.model import GraspObject
from grasp_rl.search.brute_force import brute_force
from grasp_rl.search.evaluation import Evaluation, GraspCollector, GraspEvaluator
from grasp_rl.search.grid import Cell, Grid
from grasp_rl.training import rundir
from grasp_rl.training.config import TrainConfig

CHECKPOINT_FORMAT = "grasp_rl.checkpoint"
CHECKPOINT_VERSION = 1


def load_run_object(config: TrainConfig) -> GraspObject:
    o = config.object
    return load_object(o.name, scale=o.scale, mass=o.mass, density=o.density)


def open_checkpoint(
    run_dir: Path, method: str, episodes: int | None
) -> tuple[TrainConfig, dict[str, Any]]:
    """The configuration (optionally with a new total of `episodes`) and the checkpoint state
    of the `method` run in `run_dir`; a RunDirError when it is not one."""
    from dataclasses import replace

    rundir.require_run(run_dir)
    config = load_toml(TrainConfig, run_dir / rundir.CONFIG)
    if config.method != method:
        raise RunDirError(f"{run_dir} is a {config.method} run, not a {method} run")
    if episodes is not None:
        config = replace(config, episodes=episodes)
    path = run_dir / rundir.CHECKPOINT
    try:
        state = load_state(path)
    except (OSError, ValueError, KeyError) as exc:
        raise RunDirError(f"{path} cannot be read: {exc}") from None
    if state.get("format") != CHECKPOINT_FORMAT or state.get("method", "td-lambda") != method:
        raise RunDirError(f"{path} is not a grasp_rl {method} checkpoint")
    return config, state


def write_checkpoint(run_dir: Path, state: dict[str, Any]) -> None:
    """Write checkpoint `state` (plain data and arrays) atomically."""
    with atomic_write(run_dir / rundir.CHECKPOINT) as tmp:
        save_state(tmp, state)


@dataclass
class Interrupt:
    """Set by the first Ctrl-C; the loop stops at the next episode boundary."""

    requested: bool = False


@contextlib.contextmanager
def deferred_interrupt() -> Iterator[Interrupt]:
    """Turn the first SIGINT into a flag (so the run can save and stop cleanly); a second
    SIGINT interrupts at once."""
    flag = Interrupt()
    previous = signal.getsignal(signal.SIGINT)

    def handler(signum: int, frame: Any) -> None:
        if flag.requested:
            signal.signal(signal.SIGINT, previous)
            raise KeyboardInterrupt
        flag.requested = True

    try:
        signal.signal(signal.SIGINT, handler)
    except ValueError:  # not the main thread: no signal handling
        yield flag
        return
    try:
        yield flag
    finally:
        signal.signal(signal.SIGINT, previous)


@dataclass(frozen=True)
class EpisodeRecord:
    """What one training episode did, handed to `on_episode` hooks (e.g. the Rerun log)."""

    episode: int
    """1-based index over the whole run."""
    path: tuple[Cell, ...]
    """The cells the hand visited, from the start cell to the last one."""
    episode_return: float
    new_grasp: bool
    """The grasp at the end was stable and not found before."""
    evaluation: Evaluation | None
    """The grasp trial at the end of the episode (None when it ended without a grasp)."""
    trial: int | None
    """Index of that grasp trial over the run."""
    epsilon: float
    """Exploration rate of the episode."""
    cutoff: CutoffEvent | None
    """The grasp action the value cutoff removed in this episode, if any."""


EpisodeHook = Callable[["TrainingRun", EpisodeRecord], None]


@dataclass
class RunResult:
    summary: dict[str, Any]
    interrupted: bool
    run_dir: Path


@dataclass
class _Curve:
    rows: list[tuple[int, int, int, int]] = field(default_factory=list)

    def add(self, trials: int, physics: int, grasps: int, episode: int) -> None:
        self.rows.append((trials, physics, grasps, episode))

    def arrays(self) -> dict[str, np.ndarray]:
        table = np.array(self.rows, dtype=np.int64).reshape(-1, len(rundir.CURVE_COLUMNS))
        return {name: table[:, i] for i, name in enumerate(rundir.CURVE_COLUMNS)}

    @classmethod
    def from_arrays(cls, data: dict[str, Any]) -> _Curve:
        cols = [np.asarray(data[name], dtype=np.int64) for name in rundir.CURVE_COLUMNS]
        return cls([tuple(int(v) for v in row) for row in zip(*cols, strict=True)])


class _RunBase:
    """What both methods share: the object, evaluator, collector, counters and outputs."""

    def __init__(self, config: TrainConfig, run_dir: Path, obj: GraspObject | None = None):
        self.config = config
        self.run_dir = run_dir
        self.obj = obj if obj is not None else load_run_object(config)
        self.curve = _Curve()
        self.wall_time_s = 0.0
        self.status = "running"

    def _episode_loop(self, *, progress: bool) -> RunResult:
        """Run episodes until `_done()`, with a progress bar, checkpoints every
        `checkpoint_every` episodes and a clean stop on Ctrl-C (saved, then returned)."""
        by_trials = self.config.budget is not None
        bar = tqdm(
            total=self.config.budget if by_trials else self.config.episodes,
            initial=self._trials() if by_trials else self.episodes_done,
            unit="trial" if by_trials else "ep",
            disable=not progress,
            dynamic_ncols=True,
        )
        interrupted = False
        with bar, deferred_interrupt() as stop:
            started = time.perf_counter()
            last_checkpoint = self.episodes_done
            while not self._done():
                record = self.run_episode()
                if self.on_episode is not None:
                    self.on_episode(self, record)
                bar.update(int(record.trial is not None) if by_trials else 1)
                bar.set_postfix(self._progress(), refresh=False)
                if self.episodes_done - last_checkpoint >= self.config.checkpoint_every:
                    self.wall_time_s += time.perf_counter() - started
                    started = time.perf_counter()
                    self.save()
                    last_checkpoint = self.episodes_done
                if stop.requested:
                    interrupted = True
                    break
            self.wall_time_s += time.perf_counter() - started
            self.status = "interrupted" if interrupted else "finished"
            self.save()
        return RunResult(self.summary(), interrupted, self.run_dir)

    def _save_grasps(self) -> None:
        export_grasp_set(self.grasp_set, self.run_dir / rundir.GRASPS, self.obj.mesh)

    def _base_summary(self, evaluator: GraspEvaluator, grasp_trials: int) -> dict[str, Any]:
        grasps = self.grasp_set
        eps = [g.epsilon for g in grasps]
        return {
            "object": self.obj.name,
            "method": self.config.method,
            "cutoff": bool(self.config.agent.cutoff) if self.config.method == "td-lambda" else None,
            "seed": self.config.seed,
            "status": self.status,
            "grasp_trials": grasp_trials,
            "physics_evaluations": evaluator.physics_evaluations,
            "prescreen_answers": evaluator.prescreen_answers,
            "collision_answers": evaluator.collision_answers,
            "distinct_grasps": len(grasps),
            "physically_distinct_grasps": n_distinct(grasps) if len(grasps) else 0,
            "best_epsilon": max(eps) if eps else 0.0,
            "state_space_cells": evaluator.grid.n_cells(),
            "wall_time_s": round(self.wall_time_s, 3),
        }


class TrainingRun(_RunBase):
    """TD(λ) training on one object (new, or resumed from a run folder)."""

    def __init__(
        self,
        config: TrainConfig,
        run_dir: Path,
        *,
        obj: GraspObject | None = None,
        on_episode: EpisodeHook | None = None,
    ) -> None:
        super().__init__(config, run_dir, obj)
        self.env = GraspSearchEnv(
            self.obj, config=config.env, grid_config=config.grid, reward_config=config.reward
        )
        self.agent = TDLambdaAgent(
            self.env.action_space.n, {self.env.grasp_action}, config.agent, seed=config.seed
        )
        self.on_episode = on_episode
        self.episodes_done = 0

    @property
    def grasp_set(self) -> GraspSet:
        return self.env.grasp_set

    # -- the loop ----------------------------------------------------------------------
    def run_episode(self) -> EpisodeRecord:
        env, agent = self.env, self.agent
        seed = self.config.seed if self.episodes_done == 0 else None
        _, info = env.reset(seed=seed)
        path = [env.cell]
        action = agent.begin_episode(env.cell, info["action_mask"])
        episode_return, found, cutoff = 0.0, False, None
        while action is not None:
            _, reward, terminated, truncated, info = env.step(action)
            episode_return += reward
            if terminated:
                agent.step(reward, None, None, True)
                found, cutoff = bool(info["new_grasp"]), agent.last_cutoff
                self.curve.add(
                    env.grasp_trials,
                    env.evaluator.physics_evaluations,
                    env.distinct_grasps,
                    env.episodes,
                )
                break
            if env.cell != path[-1]:
                path.append(env.cell)
            action = agent.step(reward, env.cell, info["action_mask"], False)
            if truncated and action is not None:
                agent.end_episode()
                break
        self.episodes_done += 1
        grasped = env.last_evaluation is not None
        return EpisodeRecord(
            episode=self.episodes_done,
            path=tuple(path),
            episode_return=episode_return,
            new_grasp=found,
            evaluation=env.last_evaluation,
            trial=env.grasp_trials if grasped else None,
            epsilon=agent.epsilon,
            cutoff=cutoff,
        )

    def _done(self) -> bool:
        if self.episodes_done >= self.config.episodes:
            return True
        budget = self.config.budget
        return budget is not None and self.env.grasp_trials >= budget

    def run(self, *, progress: bool = True) -> RunResult:
        """Train until the episode count or the trial budget is reached, or Ctrl-C."""
        return self._episode_loop(progress=progress)

    def _trials(self) -> int:
        return self.env.grasp_trials

    def _progress(self) -> dict[str, int]:
        return {
            "grasps": self.env.distinct_grasps,
            "trials": self.env.grasp_trials,
            "table": self.agent.table.entries,
        }

    # -- outputs -------------------------------------------------------------------------
    def summary(self) -> dict[str, Any]:
        table = self.agent.table
        out = self._base_summary(self.env.evaluator, self.env.grasp_trials)
        out.update(
            episodes=self.episodes_done,
            q_table_entries=table.entries,
            q_table_states=table.n_states,
            q_table_bytes=table.nbytes,
            cutoffs=self.agent.counters.cutoffs,
        )
        return out

    def save(self) -> None:
        """Write config, grasps, curve, checkpoint and summary (each atomically)."""
        save_toml(self.config, self.run_dir / rundir.CONFIG)
        self._save_grasps()
        rundir.write_curve(self.run_dir, self.curve.rows)
        env = self.env
        state = {
            "format": CHECKPOINT_FORMAT,
            "version": CHECKPOINT_VERSION,
            "episodes_done": self.episodes_done,
            "wall_time_s": self.wall_time_s,
            "agent": self.agent.state_dict(),
            "env": {
                "episodes": env.episodes,
                "grasp_trials": env.grasp_trials,
                "rng": env.np_random.bit_generator.state,
            },
            "evaluator": env.evaluator.state_dict(),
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
    ) -> TrainingRun:
        """Continue the run in `run_dir` (optionally to a new total of `episodes`)."""
        config, state = open_checkpoint(run_dir, "td-lambda", episodes)
        run = cls(config, run_dir, on_episode=on_episode)
        run.agent.load_state_dict(state["agent"])
        env = run.env
        env.episodes = int(state["env"]["episodes"])
        env.grasp_trials = int(state["env"]["grasp_trials"])
        bit_generator = np.random.PCG64()
        bit_generator.state = state["env"]["rng"]
        env.np_random = np.random.Generator(bit_generator)
        env.evaluator.load_state_dict(state["evaluator"])
        grasps = load_h5(run_dir / rundir.GRASPS)
        env.collector = GraspCollector(
            env.grid, grasps, _seen={g.state for g in grasps if g.state is not None}
        )
        run.curve = _Curve.from_arrays(state["curve"])
        run.episodes_done = int(state["episodes_done"])
        run.wall_time_s = float(state["wall_time_s"])
        return run


class BruteForceRun(_RunBase):
    """The baseline: the grasp at every collision-free cell, in the lattice's order."""

    def __init__(self, config: TrainConfig, run_dir: Path, *, obj: GraspObject | None = None):
        super().__init__(config, run_dir, obj)
        grid = Grid.around(config.grid, np.asarray(self.obj.mesh.bounds, dtype=float))
        self.evaluator = GraspEvaluator(
            self.obj, grid, reward_config=config.reward, prescreen=config.env.prescreen
        )
        self.collector = GraspCollector(grid, GraspSet.from_object(self.obj))
        self.grasp_trials = 0

    @property
    def grasp_set(self) -> GraspSet:
        return self.collector.grasp_set

    def run(self, *, progress: bool = True) -> RunResult:
        cells = self.evaluator.grid.n_cells()
        bar = tqdm(
            total=cells if self.config.budget is None else self.config.budget,
            unit="trial",
            disable=not progress,
            dynamic_ncols=True,
        )

        def on_trial(trial: int, evaluation: Any, new: bool) -> None:
            self.grasp_trials = trial
            self.curve.add(trial, self.evaluator.physics_evaluations, len(self.collector), 0)
            bar.update(1)
            if new:
                bar.set_postfix(grasps=len(self.collector), refresh=False)

        with bar, deferred_interrupt() as stop:
            started = time.perf_counter()
            result = brute_force(
                self.evaluator,
                self.collector,
                budget=self.config.budget,
                reachable_only=self.config.env.reachable_only,
                on_trial=on_trial,
                should_stop=lambda: stop.requested,
            )
            self.wall_time_s = time.perf_counter() - started
        interrupted = stop.requested and not result.completed
        self.status = "interrupted" if interrupted else "finished"
        self.completed = result.completed
        self.save()
        return RunResult(self.summary(), interrupted, self.run_dir)

    def summary(self) -> dict[str, Any]:
        out = self._base_summary(self.evaluator, self.grasp_trials)
        out.update(
            episodes=0,
            q_table_entries=0,
            q_table_states=0,
            q_table_bytes=0,
            completed=getattr(self, "completed", False),
        )
        return out

    def save(self) -> None:
        save_toml(self.config, self.run_dir / rundir.CONFIG)
        self._save_grasps()
        rundir.write_curve(self.run_dir, self.curve.rows)
        rundir.write_summary(self.run_dir, self.summary())
