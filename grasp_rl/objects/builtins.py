"""The shipped built-in objects: `assets/objects/builtins.json` and the meshes it names.

The files are made by `scripts/assets/make_objects.py` from `grasp_rl.objects.catalog`; loading one
reads a few small STL files (the mesh and its convex parts) and needs no CoACD.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import cache

import trimesh

from grasp_rl.core.errors import ObjectLoadError
from grasp_rl.core.paths import OBJECTS_DIR
from grasp_rl.objects.mass import mass_properties
from grasp_rl.objects.model import GraspObject

METADATA_FILE = OBJECTS_DIR / "builtins.json"


@dataclass(frozen=True)
class BuiltinInfo:
    """One entry of builtins.json: what `grasp-rl objects` lists, without loading meshes."""

    name: str
    description: str
    mass: float
    """Kilograms."""
    friction: float
    extents: tuple[float, float, float]
    """Axis-aligned size in metres."""
    mesh: str
    """Mesh file, relative to assets/objects/."""
    parts: tuple[str, ...]
    """Convex part files, relative to assets/objects/."""


@cache
def _metadata() -> dict[str, BuiltinInfo]:
    try:
        data = json.loads(METADATA_FILE.read_text())
    except (OSError, ValueError) as exc:
        raise ObjectLoadError(
            f"cannot read the built-in objects' metadata {METADATA_FILE} ({exc}); "
            "regenerate it with scripts/assets/make_objects.py"
        ) from None
    return {
        e["name"]: BuiltinInfo(
            name=e["name"],
            description=e["description"],
            mass=float(e["mass"]),
            friction=float(e["friction"]),
            extents=tuple(float(x) for x in e["extents"]),
            mesh=e["mesh"],
            parts=tuple(e["parts"]),
        )
        for e in data["objects"]
    }


def builtin_names() -> tuple[str, ...]:
    """Names of the built-in objects, in catalogue order."""
    return tuple(_metadata())


def builtin_info(name: str) -> BuiltinInfo:
    """Metadata of one built-in; ObjectLoadError listing the known names if it is unknown."""
    try:
        return _metadata()[name]
    except KeyError:
        raise ObjectLoadError(
            f"unknown object {name!r}; built-ins are {', '.join(builtin_names())}, "
            "or give the path of a mesh file (STL, OBJ, PLY, GLB)"
        ) from None


def _read_stl(relative: str) -> trimesh.Trimesh:
    path = OBJECTS_DIR / relative
    try:
        return trimesh.load(str(path), force="mesh")
    except (OSError, ValueError) as exc:
        raise ObjectLoadError(
            f"built-in mesh {path} is missing or unreadable ({exc}); "
            "regenerate it with scripts/assets/make_objects.py"
        ) from None


def load_builtin(
    name: str,
    *,
    scale: float = 1.0,
    mass: float | None = None,
    density: float | None = None,
    friction: float | None = None,
) -> GraspObject:
    """A built-in object, uniformly scaled about its frame's origin (so it still rests at
    z = 0). Without `mass` or `density` it keeps its catalogue density, so the mass grows as
    scale^3. Arguments are assumed checked (see `load_object`)."""
    info = builtin_info(name)
    mesh = _read_stl(info.mesh)
    parts = tuple(_read_stl(p) for p in info.parts)
    if scale != 1.0:
        mesh.apply_scale(scale)
        for p in parts:
            p.apply_scale(scale)
    if mass is None and density is None:
        mass = info.mass * scale**3
    props = mass_properties(mesh, mass=mass, density=density)
    return GraspObject(
        name=info.name,
        mesh=mesh,
        convex_parts=parts,
        mass=props.mass,
        com=props.com,
        inertia=props.inertia,
        friction=info.friction if friction is None else float(friction),
        source=f"builtin:{info.name}",
        scale=float(scale),
        description=info.description,
    )
