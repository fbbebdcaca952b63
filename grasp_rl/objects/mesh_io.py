"""Reading a user's mesh file (STL, OBJ, PLY, GLB/glTF, OFF) into one checked triangle mesh.

Every way a file can fail becomes an ObjectLoadError whose message names the file, what is
wrong with it and what to do. Duplicate vertices are merged silently; every other repair
(degenerate or duplicate triangles dropped, holes closed, inside-out winding flipped) is listed
in ``mesh.metadata["repairs"]``, which `grasp_rl.objects.load_object` reports as a warning.

The size of what is read is bounded before it is parsed: at most `MAX_FILE_BYTES` per file and
`MAX_FACES` triangles (a binary STL's count is checked against its header first), so a huge or
corrupt file is refused instead of filling the memory.
"""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import trimesh

from grasp_rl.core.errors import ObjectLoadError

MESH_SUFFIXES = (".stl", ".obj", ".ply", ".glb", ".gltf", ".off")
"""File types read by `read_mesh` (a GLB or glTF scene is flattened into one mesh)."""

MAX_FILE_BYTES = 200 * 2**20
"""Largest mesh file read (200 MiB: a binary STL of 4 million triangles)."""
MAX_FACES = 500_000
"""Most triangles a mesh may have: simulation, collision checks and the convex decomposition
all grow with them, and a grasp needs far fewer (decimate a finer scan first)."""

_STL_HEADER = 84
"""A binary STL: an 80-byte header, a uint32 triangle count, then 50 bytes per triangle."""


def _check_stl(path: Path, size: int) -> None:
    """ObjectLoadError unless `path` is a well-formed binary STL or starts like an ASCII one
    (so that no parser is handed random bytes, and no count from a broken header is trusted)."""
    with open(path, "rb") as f:
        head = f.read(_STL_HEADER)
    if size >= _STL_HEADER:
        (count,) = struct.unpack("<I", head[80:84])
        if size == _STL_HEADER + 50 * count:
            if count > MAX_FACES:
                raise ObjectLoadError(
                    f"{path} has {count} triangles, more than {MAX_FACES}; "
                    "decimate the mesh first (e.g. to 100000 triangles)"
                )
            return
    text = head.lstrip()
    if text[:5].lower() == b"solid" and all(32 <= b < 127 or b in b"\t\r\n" for b in text):
        return
    raise ObjectLoadError(
        f"{path} is not a valid STL file (its {size} bytes are neither a binary STL, whose "
        "length must match the triangle count in its header, nor text starting with 'solid'); "
        "the file is damaged or of another type: re-export it"
    )


def _reason(exc: Exception) -> str:
    """What a parser's exception says about the file (not about the parser's own modules)."""
    if isinstance(exc, ImportError | MemoryError | RecursionError):
        return "the file is damaged or not of this type"
    if isinstance(exc, KeyError | FileNotFoundError):  # a part it names is not there
        return (
            f"it refers to {exc.args[0]!r}, which is missing" if exc.args else "a part is missing"
        )
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def _load_raw(path: Path) -> trimesh.Trimesh:
    """The file's triangles, all scene nodes concatenated in the scene's frame, unprocessed."""
    try:
        loaded = trimesh.load(str(path), process=False)
    except Exception as exc:  # trimesh raises anything from its many parsers
        raise ObjectLoadError(
            f"cannot read {path} as a {path.suffix[1:].upper()} mesh ({_reason(exc)}); "
            "check that the file is a valid mesh, or re-export it"
        ) from None
    if isinstance(loaded, trimesh.Scene):
        parts = [g for g in loaded.dump() if isinstance(g, trimesh.Trimesh) and len(g.faces)]
        loaded = trimesh.util.concatenate(parts) if parts else trimesh.Trimesh()
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise ObjectLoadError(
            f"{path} contains no triangles (a point cloud, lines or an empty file?); "
            "give a surface mesh of the object"
        )
    return loaded


