"""The Rerun log of a run, any method: an episode hook that writes ``DIR/train.rrd``.

It is fed only from the run's `EpisodeRecord`s (and the run's object and folder), so every
method of `grasp_rl.training.registry` logs the same way, a cascade's stages included.

What is logged (entity paths and timelines: `grasp_rl.viz.paths`):

- static: table, object mesh, hand geom meshes (a shade per part);
- every episode, on `episode` and on `step` (at the episode's last step, so that the curves
  share the timeline of the hand poses): the series (episode return and its rolling mean,
  distinct grasps so far, Q-table entries, the policy's exploration rate, value cutoffs so
  far, the stage, and the agent's own under ``series/agent``, e.g. a deep learner's loss);
  the palm path through the episode's cells and a gripper marker at the grasp that ended it,
  coloured by how it ended (`outcome_class`, `style.OUTCOME_COLORS`); the palm position of
  its grasp trial, which the second 3D view accumulates into the cloud
  of cells tried so far; new grasps in the event log (INFO), the value cutoffs summarised
  once per `flush_every` episodes (DEBUG);
- every `detail_every`-th episode, and every episode that found a new grasp, in full: the hand
  along the episode's path (palm transform and the open fingers at each cell's spread) on
  `episode` and `step`, then the grasp trial at its end (`trial`, and `grasp` for a new grasp):
  the closed hand from the executor's joint angles, contacts, normals, friction cones, and the
  trial's ε and reward.

The 3D views frame the object's box with half the lattice's workspace margin around it, where
the paths run (they start on the approach lines next to the object). The counts' axes start
at 0 and end at the run's final values: the blueprint is sent again on `close()` with them.

Detail is what makes a recording large, so it is bounded (scripts/bench/bench_rerun.py measures the
cost); the series, paths and events are cheap and always complete. Rows are buffered and sent
in columns every `flush_every` episodes and on `close()`.

Usage::

    logger = TrainingLogger.for_run(run)       # DIR/train.rrd (or train-resumed-N.rrd)
    run.on_episode = logger.on_episode
    try:
        run.run()
    finally:
        logger.close()
"""

from __future__ import annotations

from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from grasp_rl.core.errors import ConfigError, OutputError
from grasp_rl.viz import framing, paths, style
from grasp_rl.viz.geometry import HandGeometry

if TYPE_CHECKING:
    from grasp_rl.agents.protocol import CutoffEvent
    from grasp_rl.search.evaluation import Evaluation
    from grasp_rl.search.grid import Grid
    from grasp_rl.training.loop import EpisodeRecord
    from grasp_rl.training.run import Run

TRAIN_RRD = "train.rrd"
APPLICATION_ID = "grasp_rl_train"
RETURN_WINDOW = 50
"""Episodes of the rolling mean of the episode return."""
SERIES = (
    paths.EPISODE_RETURN_RAW,
    paths.EPISODE_RETURN_MEAN,
    paths.DISTINCT_GRASPS,
    paths.Q_TABLE_ENTRIES,
    paths.EXPLORATION,
    paths.VALUE_CUTOFFS,
    paths.STAGE,
)
COUNTS = (paths.DISTINCT_GRASPS, paths.Q_TABLE_ENTRIES, paths.VALUE_CUTOFFS, paths.STAGE)
"""Series of whole numbers: stepped lines on axes from 0."""


