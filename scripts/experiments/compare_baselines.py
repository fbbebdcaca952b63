"""The cascade against the baselines at one budget: stable grasps, GraspIt!-distinct grasps,
physics evaluations and CPU seconds per method, and the ratios cascade / baseline in
GraspIt!-distinct grasps per physics evaluation and per CPU second.

Each method runs in its own process (``--jobs`` at a time) with the run's defaults
(`TrainConfig()`, i.e. the default lattice) unless ``--config`` says otherwise; CPU seconds
are the process's own (``time.process_time``) from building the run to its end. A method
whose result file exists is not run again, so an interrupted comparison goes on where it
stopped.

    python scripts/experiments/compare_baselines.py --object mug --budget 2000 --seed 0 \\
        --out /tmp/baselines
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

METHODS = ("cascade", "random", "surface", "annealing", "brute-force", "td-lambda")


def run_one(method: str, args: argparse.Namespace) -> None:
    """One method in this process; writes OUT/METHOD.json."""
    import dataclasses

    from grasp_rl.core.configio import load_toml
    from grasp_rl.training.config import ObjectConfig, TrainConfig
    from grasp_rl.training.run import start_run

    base = load_toml(TrainConfig, args.config) if args.config else TrainConfig()
    config = dataclasses.replace(
        base,
        method=method,
        object=ObjectConfig(args.object),
        budget=args.budget,
        seed=args.seed,
        episodes=args.budget * 50,
    )
    folder = args.out / method
    folder.mkdir(parents=True, exist_ok=True)
    cpu, wall = time.process_time(), time.perf_counter()
    result = start_run(config, folder).run(progress=False)
    cpu, wall = time.process_time() - cpu, time.perf_counter() - wall
    record = {"method": method, "cpu_s": cpu, "process_wall_s": wall, **result.summary}
    (args.out / f"{method}.json").write_text(json.dumps(record, indent=2) + "\n")


def table(results: dict[str, dict[str, Any]], reference: str) -> str:
    """Markdown: per method the counts and costs, and the reference's advantage."""
    ref = results.get(reference)
    lines = [
        "| method | stable | GraspIt!-distinct | physics evals | CPU s | distinct / 1000 evals "
        f"| distinct / CPU min | {reference} / it, per eval | per CPU s |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for method, r in results.items():
        g, phys, cpu = r["graspit_distinct_grasps"], r["physics_evaluations"], r["cpu_s"]
        per_eval, per_cpu = g / max(phys, 1), g / max(cpu, 1e-9)
        ratio_eval = ratio_cpu = "—"
        if ref is not None and method != reference:
            ref_eval = ref["graspit_distinct_grasps"] / max(ref["physics_evaluations"], 1)
            ref_cpu = ref["graspit_distinct_grasps"] / max(ref["cpu_s"], 1e-9)
            ratio_eval = f"{ref_eval / per_eval:.1f}" if per_eval else "∞"
            ratio_cpu = f"{ref_cpu / per_cpu:.1f}" if per_cpu else "∞"
        lines.append(
            f"| {method} | {r['distinct_grasps']} | {g} | {phys} | {cpu:.0f} | "
            f"{1000 * per_eval:.1f} | {60 * per_cpu:.2f} | {ratio_eval} | {ratio_cpu} |"
        )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--object", default="mug")
    parser.add_argument("--budget", type=int, default=2000, help="grasp trials per method")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--methods", nargs="+", default=list(METHODS))
    parser.add_argument("--config", type=Path, help="TOML settings (default: TrainConfig())")
    parser.add_argument("--jobs", type=int, default=1, help="methods run at the same time")
    parser.add_argument("--out", type=Path, default=Path("/tmp/compare_baselines"))
    parser.add_argument("--one", help=argparse.SUPPRESS)  # a child: run this method only
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    if args.one:
        run_one(args.one, args)
        return

    todo = [m for m in args.methods if not (args.out / f"{m}.json").exists()]
    child = [sys.executable, __file__, "--object", args.object, "--budget", str(args.budget)]
    child += ["--seed", str(args.seed), "--out", str(args.out)]
    if args.config:
        child += ["--config", str(args.config)]
    running: list[tuple[str, subprocess.Popen]] = []
    while todo or running:
        while todo and len(running) < args.jobs:
            method = todo.pop(0)
            log = open(args.out / f"{method}.log", "w")  # the child's output, kept
            running.append(
                (method, subprocess.Popen([*child, "--one", method], stdout=log, stderr=log))
            )
            print(f"started {method}", flush=True)
        for method, proc in list(running):
            if proc.poll() is not None:
                running.remove((method, proc))
                print(f"{method}: exit {proc.returncode}", flush=True)
        time.sleep(1.0)

    results = {}
    for method in args.methods:
        path = args.out / f"{method}.json"
        if path.exists():
            results[method] = json.loads(path.read_text())
    print(f"{args.object}, seed {args.seed}, {args.budget} grasp trials")
    print(table(results, "cascade"))
    extra = results.get("annealing")
    if extra:
        rate = extra["energy_evaluations"] / max(extra["annealing_cpu_s"], 1e-9)
        print(
            f"annealing: {extra['annealing_runs']} runs, {extra['energy_evaluations']} energy "
            f"evaluations in {extra['annealing_cpu_s']:.0f} CPU s ({rate:.0f} per second)"
        )
    (args.out / "table.md").write_text(table(results, "cascade") + "\n")


if __name__ == "__main__":
    main()
