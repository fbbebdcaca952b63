"""The project's one door to Rerun: recordings of the grasp scene, their blueprints, and
reading a recording back.

`SceneRecording` wraps a `rerun.RecordingStream`: the static scene (table, object, hand
meshes), the hand at poses with its fingers, a grasp's contacts with normals and friction
cones, scalar series, events and markdown (bulk data in columns, `send_columns`). Entity
paths and timelines come from `grasp_rl.viz.paths`; colours from this module, so that tests
can look for them on screen.
`read_recording` reads an .rrd file back with Rerun's own reader (`rerun.chunk.RrdReader`).

Nothing else in the project imports `rerun`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import rerun as rr
import rerun.blueprint as rrb
import trimesh
from scipy.spatial.transform import Rotation

from grasp_rl.viz import paths
from grasp_rl.viz.geometry import HandGeometry, cone_strips, normal_arrows, table_mesh

OBJECT_COLOR = (235, 110, 20)
"""Orange: the object (a hue nothing else in the scene or the viewer's chrome has)."""
HAND_COLOR = (20, 190, 170)
"""Teal: the hand."""
TABLE_COLOR = (150, 150, 150)
CONTACT_COLOR = (40, 220, 60)
CONE_COLOR = (220, 60, 220)
EVENT_COLORS = {"new_grasp": (40, 220, 60), "cutoff": (160, 160, 160)}


def _mesh3d(mesh: trimesh.Trimesh, color: tuple[int, int, int]) -> rr.Mesh3D:
    return rr.Mesh3D(
        vertex_positions=np.asarray(mesh.vertices, dtype=np.float32),
        triangle_indices=np.asarray(mesh.faces, dtype=np.uint32),
        vertex_normals=np.asarray(mesh.vertex_normals, dtype=np.float32),
        albedo_factor=color,
    )


def _transforms(poses: npt.ArrayLike) -> dict[str, np.ndarray]:
    """Transform3D columns of rigid poses (n, 4, 4): translations (n, 3), quaternions (n, 4)
    x y z w (Rerun's order and SciPy's; cheaper for Rerun to encode than matrices)."""
    poses = np.asarray(poses, dtype=float).reshape(-1, 4, 4)
    quat = Rotation.from_matrix(poses[:, :3, :3]).as_quat()
    return {
        "translation": poses[:, :3, 3].astype(np.float32),
        "quaternion": quat.astype(np.float32),
    }


def _times(indexes: Mapping[str, np.ndarray]) -> list[rr.TimeColumn]:
    return [rr.TimeColumn(name, sequence=v) for name, v in indexes.items()]


class SceneRecording:
    """One Rerun recording of the hand, the object and what the search did.

    Args:
        application_id: groups recordings in the viewer (``grasp_rl_train``, ``grasp_rl_replay``).
        hand: the hand's geoms; their entities are `paths.hand_geom(name)`.
        recording_id: reuse an id to make several files one recording in the viewer (a
            resumed run continues the recording of its first part).
    """

    def __init__(
        self, application_id: str, hand: HandGeometry, *, recording_id: str | None = None
    ) -> None:
        self.hand = hand
        self._geom_paths = [paths.hand_geom(name) for name in hand.names]
        self._stream = rr.RecordingStream(application_id, recording_id=recording_id)
        self._stream.set_log_time_enabled(False)  # only the timelines of `paths`
        self._stream.set_log_tick_enabled(False)

    @property
    def recording_id(self) -> str:
        return str(self._stream.get_recording_id())

    def save(self, path: Path, blueprint: rrb.Blueprint) -> None:
        """Stream everything (what was logged so far and all that follows) to `path`."""
        self._stream.save(path, default_blueprint=blueprint)

    def close(self) -> None:
        """Flush and close the file."""
        self._stream.flush()
        self._stream.disconnect()

    def set_time(self, **indexes: int) -> None:
        """Log what follows at exactly these timeline indexes (others unset)."""
        self._stream.reset_time()
        for timeline, value in indexes.items():
            self._stream.set_time(timeline, sequence=int(value))

    # -- static scene -------------------------------------------------------------------
    def log_scene(self, object_mesh: trimesh.Trimesh) -> None:
        """The table (a square 1.5 object sizes either side of the object), the object (object
        frame = world, z up) and the hand's meshes."""
        log = self._stream.log
        table_half_size = max(0.15, 1.5 * float(np.max(object_mesh.extents)))
        log(paths.WORLD, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        log(paths.TABLE, _mesh3d(table_mesh(table_half_size), TABLE_COLOR), static=True)
        log(paths.OBJECT, _mesh3d(object_mesh, OBJECT_COLOR), static=True)
        for path, mesh in zip(self._geom_paths, self.hand.meshes, strict=True):
            log(path, _mesh3d(mesh, HAND_COLOR), static=True)

    # -- the hand -------------------------------------------------------------------------
    def send_hand_path(
        self,
        indexes: Mapping[str, npt.ArrayLike],
        poses: np.ndarray,
        geoms: np.ndarray,
        starts: npt.ArrayLike | None = None,
    ) -> None:
        """Many hand rows in one call per entity: `poses` (n, 4, 4), `geoms` (n, G, 4, 4), at
        the timeline `indexes` (each (n,) sequence numbers). `starts` (n,) bool marks where a
        path starts: within a path a geom's transform is sent only where it changes (the
        fingers move only when the spread does). None: every row is sent in full."""
        index = {name: np.asarray(v, dtype=np.int64) for name, v in indexes.items()}
        send = self._stream.send_columns
        send(paths.HAND, _times(index), rr.Transform3D.columns(**_transforms(poses)))
        geoms = np.asarray(geoms, dtype=float)  # (n, G, 4, 4)
        n, g = geoms.shape[:2]
        moved = np.ones((n, g), dtype=bool)
        if starts is not None:
            moved[1:] = np.any(np.abs(np.diff(geoms, axis=0)) > 1e-9, axis=(2, 3))
            moved |= np.asarray(starts, dtype=bool)[:, None]
        flat = _transforms(geoms.reshape(n * g, 4, 4))  # one rotation conversion for all
        cols = {k: v.reshape(n, g, -1) for k, v in flat.items()}
        for i, path in enumerate(self._geom_paths):
            rows = moved[:, i]
            times = _times({name: v[rows] for name, v in index.items()})
            columns = {k: v[rows, i] for k, v in cols.items()}
            send(path, times, rr.Transform3D.columns(**columns))

    # -- contacts ------------------------------------------------------------------------
    def log_contacts(
        self, points: npt.ArrayLike, normals: npt.ArrayLike, mu: float | None, *, edges: int = 8
    ) -> None:
        """Contact points (k, 3), inward normals (k, 3) as arrows ending at the points, and the
        friction cones of coefficient `mu` (none when `mu` is None or NaN); no contacts
        clears the previous ones."""
        p = np.asarray(points, dtype=float).reshape(-1, 3)
        n = np.asarray(normals, dtype=float).reshape(-1, 3)
        log = self._stream.log
        if len(p) == 0:
            log(paths.CONTACTS, rr.Clear(recursive=True))
            return
        log(paths.CONTACT_POINTS, rr.Points3D(p, radii=0.003, colors=CONTACT_COLOR))
        origins, vectors = normal_arrows(p, n)
        log(
            paths.CONTACT_NORMALS,
            rr.Arrows3D(origins=origins, vectors=vectors, colors=CONTACT_COLOR),
        )
        if mu is not None and np.isfinite(mu):
            strips = cone_strips(p, n, float(mu), edges=edges)
            log(paths.FRICTION_CONES, rr.LineStrips3D(strips, radii=0.0006, colors=CONE_COLOR))
        else:
            log(paths.FRICTION_CONES, rr.Clear(recursive=False))

    def log_label(self, text: str) -> None:
        """A text label at the palm origin, at the current time."""
        self._stream.log(
            paths.HAND_LABEL,
            rr.Points3D([[0.0, 0.0, 0.0]], radii=0.002, labels=[text], show_labels=True),
        )

    def clear_trial(self) -> None:
        """Clear the contacts and the label of the trial shown before, at the current time."""
        self._stream.log(paths.CONTACTS, rr.Clear(recursive=True))
        self._stream.log(paths.HAND_LABEL, rr.Clear(recursive=False))

    # -- series and text -------------------------------------------------------------------
    def send_series(
        self, path: str, indexes: Mapping[str, npt.ArrayLike], values: npt.ArrayLike
    ) -> None:
        """A series of scalars (n,) at the timeline `indexes` (each (n,)), in one call."""
        times = _times({name: np.asarray(v, dtype=np.int64) for name, v in indexes.items()})
        self._stream.send_columns(
            path, times, rr.Scalars.columns(scalars=np.asarray(values, dtype=float))
        )

    def send_events(
        self,
        indexes: Mapping[str, npt.ArrayLike],
        texts: list[str],
        *,
        kind: str = "info",
        level: str = "INFO",
    ) -> None:
        """Many lines of the event log (n,) at the timeline `indexes` (each (n,)), in one call."""
        times = _times({name: np.asarray(v, dtype=np.int64) for name, v in indexes.items()})
        color = EVENT_COLORS.get(kind, (255, 255, 255))
        columns = rr.TextLog.columns(
            text=texts, level=[level] * len(texts), color=[color] * len(texts)
        )
        self._stream.send_columns(paths.EVENTS, times, columns)

    def log_markdown(self, path: str, text: str) -> None:
        self._stream.log(path, rr.TextDocument(text, media_type="text/markdown"))


# -- blueprints --------------------------------------------------------------------------
def _scene_view(extent: float) -> rrb.Spatial3DView:
    """The 3D view, looking at the object from the front right, a little above it."""
    d = 0.12 + 1.5 * extent
    return rrb.Spatial3DView(
        origin=paths.WORLD,
        name="Hand and object",
        eye_controls=rrb.EyeControls3D(
            position=(0.9 * d, -0.9 * d, 0.25 * d + 0.5 * extent),
            look_target=(0.0, 0.0, 0.5 * extent),
            eye_up=(0, 0, 1),
        ),
    )


def training_blueprint(extent: float) -> rrb.Blueprint:
    """3D view, the four training series, and the event log. `extent` (m): object size."""
    series = [
        rrb.TimeSeriesView(origin=path, name=name)
        for path, name in (
            (paths.EPISODE_RETURN, "Episode return"),
            (paths.DISTINCT_GRASPS, "Distinct grasps"),
            (paths.Q_TABLE_ENTRIES, "Q-table entries"),
            (paths.EXPLORATION, "Exploration rate"),
        )
    ]
    return rrb.Blueprint(
        rrb.Horizontal(
            _scene_view(extent),
            rrb.Vertical(rrb.Grid(*series), rrb.TextLogView(origin=paths.EVENTS, name="Events")),
            column_shares=[3, 2],
        ),
        rrb.TimePanel(timeline=paths.EPISODE, play_state="paused"),
        collapse_panels=True,
    )


def replay_blueprint(extent: float) -> rrb.Blueprint:
    """3D view beside the grasp's card, its ε over the ranks and the event log."""
    return rrb.Blueprint(
        rrb.Horizontal(
            _scene_view(extent),
            rrb.Vertical(
                rrb.TextDocumentView(origin=paths.GRASP_CARD, name="Grasp"),
                rrb.TimeSeriesView(origin=paths.GRASP_EPSILON, name="ε by rank"),
                rrb.TextLogView(origin=paths.EVENTS, name="Grasps"),
                row_shares=[2, 2, 1],
            ),
            column_shares=[3, 1],
        ),
        rrb.TimePanel(timeline=paths.GRASP, play_state="paused"),
        collapse_panels=True,
    )


# -- reading back ------------------------------------------------------------------------
@dataclass
class EntityContents:
    """What a recording holds for one entity."""

    static: bool = False
    """Something was logged static at this entity."""
    components: set[str] = field(default_factory=set)
    indexes: dict[str, np.ndarray] = field(default_factory=dict)
    """Timeline name -> (rows,) index values, sorted."""


@dataclass
class RecordingContents:
    application_id: str
    recording_id: str
    blueprints: int
    entities: dict[str, EntityContents]

    def last_index(self, timeline: str) -> int | None:
        """The largest index on `timeline` over all entities (None when it is unused)."""
        values = [
            int(e.indexes[timeline].max()) for e in self.entities.values() if timeline in e.indexes
        ]
        return max(values) if values else None


_ROW_ID = "rerun.controls.RowId"


def read_recording(path: Path) -> RecordingContents:
    """The entities, components and timeline indexes of the first recording in an .rrd file."""
    from rerun.chunk import RrdReader

    reader = RrdReader(str(path))
    recordings = reader.recordings()
    if not recordings:
        raise ValueError(f"{path} holds no recording")
    entities: dict[str, EntityContents] = {}
    for chunk in reader.store().stream():
        entry = entities.setdefault(str(chunk.entity_path), EntityContents())
        batch = chunk.to_record_batch()
        timelines = set(chunk.timeline_names)
        entry.components |= {n for n in batch.schema.names if n not in timelines and n != _ROW_ID}
        if chunk.is_static:
            entry.static = True
            continue
        for name in timelines:
            values = np.asarray(batch.column(name).cast("int64").to_numpy(zero_copy_only=False))
            old = entry.indexes.get(name, np.zeros(0, dtype=np.int64))
            entry.indexes[name] = np.sort(np.concatenate([old, values]))
    first = recordings[0]
    return RecordingContents(
        str(first.application_id), str(first.recording_id), len(reader.blueprints()), entities
    )


def read_rows(path: Path, entity: str) -> list[dict[str, Any]]:
    """Every temporal row logged at `entity` in an .rrd file, in the order it was logged: its
    timeline indexes and its components (each a list, one item per instance)."""
    from rerun.chunk import RrdReader

    entity = "/" + entity.lstrip("/")
    rows = []
    for chunk in RrdReader(str(path)).store().stream():
        if str(chunk.entity_path) == entity and not chunk.is_static:
            rows.extend(chunk.to_record_batch().to_pylist())
    rows.sort(key=lambda row: row[_ROW_ID])  # row ids grow in logging order
    for row in rows:
        del row[_ROW_ID]
    return rows
