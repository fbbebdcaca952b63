"""Running a batch on Ray: local by default, or on a cluster given its address.

Each task is one Ray task of `worker.run_task` asking for one CPU and `task_memory_mb` of
memory. The client keeps at most `slots` tasks in flight (one per worker), writes each result
into the dataset as it arrives and shows a progress bar. Ctrl-C cancels what is in flight,
keeps every finished result and returns with ``interrupted`` set.
"""

from __future__ import annotations

import contextlib
import logging
import os
import socket
import time
from collections import deque
from collections.abc import Iterator, Sequence
from dataclasses import asdict, dataclass
from types import ModuleType
from typing import Any

from tqdm import tqdm

from grasp_rl.batch.dataset import Dataset
from grasp_rl.batch.errors import BatchError, RayMissingError
from grasp_rl.batch.tasks import BatchTask
from grasp_rl.batch.worker import INTERRUPTED, OK, TaskResult, error_line, run_task
from grasp_rl.core.interrupt import deferred_interrupt

DEFAULT_TASK_MEMORY_MB = 512
"""Memory a task asks Ray for. A fresh worker that trained the mug at the default settings
(3000 episodes) peaked at 256 MB resident (scripts/bench/bench_batch.py --memory); the rest is
margin, e.g. for the convex decomposition of a large user mesh."""
POLL_S = 0.25
"""How often the client wakes to notice Ctrl-C while waiting for results."""
CANCEL_GRACE_S = 10.0
"""How long cancelled tasks get to stop by themselves, and then to die, after Ctrl-C."""


def import_ray() -> ModuleType:
    """The `ray` module, or RayMissingError saying how to install it."""
    try:
        import ray
    except ImportError:
        raise RayMissingError() from None
    return ray


def check_reachable(address: str, timeout_s: float = 3.0) -> None:
    """BatchError unless a ``HOST:PORT`` address accepts connections (Ray itself retries for
    minutes before it gives up). Other forms (``auto``, ``ray://...``) are left to Ray."""
    host, sep, port = address.rpartition(":")
    if not sep or "://" in address or not port.isdigit():
        return
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=timeout_s).close()
    except OSError as exc:
        raise BatchError(
            f"cannot reach the Ray cluster at {address} ({exc.strerror or exc}); start it with "
            "'ray start --head' on that machine, or check --address"
        ) from None


@contextlib.contextmanager
def ray_session(workers: int | None = None, address: str | None = None) -> Iterator[int]:
    """Connect to Ray (start a local instance with `workers` CPUs, or join the cluster at
    `address`) unless it is already initialised; yields how many tasks to keep in flight.

    Shuts down only what it started.
    """
    if workers is not None and workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    ray = import_ray()
    started = not ray.is_initialized()
    if started:
        quiet: dict[str, Any] = {"logging_level": logging.WARNING, "log_to_driver": False}
        try:
            if address:
                check_reachable(address)
                ray.init(address=address, **quiet)
            else:
                # "local" starts a new instance even where `ray start` left one to join.
                ray.init(
                    address="local",
                    num_cpus=workers or os.cpu_count() or 1,
                    include_dashboard=False,
                    **quiet,
                )
        except (ConnectionError, RuntimeError, ValueError) as exc:
            where = f"connect to the Ray cluster at {address}" if address else "start Ray"
            raise BatchError(f"cannot {where}: {error_line(exc)}") from None
    try:
        cpus = int(ray.cluster_resources().get("CPU", 1))
        yield max(1, workers if workers is not None else cpus)
    finally:
        if started:
            ray.shutdown()


@dataclass
class BatchReport:
    """What one `run_batch` call did."""

    tasks: int
    ran: int
    skipped: int
    ok: int
    failed: int
    grasps: int
    """Grasps in the grasp files of all the batch's ok tasks (skipped ones included)."""
    wall_time_s: float
    interrupted: bool
    failures: dict[str, str]
    """Error line by task key, for the tasks of this call that failed."""


