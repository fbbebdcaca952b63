"""The Rerun log of a run, any method: an episode hook that writes ``DIR/train.rrd``.

It is fed only from the run's `EpisodeRecord`s (and the run's object and folder), so every
method of `grasp_rl.training.registry` logs the same way, a cascade's stages included.

What is logged (entity paths and timelines: `grasp_rl.viz.paths`):

- static: table, object mesh, hand geom meshes;
- every episode: the series (episode return, distinct grasps so far, Q-table entries, the
  policy's exploration rate, the stage) on `episode`, and events (new grasp, value cutoff) as text;
- every `detail_every`-th episode, and every episode that found a new grasp, in full: the hand
  along the episode's path (palm transform and the open fingers at each cell's spread) on
  `episode` and `step`, then the grasp trial at its end (`trial`, and `grasp` for a new grasp):
  the closed hand from the executor's joint angles, contacts, normals, friction cones, and the
  trial's ε and reward.

Detail is what makes a recording large, so it is bounded (scripts/bench/bench_rerun.py measures the
cost); the series and events are cheap and always complete. Series are buffered and sent in
columns every `flush_every` episodes and on `close()`.

Usage::

    logger = TrainingLogger.for_run(run)       # DIR/train.rrd (or train-resumed-N.rrd)
    run.on_episode = logger.on_episode
    try:
        run.run()
    finally:
        logger.close()
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from grasp_rl.core.errors import ConfigError, OutputError
from grasp_rl.viz import paths
from grasp_rl.viz.geometry import HandGeometry

if TYPE_CHECKING:
    from grasp_rl.search.evaluation import Evaluation
    from grasp_rl.search.grid import Grid
    from grasp_rl.training.loop import EpisodeRecord
    from grasp_rl.training.run import Run

TRAIN_RRD = "train.rrd"
APPLICATION_ID = "grasp_rl_train"


@dataclass(frozen=True)
class TrainingLogConfig:
    """How much of a training run goes into the recording."""

    detail_every: int = 10
    """Log every k-th episode in full (the hand along its path, the trial's contacts)."""
    new_grasps: bool = True
    """Also log in full every episode that found a new grasp."""
    flush_every: int = 100
    """Episodes between sends of the buffered series."""

    def __post_init__(self) -> None:
        if self.detail_every < 1:
            raise ConfigError(f"detail_every must be >= 1, got {self.detail_every}")
        if self.flush_every < 1:
            raise ConfigError(f"flush_every must be >= 1, got {self.flush_every}")


def resumed_path(run_dir: Path) -> Path:
    """Where the log of a run's next part goes: ``train.rrd`` for the first,
    ``train-resumed-N.rrd`` (N = 1, 2, ...) for each resume after it."""
    first = run_dir / TRAIN_RRD
    if not first.exists():
        return first
    n = 1
    while (run_dir / f"train-resumed-{n}.rrd").exists():
        n += 1
    return run_dir / f"train-resumed-{n}.rrd"


@dataclass
class _Rows:
    """Rows waiting to be sent in columns, all indexed on the same timelines."""

    times: dict[str, list[int]] = field(default_factory=dict)
    values: dict[str, list[Any]] = field(default_factory=dict)

    def add(self, times: Mapping[str, int], **values: Any) -> None:
        for name, t in times.items():
            self.times.setdefault(name, []).append(int(t))
        for name, value in values.items():
            self.values.setdefault(name, []).append(value)

    def index(self) -> dict[str, np.ndarray]:
        return {name: np.asarray(v, dtype=np.int64) for name, v in self.times.items()}


class TrainingLogger:
    """Writes a training run to an .rrd file; `on_episode` is the run's hook.

    Args:
        path: the .rrd file to write (its folder must exist).
        config: how much detail (`TrainingLogConfig`).
        recording_id: continue this recording (a resumed run); default: a new one.
        step: index of the first `step` this logger writes (a resumed run continues).
    """

    def __init__(
        self,
        path: Path,
        *,
        config: TrainingLogConfig | None = None,
        recording_id: str | None = None,
        step: int = 0,
    ) -> None:
        from grasp_rl.viz.rerun_log import SceneRecording

        if not path.parent.is_dir():
            raise OutputError(f"cannot write {path}: {path.parent} is not a folder")
        self.path = path
        self.config = config if config is not None else TrainingLogConfig()
        self.hand = HandGeometry.barrett()
        self.recording = SceneRecording(APPLICATION_ID, self.hand, recording_id=recording_id)
        self.step = step
        """Next index on the `step` timeline."""
        self.episodes_logged = 0
        self.detailed_episodes = 0
        # (what, timelines) -> rows; sent in this order at each flush, so that within an
        # episode the trial's hand rows follow its path's (the viewer's latest-at on `episode`).
        self._pending: dict[tuple[str, tuple[str, ...]], _Rows] = {}
        self._since_flush = 0
        self._trial_shown = False
        self._started = False
        self._closed = False

    def _rows(self, what: str, times: Mapping[str, int], **values: Any) -> None:
        self._pending.setdefault((what, tuple(times)), _Rows()).add(times, **values)

    @classmethod
    def for_run(cls, run: Run, *, config: TrainingLogConfig | None = None) -> TrainingLogger:
        """The logger for `run`: ``DIR/train.rrd`` for a new run; for a resumed run (whose
        folder already has a log) ``DIR/train-resumed-N.rrd``, which continues the first
        file's recording (same recording id, `step` counting on), so opening the files
        together shows one recording."""
        from grasp_rl.viz.rerun_log import read_recording

        path = resumed_path(run.run_dir)
        recording_id, step = None, 0
        if path.name != TRAIN_RRD:
            try:
                recording_id = read_recording(run.run_dir / TRAIN_RRD).recording_id
                for earlier in sorted(run.run_dir.glob("train*.rrd")):
                    last = read_recording(earlier).last_index(paths.STEP)
                    step = max(step, (last or -1) + 1)
            except (OSError, ValueError) as exc:
                raise OutputError(
                    f"an earlier log in {run.run_dir} cannot be read: {exc}"
                ) from None
        return cls(path, config=config, recording_id=recording_id, step=step)

    # -- the hook -------------------------------------------------------------------------
    def on_episode(self, run: Run, record: EpisodeRecord) -> None:
        if self._closed:
            raise ValueError("the logger is closed")
        if not self._started:
            self._start(run)
        ep = record.episode
        self._rows(
            "series",
            {paths.EPISODE: ep},
            **{
                paths.EPISODE_RETURN: record.episode_return,
                paths.DISTINCT_GRASPS: record.grasps,
                paths.Q_TABLE_ENTRIES: record.table_entries,
                paths.EXPLORATION: record.exploration,
                paths.STAGE: record.stage + 1,
            },
        )
        first_step = self.step
        self.step += len(record.path) + (record.evaluation is not None)
        detail = ep % self.config.detail_every == 0 or (record.new_grasp and self.config.new_grasps)
        if detail:
            grid = record.grid
            for i, cell in enumerate(record.path):
                times = {paths.EPISODE: ep, paths.STEP: first_step + i}
                pose, geoms = grid.pose(cell), self.hand.open(grid.spread(cell))
                self._rows("hand", times, pose=pose, geoms=geoms, start=i == 0)
            if self._trial_shown:  # the previous trial's contacts and label go
                self.recording.set_time(**{paths.EPISODE: ep, paths.STEP: first_step})
                self.recording.clear_trial()
                self._trial_shown = False
            self.detailed_episodes += 1
        e = record.evaluation
        stage = f" (stage {record.stage + 1})" if record.stage else ""
        if e is not None and record.trial is not None:
            grasp = record.grasps if record.new_grasp else None
            if detail:
                self._log_trial(record.grid, e, ep, self.step - 1, record.trial, grasp)
            if record.new_grasp:
                self._rows(
                    "new_grasp",
                    {paths.EPISODE: ep, paths.TRIAL: record.trial},
                    text=f"episode {ep}{stage}, trial {record.trial}: new grasp #{grasp} at cell "
                    f"{e.cell}, ε {e.epsilon:.4f}, volume {e.volume:.3g}",
                )
        if record.cutoff is not None:
            c = record.cutoff
            self._rows(
                "cutoff",
                {paths.EPISODE: ep},
                text=f"episode {ep}: value cutoff removed the grasp at state {c.state} "
                f"(reward {c.reward:.4g}, Q {c.q:.4g})",
            )
        self.episodes_logged += 1
        self._since_flush += 1
        if self._since_flush >= self.config.flush_every:
            self._flush()

    def _start(self, run: Run) -> None:
        from grasp_rl.viz.rerun_log import training_blueprint

        mesh = run.obj.mesh
        self.mu = float(run.obj.friction)
        try:
            self.recording.save(self.path, training_blueprint(float(np.max(mesh.extents))))
        except Exception as exc:  # rerun reports an unwritable file in several ways
            raise OutputError(f"cannot write {self.path}: {exc}") from None
        self.recording.log_scene(mesh)
        self._started = True

    def _log_trial(
        self,
        grid: Grid,
        e: Evaluation,
        episode: int,
        step: int,
        trial: int,
        grasp: int | None,
    ) -> None:
        """The hand closed at the end of a detailed episode, its contacts, ε and reward."""
        rec = self.recording
        times = {paths.EPISODE: episode, paths.STEP: step, paths.TRIAL: trial}
        if grasp is not None:
            times[paths.GRASP] = grasp
        spread, outcome = grid.spread(e.cell), e.outcome
        closed = (
            self.hand.closed(spread, outcome.joint_positions) if outcome else self.hand.open(spread)
        )
        self._rows("hand", times, pose=grid.pose(e.cell), geoms=closed, start=True)
        self._rows("trial", times, epsilon=e.epsilon, reward=e.reward)
        contacts = outcome.contacts if outcome is not None else ()
        rec.set_time(**times)
        if contacts or self._trial_shown:  # no contacts: clear the last trial's
            rec.log_contacts(
                np.array([c.position for c in contacts]).reshape(-1, 3),
                np.array([c.normal for c in contacts]).reshape(-1, 3),
                self.mu,
            )
        fingers = outcome.n_fingers_in_contact if outcome is not None else 0
        rec.log_label(
            f"trial {trial}: {e.source}, {e.n_contacts} contacts, {fingers} fingers, "
            f"ε {e.epsilon:.4f}, reward {e.reward:.4g}"
        )
        self._trial_shown = True

    def _flush(self) -> None:
        """Send the buffered rows in columns: the hand, the series, the events."""
        rec = self.recording
        for (what, timelines), rows in sorted(self._pending.items(), key=_flush_order):
            index, v = rows.index(), rows.values
            if what == "hand":
                starts = (
                    np.asarray(v["start"]) if timelines == (paths.EPISODE, paths.STEP) else None
                )
                rec.send_hand_path(index, np.stack(v["pose"]), np.stack(v["geoms"]), starts)
            elif what == "series":
                for path in (
                    paths.EPISODE_RETURN,
                    paths.DISTINCT_GRASPS,
                    paths.Q_TABLE_ENTRIES,
                    paths.EXPLORATION,
                    paths.STAGE,
                ):
                    rec.send_series(path, index, v[path])
            elif what == "trial":
                rec.send_series(paths.GRASP_EPSILON, index, v["epsilon"])
                rec.send_series(paths.GRASP_REWARD, index, v["reward"])
            else:
                level = "DEBUG" if what == "cutoff" else "INFO"
                rec.send_events(index, v["text"], kind=what, level=level)
        self._pending.clear()
        self._since_flush = 0

    def close(self) -> None:
        """Send what is buffered and close the file (safe to call twice)."""
        if self._closed:
            return
        self._closed = True
        if self._started:
            self._flush()
            self.recording.close()

    def __enter__(self) -> TrainingLogger:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _flush_order(item: tuple[tuple[str, tuple[str, ...]], _Rows]) -> int:
    # path rows (episode, step) before trial rows (which also carry `trial`)
    (what, timelines), _ = item
    return 0 if what == "hand" and len(timelines) == 2 else 1
