"""Convex hulls as closed, outward-wound meshes, straight from Qhull.

`trimesh.Trimesh.convex_hull` repairs the winding through networkx when floating point
leaves a face backwards, and fails on flat input that way; here every face is oriented by
Qhull's own outward plane normal, so the hull is always consistently wound.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import trimesh
from scipy.spatial import ConvexHull, QhullError

__all__ = ["QhullError", "convex_hull", "hull_volume"]


def convex_hull(points: npt.ArrayLike) -> trimesh.Trimesh:
    """The convex hull of `points` (n, 3) as a watertight mesh with outward normals.

    Raises QhullError when the points are flat (coplanar) or fewer than four.
    """
    pts = np.asarray(points, dtype=float)
    hull = ConvexHull(pts)
    faces = hull.simplices.copy()  # (t, 3), arbitrary winding
    tri = pts[faces]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    backwards = np.einsum("ij,ij->i", cross, hull.equations[:, :3]) < 0.0
    faces[backwards] = faces[backwards][:, ::-1]
    used, inverse = np.unique(faces, return_inverse=True)
    return trimesh.Trimesh(pts[used], inverse.reshape(-1, 3), process=False)


def hull_volume(points: npt.ArrayLike) -> float:
    """Volume of the convex hull of `points` (n, 3); 0 for flat or too few points."""
    try:
        return float(ConvexHull(np.asarray(points, dtype=float)).volume)
    except (QhullError, ValueError):
        return 0.0