def _cancel(ray: ModuleType, pending: dict[Any, BatchTask], collect: Any) -> None:
    """Cancel the tasks in flight: first as a Ctrl-C in the worker (a training run stops at
    the next episode and cleans up after itself), then by killing those that do not stop.
    What finished before the cancel is still collected."""
    for force, grace_s in ((False, CANCEL_GRACE_S), (True, CANCEL_GRACE_S)):
        for ref in pending:
            ray.cancel(ref, force=force)
        ready, _ = ray.wait(list(pending), num_returns=len(pending), timeout=grace_s)
        for ref in ready:
            collect(ref)
        if not pending:
            return


def run_batch(
    tasks: Sequence[BatchTask],
    dataset: Dataset,
    *,
    slots: int,
    task_memory_mb: float = DEFAULT_TASK_MEMORY_MB,
    progress: bool = True,
) -> BatchReport:
    """Run every task of `tasks` that `dataset` does not hold yet, on the Ray session that
    is initialised (see `ray_session`), keeping at most `slots` in flight.

    A task that fails, or whose worker dies, is recorded as failed with its error line and
    the others go on. Failed tasks of an earlier call are run again.
    """
    if slots < 1:
        raise ValueError(f"slots must be >= 1, got {slots}")
    if task_memory_mb <= 0:
        raise ValueError(f"task_memory_mb must be > 0, got {task_memory_mb}")
    ray = import_ray()
    remote = ray.remote(run_task).options(
        num_cpus=1, memory=int(task_memory_mb * 2**20), max_retries=0
    )
    todo = deque(t for t in tasks if not dataset.is_done(t))
    skipped = len(tasks) - len(todo)
    ok = failed = 0
    grasps = sum(dataset.entries[t.key]["grasps"] for t in tasks if dataset.is_done(t))
    failures: dict[str, str] = {}
    meshes: dict[str, Any] = {}  # object key -> ObjectRef of the mesh file's bytes
    pending: dict[Any, BatchTask] = {}
    started = time.perf_counter()

    def submit(task: BatchTask) -> None:
        mesh_ref = None
        path = task.obj.mesh_path
        if path is not None:
            if task.obj.key not in meshes:
                try:
                    meshes[task.obj.key] = ray.put(path.read_bytes())
                except OSError as exc:
                    finish(task, None, error_line(exc))
                    return
            mesh_ref = meshes[task.obj.key]
        pending[remote.remote(task.spec(), mesh_ref)] = task

    def finish(task: BatchTask, result: TaskResult | None, error: str = "") -> None:
        nonlocal ok, failed, grasps
        if result is None:
            entry = dataset.record_failure(task, error)
        else:
            entry = dataset.record(task, result)
        if entry["status"] == OK:
            ok += 1
            grasps += entry["grasps"]
        else:
            failed += 1
            failures[task.key] = entry["error"]
        bar.update(1)

    def collect(ref: Any) -> None:
        task = pending.pop(ref)
        try:
            result = ray.get(ref)
        except ray.exceptions.TaskCancelledError:
            return  # cancelled on Ctrl-C: not finished, so not recorded
        except ray.exceptions.RayError as exc:  # a crashed worker, a lost node, out of memory
            if not stop.requested:  # after Ctrl-C, a worker that stopped is not a failure
                finish(task, None, error_line(exc))
            return
        if result.status == INTERRUPTED:
            return  # the worker saw the Ctrl-C itself and stopped early
        finish(task, result)

    bar = tqdm(
        total=len(tasks), initial=skipped, unit="task", disable=not progress, dynamic_ncols=True
    )
    shown = ""
    with bar, deferred_interrupt() as stop:
        while (todo or pending) and not stop.requested:
            while todo and len(pending) < slots:
                submit(todo.popleft())
            if pending:
                ready, _ = ray.wait(list(pending), num_returns=1, timeout=POLL_S)
                for ref in ready:
                    collect(ref)
            status = f"running={len(pending)} failed={failed} grasps={grasps}"
            if status != shown:
                bar.set_postfix_str(status)
                shown = status
        if stop.requested and pending:
            _cancel(ray, pending, collect)
    report = BatchReport(
        tasks=len(tasks),
        ran=ok + failed,
        skipped=skipped,
        ok=ok,
        failed=failed,
        grasps=grasps,
        wall_time_s=round(time.perf_counter() - started, 3),
        interrupted=stop.requested,
        failures=failures,
    )
    dataset.write_index()
    dataset.write_summary({k: v for k, v in asdict(report).items() if k != "failures"})
    return report
