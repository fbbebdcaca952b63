"""What the recordings draw, as plain arrays and trimesh meshes (no Rerun here).

`HandGeometry` turns the hand's collision geoms in the compiled MuJoCo model (boxes, capsules,
cylinders, spheres, ellipsoids, meshes) into triangle meshes in each geom's own frame, and
poses them with MuJoCo's forward kinematics (`grasp_rl.collision.kinematics.HandKinematics`):
the open hand at a spread, or the closed hand at measured joint angles. `cone_strips` and
`normal_arrows` draw a grasp's contacts; `table_mesh` the table top.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass, field

import mujoco
import numpy as np
import numpy.typing as npt
import trimesh

from grasp_rl import hand
from grasp_rl.collision.kinematics import HandKinematics
from grasp_rl.collision.shapes import HandGeoms
from grasp_rl.graspset import JOINT_NAMES
from grasp_rl.gws import cone_edges

_SECTIONS = 24  # segments round a cylinder or capsule


def geom_mesh(
    kind: int, size: npt.ArrayLike, vertices: np.ndarray | None = None
) -> trimesh.Trimesh:
    """Triangle mesh of one MuJoCo geom in its own frame (centred; capsule and cylinder along
    z with half length size[1], as MuJoCo has them). `vertices` (m, 3): a mesh geom's hull."""
    size = np.asarray(size, dtype=float)
    if kind == mujoco.mjtGeom.mjGEOM_BOX:
        return trimesh.creation.box(extents=2.0 * size)
    if kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
        return trimesh.creation.capsule(height=2.0 * size[1], radius=size[0], count=[_SECTIONS] * 2)
    if kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
        return trimesh.creation.cylinder(radius=size[0], height=2.0 * size[1], sections=_SECTIONS)
    if kind == mujoco.mjtGeom.mjGEOM_SPHERE:
        return trimesh.creation.icosphere(subdivisions=2, radius=size[0])
    if kind == mujoco.mjtGeom.mjGEOM_ELLIPSOID:
        mesh = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
        mesh.apply_scale(size)
        return mesh
    if kind == mujoco.mjtGeom.mjGEOM_MESH and vertices is not None:
        return trimesh.convex.convex_hull(vertices)  # what MuJoCo collides
    raise ValueError(f"geom type {mujoco.mjtGeom(kind).name} has no mesh here")


@dataclass(frozen=True, eq=False)
class HandGeometry:
    """The hand's collision geoms as meshes, and where they sit in the palm frame."""

    names: tuple[str, ...]
    """(G,) one entity-safe name per geom (the geom's name, else body and index)."""
    meshes: tuple[trimesh.Trimesh, ...]
    """(G,) each geom's triangle mesh in its own frame."""
    kinematics: HandKinematics
    _open: dict[float, np.ndarray] = field(default_factory=dict, repr=False)

    @classmethod
    def from_model(cls, model: mujoco.MjModel) -> HandGeometry:
        """The collision geoms of the palm subtree of a compiled model holding the hand."""
        geoms = HandGeoms.from_model(model, model.body(hand.PALM_BODY).id)
        names, meshes = [], []
        for i, g in enumerate(geoms.geom_ids):
            raw = model.geom(int(g)).name or f"{geoms.body_names[i]}_geom{i}"
            name = re.sub(r"[^A-Za-z0-9_]", "_", raw)
            names.append(name if name not in names else f"{name}_{i}")
            meshes.append(
                geom_mesh(int(geoms.types[i]), geoms.sizes[i], geoms.mesh_vertices.get(i))
            )
        kinematics = HandKinematics(
            model,
            geoms.geom_ids,
            palm_body=hand.PALM_BODY,
            palm_site=hand.PALM_SITE,
            spread_joints=hand.SPREAD_JOINTS,
        )
        return cls(tuple(names), tuple(meshes), kinematics)

    @classmethod
    def barrett(cls) -> HandGeometry:
        """The project's Barrett-like hand (`grasp_rl.hand`)."""
        return cls.from_model(hand.get_spec().compile())

    def __len__(self) -> int:
        return len(self.names)

    def open(self, spread: float) -> np.ndarray:
        """(G, 4, 4) geom frames in the palm frame: fingers straight at `spread` (radians).
        Kept per spread value: a search visits a few spread levels many times."""
        known = self._open.get(spread)
        if known is None:
            known = self.kinematics.geom_transforms(spread)
            if len(self._open) < 1024:
                self._open[spread] = known
        return known.copy()

    def closed(self, spread: float, joints: Mapping[str, float] | npt.ArrayLike) -> np.ndarray:
        """(G, 4, 4) geom frames with the finger joints at `joints`: a mapping by joint name
        (`GraspOutcome.joint_positions`) or an (8,) array in `JOINT_NAMES` order
        (`Grasp.joint_positions`). NaN or missing joints stay open."""
        if not isinstance(joints, Mapping):
            values = np.asarray(joints, dtype=float).reshape(-1)
            if values.shape != (len(JOINT_NAMES),):
                raise ValueError(
                    f"joints must have shape ({len(JOINT_NAMES)},), got {values.shape}"
                )
            joints = dict(zip(JOINT_NAMES, values.tolist(), strict=True))
        known = {k: float(v) for k, v in joints.items() if np.isfinite(v)}
        spread = self.kinematics.check_spread(spread)
        return self.kinematics.geom_transforms(spread, known)


def table_mesh(half_size: float = 0.25, thickness: float = 0.02) -> trimesh.Trimesh:
    """The table top: a slab whose upper face is z = 0 of the object frame."""
    slab = trimesh.creation.box(extents=[2.0 * half_size, 2.0 * half_size, thickness])
    slab.apply_translation([0.0, 0.0, -0.5 * thickness])
    return slab


def normal_arrows(
    points: npt.ArrayLike, normals: npt.ArrayLike, length: float = 0.03
) -> tuple[np.ndarray, np.ndarray]:
    """Arrows that end at each contact point (k, 3) along its inward unit normal (k, 3):
    (origins (k, 3), vectors (k, 3)), drawn outside the object."""
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    n = np.asarray(normals, dtype=float).reshape(-1, 3)
    vectors = length * n
    return p - vectors, vectors


def cone_strips(
    points: npt.ArrayLike,
    normals: npt.ArrayLike,
    mu: float,
    *,
    edges: int = 8,
    length: float = 0.025,
) -> np.ndarray:
    """Line strips of the linearised friction cones (the GWS's own edges, `gws.cone_edges`),
    mirrored outside the object: per contact one strip from the apex out along each edge and
    back, then the rim through the edge ends. (k, 3 * edges + 1, 3), one strip per contact
    (all contacts of many grasps in one call: the strips are computed together)."""
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    if len(p) == 0:
        return np.zeros((0, 3 * edges + 1, 3))
    e = cone_edges(normals, mu, edges)  # (k, m, 3), unit normal component
    rim = p[:, None, :] - length * e / np.linalg.norm(e, axis=2, keepdims=True)  # (k, m, 3)
    apex = np.broadcast_to(p[:, None, :], rim.shape)
    spokes = np.stack([apex, rim], axis=2).reshape(len(p), 2 * edges, 3)
    return np.concatenate([spokes, rim, rim[:, :1]], axis=1)
