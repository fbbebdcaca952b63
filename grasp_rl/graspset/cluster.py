"""Near-duplicate grasps: which grasps are the same grasp found twice.

Two grasps are *near* when their palm positions lie within `position_tol`, the geodesic angle
between their palm rotations is within `angle_tol`, and their spreads differ by at most
`spread_tol` (all inclusive). Clusters are the connected components of the "near" graph,
i.e. single linkage: a chain a-b-c of near pairs is one cluster even if a and c are far apart.
Candidates come from a k-d tree on positions, so 10^4 grasps cluster in well under a second
unless very many of them crowd within `position_tol` of each other.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

import numpy as np
import numpy.typing as npt
import trimesh
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from grasp_rl.graspset.grasp import Grasp
from grasp_rl.graspset.grasp_set import GraspSet

POSITION_TOL = 0.01
"""Metres."""
ANGLE_TOL = math.radians(15.0)
SPREAD_TOL = math.radians(10.0)


def _tolerance(name: str, value: float, upper: float = math.inf) -> float:
    value = float(value)
    if not 0.0 <= value <= upper:
        raise ValueError(f"{name} must lie in [0, {upper}], got {value}")
    return value


def cluster_poses(
    transforms: npt.ArrayLike,
    spreads: npt.ArrayLike | None = None,
    *,
    position_tol: float = POSITION_TOL,
    angle_tol: float = ANGLE_TOL,
    spread_tol: float = SPREAD_TOL,
) -> np.ndarray:
    """(N,) int cluster labels of (N, 4, 4) palm poses and (N,) spreads (radians).

    Labels count from 0 in order of first appearance. A NaN spread (unknown) matches any
    spread, so grasps without one cluster on pose alone.
    """
    t = np.asarray(transforms, dtype=float).reshape(-1, 4, 4)
    n = t.shape[0]
    s = np.full(n, np.nan) if spreads is None else np.asarray(spreads, dtype=float).reshape(n)
    position_tol = _tolerance("position_tol", position_tol)
    angle_tol = _tolerance("angle_tol", angle_tol, math.pi)
    spread_tol = _tolerance("spread_tol", spread_tol)
    if n == 0:
        return np.zeros(0, dtype=np.int64)

    pairs = cKDTree(t[:, :3, 3]).query_pairs(r=position_tol, output_type="ndarray")  # (P, 2)
    i, j = pairs[:, 0], pairs[:, 1]
    # |R_i - R_j|_F = 2 sqrt(2) sin(theta / 2) for rotations: well conditioned at small angles.
    chord = np.linalg.norm(t[i, :3, :3] - t[j, :3, :3], axis=(1, 2)) / (2.0 * math.sqrt(2.0))
    angle = 2.0 * np.arcsin(np.clip(chord, 0.0, 1.0))  # (P,)
    with np.errstate(invalid="ignore"):
        spread_ok = ~(np.abs(s[i] - s[j]) > spread_tol)  # NaN compares False: matches
    near = (angle <= angle_tol) & spread_ok
    graph = coo_matrix((np.ones(int(near.sum())), (i[near], j[near])), shape=(n, n))
    _, labels = connected_components(graph, directed=False)
    # Renumber by first appearance so that labels do not depend on the library's traversal.
    _, first, inverse = np.unique(labels, return_index=True, return_inverse=True)
    rank = np.empty(first.size, dtype=np.int64)
    rank[np.argsort(first)] = np.arange(first.size)
    return rank[inverse]


def _grasps(grasps: GraspSet | Iterable[Grasp]) -> list[Grasp]:
    return list(grasps.grasps if isinstance(grasps, GraspSet) else grasps)


def cluster_grasps(
    grasps: GraspSet | Iterable[Grasp],
    *,
    position_tol: float = POSITION_TOL,
    angle_tol: float = ANGLE_TOL,
    spread_tol: float = SPREAD_TOL,
) -> np.ndarray:
    """(N,) int cluster labels of grasps; near-duplicates share a label (see module doc)."""
    gs = _grasps(grasps)
    return cluster_poses(
        np.array([g.transform for g in gs]).reshape(-1, 4, 4),
        np.array([g.spread for g in gs], dtype=float),
        position_tol=position_tol,
        angle_tol=angle_tol,
        spread_tol=spread_tol,
    )


def n_distinct(
    grasps: GraspSet | Iterable[Grasp],
    *,
    position_tol: float = POSITION_TOL,
    angle_tol: float = ANGLE_TOL,
    spread_tol: float = SPREAD_TOL,
) -> int:
    """Number of distinct grasps: clusters of near-duplicates."""
    labels = cluster_grasps(
        grasps, position_tol=position_tol, angle_tol=angle_tol, spread_tol=spread_tol
    )
    return int(labels.max()) + 1 if labels.size else 0


def distinct(
    grasp_set: GraspSet,
    *,
    position_tol: float = POSITION_TOL,
    angle_tol: float = ANGLE_TOL,
    spread_tol: float = SPREAD_TOL,
) -> GraspSet:
    """A copy keeping the best-ε grasp of each cluster, best first."""
    ordered = grasp_set.sorted_by_epsilon()
    labels = cluster_grasps(
        ordered, position_tol=position_tol, angle_tol=angle_tol, spread_tol=spread_tol
    )
    _, first = np.unique(labels, return_index=True)
    return ordered.with_grasps(ordered.grasps[k] for k in np.sort(first))


# GraspIt!'s duplicate rule ----------------------------------------------------------------

GRASPIT_THRESHOLD = 0.2
"""GraspIt!'s distance below which two grasps count as the same grasp."""


