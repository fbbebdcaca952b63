"""Putting a mesh into the object frame: resting on the table (z = 0), z up, the origin at the
centre of the face it rests on (docs/design.md, Conventions).

"The face it rests on" is the support polygon: the convex hull of the vertices that touch the
table. Its centre is the polygon's area centroid (the point, or the segment's midpoint, when
the object touches the table at one point or along one edge).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import trimesh
from scipy.spatial import ConvexHull, QhullError
from trimesh.bounds import oriented_bounds_2D
from trimesh.geometry import align_vectors
from trimesh.transformations import rotation_matrix

from grasp_rl.objects.stable_pose import stable_poses

_CONTACT_TOL = 1e-5
"""Vertices within this fraction of the mesh's size above its lowest point touch the table."""


def support_polygon(vertices: npt.ArrayLike) -> np.ndarray:
    """(k, 2) corners, counter-clockwise, of the hull of the lowest vertices (n, 3), in xy.

    k is 1 for a point contact and 2 for an edge contact.
    """
    v = np.asarray(vertices, dtype=float)
    tol = _CONTACT_TOL * max(float(np.max(np.ptp(v, axis=0))), 1e-12)
    low = v[v[:, 2] <= v[:, 2].min() + tol, :2]
    try:
        return low[ConvexHull(low).vertices]
    except (QhullError, ValueError):
        # Fewer than three points, or all on one line: keep the two extremes.
        if len(low) == 1:
            return low
        d = low - low.mean(axis=0)
        axis = np.linalg.svd(d, full_matrices=False)[2][0]
        s = d @ axis
        ends = low[[np.argmin(s), np.argmax(s)]]
        return ends if np.ptp(s) > tol else low[:1]


def polygon_centre(polygon: npt.ArrayLike) -> np.ndarray:
    """(2,) area centroid of a counter-clockwise polygon (k, 2); the mean for k < 3."""
    p = np.asarray(polygon, dtype=float)
    if len(p) < 3:
        return p.mean(axis=0)
    q = np.roll(p, -1, axis=0)
    cross = p[:, 0] * q[:, 1] - q[:, 0] * p[:, 1]
    return ((p + q) * cross[:, None]).sum(axis=0) / (3.0 * cross.sum())


def support_margin(polygon: npt.ArrayLike, point: npt.ArrayLike) -> float:
    """Distance from `point` (2,) to the edge of a convex polygon (k, 2), counter-clockwise.

    Positive inside (the centre of mass must be this far from tipping), zero or negative
    outside; for a point or segment support, minus the distance to it.
    """
    p = np.asarray(polygon, dtype=float)
    x = np.asarray(point, dtype=float)
    if len(p) < 3:
        a, b = p[0], p[-1]
        ab = b - a
        t = 0.0 if not ab.any() else float(np.clip((x - a) @ ab / (ab @ ab), 0.0, 1.0))
        return -float(np.linalg.norm(x - (a + t * ab)))
    edge = np.roll(p, -1, axis=0) - p
    inward = np.column_stack([-edge[:, 1], edge[:, 0]]) / np.linalg.norm(edge, axis=1)[:, None]
    return float(np.min(np.einsum("ij,ij->i", x - p, inward)))


def drop_to_table(mesh: trimesh.Trimesh) -> tuple[trimesh.Trimesh, np.ndarray]:
    """Translate `mesh` so that its lowest point is at z = 0 and its support polygon's centre
    at x = y = 0; returns the moved copy and the (4, 4) transform applied."""
    v = mesh.vertices
    centre = polygon_centre(support_polygon(v))
    transform = np.eye(4)
    transform[:3, 3] = [-centre[0], -centre[1], -v[:, 2].min()]
    return mesh.copy().apply_transform(transform), transform


def canonical_yaw(vertices: npt.ArrayLike) -> np.ndarray:
    """(4, 4) rotation about z that aligns the smallest rectangle around the top view of
    `vertices` (n, 3) with x and y, its long side along x, by the smallest such turn."""
    transform, rect = oriented_bounds_2D(np.asarray(vertices, dtype=float)[:, :2])
    angle = np.arctan2(transform[1, 0], transform[0, 0])
    if rect[1] > rect[0] * (1.0 + 1e-9):
        angle += 0.5 * np.pi
    angle = (angle + 0.5 * np.pi) % np.pi - 0.5 * np.pi  # (-90, 90] degrees: same rectangle
    return rotation_matrix(angle, [0.0, 0.0, 1.0])


def rest_on_table(
    mesh: trimesh.Trimesh,
    com: npt.ArrayLike | None = None,
    *,
    keep_orientation: bool = True,
) -> tuple[trimesh.Trimesh, np.ndarray]:
    """Place `mesh` in the object frame; returns the placed copy and the (4, 4) transform.

    With `keep_orientation` the mesh is only translated (see `drop_to_table`). Otherwise it
    rests on its most probable quasi-static pose (`stable_poses`, centre of mass `com` (3,),
    the mesh's own uniform-density centre of mass if None): if that is the pose it is given
    in, it is only translated; else it is tilted onto the supporting facet and turned about z
    by `canonical_yaw`, so that a box comes out with its sides along x and y.
    """
    if keep_orientation:
        return drop_to_table(mesh)
    c = mesh.center_mass if com is None else np.asarray(com, dtype=float)
    best = stable_poses(mesh.vertices, c)[0]
    rotation = np.eye(4)
    if not np.allclose(best.normal, [0.0, 0.0, -1.0], atol=1e-9):
        tilt = align_vectors(best.normal, [0.0, 0.0, -1.0])
        tilted = trimesh.transform_points(mesh.vertices, tilt)
        rotation = canonical_yaw(tilted) @ tilt
    turned = mesh.copy().apply_transform(rotation)
    placed, shift = drop_to_table(turned)
    return placed, shift @ rotation
