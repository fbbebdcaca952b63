"""Writing recordings of the grasp scene: `SceneRecording`.

`SceneRecording` wraps a `rerun.RecordingStream`: the static scene (table, object, hand
meshes with a shade per part), the hand at poses with its fingers, a grasp's contacts with
normals and friction cones, cameras, markers, scalar series, events and markdown (bulk data in
columns, `send_columns`). Entity paths and timelines come from `grasp_rl.viz.paths`; colours
from `grasp_rl.viz.style`, so that tests can look for them on screen.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import rerun as rr
import rerun.blueprint as rrb
import trimesh
from scipy.spatial.transform import Rotation

from grasp_rl.viz import paths, style
from grasp_rl.viz.framing import CameraPose, rotations
from grasp_rl.viz.geometry import HandGeometry, table_mesh

ASPECT = 1.6
"""Width over height of the framing cameras' pinhole (the grasp view is about that wide)."""


def _mesh3d(mesh: trimesh.Trimesh, color: Sequence[int]) -> rr.Mesh3D:
    return rr.Mesh3D(
        vertex_positions=np.asarray(mesh.vertices, dtype=np.float32),
        triangle_indices=np.asarray(mesh.faces, dtype=np.uint32),
        vertex_normals=np.asarray(mesh.vertex_normals, dtype=np.float32),
        albedo_factor=tuple(color),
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


def _times(indexes: Mapping[str, npt.ArrayLike]) -> list[rr.TimeColumn]:
    return [
        rr.TimeColumn(name, sequence=np.asarray(v, dtype=np.int64)) for name, v in indexes.items()
    ]


def _lengths(groups: Sequence[Sequence[Any]]) -> np.ndarray:
    return np.array([len(g) for g in groups], dtype=np.int64)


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
        self._stream = rr.RecordingStream(application_id, recording_id=recording_id)
        self._stream.set_log_time_enabled(False)  # only the timelines of `paths`
        self._stream.set_log_tick_enabled(False)

    @property
    def recording_id(self) -> str:
        return str(self._stream.get_recording_id())

    def save(self, path: Path, blueprint: rrb.Blueprint) -> None:
        """Stream everything (what was logged so far and all that follows) to `path`."""
        self._stream.save(path, default_blueprint=blueprint)

    def send_blueprint(self, blueprint: rrb.Blueprint) -> None:
        """Replace the default blueprint (e.g. with axis ranges known only at the end)."""
        self._stream.send_blueprint(blueprint, make_active=True, make_default=True)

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
    def log_scene(
        self, object_mesh: trimesh.Trimesh, *, hand_alpha: int = 255, object_alpha: int = 255
    ) -> None:
        """The table (a square 1.5 object sizes either side of the object), the object (object
        frame = world, z up) and the hand's meshes, a shade per part; opacities of 255."""
        log = self._stream.log
        log(paths.WORLD, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        log(paths.TABLE, _mesh3d(_table(object_mesh), style.TABLE_COLOR), static=True)
        log(paths.OBJECT, _mesh3d(object_mesh, (*style.OBJECT_COLOR, object_alpha)), static=True)
        self._log_hand_meshes(paths.HAND, hand_alpha)

    def log_motion_scene(self, object_mesh: trimesh.Trimesh) -> None:
        """The scene of the grasps in motion: the object's mesh under its moving frame, the
        opaque hand (the table is logged per grasp: the hold test takes it away)."""
        log = self._stream.log
        log(paths.MOTION, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        log(paths.MOTION_OBJECT_MESH, _mesh3d(object_mesh, style.OBJECT_COLOR), static=True)
        self._log_hand_meshes(paths.MOTION_HAND, 255)

    def _log_hand_meshes(self, root: str, alpha: int) -> None:
        for name, mesh in zip(self.hand.names, self.hand.meshes, strict=True):
            color = (*style.HAND_PART_COLORS[style.hand_part(name)], alpha)
            self._stream.log(paths.hand_geom(name, root), _mesh3d(mesh, color), static=True)

    def log_table(self, object_mesh: trimesh.Trimesh, path: str = paths.MOTION_TABLE) -> None:
        """The table at the current time (a later `clear` takes it away)."""
        self._stream.log(path, _mesh3d(_table(object_mesh), style.TABLE_COLOR))

    def clear(self, path: str, *, recursive: bool = False) -> None:
        """Nothing at `path` from the current time on."""
        self._stream.log(path, rr.Clear(recursive=recursive))

    # -- poses ---------------------------------------------------------------------------
    def send_poses(
        self, path: str, indexes: Mapping[str, npt.ArrayLike], poses: npt.ArrayLike
    ) -> None:
        """Transforms of `path` over time: `poses` (n, 4, 4) at the timeline `indexes`."""
        self._stream.send_columns(
            path, _times(indexes), rr.Transform3D.columns(**_transforms(poses))
        )

    def send_hand_path(
        self,
        indexes: Mapping[str, npt.ArrayLike],
        poses: np.ndarray,
        geoms: np.ndarray,
        starts: npt.ArrayLike | None = None,
        *,
        root: str = paths.HAND,
    ) -> None:
        """Many hand rows in one call per entity: `poses` (n, 4, 4), `geoms` (n, G, 4, 4), at
        the timeline `indexes` (each (n,) sequence numbers). `starts` (n,) bool marks where a
        path starts: within a path a geom's transform is sent only where it changes (the
        fingers move only when the spread does). None: every row is sent in full."""
        index = {name: np.asarray(v, dtype=np.int64) for name, v in indexes.items()}
        self.send_poses(root, index, poses)
        geoms = np.asarray(geoms, dtype=float)  # (n, G, 4, 4)
        n, g = geoms.shape[:2]
        moved = np.ones((n, g), dtype=bool)
        if starts is not None:
            moved[1:] = np.any(np.abs(np.diff(geoms, axis=0)) > 1e-9, axis=(2, 3))
            moved |= np.asarray(starts, dtype=bool)[:, None]
        flat = _transforms(geoms.reshape(n * g, 4, 4))  # one rotation conversion for all
        cols = {k: v.reshape(n, g, -1) for k, v in flat.items()}
        for i, name in enumerate(self.hand.names):
            rows = moved[:, i]
            times = _times({name: v[rows] for name, v in index.items()})
            columns = {k: v[rows, i] for k, v in cols.items()}
            self._stream.send_columns(
                paths.hand_geom(name, root), times, rr.Transform3D.columns(**columns)
            )

    def send_cameras(
        self, indexes: Mapping[str, npt.ArrayLike], cameras: Sequence[CameraPose]
    ) -> None:
        """The framing camera (`paths.CAMERA`) at each row of `indexes`: a pinhole looking
        along +z of its frame (right, down, forward), the grasp view's eye."""
        poses = np.repeat(np.eye(4)[None], len(cameras), axis=0)
        poses[:, :3, :3] = rotations(list(cameras))
        poses[:, :3, 3] = [cam.eye for cam in cameras]
        fov = cameras[0].fov_y if cameras else 0.7
        self._stream.log(
            paths.CAMERA,
            rr.Pinhole(
                fov_y=fov,
                aspect_ratio=ASPECT,
                camera_xyz=rr.ViewCoordinates.RDF,
                image_plane_distance=0.005,
            ),
            static=True,
        )
        self.send_poses(paths.CAMERA, indexes, poses)

    # -- contacts ------------------------------------------------------------------------
    def send_contacts(
        self,
        indexes: Mapping[str, npt.ArrayLike],
        points: Sequence[np.ndarray],
        arrows: Sequence[tuple[np.ndarray, np.ndarray]],
        cones: np.ndarray | None,
        *,
        radius: float,
        line_radius: float,
    ) -> None:
        """Contacts of many grasps in columns: per row the points (k, 3) and the normal arrows
        (origins, vectors) ending at them; `cones` the friction cones' strips of all rows'
        contacts in order, (K, L, 3) (None: no cones). A row without contacts shows none."""
        times = _times(indexes)
        flat = np.concatenate([np.asarray(p).reshape(-1, 3) for p in points] or [np.zeros((0, 3))])
        k = len(flat)
        send = self._stream.send_columns
        send(
            paths.CONTACT_POINTS,
            times,
            rr.Points3D.columns(
                positions=flat, radii=np.full(k, radius), colors=[style.CONTACT_COLOR] * k
            ).partition(_lengths(points)),
        )
        origins = np.concatenate([a[0].reshape(-1, 3) for a in arrows] or [np.zeros((0, 3))])
        vectors = np.concatenate([a[1].reshape(-1, 3) for a in arrows] or [np.zeros((0, 3))])
        send(
            paths.CONTACT_NORMALS,
            times,
            rr.Arrows3D.columns(
                origins=origins,
                vectors=vectors,
                radii=np.full(k, line_radius),
                colors=[style.CONTACT_COLOR] * k,
            ).partition(_lengths(points)),
        )
        if cones is not None:
            send(
                paths.FRICTION_CONES,
                times,
                rr.LineStrips3D.columns(
                    strips=np.asarray(cones, dtype=np.float32),
                    radii=np.full(len(cones), 0.6 * line_radius),
                    colors=np.tile(style.CONE_COLOR, (len(cones), 1)).astype(np.uint8),
                ).partition(_lengths(points)),
            )

    def log_contacts(
        self,
        points: npt.ArrayLike,
        normals: npt.ArrayLike,
        mu: float | None,
        *,
        edges: int = 8,
        radius: float = 0.003,
        cone_length: float = 0.025,
    ) -> None:
        """Contact points (k, 3), inward normals (k, 3) as arrows ending at the points, and the
        friction cones of coefficient `mu` (none when `mu` is None or NaN) at the current
        time; no contacts clears the previous ones."""
        from grasp_rl.viz.geometry import cone_strips, normal_arrows

        p = np.asarray(points, dtype=float).reshape(-1, 3)
        n = np.asarray(normals, dtype=float).reshape(-1, 3)
        log = self._stream.log
        if len(p) == 0:
            log(paths.CONTACTS, rr.Clear(recursive=True))
            return
        log(paths.CONTACT_POINTS, rr.Points3D(p, radii=radius, colors=style.CONTACT_COLOR))
        origins, vectors = normal_arrows(p, n, length=cone_length)
        log(
            paths.CONTACT_NORMALS,
            rr.Arrows3D(
                origins=origins, vectors=vectors, radii=0.2 * radius, colors=style.CONTACT_COLOR
            ),
        )
        if mu is not None and np.isfinite(mu):
            strips = cone_strips(p, n, float(mu), edges=edges, length=cone_length)
            log(
                paths.FRICTION_CONES,
                rr.LineStrips3D(
                    strips.astype(np.float32), radii=0.12 * radius, colors=style.CONE_COLOR
                ),
            )
        else:
            log(paths.FRICTION_CONES, rr.Clear(recursive=False))

    def log_label(
        self,
        text: str,
        position: npt.ArrayLike = (0.0, 0.0, 0.0),
        color: Sequence[int] = (255, 255, 255),
        path: str = paths.LABEL,
    ) -> None:
        """A text label at `position`, in `color`, at the current time."""
        self._stream.log(
            path,
            rr.Points3D(
                [np.asarray(position, dtype=float)],
                radii=0.001,
                colors=[tuple(color)],
                labels=[text],
                show_labels=True,
            ),
        )

    def send_labels(
        self,
        indexes: Mapping[str, npt.ArrayLike],
        positions: npt.ArrayLike,
        texts: Sequence[str],
        colors: npt.ArrayLike,
    ) -> None:
        """One label (`paths.LABEL`) per row of `indexes`."""
        n = len(texts)
        self._stream.send_columns(
            paths.LABEL,
            _times(indexes),
            rr.Points3D.columns(
                positions=np.asarray(positions, dtype=float).reshape(n, 3),
                radii=np.full(n, 0.001),
                colors=np.asarray(colors, dtype=np.uint8).reshape(n, 3),
                labels=list(texts),
                show_labels=[True] * n,
            ),
        )

    def clear_trial(self) -> None:
        """Clear the contacts and the label of the trial shown before, at the current time."""
        self._stream.log(paths.CONTACTS, rr.Clear(recursive=True))
        self._stream.log(paths.LABEL, rr.Clear(recursive=False))

    # -- markers, arrows, points -----------------------------------------------------------
    def log_strips(
        self,
        path: str,
        strips: np.ndarray | Sequence[np.ndarray],
        colors: npt.ArrayLike,
        radius: float,
        *,
        static: bool = False,
    ) -> None:
        """Line strips ((n, m, 3), or n of (m_i, 3)) with one colour each ((n, 3)), at the
        current time or static."""
        self._stream.log(
            path,
            rr.LineStrips3D(
                np.asarray(strips, dtype=np.float32)
                if isinstance(strips, np.ndarray)
                else list(strips),
                radii=radius,
                colors=np.asarray(colors, dtype=np.uint8).reshape(-1, 3),
            ),
            static=static,
        )

    def send_strips(
        self,
        path: str,
        indexes: Mapping[str, npt.ArrayLike],
        rows: Sequence[Sequence[np.ndarray]],
        colors: Sequence[npt.ArrayLike],
        radius: float,
    ) -> None:
        """Line strips over time: per row of `indexes` its strips and their colours."""
        strips: Any = [s for row in rows for s in row]
        if strips and all(np.shape(s) == np.shape(strips[0]) for s in strips):
            strips = np.asarray(strips, dtype=np.float32)  # one shape: Rerun's fast path
        flat_colors = np.concatenate(
            [np.asarray(c, dtype=np.uint8).reshape(-1, 3) for c in colors] or [np.zeros((0, 3))]
        ).astype(np.uint8)
        self._stream.send_columns(
            path,
            _times(indexes),
            rr.LineStrips3D.columns(
                strips=strips, radii=np.full(len(strips), radius), colors=flat_colors
            ).partition(_lengths(rows)),
        )

    def send_arrows(
        self,
        path: str,
        indexes: Mapping[str, npt.ArrayLike],
        origins: Sequence[np.ndarray],
        vectors: Sequence[np.ndarray],
        colors: Sequence[np.ndarray],
        radius: float,
    ) -> None:
        """Arrows over time: per row its origins (k, 3), vectors (k, 3) and colours (k, 3)."""
        flat = [
            np.concatenate([np.reshape(a, (-1, 3)) for a in x] or [np.zeros((0, 3))])
            for x in (origins, vectors, colors)
        ]
        self._stream.send_columns(
            path,
            _times(indexes),
            rr.Arrows3D.columns(
                origins=flat[0],
                vectors=flat[1],
                radii=np.full(len(flat[0]), radius),
                colors=flat[2].astype(np.uint8),
            ).partition(_lengths(origins)),
        )

    def send_points(
        self,
        path: str,
        indexes: Mapping[str, npt.ArrayLike],
        positions: npt.ArrayLike,
        colors: npt.ArrayLike,
        radius: float,
        labels: Sequence[str] | None = None,
    ) -> None:
        """Points over time, one per row of `indexes`: positions (n, 3), colours (n, 3)."""
        p = np.asarray(positions, dtype=float).reshape(-1, 3)
        extra: dict[str, Any] = {}
        if labels is not None:
            extra = {"labels": list(labels), "show_labels": [True] * len(p)}
        self._stream.send_columns(
            path,
            _times(indexes),
            rr.Points3D.columns(
                positions=p,
                radii=np.full(len(p), radius),
                colors=np.asarray(colors, dtype=np.uint8).reshape(-1, 3),
                **extra,
            ),
        )

    def log_points(
        self,
        path: str,
        positions: npt.ArrayLike,
        color: Sequence[int],
        radius: float,
        labels: Sequence[str] | None = None,
    ) -> None:
        """Points of one colour at the current time (none clears what was there)."""
        p = np.asarray(positions, dtype=float).reshape(-1, 3)
        self._stream.log(
            path,
            rr.Points3D(
                p,
                radii=radius,
                colors=tuple(color),
                labels=list(labels) if labels else None,
                show_labels=bool(labels),
            ),
        )

    def log_arrows(
        self,
        path: str,
        origins: npt.ArrayLike,
        vectors: npt.ArrayLike,
        colors: npt.ArrayLike,
        radius: float,
        labels: Sequence[str] | None = None,
    ) -> None:
        """Arrows at the current time, one colour each."""
        self._stream.log(
            path,
            rr.Arrows3D(
                origins=np.asarray(origins, dtype=float).reshape(-1, 3),
                vectors=np.asarray(vectors, dtype=float).reshape(-1, 3),
                radii=radius,
                colors=np.asarray(colors, dtype=np.uint8).reshape(-1, 3),
                labels=list(labels) if labels else None,
                show_labels=bool(labels),
            ),
        )

    # -- series and text -------------------------------------------------------------------
    def send_series(
        self, path: str, indexes: Mapping[str, npt.ArrayLike], values: npt.ArrayLike
    ) -> None:
        """A series of scalars (n,) at the timeline `indexes` (each (n,)), in one call."""
        self._stream.send_columns(
            path, _times(indexes), rr.Scalars.columns(scalars=np.asarray(values, dtype=float))
        )

    def style_series(
        self,
        path: str,
        color: Sequence[int],
        name: str,
        *,
        points: bool = False,
        width: float = 1.5,
        step: bool = False,
    ) -> None:
        """How a series is drawn (static): a line of `width` (stepped for counts) or points."""
        if points:
            look: Any = rr.SeriesPoints(colors=[tuple(color)], names=[name], marker_sizes=[2.0])
        else:
            look = rr.SeriesLines(
                colors=[tuple(color)],
                names=[name],
                widths=[width],
                interpolation_mode="StepAfter" if step else None,
            )
        self._stream.log(path, look, static=True)

    def send_events(
        self,
        indexes: Mapping[str, npt.ArrayLike],
        texts: list[str],
        *,
        kind: str = "info",
        level: str = "INFO",
        colors: npt.ArrayLike | None = None,
    ) -> None:
        """Many lines of the event log (n,) at the timeline `indexes` (each (n,)), in one call;
        one colour for the `kind`, or one per line."""
        n = len(texts)
        if colors is None:
            rgb = np.tile(style.EVENT_COLORS.get(kind, (255, 255, 255)), (n, 1))
        else:
            rgb = np.asarray(colors, dtype=np.uint8).reshape(n, 3)
        columns = rr.TextLog.columns(text=texts, level=[level] * n, color=rgb.astype(np.uint8))
        self._stream.send_columns(paths.EVENTS, _times(indexes), columns)

    def log_markdown(self, path: str, text: str) -> None:
        self._stream.log(path, rr.TextDocument(text, media_type="text/markdown"))

    def send_markdown(
        self, path: str, indexes: Mapping[str, npt.ArrayLike], texts: Sequence[str]
    ) -> None:
        """Markdown documents over time, one per row of `indexes`."""
        self._stream.send_columns(
            path,
            _times(indexes),
            rr.TextDocument.columns(text=list(texts), media_type=["text/markdown"] * len(texts)),
        )


def _table(object_mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    return table_mesh(max(0.15, 1.5 * float(np.max(object_mesh.extents))))
