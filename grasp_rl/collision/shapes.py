"""MuJoCo collision geoms as python-fcl shapes, and their support functions.

`HandGeoms` reads the collision geoms of a body subtree of a compiled `mujoco.MjModel` (geoms
with ``contype | conaffinity != 0``) once: one fcl shape per geom (box, sphere, capsule,
cylinder, ellipsoid as fcl primitives; a mesh as the fcl convex hull of its vertices, which is
what MuJoCo collides); `ObjectParts` does the same for an object's convex parts.
`PlacedGeoms` freezes the hand geoms in one frame and evaluates their support functions, which
give exact axis-aligned bounds and the exact clearance above a plane (the table) for many poses
at once, without any fcl call.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import fcl
import mujoco
import numpy as np
import trimesh

_BOX = int(mujoco.mjtGeom.mjGEOM_BOX)
_SPHERE = int(mujoco.mjtGeom.mjGEOM_SPHERE)
_CAPSULE = int(mujoco.mjtGeom.mjGEOM_CAPSULE)
_CYLINDER = int(mujoco.mjtGeom.mjGEOM_CYLINDER)
_ELLIPSOID = int(mujoco.mjtGeom.mjGEOM_ELLIPSOID)
_MESH = int(mujoco.mjtGeom.mjGEOM_MESH)
_SUPPORTED = (_BOX, _SPHERE, _CAPSULE, _CYLINDER, _ELLIPSOID, _MESH)


def convex_shape(vertices: np.ndarray) -> tuple[fcl.Convex, np.ndarray]:
    """fcl convex hull of a point set (n, 3); also returns the hull's vertices (m, 3)."""
    hull = trimesh.convex.convex_hull(np.asarray(vertices, dtype=float))
    faces = np.hstack([np.full((len(hull.faces), 1), 3), hull.faces]).ravel()
    verts = np.ascontiguousarray(hull.vertices, dtype=float)
    return fcl.Convex(verts, len(hull.faces), faces), verts


class ObjectParts:
    """An object's convex parts as fcl convex hulls (built once), moved together into the
    frame of the hand for each query."""

    def __init__(self, parts: Sequence[trimesh.Trimesh]) -> None:
        hulls = [convex_shape(part.vertices) for part in parts]
        self.objects = [fcl.CollisionObject(shape, fcl.Transform()) for shape, _ in hulls]
        lo = np.array([v.min(axis=0) for _, v in hulls])  # (P, 3)
        hi = np.array([v.max(axis=0) for _, v in hulls])
        self.centres = 0.5 * (lo + hi)  # (P, 3) object-frame bounding boxes
        self.halves = 0.5 * (hi - lo)  # (P, 3)
        self.manager = fcl.DynamicAABBTreeCollisionManager()
        self.manager.registerObjects(self.objects)
        self.manager.setup()

    def __len__(self) -> int:
        return len(self.objects)

    def place(self, pose: np.ndarray, which: Iterable[int] | None = None) -> None:
        """Put the parts (`which`, default all) where the object is seen from a hand frame at
        `pose` (4, 4) in the object frame, i.e. at pose^-1."""
        rot_t = pose[:3, :3].T
        transform = fcl.Transform(rot_t, -rot_t @ pose[:3, 3])
        for p in range(len(self.objects)) if which is None else which:
            self.objects[p].setTransform(transform)

    def box_gaps(
        self, pose: np.ndarray, lo: np.ndarray, hi: np.ndarray, which: np.ndarray | None = None
    ) -> np.ndarray:
        """(P, G) gap between each part's (or the parts `which`'s) bounding box, seen as an
        axis-aligned box in the hand frame at `pose`, and boxes `lo`, `hi` (G, 3) in that
        frame: a lower bound on the distance between anything inside them."""
        rot = pose[:3, :3]
        centres, halves = (
            (self.centres, self.halves)
            if which is None
            else (self.centres[which], self.halves[which])
        )
        centres = ((centres - pose[:3, 3]) @ rot)[:, None, :]  # (P, 1, 3)
        halves = (halves @ np.abs(rot))[:, None, :]  # (P, 1, 3)
        gap = np.maximum(np.maximum(lo - centres, centres - hi) - halves, 0.0)  # (P, G, 3)
        return np.sqrt((gap * gap).sum(axis=-1))


def subtree_bodies(model: mujoco.MjModel, root: int) -> np.ndarray:
    """(nbody,) bool: bodies in the subtree rooted at body `root` (itself included)."""
    inside = np.zeros(model.nbody, dtype=bool)
    inside[root] = True
    for body in range(root + 1, model.nbody):  # MuJoCo orders parents before children
        inside[body] = inside[model.body_parentid[body]]
    return inside


