"""The object a grasp file describes, rebuilt for simulation: `verification_object`.

A grasp file records its object as a mesh beside the file (already in the object frame,
scaled by the file's `scale`) plus mass, centre of mass and friction. For a built-in
(``source`` = ``builtin:NAME``) whose shipped mesh is the mesh beside the file (possibly
uniformly scaled), the built-in is loaded instead: it brings its shipped convex parts, so the
object is the very one the search used and grasps re-simulate bit for bit. Otherwise the mesh
beside the file is taken as it lies (it is never moved, so the grasp transforms keep their
meaning), with uniform-density inertia for the file's mass and convex parts from
`grasp_rl.objects.convex_parts` (CoACD, cached on disk).

Closing a hand is sensitive to round-off: a mesh that differs from the search's by 1e-13 m
(the OBJ beside a file keeps 12 decimals) can change a grasp's contacts. Grasps on a user
mesh therefore re-simulate close to, not exactly, their stored ε.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import trimesh

from grasp_rl.core.errors import GraspRLError
from grasp_rl.graspset import GraspSet, GraspSetError
from grasp_rl.objects import (
    DEFAULT_FRICTION,
    builtin_names,
    convex_parts,
    drop_to_table,
    load_object,
    mass_properties,
)
from grasp_rl.objects.model import GraspObject

BUILTIN_PREFIX = "builtin:"
FRAME_ATOL = 1e-6
"""Metres: how far the mesh beside a file may lie from the object frame (or from a built-in)."""


def _finite(value: float) -> float | None:
    return None if math.isnan(value) else float(value)


def _same_shape(a: GraspObject, bounds: np.ndarray) -> bool:
    return bool(np.allclose(a.mesh.bounds, bounds, rtol=0.0, atol=FRAME_ATOL))


def _builtin(
    name: str, bounds: np.ndarray, mass: float | None, friction: float | None
) -> GraspObject | None:
    obj = load_object(name, mass=mass, friction=friction)
    if _same_shape(obj, bounds):
        return obj
    # A built-in loaded with a scale: the extents tell it (the frame's origin is fixed).
    ratio = (bounds[1] - bounds[0]) / np.asarray(obj.extents)
    if np.ptp(ratio) <= 1e-9 * ratio.mean():
        scaled = load_object(name, scale=float(ratio.mean()), mass=mass, friction=friction)
        if _same_shape(scaled, bounds):
            return scaled
    return None


def verification_object(grasp_set: GraspSet) -> GraspObject:
    """The `GraspObject` the grasps of `grasp_set` (loaded from a file) refer to.

    Raises GraspSetError when the mesh is not recorded, missing or unreadable, or does not lie
    in this project's object frame (resting on z = 0, its bottom face centred on the origin).
    """
    where = f"{grasp_set.path}: " if grasp_set.path is not None else ""
    mesh_path = grasp_set.mesh_path()
    if not mesh_path.is_file():
        raise GraspSetError(
            f"{where}object mesh {mesh_path} is missing (it must lie beside the grasp file)"
        )
    mesh = grasp_set.load_mesh()
    bounds = np.asarray(mesh.bounds, dtype=float)  # (2, 3)
    mass, friction = _finite(grasp_set.mass), _finite(grasp_set.friction)

    obj = None
    name = grasp_set.source.removeprefix(BUILTIN_PREFIX)
    if grasp_set.source.startswith(BUILTIN_PREFIX) and name in builtin_names():
        obj = _builtin(name, bounds, mass, friction)
    if obj is None:
        try:
            obj = _from_mesh(grasp_set, mesh, mass, friction)
        except GraspRLError as error:
            raise GraspSetError(f"{where}cannot use object mesh {mesh_path}: {error}") from error
    com = grasp_set.com if np.all(np.isfinite(grasp_set.com)) else obj.com
    return dataclasses.replace(
        obj,
        name=grasp_set.name,
        com=np.array(com, dtype=float),
        source=grasp_set.source or obj.source,
    )


def _from_mesh(
    grasp_set: GraspSet, mesh: trimesh.Trimesh, mass: float | None, friction: float | None
) -> GraspObject:
    _, shift = drop_to_table(mesh)  # the move that would put it into the object frame
    if np.max(np.abs(shift[:3, 3])) > FRAME_ATOL:
        raise GraspSetError(
            "it is not in the object frame (it must rest on z = 0 with its bottom face "
            f"centred on the origin; it is {(np.round(-shift[:3, 3], 4) + 0.0).tolist()} m off)"
        )
    props = mass_properties(mesh, mass=mass)
    return GraspObject(
        name=grasp_set.name,
        mesh=mesh,
        convex_parts=convex_parts(mesh),
        mass=props.mass,
        com=props.com,
        inertia=props.inertia,
        friction=DEFAULT_FRICTION if friction is None else friction,
        source=grasp_set.source,
        scale=grasp_set.scale,
    )
