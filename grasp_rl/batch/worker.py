"""One batch task, as a worker runs it: train, export, and hand the files back.

`run_task` works in a temporary folder and returns the files it made as bytes, so a worker
needs no shared file system with the client: only the client writes into the dataset. It never
raises for a failing object: the error comes back as one line in a `TaskResult` with status
``failed``. It imports no Ray, so it runs the same in-process (tests, benchmarks).
"""

from __future__ import annotations

import dataclasses
import os
import resource
import shutil
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from grasp_rl.core.configio import from_dict
from grasp_rl.graspset import export_grasp_set
from grasp_rl.objects import load_object
from grasp_rl.objects.model import GraspObject
from grasp_rl.training.config import TrainConfig
from grasp_rl.training.run import load_run_object, start_run

OK, FAILED, INTERRUPTED = "ok", "failed", "interrupted"
MAX_ERROR_CHARS = 400
TMP_PREFIX = "grasp-rl-task-"
"""Temporary task folders are named ``grasp-rl-task-<worker pid>-<random>``."""


@dataclass(frozen=True)
class TaskSpec:
    """What travels to the worker: plain data only."""

    key: str
    object: str
    """The object's key in the dataset."""
    source: str
    """Built-in name, or the mesh file's path on the client."""
    seed: int
    config: dict[str, Any]
    """`TrainConfig` as `configio.to_dict` gives it."""
    grasp_file: str
    """Where the grasp file goes, relative to the dataset (its mesh goes beside it)."""
    run_dir: str
    """Where the run folder goes, relative to the dataset."""


@dataclass
class TaskResult:
    """What a task did; `files` maps dataset-relative paths to their contents."""

    key: str
    object: str
    source: str
    seed: int
    status: str
    grasps: int = 0
    """Stable grasps found (the length of the grasp file)."""
    physically_distinct: int = 0
    trials: int = 0
    episodes: int = 0
    best_epsilon: float = 0.0
    time_s: float = 0.0
    """Wall time of the whole task: loading, training and export."""
    cpu_s: float = 0.0
    """CPU time the worker process spent meanwhile (all its threads)."""
    peak_rss_mb: float = 0.0
    """Peak resident memory of the worker process so far (covers this task and earlier ones)."""
    error: str = ""
    files: dict[str, bytes] = field(default_factory=dict, repr=False)


def error_line(exc: BaseException, replacements: dict[str, str] | None = None) -> str:
    """``Type: first line of the message``, with paths swapped by `replacements`, capped."""
    lines = [line.strip() for line in str(exc).splitlines() if line.strip()]
    text = lines[0] if lines else ""
    for old, new in (replacements or {}).items():
        text = text.replace(old, new)
    line = f"{type(exc).__name__}: {text}" if text else type(exc).__name__
    return line if len(line) <= MAX_ERROR_CHARS else line[: MAX_ERROR_CHARS - 3] + "..."


def _peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # Linux: KiB


def _load(config: TrainConfig, mesh: bytes | None, mesh_name: str, folder: Path) -> GraspObject:
    if mesh is None:
        return load_run_object(config)
    # The mesh file travels as bytes: write it under its own name (the object's name is the
    # file's stem), load it, and keep the client's path as the object's source.
    path = folder / mesh_name
    path.write_bytes(mesh)
    o = config.object
    obj = load_object(
        path,
        scale=o.scale,
        mass=o.mass,
        density=o.density,
        keep_orientation=o.keep_orientation,
        any_size=o.any_size,
    )
    return dataclasses.replace(obj, source=o.name)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    return True


def remove_stale_task_dirs(folder: str | os.PathLike[str] | None = None) -> int:
    """Remove the temporary folders of tasks whose worker process is gone (a task killed
    mid-run, by a crash or a forced cancel, cannot clean up after itself); returns how many.

    folder: where to look (default: the system's temporary folder, where tasks work).
    """
    removed = 0
    for path in Path(folder or tempfile.gettempdir()).glob(f"{TMP_PREFIX}*-*"):
        pid = path.name[len(TMP_PREFIX) :].split("-", 1)[0]
        if path.is_dir() and pid.isdigit() and not _alive(int(pid)):
            shutil.rmtree(path, ignore_errors=True)
            removed += 1
    return removed


def _collect(folder: Path) -> dict[str, bytes]:
    return {
        p.relative_to(folder).as_posix(): p.read_bytes()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def run_task(spec: TaskSpec, mesh: bytes | None = None) -> TaskResult:
    """Search one object with one seed (the config's method, no progress bar) and export its grasp
    set with the mesh beside it.

    mesh: the contents of the mesh file for an object given as a file (None for a built-in).
    """
    started, cpu_started = time.perf_counter(), time.process_time()
    result = TaskResult(spec.key, spec.object, spec.source, spec.seed, FAILED)
    remove_stale_task_dirs()
    with tempfile.TemporaryDirectory(prefix=f"{TMP_PREFIX}{os.getpid()}-") as tmp:
        work = Path(tmp).resolve()
        out, scratch = work / "out", work / "mesh"
        scratch.mkdir()
        mesh_name = Path(spec.source).name
        try:
            config = from_dict(TrainConfig, spec.config)
            obj = _load(config, mesh, mesh_name, scratch)
            run_dir = out / spec.run_dir
            run_dir.mkdir(parents=True)
            run = start_run(config, run_dir, obj=obj)
            summary = run.run(progress=False).summary
            grasp_file = out / spec.grasp_file
            grasp_file.parent.mkdir(parents=True, exist_ok=True)
            export_grasp_set(run.grasp_set, grasp_file, obj.mesh)
        except Exception as exc:  # any failure of one object is that task's result
            result.error = error_line(exc, {str(scratch / mesh_name): spec.source})
        else:
            result.status = INTERRUPTED if summary["status"] == "interrupted" else OK
            result.files = _collect(out) if result.status == OK else {}
            result.grasps = int(summary["distinct_grasps"])
            result.physically_distinct = int(summary["physically_distinct_grasps"])
            result.trials = int(summary["grasp_trials"])
            result.episodes = int(summary["episodes"])
            result.best_epsilon = float(summary["best_epsilon"])
    result.time_s = round(time.perf_counter() - started, 3)
    result.cpu_s = round(time.process_time() - cpu_started, 3)
    result.peak_rss_mb = round(_peak_rss_mb(), 1)
    return result
