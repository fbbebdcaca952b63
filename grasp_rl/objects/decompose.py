"""Convex parts for MuJoCo, which collides every mesh geom as its convex hull.

A convex mesh is its own single part. A concave one is split by CoACD (Wei et al.,
"Approximate convex decomposition for 3D meshes with collision-aware concavity and tree
search", SIGGRAPH 2022). CoACD takes seconds, so the parts are cached on disk under
`grasp_rl.core.paths.cache_dir()` (env var GRASP_RL_CACHE), keyed by a hash of the mesh's vertices
and faces and of the parameters, and written atomically so that concurrent runs never read
a half-written file.

CoACD runs in a child process (`_run_coacd`): its native code holds the interpreter, so in
the same process a Ctrl-C would wait until it ends. The parent waits, logs what it is doing
and for how long (logger ``grasp_rl.objects.decompose``: the command line prints it), and on
Ctrl-C stops the child at once and raises KeyboardInterrupt saying that nothing was cached.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict, dataclass
from importlib.metadata import version
from pathlib import Path

import numpy as np
import trimesh

from grasp_rl.core.errors import ObjectLoadError
from grasp_rl.core.limits import MEMORY_LIMIT_ENV, memory_limit_mb
from grasp_rl.core.paths import cache_dir
from grasp_rl.objects.hull import QhullError, convex_hull, hull_volume

_CACHE_FORMAT = 1
NOTE_EVERY_S = 10.0
"""Seconds between the progress notes of a running decomposition."""
STOP_GRACE_S = 1.0
"""How long a stopped CoACD process gets to exit before it is killed."""

log = logging.getLogger(__name__)

_CHILD = """
import json, resource, sys
limit = int(float(sys.argv[4]) * 2**20)
resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
import numpy as np
import coacd
source, target, params = sys.argv[1], sys.argv[2], json.loads(sys.argv[3])
with np.load(source) as f:
    mesh = coacd.Mesh(f["vertices"], f["faces"])
coacd.set_log_level("error")
pieces = coacd.run_coacd(mesh, **params)
arrays = {}
for i, (v, f) in enumerate(pieces):
    arrays[f"v{i}"], arrays[f"f{i}"] = np.asarray(v, dtype=float), np.asarray(f, dtype=np.int64)
with open(target, "wb") as out:
    np.savez(out, **arrays)
"""
"""The child process: limit its address space to the memory limit (a mesh CoACD cannot
split within it fails with an error instead of filling the machine), read the mesh, run
CoACD, write each piece's vertices and faces (it imports numpy and CoACD only, so it starts
in a fraction of a second)."""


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


def _stop(child: subprocess.Popen) -> None:
    child.terminate()
    try:
        child.wait(STOP_GRACE_S)
    except subprocess.TimeoutExpired:
        child.kill()
        child.wait()


def _run_coacd(mesh: trimesh.Trimesh, params: DecompositionParams) -> list[tuple]:
    """CoACD's raw output: a list of (vertices (n, 3), faces (m, 3)) per part, computed in a
    child process (see the module docstring). Raises ObjectLoadError when CoACD fails, and
    KeyboardInterrupt (with what was kept) when Ctrl-C stops it."""
    options = {
        "threshold": params.threshold,
        "max_convex_hull": params.max_convex_hull,
        "resolution": params.resolution,
        "mcts_iterations": params.mcts_iterations,
        "seed": params.seed,
    }
    with tempfile.TemporaryDirectory(prefix="grasp-rl-coacd-") as tmp:
        source, target, errors = Path(tmp, "mesh.npz"), Path(tmp, "parts.npz"), Path(tmp, "err")
        np.savez(source, vertices=np.asarray(mesh.vertices), faces=np.asarray(mesh.faces))
        started = time.monotonic()
        with open(errors, "wb") as err:
            # Apart from the terminal: a Ctrl-C at it reaches this process only, which then
            # stops the child (a child that got it too would print a traceback).
            child = subprocess.Popen(
                [
                    sys.executable,
                    "-c",
                    _CHILD,
                    str(source),
                    str(target),
                    json.dumps(options),
                    str(memory_limit_mb()),
                ],
                stdin=subprocess.DEVNULL,
                stdout=subprocess.DEVNULL,
                stderr=err,
                start_new_session=True,
            )
        try:
            while True:
                try:
                    code = child.wait(NOTE_EVERY_S)
                    break
                except subprocess.TimeoutExpired:
                    log.info("still decomposing: %.0f s", time.monotonic() - started)
        except KeyboardInterrupt:
            _stop(child)
            raise KeyboardInterrupt(
                f"the convex decomposition stopped after {time.monotonic() - started:.1f} s; "
                "nothing was cached"
            ) from None
        except BaseException:
            _stop(child)
            raise
        if code != 0 or not target.is_file():
            lines = errors.read_bytes().decode(errors="replace").strip().splitlines()
            why = lines[-1] if lines else f"exit code {code}"
            if code < 0:
                why = f"stopped by signal {signal.Signals(-code).name}"
            elif "memory" in why.lower() or "bad_alloc" in why:  # Python, OpenBLAS, C++
                why = (
                    f"out of memory within its limit ({MEMORY_LIMIT_ENV}, {memory_limit_mb():g} MB)"
                )
            raise ObjectLoadError(
                f"the convex decomposition (CoACD) failed: {why}; repair or simplify the mesh"
            )
        with np.load(target) as f:
            return [(f[f"v{i}"], f[f"f{i}"]) for i in range(len(f.files) // 2)]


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
    log.info(
        "decomposing the mesh (%d triangles) into convex parts with CoACD; %sCtrl-C stops",
        len(mesh.faces),
        f"this runs once, the parts are cached in {path.parent} (GRASP_RL_CACHE); "
        if use_cache
        else "",
    )
    started = time.monotonic()
    parts = _hulls(_run_coacd(mesh, params))
    if not parts:  # CoACD gave nothing usable: fall back to the hull, which always collides
        parts = (convex_hull(mesh.vertices),)
    if use_cache:
        _write(path, parts)
    log.info(
        "decomposed into %d convex parts in %.1f s%s",
        len(parts),
        time.monotonic() - started,
        f", cached as {path}" if use_cache else "",
    )
    return parts