@dataclass(frozen=True, eq=False)
class HandGeoms:
    """The collision geoms of one body subtree, with their fcl shapes built once."""

    geom_ids: np.ndarray
    """(G,) MuJoCo geom ids."""
    body_names: tuple[str, ...]
    """(G,) name of the body each geom belongs to."""
    types: np.ndarray
    """(G,) mjtGeom type codes."""
    sizes: np.ndarray
    """(G, 3) MuJoCo geom sizes (half-lengths, radii)."""
    shapes: tuple[fcl.CollisionGeometry, ...]
    """(G,) fcl shapes in each geom's own frame."""
    mesh_vertices: dict[int, np.ndarray]
    """Geom index -> (m, 3) hull vertices in the geom frame, for mesh geoms."""

    @classmethod
    def from_model(cls, model: mujoco.MjModel, root_body: int) -> HandGeoms:
        """Collect and convert the collision geoms of the subtree of `root_body`."""
        inside = subtree_bodies(model, root_body)
        ids = [
            g
            for g in range(model.ngeom)
            if inside[model.geom_bodyid[g]]
            and (model.geom_contype[g] | model.geom_conaffinity[g]) != 0
        ]
        if not ids:
            raise ValueError(f"body {model.body(root_body).name!r} has no collision geoms")
        shapes, meshes = [], {}
        for i, g in enumerate(ids):
            kind, size = int(model.geom_type[g]), model.geom_size[g]
            if kind == _BOX:
                shapes.append(fcl.Box(*(2.0 * size)))
            elif kind == _SPHERE:
                shapes.append(fcl.Sphere(size[0]))
            elif kind == _CAPSULE:  # both along the geom's z axis, centred, like MuJoCo
                shapes.append(fcl.Capsule(size[0], 2.0 * size[1]))
            elif kind == _CYLINDER:
                shapes.append(fcl.Cylinder(size[0], 2.0 * size[1]))
            elif kind == _ELLIPSOID:
                shapes.append(fcl.Ellipsoid(*size))
            elif kind == _MESH:
                mesh = model.geom_dataid[g]
                start, count = model.mesh_vertadr[mesh], model.mesh_vertnum[mesh]
                shape, verts = convex_shape(model.mesh_vert[start : start + count])
                shapes.append(shape)
                meshes[i] = verts
            else:
                name = model.geom(g).name or f"#{g}"
                raise ValueError(f"geom {name}: type {mujoco.mjtGeom(kind).name} not supported")
        return cls(
            geom_ids=np.asarray(ids),
            body_names=tuple(model.body(model.geom_bodyid[g]).name for g in ids),
            types=model.geom_type[ids].astype(int),
            sizes=model.geom_size[ids].astype(float),
            shapes=tuple(shapes),
            mesh_vertices=meshes,
        )

    def __len__(self) -> int:
        return len(self.geom_ids)

    @property
    def radii(self) -> np.ndarray:
        """(G,) radius of a ball about each geom's origin that holds the geom."""
        r, h = self.sizes[:, 0], self.sizes[:, 1]
        t = self.types
        out = np.select(
            [t == _BOX, t == _SPHERE, t == _CAPSULE, t == _CYLINDER],
            [np.linalg.norm(self.sizes, axis=1), r, r + h, np.hypot(r, h)],
            default=self.sizes.max(axis=1),  # ellipsoid
        )
        for i, verts in self.mesh_vertices.items():
            out[i] = np.linalg.norm(verts, axis=1).max()
        return out

    def place(self, transforms: np.ndarray) -> PlacedGeoms:
        """The geoms rigidly placed at `transforms` (G, 4, 4) in some frame (the palm's)."""
        return PlacedGeoms.build(self, np.asarray(transforms, dtype=float))


