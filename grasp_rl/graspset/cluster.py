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

import numpy as np
import numpy.typing as npt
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
