"""Quasi-static stable poses of a rigid object on a plane (Goldberg et al., "Part pose
statistics: estimators and experiments", IEEE T-RA 1999).

An object dropped onto a table in a uniformly random orientation first lands on the facet of
its convex hull that the downward direction points through, so facet f is hit with probability
Ω_f / 4π, Ω_f being the solid angle f subtends at the centre of mass. A facet is stable when the
centre of mass projects inside it; otherwise the object topples across the facet edge that the
ray from the facet's centroid to the projected centre of mass leaves through (trimesh's rule),
onto the neighbouring facet, and on until it reaches a stable facet. The probability of a rest
pose is the sum over the facets that end in it.

This is the computation of `trimesh.poses.compute_stable_poses`, done on merged coplanar
facets (not triangles) and without its networkx dependency.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import ConvexHull
from trimesh.triangles import points_to_barycentric


@dataclass(frozen=True)
class StablePose:
    """One rest pose: the hull facet the object lies on, and how likely it ends up there."""

    normal: np.ndarray
    """(3,) outward unit normal of the supporting facet, in the mesh's frame (points down
    onto the table in the rest pose)."""
    probability: float
    """Probability of coming to rest on this facet when dropped at random; all sum to 1."""


def _solid_angles(tris: np.ndarray, apex: np.ndarray) -> np.ndarray:
    """(n,) solid angle of each triangle (n, 3, 3) seen from `apex` (Van Oosterom–Strackee)."""
    a, b, c = (tris[:, k] - apex for k in range(3))
    la, lb, lc = (np.linalg.norm(v, axis=1) for v in (a, b, c))
    num = np.abs(np.einsum("ij,ij->i", a, np.cross(b, c)))
    den = (
        la * lb * lc
        + np.einsum("ij,ij->i", a, b) * lc
        + np.einsum("ij,ij->i", a, c) * lb
        + np.einsum("ij,ij->i", b, c) * la
    )
    return 2.0 * np.arctan2(num, den)


def _merge_coplanar(hull: ConvexHull, tol: float) -> tuple[np.ndarray, int]:
    """Label each hull triangle with its facet: neighbours in one plane share a label."""
    eq = hull.equations  # (t, 4): outward normal, offset
    rows = np.repeat(np.arange(len(eq)), 3)
    cols = hull.neighbors.ravel()
    # Loose enough for float32 files (a box's face in an STL is not exactly flat), tight
    # enough to keep a 500-gon cylinder's sides apart (1 - cos(2 pi / 500) ~ 8e-5).
    same = (np.einsum("ij,ij->i", eq[rows, :3], eq[cols, :3]) > 1.0 - 1e-6) & (
        np.abs(eq[rows, 3] - eq[cols, 3]) < tol
    )
    graph = coo_matrix((np.ones(same.sum()), (rows[same], cols[same])), shape=(len(eq),) * 2)
    count, labels = connected_components(graph, directed=False)
    return labels, count


def stable_poses(points: npt.ArrayLike, com: npt.ArrayLike) -> list[StablePose]:
    """Stable rest poses of a rigid body with vertices `points` (n, 3) and centre of mass `com`.

    Returns the poses sorted by probability, most probable first (ties keep facet order).
    Raises ValueError when the points span no volume or `com` is not inside their hull.
    """
    raw = np.asarray(points, dtype=float)  # (n, 3)
    # Work about the centre of mass (the origin from here on): plane offsets then do not
    # grow with the object's distance from the origin.
    pts = raw - np.asarray(com, dtype=float)
    hull = ConvexHull(pts)
    tris = pts[hull.simplices]  # (t, 3, 3)
    normal, offset = hull.equations[:, :3], hull.equations[:, 3]  # n.x + offset <= 0 inside
    if np.any(offset > 0.0):
        raise ValueError("the centre of mass is outside the convex hull")
    # Coordinates read from float32 files are off by ~1e-7 of their magnitude, which may
    # exceed the object's size when it sits far from the origin.
    scale = max(float(np.max(np.ptp(raw, axis=0))), float(np.max(np.abs(raw))))
    labels, n_facets = _merge_coplanar(hull, 1e-6 * scale)

    prob = np.bincount(labels, _solid_angles(tris, np.zeros(3)), n_facets) / (4.0 * np.pi)
    area = np.linalg.norm(np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]), axis=1)
    normals = np.zeros((n_facets, 3))
    np.add.at(normals, labels, area[:, None] * normal)
    normals /= np.linalg.norm(normals, axis=1)[:, None]
    height = np.zeros(n_facets)  # how high the centre of mass is above each facet
    np.maximum.at(height, labels, -offset)
    centroid = np.zeros((n_facets, 3))
    np.add.at(centroid, labels, area[:, None] * tris.mean(axis=1))
    centroid /= np.bincount(labels, area, n_facets)[:, None]
    # The centre of mass projected onto each triangle's plane; a facet is stable when the
    # projection lies in any of its triangles.
    proj = -offset[:, None] * normal  # (t, 3)
    inside = np.all(points_to_barycentric(tris, proj) >= -1e-9, axis=1)
    stable = np.bincount(labels, inside.astype(float), n_facets) > 0

    # An unstable facet topples across the boundary edge whose wedge (seen from the facet's
    # centroid) holds the projected centre of mass; the best-scoring edge when rounding
    # leaves the ray on a corner.
    successor = np.arange(n_facets)
    score = np.full(n_facets, -np.inf)
    for t in np.flatnonzero(~stable[labels]):
        f = labels[t]
        ray, n = proj[t] - centroid[f], normals[f]
        for j in range(3):
            nb = hull.neighbors[t, j]
            if labels[nb] == f:
                continue  # an inner edge of the facet
            e1 = pts[hull.simplices[t, (j + 1) % 3]] - centroid[f]
            e2 = pts[hull.simplices[t, (j + 2) % 3]] - centroid[f]
            if np.cross(e1, e2) @ n < 0.0:
                e1, e2 = e2, e1
            s = min(np.cross(e1, ray) @ n, np.cross(ray, e2) @ n)
            if s > score[f]:
                score[f], successor[f] = s, labels[nb]

    final = np.zeros(n_facets)
    for f in range(n_facets):
        g, seen = f, {f}
        while successor[g] != g and successor[g] not in seen:
            g = successor[g]
            seen.add(g)
        # A cycle cannot lower the centre of mass forever; rest on its lowest facet.
        if successor[g] != g:
            g = min(seen, key=lambda k: height[k])
        final[g] += prob[f]
    order = [f for f in np.argsort(-final, kind="stable") if final[f] > 0.0]
    return [StablePose(normal=normals[f].copy(), probability=float(final[f])) for f in order]