def _support_weights(kind: int, size: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(w2, w1), each (3,): the support function of a centred primitive in its own frame is
    h(u) = |w2 * u|_2 + |w1 * u|_1 (box: half sizes in w1; sphere, ellipsoid: radii in w2;
    capsule: radius in w2, half length on z in w1; cylinder: radius on x, y in w2, ditto)."""
    r, h = size[0], size[1]
    zero = np.zeros(3)
    if kind == _BOX:
        return zero, size.copy()
    if kind == _SPHERE:
        return np.full(3, r), zero
    if kind == _ELLIPSOID:
        return size.copy(), zero
    if kind == _CAPSULE:
        return np.full(3, r), np.array([0.0, 0.0, h])
    return np.array([r, r, 0.0]), np.array([0.0, 0.0, h])  # cylinder


@dataclass(frozen=True, eq=False)
class PlacedGeoms:
    """Hand geoms frozen in one frame, with what the support-function queries need.

    The height of geom g's lowest point along a unit direction w (frame coordinates) is
    c_g . w - |A2_g w|_2 - |A1_g w|_1 for a primitive (A = diag(weights) R_g^T) and the
    smallest v . w over its hull vertices v for a mesh. All of these are rows of one matrix
    (`rows`), so a batch of directions costs a single matrix product.
    """

    transforms: np.ndarray  # (G, 4, 4)
    prim: np.ndarray  # (Gp,) indices of the primitive geoms
    rows: np.ndarray  # (7 Gp + N, 3): centres (Gp), A2 (3 Gp), A1 (3 Gp), mesh points (N)
    owners: np.ndarray  # (N,) geom index of each mesh point
    lo: np.ndarray  # (G, 3) axis-aligned bounds in the frame
    hi: np.ndarray  # (G, 3)

    @classmethod
    def build(cls, geoms: HandGeoms, transforms: np.ndarray) -> PlacedGeoms:
        rot, pos = transforms[:, :3, :3], transforms[:, :3, 3]
        prim = np.array([i for i in range(len(geoms)) if i not in geoms.mesh_vertices], dtype=int)
        weights = [_support_weights(int(geoms.types[i]), geoms.sizes[i]) for i in prim]
        w2 = np.array([w[0] for w in weights]).reshape(-1, 3)
        w1 = np.array([w[1] for w in weights]).reshape(-1, 3)
        rot_t = np.swapaxes(rot[prim], 1, 2)  # (Gp, 3, 3)
        a2, a1 = w2[:, :, None] * rot_t, w1[:, :, None] * rot_t
        meshes = sorted(geoms.mesh_vertices)
        points = [geoms.mesh_vertices[i] @ rot[i].T + pos[i] for i in meshes]
        lo, hi = np.empty((len(geoms), 3)), np.empty((len(geoms), 3))
        # Extent along axis e_j: |A2 e_j|_2 + |A1 e_j|_1, i.e. column norms.
        extent = np.linalg.norm(a2, axis=1) + np.abs(a1).sum(axis=1)  # (Gp, 3)
        lo[prim], hi[prim] = pos[prim] - extent, pos[prim] + extent
        for i, p in zip(meshes, points, strict=True):
            lo[i], hi[i] = p.min(axis=0), p.max(axis=0)
        rows = [pos[prim], a2.reshape(-1, 3), a1.reshape(-1, 3), *points]
        owners = [np.full(len(p), i) for i, p in zip(meshes, points, strict=True)]
        return cls(
            transforms=transforms,
            prim=prim,
            rows=np.ascontiguousarray(np.concatenate(rows)),
            owners=np.concatenate(owners) if owners else np.empty(0, dtype=int),
            lo=lo,
            hi=hi,
        )

    def lowest(self, up: np.ndarray) -> np.ndarray:
        """(K,) smallest height over all geoms along unit directions `up` (K, 3)."""
        values = up @ self.rows.T  # (K, 7 Gp + N)
        low = self._primitive_heights(values).min(axis=1, initial=np.inf)
        if len(self.owners):
            low = np.minimum(low, values[:, 7 * len(self.prim) :].min(axis=1))
        return low

    def heights(self, up: np.ndarray) -> np.ndarray:
        """(K, G) height of each geom's lowest point along unit directions `up` (K, 3)."""
        values = up @ self.rows.T
        out = np.full((len(up), len(self.transforms)), np.inf)
        out[:, self.prim] = self._primitive_heights(values)
        points = values[:, 7 * len(self.prim) :]
        for i in np.unique(self.owners):
            out[:, i] = points[:, self.owners == i].min(axis=1)
        return out

    def _primitive_heights(self, values: np.ndarray) -> np.ndarray:
        n = len(self.prim)  # (K, Gp): c . w - |A2 w| - |A1 w|_1
        v2 = values[:, n : 4 * n].reshape(len(values), n, 3)
        v1 = values[:, 4 * n : 7 * n].reshape(len(values), n, 3)
        return values[:, :n] - np.sqrt((v2 * v2).sum(axis=-1)) - np.abs(v1).sum(axis=-1)
