"""`load_object`: the one entry point for built-in names and mesh files alike."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import trimesh

from grasp_rl.core.errors import ObjectLoadError
from grasp_rl.objects.builtins import builtin_info, builtin_names, load_builtin
from grasp_rl.objects.decompose import DecompositionParams, convex_parts
from grasp_rl.objects.hull import hull_volume
from grasp_rl.objects.mass import check_positive, mass_properties
from grasp_rl.objects.mesh_io import read_mesh
from grasp_rl.objects.model import GraspObject
from grasp_rl.objects.placement import rest_on_table, support_margin, support_polygon

DEFAULT_FRICTION = 0.8
"""Coulomb friction between the hand's rubber pads and an everyday object."""

_FLAT = 1e-6
"""A mesh whose hull holds less than this fraction of its bounding cube is flat."""


def _looks_like_name(x: str | os.PathLike) -> bool:
    s = os.fspath(x)
    return isinstance(x, str) and not Path(s).suffix and "/" not in s and os.sep not in s


def _check_solid(mesh: trimesh.Trimesh, path: Path) -> None:
    """ObjectLoadError unless the mesh spans a volume (judged by its hull, which exists for
    open meshes too)."""
    size = float(np.max(mesh.extents))
    if not size > 0.0 or hull_volume(mesh.vertices) < _FLAT * size**3:
        raise ObjectLoadError(
            f"{path} is flat or a single point (its convex hull has no volume); "
            "give a mesh of a solid object"
        )


def _describe(path: Path, mesh: trimesh.Trimesh, from_hull: bool) -> str:
    notes = []
    if mesh.metadata.get("holes_closed"):
        notes.append(f"{mesh.metadata['holes_closed']} hole(s) closed")
    if from_hull:
        notes.append("not watertight: mass and collision from its convex hull")
    return f"mesh {path.name}" + (f" ({'; '.join(notes)})" if notes else "")


def load_object(
    name_or_path: str | os.PathLike,
    *,
    scale: float = 1.0,
    mass: float | None = None,
    density: float | None = None,
    friction: float | None = None,
    keep_orientation: bool = False,
    decomposition: DecompositionParams | None = None,
) -> GraspObject:
    """Load a built-in object by name (see `builtin_names()`) or any mesh file by path.

    A mesh file (STL, OBJ, PLY, GLB/glTF, OFF; a scene's nodes are concatenated) is scaled by
    `scale` (its units times `scale` must be metres: 0.001 for a file in millimetres), turned
    onto its most probable quasi-static rest pose (`stable_poses`) unless `keep_orientation`,
    and moved into the object frame: lowest point at z = 0, the centre of the face it rests on
    at x = y = 0. Its mass is `mass`, or `density` times its volume, or `DEFAULT_DENSITY`
    (500 kg/m^3) times its volume: give one of the two at most; density is uniform.

    Meshes that are not watertight: simple holes are closed first (`mesh_io.close_holes`); a
    mesh that stays open encloses no volume, so its convex hull gives the volume, centre of
    mass, inertia and the one collision part, while its own surface stays the display and GWS
    mesh (`GraspObject.description` says so). Closed concave meshes are split into convex
    parts by CoACD and cached on disk (`grasp_rl.objects.decompose`, parameters
    `decomposition`).

    A built-in is scaled about its origin and keeps its shipped orientation and parts.
    `friction` (default: the built-in's, or 0.8) is the Coulomb coefficient against the hand.

    Raises ObjectLoadError for an unknown name, a missing, empty, unreadable, non-finite or
    flat mesh, a non-positive scale, mass, density or friction, or both mass and density; and
    with `keep_orientation` when the mesh as given would tip over.
    """
    scale = check_positive("scale", scale)
    mass = check_positive("mass", mass)
    density = check_positive("density", density)
    friction = check_positive("friction", friction)
    if mass is not None and density is not None:
        raise ObjectLoadError("give either mass or density, not both")

    if isinstance(name_or_path, str) and name_or_path in builtin_names():
        return load_builtin(
            name_or_path, scale=scale, mass=mass, density=density, friction=friction
        )
    if _looks_like_name(name_or_path) and not Path(name_or_path).exists():
        builtin_info(os.fspath(name_or_path))  # raises, listing the known names

    path = Path(name_or_path).expanduser().resolve()
    mesh = read_mesh(path)
    mesh.apply_scale(scale)
    _check_solid(mesh, path)
    com = mass_properties(mesh).com
    placed, _ = rest_on_table(mesh, com, keep_orientation=keep_orientation)
    props = mass_properties(placed, mass=mass, density=density)
    if keep_orientation and support_margin(support_polygon(placed.vertices), props.com[:2]) <= 0:
        raise ObjectLoadError(
            f"{path} would tip over as oriented (its centre of mass is outside the face it "
            "stands on); load it without keep_orientation to turn it onto a stable face"
        )
    return GraspObject(
        name=path.stem,
        mesh=placed,
        convex_parts=convex_parts(placed, decomposition),
        mass=props.mass,
        com=props.com,
        inertia=props.inertia,
        friction=DEFAULT_FRICTION if friction is None else friction,
        source=str(path),
        scale=scale,
        description=_describe(path, placed, props.from_hull),
    )