def read_mesh(path: str | Path) -> trimesh.Trimesh:
    """Read and check a mesh file; returns a processed mesh in the file's own frame and units.

    Raises ObjectLoadError when the file is missing, empty, too large, of an unsupported
    type, not readable as a mesh, has no or too many triangles, or has NaN or infinite
    coordinates.
    """
    p = Path(path).expanduser()
    if not p.exists():
        raise ObjectLoadError(f"mesh file not found: {p}")
    if p.is_dir():
        raise ObjectLoadError(f"{p} is a folder; give a mesh file ({', '.join(MESH_SUFFIXES)})")
    if p.suffix.lower() not in MESH_SUFFIXES:
        raise ObjectLoadError(
            f"unsupported mesh file type {p.suffix or '(none)'!r} for {p}; "
            f"use one of {', '.join(MESH_SUFFIXES)}"
        )
    size = p.stat().st_size
    if size == 0:
        raise ObjectLoadError(f"mesh file is empty: {p}")
    if size > MAX_FILE_BYTES:
        raise ObjectLoadError(
            f"{p} is {size / 2**20:.0f} MiB, more than the {MAX_FILE_BYTES // 2**20} MiB read; "
            "decimate the mesh first"
        )
    if p.suffix.lower() == ".stl":
        _check_stl(p, size)
    raw = _load_raw(p)
    vertices = np.asarray(raw.vertices, dtype=float)  # (n, 3)
    faces = np.asarray(raw.faces, dtype=np.int64)  # (m, 3)
    if len(faces) > MAX_FACES:
        raise ObjectLoadError(
            f"{p} has {len(faces)} triangles, more than {MAX_FACES}; "
            "decimate the mesh first (e.g. to 100000 triangles)"
        )
    bad = ~np.isfinite(vertices).all(axis=1)
    if bad.any():
        raise ObjectLoadError(
            f"{p} has {int(bad.sum())} {'vertex' if bad.sum() == 1 else 'vertices'} with NaN "
            "or infinite coordinates; "
            "repair or re-export the mesh"
        )
    if faces.min() < 0 or faces.max() >= len(vertices):
        raise ObjectLoadError(f"{p} has faces that index missing vertices; re-export the mesh")
    mesh = clean(trimesh.Trimesh(vertices, faces, process=True))
    if len(mesh.faces) == 0:
        raise ObjectLoadError(
            f"{p} has no triangle with an area (all {len(faces)} are degenerate: the mesh is a "
            "line or a point); give a surface mesh of the object"
        )
    return mesh


def close_holes(mesh: trimesh.Trimesh) -> int:
    """Close each hole (a loop of boundary edges) with a fan of triangles, in place, when that
    makes `mesh` a closed volume; returns the number of holes closed (0 if left as it was).

    Meant for the usual small or flat holes of scans and exports (a missing base, a dropped
    triangle); a mesh whose holes cannot be closed this way stays open.
    """
    if mesh.is_watertight or not len(mesh.faces):
        return 0
    directed = [tuple(e) for e in np.asarray(mesh.edges)]  # (3m,) in face winding order
    present = set(directed)
    following: dict[int, int] = {}
    for a, b in directed:
        if (b, a) not in present:  # a boundary edge, the hole on its right-hand side
            if a in following:
                return 0  # two holes touch at a vertex: no simple loops
            following[a] = b
    fill, holes = [], 0
    while following:
        start, loop = next(iter(following)), []
        v = start
        while v in following:
            loop.append(v)
            v = following.pop(v)
        if v != start or len(loop) < 3:
            return 0
        # Reverse order: the new triangles must be wound like their neighbours.
        fill += [[loop[0], loop[i + 1], loop[i]] for i in range(1, len(loop) - 1)]
        holes += 1
    closed = trimesh.Trimesh(mesh.vertices, np.vstack([mesh.faces, fill]), process=False)
    if not closed.is_volume:
        return 0
    mesh.faces = closed.faces
    return holes


def clean(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """Drop degenerate and duplicate triangles and unused vertices, close simple holes
    (`close_holes`, count in ``mesh.metadata["holes_closed"]``) and turn an inside-out
    closed mesh right side out (in place; returns `mesh`).

    What was changed is listed, one phrase per repair, in ``mesh.metadata["repairs"]``, and
    the triangles it had in ``mesh.metadata["faces_read"]``.
    """
    with np.errstate(invalid="ignore", divide="ignore"):  # flat meshes have no volume
        return _clean(mesh)


def _clean(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    repairs = []
    before = mesh.metadata["faces_read"] = len(mesh.faces)
    mesh.update_faces(mesh.nondegenerate_faces())
    if len(mesh.faces) < before:
        repairs.append(f"{before - len(mesh.faces)} degenerate triangle(s) dropped")
    before = len(mesh.faces)
    mesh.update_faces(mesh.unique_faces())
    if len(mesh.faces) < before:
        repairs.append(f"{before - len(mesh.faces)} duplicate triangle(s) dropped")
    mesh.remove_unreferenced_vertices()
    before = len(mesh.faces)
    holes = close_holes(mesh)
    mesh.metadata["holes_closed"] = holes
    if holes:
        repairs.append(f"{holes} hole(s) closed with {len(mesh.faces) - before} new triangle(s)")
    if mesh.is_watertight and mesh.is_winding_consistent and mesh.volume < 0.0:
        mesh.invert()
        repairs.append("turned right side out (its triangles faced inward)")
    mesh.metadata["repairs"] = repairs
    return mesh
