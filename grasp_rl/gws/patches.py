"""Contact patches: the points MuJoCo reports for one touching patch, reduced before the hull.

MuJoCo reports a face-to-face touch as several points (corners of the overlap, sometimes a
point twice from two convex parts), and how many depends on the mesh's triangulation and on
round-off. The L1 grasp wrench space is the hull of the **union** of all primitive wrenches,
so a point counts by whether it is extreme, never by multiplicity, and the points of a patch
that lie inside the patch's own hull add nothing:

    With one normal ``n`` the cone edges ``f_k`` are the same for every point (they depend
    on ``n`` only), and the edge wrench ``(f_k, (p - c) x f_k / rho)`` is affine in ``p``.
    For ``p = sum_i l_i p_i`` with ``l_i >= 0``, ``sum_i l_i = 1``, its wrench is therefore
    ``sum_i l_i (f_k, (p_i - c) x f_k / rho)``, a convex combination of the edge wrenches of
    the ``p_i``: it lies in their hull, and dropping ``p`` leaves the L1 hull unchanged. The
    soft-finger wrenches ``(n, ((p - c) x n +- mu r n) / rho)`` are affine in ``p`` as well,
    and so is the single normal edge of ``mu = 0``.

A patch is represented here as: the contacts whose normals agree within
``normal_tolerance`` (connected components of that relation, so the grouping does not
depend on the order of the contacts); within it, points closer than
``position_tolerance * rho`` merged into one; then only the vertices of the patch's convex
hull, computed in the points' own affine subspace (`grasp_rl.gws.hull.extreme_indices`: the
2-D hull in the tangent plane for a flat patch, a segment's ends, a 3-D hull for points at
different depths). Which hand link touches plays no part: the L1 norm has no per-finger
budget, so a point of one finger inside the hull of another finger's points on the same face
is just as redundant.

The kept contacts are a subset of the given ones with their own normals, so the reduced hull
lies inside the full one and epsilon can only stay or drop. It stays exactly where the
normals of a patch are equal and merged points coincide. Otherwise a dropped wrench lies
within ``delta`` of the reduced hull, and epsilon (1-Lipschitz in the hull's Hausdorff
distance) drops by at most ``delta``, about ``(a + d / rho) * (1 + mu)`` in wrench units for a
patch whose normals span the angle ``a`` (the tolerance, unless a chain of near normals spans
more) and a merge over the distance ``d``: ~1e-6 with the defaults. Of merged points the
first in lexicographic order of (point, normal) is kept, so the reduced set does not depend
on the order of the contacts. With ``average_normals`` every contact of a patch takes the
patch's mean normal instead; the reduction is then exact for the averaged set, which differs
from the reported one by up to the patch's spread ``a``, and epsilon may move either way.

The reduction is for the L1 norm only: in the L-infinity norm every contact brings its own
unit of normal force, and dropping a duplicate halves what that point can push.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from grasp_rl.core.errors import ConfigError
from grasp_rl.gws.cones import _as_positive_scalar, check_contacts
from grasp_rl.gws.hull import extreme_indices

DEFAULT_NORMAL_TOLERANCE = 1e-6
"""Radians. On cylinder and mug grasps MuJoCo's normals of one flat patch differ by less
than 1e-9 (round-off), and normals of different facets or convex parts by more than 1e-5
(neighbouring facets of a 64-gon by 0.1): 1e-6 sits in that gap with 3 decades each side."""

DEFAULT_POSITION_TOLERANCE = 1e-9
"""Fraction of the torque scale rho: points closer than this are merged. A point moved by
``d`` moves its wrenches by at most ``d (1 + mu) / rho``, so the merge costs round-off only."""


@dataclass(frozen=True)
class ContactReduction:
    """How contacts are reduced to patch extremes before the L1 hull."""

    enabled: bool = True
    """False: every reported contact goes into the hull as it is."""
    normal_tolerance: float = DEFAULT_NORMAL_TOLERANCE
    """Largest angle (radians) between two normals of one patch."""
    position_tolerance: float = DEFAULT_POSITION_TOLERANCE
    """Points of a patch closer than this times rho are one point."""
    average_normals: bool = False
    """Give every contact of a patch the patch's mean normal (see the module docstring)."""

    def __post_init__(self) -> None:
        if not isinstance(self.enabled, bool):
            raise ConfigError(f"reduction.enabled must be true or false, got {self.enabled!r}")
        if not isinstance(self.average_normals, bool):
            raise ConfigError(
                f"reduction.average_normals must be true or false, got {self.average_normals!r}"
            )
        for name, upper in (("normal_tolerance", 0.1), ("position_tolerance", 0.1)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ConfigError(f"reduction.{name} must be a number, got {value!r}")
            if not (math.isfinite(value) and 0.0 <= value <= upper):
                raise ConfigError(f"reduction.{name} must be in [0, {upper}], got {value!r}")


NO_REDUCTION = ContactReduction(enabled=False)
"""Every contact as reported."""


@dataclass(frozen=True, eq=False)
class ReducedContacts:
    """Contacts after the patch reduction."""

    points: np.ndarray
    """(M, 3) kept contact points, in input order."""
    normals: np.ndarray
    """(M, 3) their unit normals (the patch means with ``average_normals``)."""
    kept: np.ndarray
    """(M,) indices of the kept contacts into the input."""
    patch: np.ndarray
    """(N,) patch number of every input contact, numbered in order of first appearance."""

    @property
    def n_patches(self) -> int:
        return int(self.patch.max(initial=-1)) + 1


def reduce_contacts(
    points: npt.ArrayLike,
    normals: npt.ArrayLike,
    *,
    torque_scale: float,
    settings: ContactReduction = ContactReduction(),  # noqa: B008 (frozen, immutable)
    keep_all: bool = False,
) -> ReducedContacts:
    """Group contacts into patches and keep each patch's extreme points.

    Args:
        points: (N, 3) contact points.
        normals: (N, 3) normals into the object (normalised here).
        torque_scale: rho > 0, the length the position tolerance is a fraction of.
        settings: tolerances; with ``enabled=False`` every contact is kept, each its own
            patch, unless `keep_all` asks for the patches.
        keep_all: find the patches (with the settings' tolerance) but keep every contact as
            it is, normals included.

    Raises:
        ValueError: on malformed contacts (see `grasp_rl.gws.cones.check_contacts`) or a
            torque scale that is not finite and > 0 (the messages of `contact_wrenches`).
    """
    p, n, _ = check_contacts(points, normals, np.zeros(3))
    rho = _as_positive_scalar(torque_scale, "torque_scale", allow_zero=False)
    count = len(p)
    if (not settings.enabled and not keep_all) or count == 0:
        return ReducedContacts(p, n, np.arange(count), np.arange(count))
    # Chord length of the angular tolerance: accurate for small angles, unlike a cosine.
    chord = 2.0 * math.sin(0.5 * settings.normal_tolerance)
    patch = _components(n, chord)
    if keep_all:
        return ReducedContacts(p, n, np.arange(count), patch)
    radius = settings.position_tolerance * rho
    kept: list[int] = []
    out_normals = n.copy()
    # Members of a patch in lexicographic order of (point, normal): which of two merged
    # points is kept, and the order of the normals' sum, then do not depend on the input
    # order, so neither does the reduced set.
    canonical = np.lexsort(np.column_stack([p, n])[:, ::-1].T)  # (N,)
    for label in range(int(patch.max()) + 1):
        members = canonical[patch[canonical] == label]
        if settings.average_normals and len(members) > 1:
            mean = n[members].sum(axis=0)
            out_normals[members] = mean / np.linalg.norm(mean)
        distinct = members[_first_of_each(_components(p[members], radius))]
        kept.extend(distinct[extreme_indices(p[distinct])].tolist())
    order = np.array(sorted(kept), dtype=int)
    return ReducedContacts(p[order], out_normals[order], order, patch)


def _components(vectors: np.ndarray, radius: float) -> np.ndarray:
    """(K,) component labels of the graph joining rows of (K, d) within `radius` of each
    other, numbered in order of first appearance (so the partition, not the order, is what
    depends on the input)."""
    count = len(vectors)
    labels = np.full(count, -1)
    if count == 0:
        return labels
    near = np.linalg.norm(vectors[:, None, :] - vectors[None, :, :], axis=2) <= radius
    current = 0
    for start in range(count):
        if labels[start] >= 0:
            continue
        labels[start] = current
        frontier = [start]
        while frontier:
            reached = np.flatnonzero(near[frontier].any(axis=0) & (labels < 0))
            labels[reached] = current
            frontier = reached.tolist()
        current += 1
    return labels


def _first_of_each(labels: np.ndarray) -> np.ndarray:
    """Index of the first member of every label, ascending."""
    _, first = np.unique(labels, return_index=True)
    return np.sort(first)


__all__ = [
    "DEFAULT_NORMAL_TOLERANCE",
    "DEFAULT_POSITION_TOLERANCE",
    "NO_REDUCTION",
    "ContactReduction",
    "ReducedContacts",
    "reduce_contacts",
]
