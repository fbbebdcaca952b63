"""The one episode loop: an agent through the env, and a run through its episodes.

- `agent_episode` plays one episode of an `Agent` in a `GraspSearchEnv`, reading only the
  observation, the reward and ``info`` (``info["evaluation"]`` and ``info["new_grasp"]`` at
  the grasp); given somewhere to send grasp evaluations, it returns an episode whose grasp
  needs physics set aside (`DeferredGrasp`), and `finish_deferred` ends it once the
  evaluation is known (grasp_rl.training.inflight);
- `run_episodes` drives any run (`grasp_rl.training.run.Run`) until it is done, one
  ``advance()`` at a time (an episode, whose record may come later when its grasp is in
  flight), with the progress bar, checkpoints every ``checkpoint_every`` episodes, and a clean
  stop on Ctrl-C (saved, then returned) or at the memory limit (`RunBase.check_memory`);
  every episode's `EpisodeRecord` goes to the run's ``on_episode`` hook (the Rerun log is
  one). A Ctrl-C before a new run's first episode has ended stops at once (KeyboardInterrupt:
  there is nothing to save yet, and a first episode may take long to find its start poses).
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Mapping
from concurrent.futures import Future
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
from tqdm import tqdm

from grasp_rl.agents.protocol import Agent, CutoffEvent
from grasp_rl.core.interrupt import deferred_interrupt
from grasp_rl.search.evaluation import Evaluation
from grasp_rl.search.grid import Cell, Grid
from grasp_rl.training import rundir

if TYPE_CHECKING:
    from grasp_rl.env import GraspSearchEnv
    from grasp_rl.env.search_env import PendingGrasp
    from grasp_rl.search.pose_evaluation import PoseKey, PoseTable
    from grasp_rl.training.run import RunBase, RunResult


@dataclass(frozen=True)
class EpisodeRecord:
    """What one episode did: all the Rerun log and other hooks are given."""

    episode: int
    """1-based index over the whole run."""
    path: tuple[Cell, ...] | tuple[PoseKey, ...]
    """The cells the hand visited, from the start cell to the last one (a search in
    continuous poses: the key of the pose it tried)."""
    grid: Grid | PoseTable
    """The lattice of `path` (a cascade's stages each have their own), or the `PoseTable`
    of a continuous search: either gives ``pose(...)`` and ``spread(...)``."""
    episode_return: float
    new_grasp: bool
    """The grasp at the end was stable and not found before."""
    evaluation: Evaluation | None
    """The grasp trial at the end of the episode (None when it ended without a grasp)."""
    trial: int | None
    """Index of that grasp trial over the run."""
    exploration: float
    """Exploration rate of the episode (the policy's ε)."""
    cutoff: CutoffEvent | None
    """The grasp action the value cutoff removed in this episode, if any."""
    grasps: int
    """Stable grasps found so far in the run."""
    table_entries: int
    """Value-table entries of the run's learners after the episode."""
    stage: int = 0
    """0-based stage of the run (a cascade's coarse-to-fine stages; 0 otherwise)."""
    outcome: str = ""
    """How the episode ended: ``grasp``, ``truncated``, ``dead-end``, ..."""
    series: Mapping[str, float] = field(default_factory=dict)
    """The agent's own figures of the episode for the log (its ``episode_series()``, e.g. a
    deep learner's loss); empty for most."""


@dataclass
class EpisodeResult:
    """What `agent_episode` saw."""

    path: list[Cell]
    episode_return: float = 0.0
    evaluation: Evaluation | None = None
    new_grasp: bool = False
    outcome: str = "dead-end"


def _cell(info: Mapping[str, Any]) -> Cell:
    """The env's current cell (``info["cell"]``: the observation may be offset or features)."""
    return tuple(int(v) for v in info["cell"])  # type: ignore[return-value]


@dataclass
class DeferredGrasp:
    """An episode that ended with a grasp whose physics runs in a worker process: the
    agent's episode is set aside (its ``suspend_episode()``) until `finish_deferred`."""

    pending: PendingGrasp
    future: Future[Evaluation]
    token: Any
    """What the agent's ``suspend_episode()`` returned."""
    result: EpisodeResult
    """The episode so far (path, return)."""


class Evaluations(Protocol):
    """Where an episode may send the physics of its grasp (grasp_rl.training.inflight)."""

    def submit(self, grid: Grid, cell: Cell) -> Future[Evaluation]: ...


def can_defer(agent: Agent) -> bool:
    """True for agents that can set an episode aside at its grasp (``suspend_episode`` and
    ``resume_episode``), which lets grasp evaluations run in worker processes."""
    return callable(getattr(agent, "suspend_episode", None)) and callable(
        getattr(agent, "resume_episode", None)
    )


def agent_episode(
    env: GraspSearchEnv,
    agent: Agent,
    *,
    seed: int | None = None,
    options: Mapping[str, Any] | None = None,
    evaluations: Evaluations | None = None,
) -> EpisodeResult | DeferredGrasp:
    """Reset `env` (with `seed` and `options`) and let `agent` act until the episode ends.

    With `evaluations` (and an agent that `can_defer`), a grasp that needs physics is handed
    to it and the episode is returned set aside, as a `DeferredGrasp` for `finish_deferred`.
    """
    obs, info = env.reset(seed=seed, options=dict(options) if options else None)
    result = EpisodeResult(path=[_cell(info)])
    action = agent.begin_episode(obs, info)
    while action is not None:
        if evaluations is not None and action == env.grasp_action and env.grasp_needs_physics():
            pending = env.begin_grasp()
            future = evaluations.submit(env.grid, pending.cell)
            return DeferredGrasp(pending, future, agent.suspend_episode(), result)  # type: ignore[attr-defined]
        obs, reward, terminated, truncated, info = env.step(action)
        result.episode_return += float(reward)
        if terminated:
            result.evaluation = info.get("evaluation")
            result.new_grasp = bool(info.get("new_grasp", False))
            result.outcome = "grasp"
        else:
            cell = _cell(info)
            if cell != result.path[-1]:
                result.path.append(cell)
            if truncated:
                result.outcome = "truncated"
        action = agent.step(float(reward), obs, info, terminated, truncated)
        if (terminated or truncated) and action is not None:
            agent.end_episode()  # the episode is over whatever the agent says
            break
    return result


def finish_deferred(
    env: GraspSearchEnv, agent: Agent, deferred: DeferredGrasp, evaluation: Evaluation
) -> EpisodeResult:
    """End the episode `deferred` with its grasp's `evaluation`: the env keeps the result,
    the agent learns from it (the agent must be between episodes)."""
    agent.resume_episode(deferred.token)  # type: ignore[attr-defined]
    obs, reward, terminated, truncated, info = env.finish_grasp(deferred.pending, evaluation)
    result = deferred.result
    result.episode_return += float(reward)
    result.evaluation = info["evaluation"]
    result.new_grasp = bool(info["new_grasp"])
    result.outcome = "grasp"
    if agent.step(float(reward), obs, info, terminated, truncated) is not None:
        agent.end_episode()
    return result


@dataclass
class Curve:
    """Grasps found against trials and physics evaluations, one row per grasp trial."""

    rows: list[tuple[int, int, int, int]] = field(default_factory=list)

    def add(self, trials: int, physics: int, grasps: int, episode: int) -> None:
        self.rows.append((trials, physics, grasps, episode))

    def arrays(self) -> dict[str, np.ndarray]:
        table = np.array(self.rows, dtype=np.int64).reshape(-1, len(rundir.CURVE_COLUMNS))
        return {name: table[:, i] for i, name in enumerate(rundir.CURVE_COLUMNS)}

    @classmethod
    def from_arrays(cls, data: dict[str, Any]) -> Curve:
        cols = [np.asarray(data[name], dtype=np.int64) for name in rundir.CURVE_COLUMNS]
        return cls([tuple(int(v) for v in row) for row in zip(*cols, strict=True)])


def run_episodes(run: RunBase, *, progress: bool) -> RunResult:
    """Run `run`'s episodes until `run.done()`, or Ctrl-C (then saved and returned)."""
    from grasp_rl.training.run import RunResult

    total, unit = run.progress_total()
    bar = tqdm(
        total=total,
        initial=run.progress_position(),
        unit=unit,
        disable=not progress,
        dynamic_ncols=True,
    )
    interrupted = False
    with (
        bar,
        deferred_interrupt(immediate=lambda: run.episodes_done == 0) as stop,
        contextlib.closing(run),
    ):
        started = time.perf_counter()
        last_checkpoint = run.episodes_done
        while not run.done():
            before = run.progress_position()
            records = run.advance()
            run.check_memory()
            if run.on_episode is not None:
                for record in records:
                    run.on_episode(run, record)
            bar.update(run.progress_position() - before)
            bar.set_postfix(run.progress_postfix(), refresh=False)
            if run.episodes_done - last_checkpoint >= run.config.checkpoint_every:
                run.wall_time_s += time.perf_counter() - started
                started = time.perf_counter()
                run.save()
                last_checkpoint = run.episodes_done
            if stop.requested:
                interrupted = True
                break
        run.wall_time_s += time.perf_counter() - started
        run.status = "interrupted" if interrupted else "finished"
        run.save()
    return RunResult(run.summary(), interrupted, run.run_dir)
