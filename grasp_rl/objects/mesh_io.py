"""Reading a user's mesh file (STL, OBJ, PLY, GLB/glTF, OFF) into one checked triangle mesh.

Every way a file can fail becomes an ObjectLoadError whose message names the file, what is
wrong with it and what to do; nothing is repaired silently except what is harmless (duplicate
vertices merged, degenerate and duplicate triangles dropped, inside-out winding flipped).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

from grasp_rl.core.errors import ObjectLoadError

MESH_SUFFIXES = (".stl", ".obj", ".ply", ".glb", ".gltf", ".off")
"""File types read by `read_mesh` (a GLB or glTF scene is flattened into one mesh)."""


def _load_raw(path: Path) -> trimesh.Trimesh:
    """The file's triangles, all scene nodes concatenated in the scene's frame, unprocessed."""
    try:
        loaded = trimesh.load(str(path), process=False)
    except Exception as exc:  # trimesh raises anything from its many parsers
        reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ObjectLoadError(
            f"cannot read {path} as a {path.suffix[1:].upper()} mesh ({reason}); "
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

    Raises ObjectLoadError when the file is missing, empty, of an unsupported type, not
    readable as a mesh, has no triangles, or has NaN or infinite coordinates.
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
    if p.stat().st_size == 0:
        raise ObjectLoadError(f"mesh file is empty: {p}")
    raw = _load_raw(p)
    vertices = np.asarray(raw.vertices, dtype=float)  # (n, 3)
    faces = np.asarray(raw.faces, dtype=np.int64)  # (m, 3)
    bad = ~np.isfinite(vertices).all(axis=1)
    if bad.any():
        raise ObjectLoadError(
            f"{p} has {int(bad.sum())} {'vertex' if bad.sum() == 1 else 'vertices'} with NaN "
            "or infinite coordinates; "
            "repair or re-export the mesh"
        )
    if faces.min() < 0 or faces.max() >= len(vertices):
        raise ObjectLoadError(f"{p} has faces that index missing vertices; re-export the mesh")
    return clean(trimesh.Trimesh(vertices, faces, process=True))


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
    closed mesh right side out (in place; returns `mesh`)."""
    mesh.update_faces(mesh.nondegenerate_faces())
    mesh.update_faces(mesh.unique_faces())
    mesh.remove_unreferenced_vertices()
    mesh.metadata["holes_closed"] = close_holes(mesh)
    if mesh.is_watertight and mesh.is_winding_consistent and mesh.volume < 0.0:
        mesh.invert()
    return mesh
