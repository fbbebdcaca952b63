"""GraspIt!'s contact energy, without physics: how far the open hand's contact points are from
lying on the object with their normals facing it.

Per contact point: the distance to the object in millimetres (GraspIt!'s unit, which its
annealing schedule is tuned to) plus ``misalignment_weight`` (GraspIt!: 100 / 2 = 50) times
1 - cos of the angle between the point's normal and the direction to the nearest object point
(on the surface: the inward surface normal there); the energy is the mean over the points
(GraspIt!'s ContactEnergy). A hand whose points lie on the surface with aligned normals has
energy 0.

Contact points (`HandContacts`): the palm's centre and the middle of the inner face of every
finger link (proximal and distal, the face toward the inside of the hand), with the face's
normal: the pads of GraspIt!'s Barrett model, here from the collision geoms of the open hand at
a spread (MuJoCo's kinematics of `grasp_rl.hand`'s model, cached per spread).

Distances (`SurfaceDistance`): the nearest of dense surface samples names a face, whose plane
gives the distance (see the class).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import trimesh
from scipy.spatial import cKDTree

from grasp_rl import hand
from grasp_rl.collision.kinematics import HandKinematics

MM_PER_M = 1000.0
"""GraspIt! measures distances in millimetres; its schedule constants assume them."""
MISALIGNMENT_WEIGHT = 50.0
"""GraspIt!'s weight of 1 - cos (``d * 100.0 / 2.0`` in its ContactEnergy)."""
_ON_SURFACE = 1e-9
"""Metres: nearer than this a point is on the surface (its direction is the face normal)."""