def outcome_class(record: EpisodeRecord) -> str:
    """How an episode ended: ``new`` (a stable grasp not found before), ``known`` (stable,
    found before, or in a search for distinct grasps the same grasp as one found before),
    ``no-closure`` (contacts without force closure), ``missed`` (fewer than two contacts, or
    a collision) or ``no-grasp`` (no grasp trial)."""
    e = record.evaluation
    if e is None:
        return "no-grasp"
    if record.new_grasp:
        return "new"
    if e.stable or e.source == "duplicate":
        return "known"
    return "no-closure" if e.n_contacts >= 2 else "missed"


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
        cutoffs: value cutoffs before this part of the run (a resumed run continues).
    """

    def __init__(
        self,
        path: Path,
        *,
        config: TrainingLogConfig | None = None,
        recording_id: str | None = None,
        step: int = 0,
        cutoffs: int = 0,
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
        self.cutoffs = cutoffs
        """Value cutoffs so far in the run."""
        self.episodes_logged = 0
        self.detailed_episodes = 0
        # (what, timelines) -> rows; sent in this order at each flush, so that within an
        # episode the trial's hand rows follow its path's (the viewer's latest-at on `episode`).
        self._pending: dict[tuple[str, tuple[str, ...]], _Rows] = {}
        self._returns: deque[float] = deque(maxlen=RETURN_WINDOW)
        self._block: list[CutoffEvent] = []
        self._block_first = 0
        self._tops: dict[str, float] = {}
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
        file's recording (same recording id, `step` and the cutoff count going on), so
        opening the files together shows one recording."""
        from grasp_rl.viz.rerun_log import read_recording, read_rows

        path = resumed_path(run.run_dir)
        recording_id, step, cutoffs = None, 0, 0
        if path.name != TRAIN_RRD:
            try:
                recording_id = read_recording(run.run_dir / TRAIN_RRD).recording_id
                for earlier in sorted(run.run_dir.glob("train*.rrd")):
                    last = read_recording(earlier).last_index(paths.STEP)
                    step = max(step, (last or -1) + 1)
                    counts = read_rows(earlier, paths.VALUE_CUTOFFS)
                    if counts:
                        cutoffs = max(cutoffs, int(counts[-1]["Scalars:scalars"][0]))
            except (OSError, ValueError) as exc:
                raise OutputError(
                    f"an earlier log in {run.run_dir} cannot be read: {exc}"
                ) from None
        return cls(path, config=config, recording_id=recording_id, step=step, cutoffs=cutoffs)

    # -- the hook -------------------------------------------------------------------------
    def on_episode(self, run: Run, record: EpisodeRecord) -> None:
        if self._closed:
            raise ValueError("the logger is closed")
        if not self._started:
            self._start(run)
        ep = record.episode
        first_step = self.step
        self.step += len(record.path) + (record.evaluation is not None)
        last = {paths.EPISODE: ep, paths.STEP: self.step - 1}
        self._returns.append(record.episode_return)
        if record.cutoff is not None:
            self.cutoffs += 1
            if not self._block:
                self._block_first = ep
            self._block.append(record.cutoff)
        values = {
            paths.EPISODE_RETURN_RAW: record.episode_return,
            paths.EPISODE_RETURN_MEAN: float(np.mean(self._returns)),
            paths.DISTINCT_GRASPS: record.grasps,
            paths.Q_TABLE_ENTRIES: record.table_entries,
            paths.EXPLORATION: record.exploration,
            paths.VALUE_CUTOFFS: self.cutoffs,
            paths.STAGE: record.stage + 1,
        }
        for name in COUNTS:
            self._tops[name] = max(self._tops.get(name, 0.0), float(values[name]))
        self._rows("series", last, **values)
        for name, value in record.series.items():  # the agent's own, e.g. a deep loss
            self._rows(f"{paths.AGENT_SERIES}/{name}", last, value=value)
        self._log_search(record, last)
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
                    {paths.EPISODE: ep, paths.STEP: self.step - 1, paths.TRIAL: record.trial},
                    text=f"episode {ep}{stage}, trial {record.trial}: new grasp #{grasp} at cell "
                    f"{e.cell}, ε {e.epsilon:.4f}, volume {e.volume:.3g}",
                )
        self.episodes_logged += 1
        self._since_flush += 1
        if self._since_flush >= self.config.flush_every:
            self._summarise_cutoffs(last)
            self._flush()

    def _log_search(self, record: EpisodeRecord, times: Mapping[str, int]) -> None:
        """The episode's palm path and the grasp at its end, coloured by how it ended."""
        grid = record.grid
        kind = outcome_class(record)
        color = style.OUTCOME_COLORS[kind]
        path = np.array([grid.pose(cell)[:3, 3] for cell in record.path]).reshape(-1, 3)
        self._rows("path", times, strip=path, color=color)
        e = record.evaluation
        if e is not None:
            pose = grid.pose(e.cell)
            contacts = [c.position for c in e.outcome.contacts] if e.outcome is not None else []
            depth = framing.marker_depth(pose, np.reshape(contacts, (-1, 3)))
            self._rows("end", times, strips=framing.marker_strips(pose, depth), color=color)
            self._rows("tried", times, position=pose[:3, 3], color=color)
        else:
            self._rows("end", times, strips=[], color=color)

    def _summarise_cutoffs(self, times: Mapping[str, int]) -> None:
        """One DEBUG line for the value cutoffs since the last summary."""
        if not self._block:
            return
        failed = sum(c.reward <= 0 for c in self._block)
        self._rows(
            "cutoff",
            times,
            text=f"episodes {self._block_first}-{times[paths.EPISODE]}: {len(self._block)} value "
            f"cutoffs ({failed} of failed grasps, {len(self._block) - failed} of grasps whose "
            f"value had converged); {self.cutoffs} so far",
        )
        self._block = []

    def _start(self, run: Run) -> None:
        from grasp_rl.viz.rerun_log import training_blueprint

        mesh = run.obj.mesh
        self.mu = float(run.obj.friction)
        # The workspace's inner part: the paths start on the approach lines next to the object.
        margin = 0.5 * float(getattr(run.config.grid, "workspace_margin", 0.2))
        b = np.asarray(mesh.bounds, dtype=float)
        self.camera = framing.overview_camera(
            np.stack([b[0] - [margin, margin, 0.0], b[1] + margin])
        )
        try:
            self.recording.save(self.path, training_blueprint(self.camera))
        except Exception as exc:  # rerun reports an unwritable file in several ways
            raise OutputError(f"cannot write {self.path}: {exc}") from None
        self.recording.log_scene(mesh)
        for name, color, label in (
            (paths.EPISODE_RETURN_RAW, (150, 150, 150), "return"),
            (paths.EPISODE_RETURN_MEAN, style.OUTCOME_COLORS["known"], f"mean of {RETURN_WINDOW}"),
        ):
            self.recording.style_series(name, color, label, points=name == paths.EPISODE_RETURN_RAW)
        for name in COUNTS:
            self.recording.style_series(name, (230, 230, 230), name.rsplit("/", 1)[-1], step=True)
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
            f"ε {e.epsilon:.4f}, reward {e.reward:.4g}",
            grid.pose(e.cell)[:3, 3],
        )
        self._trial_shown = True

    def _flush(self) -> None:
        """Send the buffered rows in columns: the hand, the series, the search, the events."""
        rec = self.recording
        for (what, timelines), rows in sorted(self._pending.items(), key=_flush_order):
            index, v = rows.index(), rows.values
            if what == "hand":
                starts = (
                    np.asarray(v["start"]) if timelines == (paths.EPISODE, paths.STEP) else None
                )
                rec.send_hand_path(index, np.stack(v["pose"]), np.stack(v["geoms"]), starts)
            elif what == "series":
                for path in SERIES:
                    rec.send_series(path, index, v[path])
            elif what == "trial":
                rec.send_series(paths.GRASP_EPSILON, index, v["epsilon"])
                rec.send_series(paths.GRASP_REWARD, index, v["reward"])
            elif what.startswith(paths.AGENT_SERIES + "/"):
                rec.send_series(what, index, v["value"])
            elif what == "path":
                rec.send_strips(
                    paths.SEARCH_PATH, index, [[s] for s in v["strip"]], v["color"], 0.002
                )
            elif what == "end":
                rec.send_strips(
                    paths.SEARCH_END,
                    index,
                    v["strips"],
                    [[c] * len(s) for c, s in zip(v["color"], v["strips"], strict=True)],
                    0.0015,
                )
            elif what == "tried":
                rec.send_points(paths.SEARCH_TRIED, index, v["position"], v["color"], 0.004)
            else:
                level = "DEBUG" if what == "cutoff" else "INFO"
                rec.send_events(index, v["text"], kind=what, level=level)
        self._pending.clear()
        self._since_flush = 0

    def close(self) -> None:
        """Send what is buffered, the blueprint with the counts' axes, and close the file
        (safe to call twice)."""
        if self._closed:
            return
        self._closed = True
        if self._started:
            from grasp_rl.viz.rerun_log import training_blueprint

            if self._block:
                self._summarise_cutoffs(self._last_times())
            self._flush()
            self.recording.send_blueprint(training_blueprint(self.camera, self._tops))
            self.recording.close()

    def _last_times(self) -> dict[str, int]:
        series = self._pending.get(("series", (paths.EPISODE, paths.STEP)))
        if series is None:
            return {paths.EPISODE: self.episodes_logged, paths.STEP: self.step - 1}
        return {name: values[-1] for name, values in series.times.items()}

    def __enter__(self) -> TrainingLogger:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _flush_order(item: tuple[tuple[str, tuple[str, ...]], _Rows]) -> int:
    # path rows (episode, step) before trial rows (which also carry `trial`)
    (what, timelines), _ = item
    return 0 if what == "hand" and len(timelines) == 2 else 1
