"""`load_object`: the one entry point for built-in names and mesh files alike."""

from __future__ import annotations

import logging
import math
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

MAX_EXTENT = 1.0
"""Largest extent of an object, metres, loaded without ``any_size``: beyond it the object is
larger than anything the hand (a 20 cm span) can grasp, and far more often a mesh in the
wrong units (an 80 mm part read as 80 m), whose lattice would be too large to search."""
MIN_EXTENT = 0.005
"""Smallest largest-extent, metres, loaded without ``any_size``: below it the fingers
(1.4 cm thick) cannot hold the object, and a mesh in metres scaled as millimetres lands here."""

_UNITS = ((0.001, "millimetres"), (0.01, "centimetres"), (1.0, "metres"))
"""Scales a file's units are likely to need, with the units' names."""

log = logging.getLogger(__name__)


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


def _suggest_scale(raw_extent: float) -> str:
    """The hint of a refused size: the usual unit that brings a file whose largest raw extent
    (in its own units) is `raw_extent` nearest a hand-sized 10 cm within the limits."""
    fits = [(s, n) for s, n in _UNITS if MIN_EXTENT <= raw_extent * s <= MAX_EXTENT]
    if not fits:
        return "check its units"
    scale, name = min(fits, key=lambda u: abs(math.log(raw_extent * u[0] / 0.1)))
    return f"looks like {name}: use scale = {scale:g}"


def check_size(extent: float, scale: float, what: str) -> None:
    """ObjectLoadError when the largest extent (metres, after `scale`) of `what` lies outside
    `MIN_EXTENT` .. `MAX_EXTENT`, with the scale its units probably need."""
    if MIN_EXTENT <= extent <= MAX_EXTENT:
        return
    size = f"{extent:.4g} m" if extent >= 0.1 else f"{extent * 1000:.3g} mm"
    side = (
        f"larger than {MAX_EXTENT:g} m"
        if extent > MAX_EXTENT
        else f"smaller than {MIN_EXTENT * 1000:g} mm"
    )
    raise ObjectLoadError(
        f"{what} is {size} across at scale {scale:g}, {side}; "
        f"{_suggest_scale(extent / scale)} (--scale, or [object] scale), or load it as it is "
        "with --any-size ([object] any_size = true)"
    )


def _warn_repairs(path: Path, mesh: trimesh.Trimesh, from_hull: bool) -> None:
    """One warning line per loaded mesh that is not used as given: what was changed."""
    notes = list(mesh.metadata.get("repairs", ()))
    if from_hull:
        notes.append("it is not closed, so its mass and collision shape are its convex hull's")
    if notes:
        log.warning(
            "mesh %s was repaired (%d triangles read, %d used): %s",
            path.name,
            mesh.metadata.get("faces_read", len(mesh.faces)),
            len(mesh.faces),
            "; ".join(notes),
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
    any_size: bool = False,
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

    Sizes: an object whose largest extent (after `scale`) is beyond `MAX_EXTENT` (1 m) or
    below `MIN_EXTENT` (5 mm) is refused as a likely unit mistake, naming the scale that
    would fit, unless `any_size`; a mass or inertia too small to simulate is refused always
    (`mass.check_simulable`). A repaired mesh (holes closed, turned right side out, bad
    triangles dropped, or taken as its hull) is logged as a warning saying what was changed.

    Raises ObjectLoadError for an unknown name, a missing, empty, unreadable, non-finite,
    flat, too large or refused-size mesh, a non-positive scale, mass, density or friction,
    or both mass and density; and with `keep_orientation` when the mesh as given would tip
    over.
    """
    scale = check_positive("scale", scale)
    mass = check_positive("mass", mass)
    density = check_positive("density", density)
    friction = check_positive("friction", friction)
    if mass is not None and density is not None:
        raise ObjectLoadError("give either mass or density, not both")

    if isinstance(name_or_path, str) and name_or_path in builtin_names():
        if not any_size:
            extent = float(np.max(builtin_info(name_or_path).extents)) * scale
            check_size(extent, scale, f"built-in {name_or_path!r}")
        return load_builtin(
            name_or_path, scale=scale, mass=mass, density=density, friction=friction
        )
    if _looks_like_name(name_or_path) and not Path(name_or_path).exists():
        builtin_info(os.fspath(name_or_path))  # raises, listing the known names

    path = Path(name_or_path).expanduser().resolve()
    mesh = read_mesh(path)
    mesh.apply_scale(scale)
    if not any_size:
        check_size(float(np.max(mesh.extents)), scale, str(path))
    _check_solid(mesh, path)
    com = mass_properties(mesh, mass=mass, density=density).com
    placed, _ = rest_on_table(mesh, com, keep_orientation=keep_orientation)
    props = mass_properties(placed, mass=mass, density=density)
    _warn_repairs(path, placed, props.from_hull)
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
