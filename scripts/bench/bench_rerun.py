"""What the Rerun log costs a training run: the same config and seed with and without it.

    python scripts/bench/bench_rerun.py                      # the defaults of `grasp-rl train`
    python scripts/bench/bench_rerun.py --object cylinder --budget 300 --detail-every 1

Reports the wall time and the CPU time (all threads: Rerun encodes and writes in its own) of
each run, the time spent inside the logger (its hook and close, timed directly), the ratios,
and the size of train.rrd. On a busy machine the CPU-time ratio is the steadier figure. Both
runs must find the same grasps: the logger only reads. Runs alternate (off, on, off, on, ...)
so that load changes on the machine hit both alike.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import tempfile
import time
from pathlib import Path

from grasp_rl.training.config import ObjectConfig, TrainConfig
from grasp_rl.training.run import start_run
from grasp_rl.viz.training_log import TrainingLogConfig, TrainingLogger


def one_run(config: TrainConfig, folder: Path, log: TrainingLogConfig | None) -> dict:
    folder.mkdir()
    run = start_run(config, folder)
    hook_s = 0.0
    logger = TrainingLogger.for_run(run, config=log) if log is not None else None
    if logger is not None:

        def hook(r, record) -> None:
            nonlocal hook_s
            t = time.perf_counter()
            logger.on_episode(r, record)
            hook_s += time.perf_counter() - t

        run.on_episode = hook
    started, cpu = time.perf_counter(), time.process_time()
    result = run.run(progress=False)
    if logger is not None:
        t = time.perf_counter()
        logger.close()
        hook_s += time.perf_counter() - t
    wall, cpu = time.perf_counter() - started, time.process_time() - cpu
    rrd = folder / "train.rrd"
    return {
        "wall_s": wall,
        "cpu_s": cpu,
        "hook_s": hook_s,
        "rrd_bytes": rrd.stat().st_size if rrd.exists() else 0,
        "grasps": result.summary["distinct_grasps"],
        "trials": result.summary["grasp_trials"],
        "detailed": logger.detailed_episodes if logger is not None else 0,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--object", default=TrainConfig().object.name)
    parser.add_argument("--budget", type=int, default=TrainConfig().budget, help="grasp trials")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--detail-every", type=int, default=TrainingLogConfig().detail_every)
    parser.add_argument("--repeats", type=int, default=1)
    args = parser.parse_args()
    config = dataclasses.replace(
        TrainConfig(), object=ObjectConfig(name=args.object), budget=args.budget, seed=args.seed
    )
    log = TrainingLogConfig(detail_every=args.detail_every)
    print(
        f"object {args.object}, {args.budget} grasp trials, seed {args.seed}, detail every "
        f"{args.detail_every}, {args.repeats} repeat(s)"
    )
    off, on = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.repeats):
            off.append(one_run(config, Path(tmp) / f"off{i}", None))
            on.append(one_run(config, Path(tmp) / f"on{i}", log))
    for a, b in zip(off, on, strict=True):
        if (a["grasps"], a["trials"]) != (b["grasps"], b["trials"]):
            raise SystemExit(f"the runs differ: {a} vs {b}")
    wall_off = statistics.median(r["wall_s"] for r in off)
    wall_on = statistics.median(r["wall_s"] for r in on)
    hook = statistics.median(r["hook_s"] for r in on)
    cpu_off = statistics.median(r["cpu_s"] for r in off)
    cpu_on = statistics.median(r["cpu_s"] for r in on)
    print(f"grasps {off[0]['grasps']}, trials {off[0]['trials']} (identical with and without)")
    print(
        f"without rerun: {wall_off:.2f} s   with rerun: {wall_on:.2f} s   "
        f"ratio {wall_on / wall_off:.3f}"
    )
    print(
        f"CPU time without: {cpu_off:.2f} s   with: {cpu_on:.2f} s   ratio {cpu_on / cpu_off:.3f}"
    )
    print(
        f"inside the logger: {hook:.2f} s = {100 * hook / wall_off:.1f} % of the run without it "
        f"({on[0]['detailed']} episodes in full)"
    )
    print(f"train.rrd: {on[0]['rrd_bytes'] / 1e6:.2f} MB")


if __name__ == "__main__":
    main()
