"""Features of a search state that carry across objects: what a learner over function
approximation sees of a lattice cell instead of its indices.

A table keyed by cells knows nothing about a cell it has not visited, nor about another
object. These features describe the hand–object geometry in terms that mean the same on
every object, so that a network trained on some objects can act on a new one:

- the palm pose relative to the object: position from the bounding-box centre divided by the
  object's size; the gap from the palm to the bounding box per axis, the height above the
  table and the distance to the box centre, each over `max_range` (the hand's scale, the
  same on every object); the palm's approach (+z) and x axes in the object frame, and the
  direction to the box centre seen from the palm;
- the spread (as a fraction of 180°) and the ``tried`` flag;
- local geometry seen from the hand: rays from the palm centre along the approach axis, and
  from each fingertip and each proximal link's middle along the direction it moves when the
  hand starts to close; for each, whether it meets the object within `max_range`, the
  distance (over `max_range`) and the object's outward surface normal there in the palm
  frame. The rays are cast against the object's convex parts (the collision geometry the
  simulator and the collision checker use), each a hull of half-spaces, so a ray costs a few
  dot products per face.

Where the rays start and point comes from MuJoCo's kinematics of the hand model (open hand,
and a small closing step for the directions), per spread, so nothing is re-derived by hand.
`CellFeatures.vector` caches per cell; `low` / `high` bound every entry (the env's ``Box``).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from grasp_rl import hand
from grasp_rl.objects.model import GraspObject
from grasp_rl.search.grid import Cell, Grid

RAYS: tuple[str, ...] = ("palm", "f1_tip", "f2_tip", "f3_tip", "f1_link", "f2_link", "f3_link")
"""The rays of the local geometry, in the order of the feature vector."""
RAY_FIELDS: tuple[str, ...] = ("hit", "distance", "normal_x", "normal_y", "normal_z")
POSE_FEATURES: tuple[str, ...] = (
    "rel_x", "rel_y", "rel_z",           # (palm - box centre) / object size
    "gap_x", "gap_y", "gap_z",           # |palm - centre| - half extent, over max_range
    "height",                            # palm above the table, over max_range
    "approach_x", "approach_y", "approach_z",  # palm +z in the object frame
    "palm_x_x", "palm_x_y", "palm_x_z",  # palm +x in the object frame
    "centre_x", "centre_y", "centre_z",  # unit direction to the box centre, palm frame
    "centre_distance",                   # over max_range
    "spread",                            # spread angle / 180°
    "tried",                             # 1 once the grasp here was executed
    "table_ahead",                       # palm-ray distance to the table over max_range (1: none)
)  # fmt: skip
FEATURE_NAMES: tuple[str, ...] = POSE_FEATURES + tuple(
    f"{ray}_{field}" for ray in RAYS for field in RAY_FIELDS
)
"""Every entry of the feature vector, in order (a weights file records it, so a network is
only loaded onto features that mean the same)."""
TRIED = FEATURE_NAMES.index("tried")


def _slice(first: str, length: int) -> slice:
    start = FEATURE_NAMES.index(first)
    return slice(start, start + length)


CLOSING_STEP = 0.05
"""Proximal radians of the closing step that gives each finger ray its direction."""


def hand_rays(
    spread: float, step: float = CLOSING_STEP, *, model: mujoco.MjModel | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """(origins, directions), each (len(RAYS), 3) in the palm frame of the open hand at
    `spread` (radians): the palm centre along +z, then each fingertip and each proximal link's
    middle along the unit direction it moves over the first `step` radians of closing (the
    distal joint at `hand.DISTAL_RATIO` of the proximal, as the TorqueSwitch closes). `model`:
    the compiled hand (default: compiled here)."""
    model = model if model is not None else hand.get_spec().compile()
    data = mujoco.MjData(model)

    def points(angle: float) -> np.ndarray:
        qpos = model.qpos0.copy()
        for name in hand.SPREAD_JOINTS:  # F2 follows F1 one to one (spread_coupling)
            qpos[model.joint(name).qposadr[0]] = spread
        for p, d in zip(hand.PROXIMAL_JOINTS, hand.DISTAL_JOINTS, strict=True):
            qpos[model.joint(p).qposadr[0]] = angle
            qpos[model.joint(d).qposadr[0]] = angle * hand.DISTAL_RATIO
        data.qpos[:] = qpos
        mujoco.mj_kinematics(model, data)
        site = model.site(hand.PALM_SITE).id
        rot, origin = data.site_xmat[site].reshape(3, 3), data.site_xpos[site]
        world = [data.site_xpos[model.site(name).id] for name in hand.TIP_SITES]
        for p, d in zip(hand.PROXIMAL_JOINTS, hand.DISTAL_JOINTS, strict=True):
            a, b = data.xanchor[model.joint(p).id], data.xanchor[model.joint(d).id]
            world.append(0.5 * (a + b))
        return (np.array(world) - origin) @ rot  # into the palm-site frame

    start, moved = points(0.0), points(step)
    move = moved - start
    directions = move / np.linalg.norm(move, axis=1, keepdims=True)
    origins = np.vstack([np.zeros(3), start])
    return origins, np.vstack([[0.0, 0.0, 1.0], directions])


class ConvexRays:
    """Ray casts against a union of convex parts, each the intersection of its faces'
    half-spaces ``n · x <= d`` (outward unit normals n)."""

    def __init__(self, obj: GraspObject) -> None:
        normals, offsets, starts = [], [], []
        for part in obj.convex_parts:
            n = np.asarray(part.face_normals, dtype=float)
            v = np.asarray(part.vertices, dtype=float)[np.asarray(part.faces)[:, 0]]
            starts.append(sum(len(x) for x in normals))
            normals.append(n)
            offsets.append(np.einsum("ij,ij->i", n, v))
        self.normals = np.vstack(normals)
        self.offsets = np.concatenate(offsets)
        self.starts = np.array(starts, dtype=np.intp)
        self._ends = np.append(self.starts[1:], len(self.offsets))

    def cast(
        self, origins: np.ndarray, directions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """For rays (R, 3) with unit directions: (hit (R,) bool, distance (R,) to the first
        surface along the ray (0 when the origin is inside a part; inf without a hit), outward
        normal (R, 3) of the face entered there (0 without a hit))."""
        speed = directions @ self.normals.T  # (R, F): n · u
        outside = origins @ self.normals.T - self.offsets  # (R, F): n · o - d
        with np.errstate(divide="ignore", invalid="ignore"):
            t = -outside / speed
        parallel = np.abs(speed) < 1e-12
        enter = np.where(speed < 0.0, t, -np.inf)
        leave = np.where(speed > 0.0, t, np.inf)
        missed = parallel & (outside > 0.0)  # parallel to a face, outside its plane
        enter[parallel], leave[parallel] = -np.inf, np.inf
        t_in = np.maximum.reduceat(enter, self.starts, axis=1)  # (R, P)
        t_out = np.minimum.reduceat(leave, self.starts, axis=1)
        blocked = np.logical_or.reduceat(missed, self.starts, axis=1)
        hits = (t_in <= t_out) & (t_out >= 0.0) & ~blocked
        near = np.where(hits, np.maximum(t_in, 0.0), np.inf)
        part = np.argmin(near, axis=1)
        rows = np.arange(len(origins))
        distance = near[rows, part]
        hit = np.isfinite(distance)
        normal = np.zeros((len(origins), 3))
        for r in np.flatnonzero(hit):
            lo, hi = self.starts[part[r]], self._ends[part[r]]
            normal[r] = self.normals[lo + int(np.argmax(enter[r, lo:hi]))]
        return hit, distance, normal


class CellFeatures:
    """The feature vector of each cell of `grid` around `obj` (see the module docstring).

    max_range: how far the rays look, metres (farther surfaces read as no hit).
    """

    def __init__(self, obj: GraspObject, grid: Grid, *, max_range: float = 0.15) -> None:
        if not (math.isfinite(max_range) and max_range > 0):
            raise ValueError(f"max_range must be > 0, got {max_range}")
        self.grid = grid
        self.max_range = float(max_range)
        bounds = np.asarray(obj.mesh.bounds, dtype=float)
        self.centre = bounds.mean(axis=0)
        self.half = 0.5 * (bounds[1] - bounds[0])
        self.size = float(2.0 * self.half.max())
        self.rays = ConvexRays(obj)
        model = hand.get_spec().compile()
        self._hand = [
            hand_rays(math.radians(level), model=model) for level in grid.config.spread_levels_deg
        ]
        self._cache: dict[Cell, np.ndarray] = {}
        self.low, self.high = self._bounds(grid)

    @property
    def names(self) -> tuple[str, ...]:
        return FEATURE_NAMES

    def _bounds(self, grid: Grid) -> tuple[np.ndarray, np.ndarray]:
        """(low, high) float32 that every vector lies in: the workspace box gives the pose
        entries, the rest are unit vectors, fractions and flags."""
        step = grid.config.position_step
        lo_pos = grid.lower * step - self.centre
        hi_pos = grid.upper * step - self.centre
        reach = np.maximum(np.abs(lo_pos), np.abs(hi_pos))
        low = np.full(len(FEATURE_NAMES), -1.0)
        high = np.full(len(FEATURE_NAMES), 1.0)
        rel, gap = _slice("rel_x", 3), _slice("gap_x", 3)
        low[rel], high[rel] = lo_pos / self.size, hi_pos / self.size
        metres = 1.0 / self.max_range
        low[gap], high[gap] = -self.half * metres, (reach - self.half) * metres
        for name, top in (
            ("height", max(float(grid.upper[2] * step), step) * metres),
            ("centre_distance", float(np.linalg.norm(reach)) * metres),
            ("spread", 1.0),
            ("tried", 1.0),
            ("table_ahead", 1.0),
        ):
            low[FEATURE_NAMES.index(name)], high[FEATURE_NAMES.index(name)] = 0.0, top
        for ray in RAYS:
            low[_slice(f"{ray}_hit", 2)] = 0.0  # hit flag and distance fraction
        # float32 rounding must not push a value past its bound
        return (
            np.nextafter(low.astype(np.float32), np.float32(-np.inf)),
            np.nextafter(high.astype(np.float32), np.float32(np.inf)),
        )

    def vector(self, cell: Cell, tried: bool = False) -> np.ndarray:
        """(len(FEATURE_NAMES),) float32 features of `cell` (a fresh array)."""
        base = self._cache.get(cell)
        if base is None:
            base = self._cache[cell] = self._compute(cell)
        out = base.copy()
        out[TRIED] = float(tried)
        return out

    def _compute(self, cell: Cell) -> np.ndarray:
        pose = self.grid.pose(cell)
        rot, palm = pose[:3, :3], pose[:3, 3]
        to_centre = self.centre - palm
        distance = float(np.linalg.norm(to_centre))
        seen = rot.T @ to_centre / distance if distance > 0 else np.zeros(3)
        approach = rot[:, 2]
        table = palm[2] / -approach[2] if approach[2] < -1e-12 else math.inf
        origins, directions = self._hand[cell[6]]
        hit, dist, normal = self.rays.cast(palm + origins @ rot.T, directions @ rot.T)
        hit &= dist <= self.max_range
        rays = np.column_stack(
            [
                hit,
                np.where(hit, dist / self.max_range, 1.0),
                np.where(hit[:, None], normal @ rot, 0.0),  # outward normal, palm frame
            ]
        )
        spread = math.degrees(self.grid.spread(cell)) / 180.0
        metres = 1.0 / self.max_range
        vec = np.concatenate(
            [
                (palm - self.centre) / self.size,
                (np.abs(palm - self.centre) - self.half) * metres,
                [palm[2] * metres],
                approach,
                rot[:, 0],
                seen,
                [distance * metres, spread, 0.0, min(table * metres, 1.0)],
                rays.ravel(),
            ]
        )
        return np.clip(vec.astype(np.float32), self.low, self.high)
