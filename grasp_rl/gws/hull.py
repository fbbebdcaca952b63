"""Convex hulls of wrench sets (Qhull through SciPy): epsilon, volume, Minkowski sums.

Degenerate input is not an error here: a point set whose affine hull is not full-dimensional
(flat, collinear, too few points) has no interior, so its epsilon and volume are 0. The rank
is checked before Qhull is called (Qhull would reject such input or, joggled with ``QJ``,
report a sliver with a meaningless volume); a `QhullError` that still occurs on nearly
degenerate input is read the same way.

Every hull of an L1-sized set is checked against all of its points before it is used (see
`_hull`): Qhull's merging, given the duplicates and coplanar rows of simulated contacts, can
otherwise return a "hull" that leaves wrenches outside.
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


def hull_measure(points: npt.ArrayLike, *, flat_faces: bool = False) -> HullMeasure:
    """Epsilon (distance from the origin to the boundary) and volume of conv(points), (K, d).

    ``flat_faces`` says that the set has many coplanar subsets (the wrenches of several
    contacts that share a normal), on which the unmerged hull that is tried first for speed
    almost always fails: the merged one is then tried first. It changes the cost, not the
    result.
    """
    p = np.asarray(points, dtype=float)
    _, dim = p.shape
    empty = HullMeasure(0.0, 0.0, None, 0)
    if p.shape[0] <= dim or affine_rank(p) < dim:
        return empty
    found = _hull(p, flat_faces=flat_faces)
    if found is None:
        return empty
    hull, volume = found
    # Rows of `equations` are (unit outward normal, offset) with normal . x + offset <= 0 inside,
    # so the distance from the origin to facet j is -offset_j.
    distance = -hull.equations[:, -1]  # (F,)
    radius = float(np.linalg.norm(p, axis=1).max())
    nearest = int(np.argmin(distance))
    if distance[nearest] <= INTERIOR_RTOL * radius:
        return HullMeasure(0.0, volume, None, len(hull.vertices))
    normal = hull.equations[nearest, :-1].copy()
    return HullMeasure(float(distance[nearest]), volume, normal, len(hull.vertices))


CHECKED_MAX_POINTS = 512
"""Hulls of sets up to this size (L1 sets of up to 51 contacts with 8 edges and soft fingers)
are checked (`_supports_all`) and computed robustly (`_hull`); larger sets (L-infinity
Minkowski sums, 729 points from 3 contacts) take Qhull's merged hull unchecked: there a check
costs points x facets, a quarter of the hull's time, and grows faster than the hull."""

DUPLICATE_RTOL = 1e-11
"""Points closer than this fraction of the set's radius are one point when Qhull needs help;
merging them moves the hull by less than `SUPPORT_RTOL` checks."""

_CHECK_BLOCK = 256
"""Facets per block of the support check (`_supports_all`)."""

SUPPORT_RTOL = 1e-10
"""Every input point must lie on the inner side of every facet to this fraction of the set's
radius for a hull to be accepted."""


def _hull(points: np.ndarray, *, flat_faces: bool = False) -> tuple[ConvexHull, float] | None:
    """Qhull's hull of full-rank points, checked to be the hull of all of them, and its
    volume; None when Qhull fails every way.

    A hull is accepted when every facet has every point on its inner side: its facets then
    all support the set and, being a closed surface, cover its boundary, so epsilon is exact
    (the nearest boundary point lies on a facet, and a supporting plane is never nearer than
    it), and so is the volume unless facets overlap. Tried in turn:

    1. without pre-merging ('Q0'): 2-3x faster than the exact merging ('Qx') that SciPy
       uses from 5-D on, and the same facets on sound input; with `flat_faces`, where it
       fails on nearly every set, only exact merging is tried in steps 1-3;
    2. of the points with duplicates merged (closer than `DUPLICATE_RTOL`), unmerged and
       with exact merging. Contacts come in duplicate and near-duplicate clusters and in
       collinear rows (MuJoCo reports several points per touching patch); their wrenches make
       Qhull's merging stop with a topology error ("wide merge due to dupridge");
    3. the same on the vertices of the joggled hull ('QJ') of those points: joggling finds
       which points are extreme, and the exact hull of those alone is usually sound;
    4. with wide merges allowed ('Q12'): once checked its facets give the exact epsilon, but
       wide merges can leave facets overlapping and the volume off (by 2e-4 on one test
       set), so the joggled hull's volume is reported with it; unchecked, a 'Q12' hull can
       miss wrenches (epsilon off by tens of percent on such sets);
    5. the joggled hull itself, unchecked (off by the joggle, ~1e-11 of the set's width).
    """
    if len(points) > CHECKED_MAX_POINTS:
        for options in (None, "Q12", "QJ"):
            hull = _try_hull(points, options)
            if hull is not None:
                return hull, float(hull.volume)
        return None
    exact = (None,) if flat_faces else ("Q0", None)
    hull = _try_hull(points, exact[0])
    if hull is not None and _supports_all(hull, points):
        return hull, float(hull.volume)
    keep = _distinct(points)
    distinct = points[keep]
    for options in exact:
        if options == exact[0] and len(keep) == len(points):
            continue  # the same attempt again
        hull = _try_hull(distinct, options)
        if hull is not None and _supports_all(hull, points):
            return hull, float(hull.volume)
    joggled = _try_hull(distinct, "QJ")
    if joggled is not None:
        candidates = distinct[np.sort(joggled.vertices)]
        for options in exact:
            hull = _try_hull(candidates, options)
            if hull is not None and _supports_all(hull, points):
                return hull, float(hull.volume)
    hull = _try_hull(distinct, "Q12")
    if hull is not None and _supports_all(hull, points):
        return hull, float(joggled.volume if joggled is not None else hull.volume)
    if joggled is None:
        return None
    return joggled, float(joggled.volume)