class SurfaceDistance:
    """Distance and direction from points to a triangle mesh (object frame), for a handful of
    points thousands of times a second (one k-d tree query and a few array operations).

    The surface is covered by `samples` points drawn by area plus every face's centroid, in a
    k-d tree. A query point's nearest sample names a face; when the point's projection onto
    that face's plane falls inside the face, that projection is the answer (exact whenever the
    nearest sample lies on the nearest face), otherwise the sample itself (off by at most the
    samples' spacing: 20,000 samples leave ~1.2 mm at most on the mug, ~0.1 mm on average).
    """

    def __init__(self, mesh: trimesh.Trimesh, *, samples: int = 20_000) -> None:
        triangles = np.asarray(mesh.triangles, dtype=float)  # (F, 3, 3)
        if not len(triangles):
            raise ValueError("the mesh has no faces")
        self.face_normals = np.asarray(mesh.face_normals, dtype=float)  # (F, 3) outward
        areas = np.asarray(mesh.area_faces, dtype=float)
        rng = np.random.default_rng(0)  # fixed: the same object gives the same distances
        faces = rng.choice(len(areas), size=samples, p=areas / areas.sum())
        r1, r2 = rng.random((2, samples))
        s = np.sqrt(r1)[:, None]
        t = triangles[faces]
        spread = (1 - s) * t[:, 0] + s * (1 - r2[:, None]) * t[:, 1] + s * r2[:, None] * t[:, 2]
        self._samples = np.concatenate([triangles.mean(axis=1), spread])
        self._owners = np.concatenate([np.arange(len(areas)), faces])
        self._tree = cKDTree(self._samples)
        # Per face, in one row so that a query gathers once: a corner, the outward normal,
        # the two edges from the corner, and what turns a point into barycentrics.
        a = triangles[:, 0]
        e1, e2 = triangles[:, 1] - a, triangles[:, 2] - a
        d00, d01, d11 = (e1 * e1).sum(axis=1), (e1 * e2).sum(axis=1), (e2 * e2).sum(axis=1)
        with np.errstate(divide="ignore"):
            inv = 1.0 / (d00 * d11 - d01 * d01)  # inf for a degenerate face: never "inside"
        bary = np.stack([d11 * inv, -d01 * inv, d00 * inv], axis=1)
        self._faces = np.concatenate([a, self.face_normals, e1, e2, bary], axis=1)  # (F, 15)

    def query(self, points: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """(distances (K,), unit directions (K, 3)) from points (K, 3) toward the surface
        (on the surface: the inward face normal)."""
        p = np.asarray(points, dtype=float).reshape(-1, 3)
        _, idx = self._tree.query(p)
        face = self._faces[self._owners[idx]]
        a, n, e1, e2, k = face[:, 0:3], face[:, 3:6], face[:, 6:9], face[:, 9:12], face[:, 12:15]
        rel = p - a
        height = (rel * n).sum(axis=1)  # signed, + outside
        flat = rel - height[:, None] * n
        x, y = (flat * e1).sum(axis=1), (flat * e2).sum(axis=1)
        v, w = k[:, 0] * x + k[:, 1] * y, k[:, 1] * x + k[:, 2] * y
        inside = (v >= 0) & (w >= 0) & (v + w <= 1)
        to_sample = self._samples[idx] - p
        gap = np.sqrt((to_sample * to_sample).sum(axis=1))
        dist = np.where(inside, np.abs(height), gap)
        with np.errstate(invalid="ignore", divide="ignore"):
            toward = np.where(
                inside[:, None], -np.sign(height)[:, None] * n, to_sample / gap[:, None]
            )
        on = dist < _ON_SURFACE
        if on.any():
            toward[on] = -n[on]
        return dist, toward


def contact_energy(
    points: npt.ArrayLike,
    normals: npt.ArrayLike,
    surface: SurfaceDistance,
    misalignment_weight: float = MISALIGNMENT_WEIGHT,
) -> float:
    """GraspIt!'s contact energy (module docstring) of contact `points` (K, 3) with unit
    `normals` (K, 3) pointing out of the hand, in the object frame."""
    dist, toward = surface.query(points)
    n = np.asarray(normals, dtype=float).reshape(-1, 3)
    cos = (n * toward).sum(axis=1)
    return float(np.mean(MM_PER_M * dist + misalignment_weight * (1.0 - cos)))


FINGER_PADS: tuple[str, ...] = tuple(
    name for finger in hand.FINGERS for name in (f"{finger}_proximal", f"{finger}_distal")
)
"""The finger link geoms of the hand model whose inner face carries a contact point."""
PALM_GEOM = "palm_plate"


class HandContacts:
    """The open hand's contact points and normals in the palm frame, per spread."""

    def __init__(self) -> None:
        import mujoco

        model = hand.get_spec().compile()
        names = (PALM_GEOM, *FINGER_PADS)
        ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name) for name in names]
        if min(ids) < 0:
            missing = [n for n, i in zip(names, ids, strict=True) if i < 0]
            raise ValueError(f"the hand model lacks the geoms {missing}")
        size = model.geom_size[ids]  # (7, 3) half sizes of the boxes
        # The palm's face is its +z side; a finger link's inner face its -y side.
        self._local_points = np.zeros((len(ids), 3))
        self._local_normals = np.zeros((len(ids), 3))
        self._local_points[0, 2], self._local_normals[0, 2] = size[0, 2], 1.0
        self._local_points[1:, 1], self._local_normals[1:, 1] = -size[1:, 1], -1.0
        self._kinematics = HandKinematics(
            model,
            ids,
            palm_body=hand.PALM_BODY,
            palm_site=hand.PALM_SITE,
            spread_joints=hand.SPREAD_JOINTS,
        )
        self._cache: dict[float, tuple[np.ndarray, np.ndarray]] = {}
        self.names = names

    def __len__(self) -> int:
        return len(self.names)

    def in_palm(self, spread: float) -> tuple[np.ndarray, np.ndarray]:
        """(points (K, 3), normals (K, 3)) in the palm frame of the open hand at `spread`."""
        key = round(float(spread), 9)
        found = self._cache.get(key)
        if found is None:
            frames = self._kinematics.geom_transforms(key)  # (K, 4, 4)
            rot = frames[:, :3, :3]
            points = np.einsum("kij,kj->ki", rot, self._local_points) + frames[:, :3, 3]
            normals = np.einsum("kij,kj->ki", rot, self._local_normals)
            found = self._cache[key] = (points, normals)
        return found

    def at(self, pose: np.ndarray, spread: float) -> tuple[np.ndarray, np.ndarray]:
        """(points, normals) in the object frame with the palm at `pose` (4, 4)."""
        points, normals = self.in_palm(spread)
        rot = pose[:3, :3]
        return points @ rot.T + pose[:3, 3], normals @ rot.T