def max_radius(mesh_or_vertices: trimesh.Trimesh | npt.ArrayLike, com: npt.ArrayLike) -> float:
    """The largest distance from the centre of mass `com` to a vertex of the object mesh.

    mesh_or_vertices: a trimesh mesh or (V, 3) vertices, in the frame `com` is given in.
    """
    vertices = getattr(mesh_or_vertices, "vertices", mesh_or_vertices)
    v = np.asarray(vertices, dtype=float).reshape(-1, 3)
    if v.shape[0] == 0:
        raise ValueError("the mesh has no vertices")
    c = np.asarray(com, dtype=float).reshape(3)
    if not (np.all(np.isfinite(v)) and np.all(np.isfinite(c))):
        raise ValueError("vertices and com must be finite")
    return float(np.sqrt(np.max(np.sum((v - c) ** 2, axis=1))))


def _graspit_near(
    pos_a: np.ndarray,
    rot_a: np.ndarray,
    pos_b: np.ndarray,
    rot_b: np.ndarray,
    limits: tuple[float, float],
) -> np.ndarray:
    """(A, B) bool: max(|dt| / radius, 0.5 angle / pi) < threshold between two pose lists.

    pos: (n, 3) palm positions (centred, so that expanding the squares loses little);
    rot: (n, 9) flattened palm rotations; limits: from `_graspit_limits`.
    """
    max_dt2, min_trace = limits
    # |a - b|^2 = |a|^2 + |b|^2 - 2 a.b, and tr(Ra^T Rb) = 1 + 2 cos(angle) is the dot product
    # of the flattened rotations: two matrix products instead of (A, B, 3) and (A, B, 9) arrays.
    dt2 = (pos_a * pos_a).sum(axis=1)[:, None] + (pos_b * pos_b).sum(axis=1)[None, :]
    dt2 -= 2.0 * (pos_a @ pos_b.T)
    return (dt2 < max_dt2) & (rot_a @ rot_b.T > min_trace)


def _graspit_limits(radius: float, threshold: float) -> tuple[float, float]:
    """(squared distance, rotation trace) bounds equivalent to the GraspIt! rule.

    |dt| / radius < threshold  <=>  |dt|^2 < (threshold radius)^2 (no pair if threshold <= 0);
    0.5 angle / pi < threshold  <=>  angle < 2 pi threshold  <=>  tr > 1 + 2 cos(2 pi threshold)
    for angle in [0, pi] (every angle passes when threshold > 0.5, none when threshold <= 0).
    """
    max_dt2 = (threshold * radius) ** 2 if threshold > 0.0 else -math.inf
    if threshold <= 0.0:
        min_trace = math.inf
    elif threshold > 0.5:
        min_trace = -math.inf
    else:
        min_trace = 1.0 + 2.0 * math.cos(2.0 * math.pi * threshold)
    return max_dt2, min_trace


