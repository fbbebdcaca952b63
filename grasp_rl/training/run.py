"""What every run is: the `Run` protocol, and `RunBase`, what every run class shares.

A run searches one object with one method and writes the run folder of
`grasp_rl.training.rundir`; `grasp_rl.training.loop.run_episodes` drives it. The method's
run class comes from `grasp_rl.training.registry`; `start_run` and `resume_run` are how the
command line, the batch workers and scripts get one.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar, Protocol

from grasp_rl.agents.protocol import TableStats
from grasp_rl.core.checkpoint import read_checkpoint, write_checkpoint
from grasp_rl.core.configio import load_toml, save_toml
from grasp_rl.core.errors import RunDirError
from grasp_rl.graspset import GraspSet, export_grasp_set, max_radius
from grasp_rl.graspset.counts import grasp_counts, held_counts
from grasp_rl.objects import load_object
from grasp_rl.objects.model import GraspObject
from grasp_rl.search.evaluation import GraspEvaluator
from grasp_rl.training import limits, outcomes, registry, rundir
from grasp_rl.training.config import TrainConfig
from grasp_rl.training.loop import Curve, EpisodeRecord, run_episodes

EpisodeHook = Callable[[Any, EpisodeRecord], None]
"""``hook(run, record)``, called after every episode."""


@dataclass
class RunResult:
    summary: dict[str, Any]
    interrupted: bool
    run_dir: Path


class Run(Protocol):
    """A search on one object: what the command line, the batch and the loop use."""

    config: TrainConfig
    run_dir: Path
    obj: GraspObject
    on_episode: EpisodeHook | None

    @property
    def grasp_set(self) -> GraspSet: ...

    def run(self, *, progress: bool = True) -> RunResult:
        """Search until the budget is spent, or Ctrl-C (saved, then returned)."""
        ...

    def summary(self) -> dict[str, Any]: ...

    def save(self) -> None:
        """Write config, grasps, curve, checkpoint and summary (each atomically)."""
        ...

    @classmethod
    def resume(
        cls,
        run_dir: Path,
        *,
        episodes: int | None = None,
        budget: int | None = None,
        workers: int | None = None,
        on_episode: EpisodeHook | None = None,
    ) -> Run:
        """Continue the run in `run_dir` (optionally to a new total of `episodes` or of grasp
        trials, `budget`, and with another number of `workers`)."""
        ...


def _counting_outcomes(
    run_episode: Callable[[Any], EpisodeRecord],
) -> Callable[[Any], EpisodeRecord]:
    """`run_episode` that also counts its trial's outcome in ``run.trial_outcomes`` (once,
    also when one run class's `run_episode` calls another's)."""

    @functools.wraps(run_episode)
    def counted(run: Any) -> EpisodeRecord:
        depth = run.__dict__.get("_episode_depth", 0)
        run._episode_depth = depth + 1
        try:
            record = run_episode(run)
        finally:
            run._episode_depth = depth
        if depth == 0:
            run.count_outcome(record)
        return record

    return counted


def load_run_object(config: TrainConfig) -> GraspObject:
    o = config.object
    return load_object(
        o.name,
        scale=o.scale,
        mass=o.mass,
        density=o.density,
        keep_orientation=o.keep_orientation,
        any_size=o.any_size,
    )


class RunBase:
    """The object, counters, curve and outputs every run has; subclasses add the search.

    A subclass implements `run_episode`, `done`, `_state` / `_load_state` (its checkpoint),
    `_evaluators`, `_grasp_trials`, `tables` and `_counters`, and may override the
    progress methods. `CHECKPOINT_VERSION` is the version of its checkpoint layout. Its
    `run_episode` is wrapped to count the trials' outcomes (`__init_subclass__`); the limits
    of `grasp_rl.training.limits` are checked when it is made and after every episode.
    """

    CHECKPOINT_VERSION: ClassVar[int] = 1

    def __init__(
        self,
        config: TrainConfig,
        run_dir: Path,
        *,
        obj: GraspObject | None = None,
        on_episode: EpisodeHook | None = None,
    ) -> None:
        self.config = config
        self.method = registry.get(config.method)
        self.run_dir = run_dir
        self.obj = obj if obj is not None else load_run_object(config)
        limits.check_run_size(config, self.obj)
        self.on_episode = on_episode
        self.curve = Curve()
        self.episodes_done = 0
        self.wall_time_s = 0.0
        self.status = "running"
        self.trial_outcomes = outcomes.empty_counts()
        """Grasp trials by how they ended (grasp_rl.training.outcomes), from the records."""
        self.memory_limit_mb = limits.memory_limit_mb()

    # -- to implement --------------------------------------------------------------------
    grasp_set: GraspSet

    def run_episode(self) -> EpisodeRecord:
        raise NotImplementedError

    def done(self) -> bool:
        raise NotImplementedError

    def tables(self) -> dict[str, TableStats]:
        return {}

    def _evaluators(self) -> list[GraspEvaluator]:
        raise NotImplementedError

    def _grasp_trials(self) -> int:
        raise NotImplementedError

    def _counters(self) -> dict[str, Any]:
        return {}

    def _state_space_cells(self) -> int | None:
        """Cells of the lattice searched (its finest, for a cascade); None for a search in
        continuous poses."""
        return self._evaluators()[-1].grid.n_cells()

    def _state(self) -> dict[str, Any]:
        raise NotImplementedError

    def _load_state(self, state: dict[str, Any]) -> None:
        raise NotImplementedError

    # -- the loop ------------------------------------------------------------------------
    def run(self, *, progress: bool = True) -> RunResult:
        return run_episodes(self, progress=progress)

    def advance(self) -> list[EpisodeRecord]:
        """Run the next episode; the records of the episodes that ended. One, except for a
        run with grasps in flight (grasp_rl.training.inflight): none while the grasp it
        began is computed, or several when older ones finish."""
        return [self.run_episode()]

    def flush(self) -> list[EpisodeRecord]:
        """Finish every episode in flight (waiting for their grasps); their records."""
        return []

    def close(self) -> None:
        """Release what the run holds besides its files (worker processes)."""

    def count_outcome(self, record: EpisodeRecord) -> None:
        """Count how the trial `record` ends with ended in `trial_outcomes` (done for every
        record `run_episode` returns; a run that finishes episodes elsewhere calls it)."""
        if record.evaluation is not None:
            self.trial_outcomes[outcomes.outcome_of(record.evaluation)] += 1

    def __init_subclass__(cls, **kwargs: Any) -> None:
        """Every run class's `run_episode` counts how the trial it ends with ended
        (`trial_outcomes`), so that every method's summary has the counts, whoever drives
        its episodes (the loop, a test, a script)."""
        super().__init_subclass__(**kwargs)
        own = cls.__dict__.get("run_episode")
        if own is not None:
            cls.run_episode = _counting_outcomes(own)  # type: ignore[method-assign]

    def check_memory(self) -> None:
        """After every episode (the loop): stop at the memory limit, saved, with a
        ResourceLimitError (grasp_rl.training.limits)."""
        peak = limits.memory_exceeded(self.memory_limit_mb)
        if peak is not None:
            self.status = "memory-limit"
            self.save()
            raise limits.ResourceLimitError(
                f"the run stopped after {self.episodes_done} episodes: the process reached "
                f"{peak:.0f} MB, over its limit of {self.memory_limit_mb:.0f} MB "
                f"({limits.MEMORY_LIMIT_ENV}); it is saved in {self.run_dir}; use a coarser "
                "[grid], a smaller budget, or raise the limit"
            )

    def progress_total(self) -> tuple[int, str]:
        """(total, unit) of the progress bar: trials when the run has a budget."""
        if self.config.budget is not None:
            return self.config.budget, "trial"
        return self.config.episodes, "ep"

    def progress_position(self) -> int:
        return self._grasp_trials() if self.config.budget is not None else self.episodes_done

    def progress_postfix(self) -> dict[str, int]:
        return {
            "grasps": len(self.grasp_set),
            "trials": self._grasp_trials(),
            "table": self.table_entries,
        }

    @property
    def table_entries(self) -> int:
        return sum(t.entries for t in self.tables().values())

    def _curve_point(self, trial: int | None = None, episode: int | None = None) -> None:
        """A curve row now, for the trial just ended (or `trial` of `episode`, one that was
        in flight: the trials begun after it have no outcome yet)."""
        physics = sum(e.physics_evaluations for e in self._evaluators())
        self.curve.add(
            self._grasp_trials() if trial is None else trial,
            physics,
            len(self.grasp_set),
            self.episodes_done if episode is None else episode,
        )

    # -- outputs -------------------------------------------------------------------------
    def summary(self) -> dict[str, Any]:
        """The same keys for every method (`SUMMARY_KEYS`), then the method's own."""
        grasps, evaluators, tables = self.grasp_set, self._evaluators(), self.tables()
        eps = [g.epsilon for g in grasps]
        radius = max_radius(self.obj.mesh, self.obj.com)
        counts, held = grasp_counts(grasps, radius), held_counts(grasps, radius)
        learners = {name: t._asdict() for name, t in tables.items()}
        out: dict[str, Any] = {
            "object": self.obj.name,
            "method": self.config.method,
            "cutoff": bool(self.config.agent.cutoff) if self.method.uses_cutoff else None,
            "seed": self.config.seed,
            "status": self.status,
            "episodes": self.episodes_done,
            "grasp_trials": self._grasp_trials(),
            "physics_evaluations": sum(e.physics_evaluations for e in evaluators),
            "prescreen_answers": sum(e.prescreen_answers for e in evaluators),
            "collision_answers": sum(e.collision_answers for e in evaluators),
            "duplicate_answers": sum(e.duplicate_answers for e in evaluators),
            "distinct_grasps": counts.grasps,
            "physically_distinct_grasps": counts.physically_distinct,
            "graspit_distinct_grasps": counts.graspit_distinct,
            "held_all_six": None if held is None else held.as_dict(),
            "trial_outcomes": {
                **self.trial_outcomes,
                "held": None if held is None else held.grasps,
            },
            "best_epsilon": max(eps) if eps else 0.0,
            "state_space_cells": self._state_space_cells(),
            "q_table_entries": sum(t.entries for t in tables.values()),
            "q_table_states": sum(t.states for t in tables.values()),
            "q_table_bytes": sum(t.bytes for t in tables.values()),
            "learners": learners,
            "wall_time_s": round(self.wall_time_s, 3),
            "workers": self.config.worker_count(),
        }
        out.update(self._counters())
        return out

    def save(self) -> None:
        """Write config, grasps, curve, checkpoint and summary (each atomically), once every
        episode in flight has finished (their records go to ``on_episode``)."""
        for record in self.flush():
            if self.on_episode is not None:
                self.on_episode(self, record)
        save_toml(self.config, self.run_dir / rundir.CONFIG)
        export_grasp_set(self.grasp_set, self.run_dir / rundir.GRASPS, self.obj.mesh)
        rundir.write_curve(self.run_dir, self.curve.rows)
        state = {
            "episodes_done": self.episodes_done,
            "wall_time_s": self.wall_time_s,
            "curve": self.curve.arrays(),
            **self._state(),
        }
        state["trial_outcomes"] = dict(self.trial_outcomes)
        path = self.run_dir / rundir.CHECKPOINT
        write_checkpoint(path, self.config.method, self.CHECKPOINT_VERSION, state)
        rundir.write_summary(self.run_dir, self.summary())

    @classmethod
    def resume(
        cls,
        run_dir: Path,
        *,
        episodes: int | None = None,
        budget: int | None = None,
        workers: int | None = None,
        on_episode: EpisodeHook | None = None,
    ) -> RunBase:
        """Continue the run in `run_dir` (optionally to a new total of `episodes` or of grasp
        trials, `budget`, and with another number of `workers`)."""
        config, state = open_run(run_dir, episodes, budget, workers)
        if registry.get(config.method).run_class() is not cls:
            mine = "/".join(m for m in registry.names() if registry.get(m).run_class() is cls)
            raise RunDirError(f"{run_dir} is a {config.method} run, not a {mine} run")
        run = cls(config, run_dir, on_episode=on_episode)
        if int(state.get("version", 1)) != cls.CHECKPOINT_VERSION:
            raise RunDirError(
                f"{run_dir / rundir.CHECKPOINT} has layout version {state.get('version')}, "
                f"this grasp-rl reads {cls.CHECKPOINT_VERSION}"
            )
        try:
            run.episodes_done = int(state["episodes_done"])
            run.wall_time_s = float(state["wall_time_s"])
            run.curve = Curve.from_arrays(state["curve"])
            run.trial_outcomes = outcomes.read_counts(state.get("trial_outcomes"))
            run._load_state(state)
        except (KeyError, IndexError, TypeError, ValueError) as exc:
            what = f"no {exc.args[0]!r}" if isinstance(exc, KeyError) else "malformed data"
            raise RunDirError(
                f"{run_dir / rundir.CHECKPOINT} is damaged ({what}); start a new run, or "
                "restore the file from a copy"
            ) from None
        return run


