"""Convex hulls of wrench sets (Qhull through SciPy): epsilon, volume, Minkowski sums.

Degenerate input is not an error here: a point set whose affine hull is not full-dimensional
(flat, collinear, too few points) has no interior, so its epsilon and volume are 0. The rank
is checked before Qhull is called (Qhull would reject such input or, joggled with ``QJ``,
report a sliver with a meaningless volume); a `QhullError` that still occurs on nearly
degenerate input is read the same way.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.spatial import ConvexHull, QhullError

RANK_RTOL = 1e-9
"""Singular values below this fraction of the set's scale (its largest singular value or
coordinate, whichever is larger) count as zero in the rank test."""

INTERIOR_RTOL = 1e-12
"""The origin must lie deeper than this fraction of the set's radius inside every facet to
count as strictly inside; closer than that it is on the boundary (epsilon = 0)."""

MAX_MINKOWSKI_POINTS = 10_000
"""Default bound on the unreduced size of a Minkowski sum (the product of the sets' sizes).

The 6-D hull of the sum has very many facets: on one core, 3 contacts with 8 edges (9 points
each with the zero wrench, 729) take ~0.3-0.9 s, 4 contacts (6561) ~5-9 s, 5 contacts (59049)
~45-90 s. The default admits up to 4 hard contacts with 8 edges (scripts/bench/bench_gws.py)."""


@dataclass(frozen=True, eq=False)
class HullMeasure:
    """What the GWS needs from the hull of a point set."""

    epsilon: float
    """Distance from the origin to the nearest facet if the origin is strictly inside, else 0."""
    volume: float
    """Volume of the hull in its full dimension (0 when the hull is flat)."""
    nearest_normal: np.ndarray | None
    """(d,) outward unit normal of the nearest facet when epsilon > 0, else None."""
    num_vertices: int
    """Vertices of the hull (0 when flat)."""


def _principal_frame(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """Centroid (d,), principal directions (d, d) as rows, and the affine rank of points."""
    centroid = points.mean(axis=0)
    centred = points - centroid
    _, sv, vt = np.linalg.svd(centred, full_matrices=False)
    scale = max(float(sv[0]) if sv.size else 0.0, float(np.abs(points).max(initial=0.0)))
    rank = int(np.sum(sv > RANK_RTOL * scale)) if scale > 0.0 else 0
    return centroid, vt, rank


def affine_rank(points: npt.ArrayLike) -> int:
    """Dimension of the affine hull of (K, d) points (0 for a single point or none)."""
    p = np.asarray(points, dtype=float)
    if p.shape[0] < 2:
        return 0
    return _principal_frame(p)[2]


def hull_measure(points: npt.ArrayLike) -> HullMeasure:
    """Epsilon (distance from the origin to the boundary) and volume of conv(points), (K, d)."""
    p = np.asarray(points, dtype=float)
    _, dim = p.shape
    empty = HullMeasure(0.0, 0.0, None, 0)
    if p.shape[0] <= dim or affine_rank(p) < dim:
        return empty
    hull = _hull(p)
    if hull is None:
        return empty
    # Rows of `equations` are (unit outward normal, offset) with normal . x + offset <= 0 inside,
    # so the distance from the origin to facet j is -offset_j.
    distance = -hull.equations[:, -1]  # (F,)
    radius = float(np.linalg.norm(p, axis=1).max())
    nearest = int(np.argmin(distance))
    if distance[nearest] <= INTERIOR_RTOL * radius:
        return HullMeasure(0.0, float(hull.volume), None, len(hull.vertices))
    normal = hull.equations[nearest, :-1].copy()
    return HullMeasure(float(distance[nearest]), float(hull.volume), normal, len(hull.vertices))


def _hull(points: np.ndarray) -> ConvexHull | None:
    """Qhull's hull of full-rank points, or None when Qhull fails every way.

    Contacts come in near-duplicate clusters (MuJoCo reports several points per touching
    patch), and their wrenches can make Qhull's default merging stop with a topology error
    ("wide merge due to dupridge") on a perfectly solid set. Allowing wide merges (Q12)
    keeps the exact points; joggling them by round-off (QJ) is the last resort.
    """
    for options in (None, "Q12", "QJ"):
        try:
            return ConvexHull(points, qhull_options=options)
        except QhullError:
            continue
    return None


def extreme_points(points: npt.ArrayLike) -> np.ndarray:
    """The vertices of conv(points), computed in the points' own affine subspace so that flat
    sets are reduced too; (V, d) with V <= K."""
    p = np.asarray(points, dtype=float)
    if p.shape[0] <= 2:
        return p
    centroid, frame, rank = _principal_frame(p)
    if rank == 0:
        return p[:1]
    local = (p - centroid) @ frame[:rank].T  # (K, rank)
    if rank == 1:
        return p[[int(np.argmin(local[:, 0])), int(np.argmax(local[:, 0]))]]
    if p.shape[0] <= rank + 1:
        return p
    try:
        return p[ConvexHull(local).vertices]
    except QhullError:
        return p


def minkowski_points(
    sets: Sequence[npt.ArrayLike],
    *,
    max_points: int = MAX_MINKOWSKI_POINTS,
    reduce_last: bool = True,
) -> np.ndarray:
    """Points whose convex hull is the hull of the Minkowski sum of point sets (each (k_i, d)).

    Computed incrementally: after each addition only the hull's vertices are kept, since a
    point of A + B that is not a sum of vertices of A and B is not a vertex of A + B. With
    ``reduce_last=False`` the last sum is returned unreduced, for a caller that takes its
    hull anyway (the last hull is the most expensive step).

    Raises:
        ValueError: if the product of the sets' vertex counts, the size of the unreduced
            sum, exceeds ``max_points``. It bounds every step and is checked before any
            hull is computed, so an oversized request fails at once.
    """
    arrays = [extreme_points(np.asarray(s, dtype=float)) for s in sets]
    if not arrays:
        raise ValueError("minkowski_points needs at least one point set")
    sizes = [len(a) for a in arrays]
    bound = math.prod(sizes)
    if bound > max_points:
        shown = " x ".join(map(str, sizes))
        raise ValueError(
            f"L-infinity GWS: the Minkowski sum of {len(arrays)} contacts has up to "
            f"{shown} = {bound} candidate wrenches, over the limit of {max_points}; use "
            "norm='L1', fewer cone edges or contacts, or a larger max_minkowski_points"
        )
    total = arrays[0]
    for index, addend in enumerate(arrays[1:], start=1):
        total = (total[:, None, :] + addend[None, :, :]).reshape(-1, total.shape[1])
        if reduce_last or index < len(arrays) - 1:
            total = extreme_points(total)
    return total