def graspit_distinct(
    transforms: npt.ArrayLike, max_radius: float, threshold: float = GRASPIT_THRESHOLD
) -> np.ndarray:
    """Indices (ascending, int64) of the grasps GraspIt! keeps as distinct, counting greedily.

    Grasps are taken in the order given; one is a duplicate of an already kept grasp when
    max(|dt| / max_radius, 0.5 * angle / pi) < threshold, where |dt| is the distance between
    the palm positions and angle (in [0, pi]) the geodesic angle between the palm rotations
    of the (N, 4, 4) palm-in-object transforms; otherwise it is kept. The result depends on
    the order (a chain a~b, b~c with a and c apart keeps a and c), not on a rigid motion
    applied to all the poses. max_radius: the object's size (see `max_radius`), metres.
    """
    t = np.asarray(transforms, dtype=float).reshape(-1, 4, 4)
    radius = float(max_radius)
    if not (math.isfinite(radius) and radius > 0.0):
        raise ValueError(f"max_radius must be finite and > 0, got {radius}")
    threshold = float(threshold)
    if math.isnan(threshold):
        raise ValueError("threshold must be a number, got NaN")
    n = t.shape[0]
    if not np.all(np.isfinite(t)):
        raise ValueError("transforms must be finite")
    pos = t[:, :3, 3] - (t[:, :3, 3].mean(axis=0) if n else 0.0)
    rot = t[:, :3, :3].reshape(n, 9)
    limits = _graspit_limits(radius, threshold)
    kept = np.zeros(n, dtype=bool)
    kept_pos = np.empty((n, 3))
    kept_rot = np.empty((n, 9))
    n_kept = 0
    block, chunk = 256, 4096  # (block, chunk) arrays: a few MB at most
    for start in range(0, n, block):
        stop = min(start + block, n)
        p, r = pos[start:stop], rot[start:stop]
        # Duplicates of the grasps kept from earlier blocks...
        dup = np.zeros(stop - start, dtype=bool)
        for k in range(0, n_kept, chunk):
            end = min(k + chunk, n_kept)
            dup |= np.any(_graspit_near(p, r, kept_pos[k:end], kept_rot[k:end], limits), axis=1)
        # ...then greedily within the block: each grasp kept here rules out its later neighbours.
        near = _graspit_near(p, r, p, r, limits)
        for j in range(stop - start):
            if dup[j]:
                continue
            kept[start + j] = True
            dup[j + 1 :] |= near[j, j + 1 :]
        new = np.flatnonzero(kept[start:stop]) + start
        kept_pos[n_kept : n_kept + new.size] = pos[new]
        kept_rot[n_kept : n_kept + new.size] = rot[new]
        n_kept += new.size
    return np.flatnonzero(kept).astype(np.int64)


def n_graspit_distinct(
    grasps_or_transforms: GraspSet | Iterable[Grasp] | npt.ArrayLike,
    max_radius: float,
    threshold: float = GRASPIT_THRESHOLD,
) -> int:
    """Number of grasps GraspIt! counts as distinct (`graspit_distinct`), in the order given.

    grasps_or_transforms: a `GraspSet`, grasps, or (N, 4, 4) palm-in-object transforms.
    """
    if isinstance(grasps_or_transforms, GraspSet):
        items: Any = grasps_or_transforms.grasps
    elif isinstance(grasps_or_transforms, np.ndarray):
        items = grasps_or_transforms
    else:
        items = list(grasps_or_transforms)
    if len(items) and isinstance(items[0], Grasp):
        transforms = np.array([g.transform for g in items]).reshape(-1, 4, 4)
    else:
        transforms = np.asarray(items, dtype=float).reshape(-1, 4, 4)
    return int(graspit_distinct(transforms, max_radius, threshold).size)


class GraspItDuplicates:
    """Whether a palm pose is the same grasp, by GraspIt!'s rule, as one of a growing set.

    `grasps`: the set a search fills, or what holds it (anything with a ``grasp_set``, such
    as a run or an env, read anew on every question, so that a set swapped on resume is
    followed). Its grasps are read as they are added, so the answer always stands against
    every grasp found so far: `covers(pose)` is True when max(|dt| / max_radius,
    0.5 angle / pi) < `threshold` for some grasp of the set. Poses are (4, 4) palm-in-object
    transforms, as `Grasp.transform`.
    """

    def __init__(
        self, grasps: Any, max_radius: float, threshold: float = GRASPIT_THRESHOLD
    ) -> None:
        radius = float(max_radius)
        if not (math.isfinite(radius) and radius > 0.0):
            raise ValueError(f"max_radius must be finite and > 0, got {radius}")
        self._source = grasps
        self._limits = _graspit_limits(radius, float(threshold))
        self._pos = np.empty((0, 3))
        self._rot = np.empty((0, 9))
        self._last: Grasp | None = None

    @property
    def grasp_set(self) -> GraspSet:
        source = self._source
        return source if isinstance(source, GraspSet) else source.grasp_set

    def covers(self, transform: npt.ArrayLike) -> bool:
        """True when the pose duplicates a grasp of the set."""
        self._sync()
        if not len(self._pos):
            return False
        t = np.asarray(transform, dtype=float).reshape(4, 4)
        dt2 = np.sum((self._pos - t[:3, 3]) ** 2, axis=1)
        trace = self._rot @ t[:3, :3].reshape(9)
        return bool(np.any((dt2 < self._limits[0]) & (trace > self._limits[1])))

    def _sync(self) -> None:
        grasps = self.grasp_set.grasps
        n = len(self._pos)
        if len(grasps) < n or (n and grasps[n - 1] is not self._last):
            n = 0  # the set was replaced or cut: read it again
        if len(grasps) == n == len(self._pos):
            return
        t = np.array([g.transform for g in grasps[n:]], dtype=float).reshape(-1, 4, 4)
        self._pos = np.concatenate([self._pos[:n], t[:, :3, 3]])
        self._rot = np.concatenate([self._rot[:n], t[:, :3, :3].reshape(-1, 9)])
        self._last = grasps[-1] if grasps else None