def open_run(
    run_dir: Path,
    episodes: int | None = None,
    budget: int | None = None,
    workers: int | None = None,
) -> tuple[TrainConfig, dict[str, Any]]:
    """The configuration (optionally with a new total of `episodes` or `budget`, or another
    number of `workers`) and the checkpoint state of the run in `run_dir`; a RunDirError
    when it is not one."""
    rundir.require_run(run_dir)
    config = load_toml(TrainConfig, run_dir / rundir.CONFIG)
    if episodes is not None:
        config = dataclasses.replace(config, episodes=episodes)
    if budget is not None:
        config = dataclasses.replace(config, budget=budget)
    if workers is not None:
        config = dataclasses.replace(config, workers=workers)
    state = read_checkpoint(run_dir / rundir.CHECKPOINT, config.method)
    return config, state


def start_run(
    config: TrainConfig,
    run_dir: Path,
    *,
    obj: GraspObject | None = None,
    on_episode: EpisodeHook | None = None,
) -> RunBase:
    """A new run of `config.method` writing into `run_dir`."""
    cls = registry.get(config.method).run_class()
    return cls(config, run_dir, obj=obj, on_episode=on_episode)


def resume_run(
    run_dir: Path,
    *,
    episodes: int | None = None,
    budget: int | None = None,
    workers: int | None = None,
    on_episode: EpisodeHook | None = None,
) -> RunBase:
    """Reopen the run in `run_dir` with the run class of the method its config names
    (optionally to a new total of `episodes` or of grasp trials, `budget`, and with another
    number of `workers`)."""
    rundir.require_run(run_dir)
    method = load_toml(TrainConfig, run_dir / rundir.CONFIG).method
    cls = registry.get(method).run_class()
    return cls.resume(
        run_dir, episodes=episodes, budget=budget, workers=workers, on_episode=on_episode
    )
