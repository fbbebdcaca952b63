"""What Ray adds to batch generation: wall time of one batch with 1 and 2 workers, against the
same tasks run directly in this process, and the memory one task needs.

The batch is `--tasks` training runs on `--object` (seeds 0..N-1, `--episodes` each), the
tasks of `grasp-rl batch OBJECT --seeds N --episodes E`. It runs
  1. directly: `grasp_rl.batch.run_task` for each task in turn, in this process;
  2. on a local Ray started with 1 CPU, then on one started with 2 CPUs (`run_batch`, the
     command's own loop, writing a dataset in a temporary folder).
Each setting runs `--repeat` batches and keeps the best; on Ray the first batch of a session
meets cold workers (they import grasp_rl and MuJoCo), later ones warm workers. Ray's start-up
(`ray.init`) and shutdown are timed apart from the batches. The per-task overhead is
(1-worker batch - direct) / tasks: worker start-up, shipping the results, the client writing
them. Times are wall times, so other processes on the machine change them: the load average
(`os.getloadavg`) is printed along.

`--memory` also trains the mug at the default settings (`TrainConfig()`) once directly in a child
process and once as a Ray task, and prints the peak resident memory of each (`ru_maxrss`).

    python scripts/bench/bench_batch.py [--object cylinder] [--tasks 4] [--episodes 60] [--repeat 2]
                                  [--memory]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import ray

from grasp_rl.batch import Dataset, expand_objects, plan_tasks, ray_session, run_batch, run_task
from grasp_rl.training.config import TrainConfig


def load() -> str:
    one, five, fifteen = os.getloadavg()
    return f"load average {one:.2f} {five:.2f} {fifteen:.2f}"


def direct(tasks) -> tuple[float, float]:
    """Wall and CPU seconds of the tasks run one after another in this process."""
    started, cpu = time.perf_counter(), time.process_time()
    for task in tasks:
        result = run_task(task.spec())
        assert result.status == "ok", result.error
    return time.perf_counter() - started, time.process_time() - cpu


def on_ray(tasks, config: TrainConfig, workers: int, repeat: int) -> dict[str, Any]:
    """One Ray session; the batch `repeat` times into fresh datasets (the first on cold
    workers, which import grasp_rl and MuJoCo; later ones on warm workers)."""
    started = time.perf_counter()
    with ray_session(workers) as slots:
        init_s = time.perf_counter() - started
        runs = []
        for _ in range(repeat):
            with tempfile.TemporaryDirectory() as tmp:
                dataset = Dataset.open(Path(tmp), config)
                cpu = time.process_time()
                report = run_batch(tasks, dataset, slots=slots, progress=False)
                assert report.ok == len(tasks), report.failures
                entries = dataset.entries.values()
                runs.append(
                    {
                        "batch_s": report.wall_time_s,
                        "client_cpu_s": time.process_time() - cpu,
                        "task_s": sum(e["time_s"] for e in entries),
                        "task_cpu_s": sum(e["cpu_s"] for e in entries),
                    }
                )
        stopping = time.perf_counter()
    return {"init_s": init_s, "runs": runs, "shutdown_s": time.perf_counter() - stopping}


CHILD = """
import json, resource, sys
from grasp_rl.batch import expand_objects, plan_tasks, run_task
from grasp_rl.training.config import TrainConfig
task = plan_tasks(expand_objects(["mug"]), TrainConfig(), 1)[0]
result = run_task(task.spec())
print(json.dumps({"status": result.status, "time_s": result.time_s,
                  "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""


def memory() -> None:
    print(f"mug, default settings ({TrainConfig().episodes} episodes); {load()}")
    child = subprocess.run([sys.executable, "-c", CHILD], capture_output=True, text=True)
    if child.returncode != 0:
        raise SystemExit(child.stderr)
    direct_run = json.loads(child.stdout.strip().splitlines()[-1])
    print(
        f"  direct (own process): peak RSS {direct_run['peak_rss_mb']:.0f} MB, "
        f"{direct_run['time_s']:.1f} s"
    )
    config = TrainConfig()
    tasks = plan_tasks(expand_objects(["mug"]), config, 1)
    with ray_session(1) as slots, tempfile.TemporaryDirectory() as tmp:
        dataset = Dataset.open(Path(tmp), config)
        run_batch(tasks, dataset, slots=slots, progress=False)
        entry = dataset.entries["mug-s0"]
    print(
        f"  Ray task (fresh worker): peak RSS {entry['peak_rss_mb']:.0f} MB, "
        f"{entry['time_s']:.1f} s, status {entry['status']}"
    )
    print(f"  {load()}")


def seconds(values: list[float]) -> str:
    return ", ".join(f"{v:.2f}" for v in values)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--object", default="cylinder")
    parser.add_argument("--tasks", type=int, default=4)
    parser.add_argument("--episodes", type=int, default=60)
    parser.add_argument("--repeat", type=int, default=2, help="batches per setting (best kept)")
    parser.add_argument("--memory", action="store_true", help="also measure the mug's memory")
    args = parser.parse_args()
    config = replace(TrainConfig(), episodes=args.episodes)
    tasks = plan_tasks(expand_objects([args.object]), config, args.tasks)
    n = args.tasks
    print(
        f"{n} tasks: {args.object}, {args.episodes} episodes each; "
        f"{os.cpu_count()} cores; ray {ray.__version__}; best of {args.repeat}"
    )
    print(f"before: {load()}")
    plain = [direct(tasks) for _ in range(args.repeat)]
    wall, cpu = min(w for w, _ in plain), min(c for _, c in plain)
    print(
        f"direct, one after another: {wall:.2f} s wall (runs: {seconds([w for w, _ in plain])}), "
        f"{cpu:.2f} s CPU; {load()}"
    )
    best = {}
    for workers in (1, 2):
        r = on_ray(tasks, config, workers, args.repeat)
        runs = r["runs"]
        best[workers] = b = min(runs, key=lambda x: x["batch_s"])
        print(
            f"ray, {workers} worker(s): batch {b['batch_s']:.2f} s wall (runs: "
            f"{seconds([x['batch_s'] for x in runs])}; cold workers first); inside the tasks "
            f"{b['task_s']:.2f} s wall, {b['task_cpu_s']:.2f} s CPU; client CPU "
            f"{b['client_cpu_s']:.2f} s; "
            f"ray.init {r['init_s']:.2f} s, shutdown {r['shutdown_s']:.2f} s; {load()}"
        )
        if workers == 1:
            cold = runs[0]
    one, two = best[1], best[2]
    print(f"speed-up, 2 workers over 1 (wall): {one['batch_s'] / two['batch_s']:.2f}x")
    extra_cpu, cold_cpu = (one["task_cpu_s"] - cpu) / n, (cold["task_cpu_s"] - cpu) / n
    print(
        f"Ray per task, 1 worker: wall {(one['batch_s'] - wall) / n:+.2f} s vs direct "
        f"(cold workers {(cold['batch_s'] - wall) / n:+.2f} s); CPU in the worker "
        f"{extra_cpu:+.2f} s vs direct (cold {cold_cpu:+.2f} s); client CPU "
        f"{one['client_cpu_s'] / n:.2f} s; wall outside the tasks "
        f"{(one['batch_s'] - one['task_s']) / n:+.2f} s"
    )
    print(f"after: {load()}")
    if args.memory:
        memory()


if __name__ == "__main__":
    main()