def _distinct(points: np.ndarray) -> np.ndarray:
    """Ascending indices of (K, d) points, one per cluster of points closer than
    `DUPLICATE_RTOL` times the set's radius (the first of each)."""
    radius = float(np.linalg.norm(points, axis=1).max())
    near = np.linalg.norm(points[:, None, :] - points[None, :, :], axis=2) <= (
        DUPLICATE_RTOL * radius
    )  # (K, K)
    keep = np.ones(len(points), dtype=bool)
    for i in range(len(points)):
        if keep[i]:
            keep[i + 1 :] &= ~near[i, i + 1 :]
    return np.flatnonzero(keep)


def _try_hull(points: np.ndarray, options: str | None) -> ConvexHull | None:
    try:
        return ConvexHull(points, qhull_options=options)
    except QhullError:
        return None


def _supports_all(hull: ConvexHull, points: np.ndarray) -> bool:
    """Whether every facet of `hull` has all of `points` (K, d) on its inner side.

    Facets are taken in blocks of `_CHECK_BLOCK`: each product then stays below the size at
    which a multi-threaded BLAS wakes its threads (which on a busy machine costs more than
    the product: 30 ms instead of 1 for 100 points and 7000 facets), and a failing hull
    stops at its first bad block."""
    equations = hull.equations
    if not (np.all(np.isfinite(equations)) and np.isfinite(hull.volume)):
        return False
    limit = SUPPORT_RTOL * max(float(np.linalg.norm(points, axis=1).max()), 1e-300)
    for start in range(0, len(equations), _CHECK_BLOCK):
        block = equations[start : start + _CHECK_BLOCK]  # (B, d + 1)
        height = points @ block[:, :-1].T + block[:, -1]  # (K, B)
        if height.max() > limit:
            return False
    return True


def extreme_indices(points: npt.ArrayLike) -> np.ndarray:
    """Indices (V,) into (K, d) points of the vertices of their convex hull, ascending,
    computed in the points' own affine subspace (see `extreme_points`). Of points that
    coincide, one index is returned."""
    p = np.asarray(points, dtype=float)
    count = p.shape[0]
    if count <= 1:
        return np.arange(count)
    centroid, frame, rank = _principal_frame(p)
    if rank == 0:
        return np.array([0])
    local = (p - centroid) @ frame[:rank].T  # (K, rank)
    if rank == 1:
        ends = {int(np.argmin(local[:, 0])), int(np.argmax(local[:, 0]))}
        return np.array(sorted(ends))
    if count <= rank + 1:
        return np.arange(count)
    try:
        return np.sort(ConvexHull(local).vertices)
    except QhullError:
        return np.arange(count)


def extreme_points(points: npt.ArrayLike) -> np.ndarray:
    """The vertices of conv(points), computed in the points' own affine subspace so that flat
    sets are reduced too; (V, d) with V <= K."""
    p = np.asarray(points, dtype=float)
    if p.shape[0] <= 2:
        return p
    return p[extreme_indices(p)]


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
