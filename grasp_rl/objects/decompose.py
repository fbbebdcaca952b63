"""Convex parts for MuJoCo, which collides every mesh geom as its convex hull.

A convex mesh is its own single part. A concave one is split by CoACD (Wei et al.,
"Approximate convex decomposition for 3D meshes with collision-aware concavity and tree
search", SIGGRAPH 2022). CoACD takes seconds, so the parts are cached on disk under
`grasp_rl.core.paths.cache_dir()` (env var GRASP_RL_CACHE), keyed by a hash of the mesh's vertices
and faces and of the parameters, and written atomically so that concurrent runs never read
a half-written file.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from dataclasses import asdict, dataclass
from importlib.metadata import version
from pathlib import Path

import numpy as np
import trimesh

from grasp_rl.core.paths import cache_dir
from grasp_rl.objects.hull import QhullError, convex_hull, hull_volume

_CACHE_FORMAT = 1


@dataclass(frozen=True)
class DecompositionParams:
    """How a concave mesh is split; every field enters the cache key."""

    threshold: float = 0.05
    """CoACD's concavity threshold, relative to the mesh's size: smaller gives more, tighter
    parts and takes longer (0.05 is CoACD's default)."""
    max_convex_hull: int = 24
    """Upper bound on the number of parts (CoACD merges the closest parts down to it)."""
    resolution: int = 2000
    """Surface samples CoACD uses to measure concavity."""
    mcts_iterations: int = 150
    """Monte Carlo tree search iterations per cut (CoACD's default)."""
    seed: int = 0
    """CoACD's random seed; fixed so that the same mesh always gives the same parts."""
    convex_tolerance: float = 0.02
    """A closed mesh whose volume is within this fraction of its hull's is taken as convex."""


def is_convex(mesh: trimesh.Trimesh, tolerance: float = 0.02) -> bool:
    """True when `mesh` is closed and fills its convex hull to within `tolerance`."""
    return bool(mesh.is_volume and mesh.volume >= (1.0 - tolerance) * hull_volume(mesh.vertices))


def cache_key(mesh: trimesh.Trimesh, params: DecompositionParams) -> str:
    """Hex digest of the mesh's geometry (vertices as float64, faces as int64), the
    parameters and the CoACD version."""
    h = hashlib.sha256()
    h.update(f"grasp_rl-convex-{_CACHE_FORMAT}-coacd-{version('coacd')}".encode())
    h.update(json.dumps(asdict(params), sort_keys=True).encode())
    h.update(np.ascontiguousarray(mesh.vertices, dtype="<f8").tobytes())
    h.update(np.ascontiguousarray(mesh.faces, dtype="<i8").tobytes())
    return h.hexdigest()


def _run_coacd(mesh: trimesh.Trimesh, params: DecompositionParams) -> list[tuple]:
    """CoACD's raw output: a list of (vertices (n, 3), faces (m, 3)) per part."""
    import coacd  # loads a native library: only when a decomposition is really needed

    coacd.set_log_level("error")
    return coacd.run_coacd(
        coacd.Mesh(np.asarray(mesh.vertices), np.asarray(mesh.faces)),
        threshold=params.threshold,
        max_convex_hull=params.max_convex_hull,
        resolution=params.resolution,
        mcts_iterations=params.mcts_iterations,
        seed=params.seed,
    )


def _hulls(pieces: list[tuple]) -> tuple[trimesh.Trimesh, ...]:
    """Each piece as a clean convex hull; pieces too flat to have one are dropped."""
    out = []
    for vertices, _ in pieces:
        try:
            hull = convex_hull(vertices)
        except QhullError:
            continue
        if hull.is_volume:
            out.append(hull)
    return tuple(out)


def _read(path: Path) -> tuple[trimesh.Trimesh, ...] | None:
    try:
        with np.load(path) as f:
            vertices, faces = f["vertices"], f["faces"]
            nv, nf = f["vertex_counts"], f["face_counts"]
    except (OSError, KeyError, ValueError):
        return None  # unreadable or from another format: decompose again
    vs = np.split(vertices, np.cumsum(nv)[:-1])
    fs = np.split(faces, np.cumsum(nf)[:-1])
    return tuple(trimesh.Trimesh(v, f, process=False) for v, f in zip(vs, fs, strict=True))


def _write(path: Path, parts: tuple[trimesh.Trimesh, ...]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.stem, suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            np.savez(
                f,
                vertices=np.concatenate([p.vertices for p in parts]),
                faces=np.concatenate([p.faces for p in parts]),
                vertex_counts=np.array([len(p.vertices) for p in parts]),
                face_counts=np.array([len(p.faces) for p in parts]),
            )
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def convex_parts(
    mesh: trimesh.Trimesh,
    params: DecompositionParams | None = None,
    *,
    use_cache: bool = True,
) -> tuple[trimesh.Trimesh, ...]:
    """Convex pieces whose union approximates `mesh`, in the mesh's frame.

    One piece (the hull) when `is_convex(mesh)`, and when the mesh is not a closed volume
    (CoACD would split the open surface as a thin shell, slowly: the object is then taken as
    its hull, as its mass is); CoACD's pieces otherwise, read from the cache when this mesh
    was split before with the same parameters.
    """
    params = params or DecompositionParams()
    if not mesh.is_volume or is_convex(mesh, params.convex_tolerance):
        return (convex_hull(mesh.vertices),)
    path = cache_dir() / "convex" / f"{cache_key(mesh, params)}.npz"
    if use_cache and path.is_file():
        parts = _read(path)
        if parts:
            return parts
    parts = _hulls(_run_coacd(mesh, params))
    if not parts:  # CoACD gave nothing usable: fall back to the hull, which always collides
        parts = (convex_hull(mesh.vertices),)
    if use_cache:
        _write(path, parts)
    return parts
