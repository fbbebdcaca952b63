"""The results report: every method on several objects, seeds and lattices; distinct grasps
against physics evaluations and CPU seconds, held grasps after verification, and the paper's
two figures (found grasps against episodes: cutoff against no cutoff; RL against brute force).
Writes a Markdown report (default docs/results.md) and, with matplotlib installed
(``pip install matplotlib``), its plots as SVG beside it.

Each task (object, lattice, method, seed) runs in its own process, ``--jobs`` at a time, on
one core (``workers = 1``), to ``--budget`` grasp trials (the cascade to ``--cascade-factor``
times that, 2 by default: it tries cells again, answered from the cache, and so spends about
half as many physics evaluations per trial). After every episode it records
(grasp trials, physics evaluations, CPU seconds of the process), so every budget up to the
run's is read off one run; then it verifies its grasps (lift and six-way hold, the default
protocol). "Distinct" is GraspIt!'s rule (two grasps are the same when
max(|dt| / maxRadius, 0.5 angle / pi) < 0.2), counted greedily in the order found; "held" are
those of them that hold in all six directions (only the distinct grasps are verified). A
finished task leaves OUT/TASK.json and is not run again, so an interrupted report goes on
where it stopped, and the report names the planned runs not done yet (``--report-only``
writes it from what is done). OUT is ``docs/results/runs`` by default: the runs' results are
kept with the report (a thinned trace, the grasps' trial, episode, distinct and held), so it
can be rewritten and extended later; the runs' folders and logs go to ``--work``.

Lattices: ``default`` (1 cm / 30 deg / five spreads, `TrainConfig`'s) and ``coarse`` (2 cm /
90 deg / three spreads, the paper's scale). Methods: every registered one (``dqn`` needs the
``[deep]`` extra; ``td-lambda`` with its default remedies, `[tabular]`), plus
``td-lambda-plain`` (the paper's monolithic learner, no remedies) and
``td-lambda-plain-nocut`` (the same without the value cutoff), for the paper's figures, and
``cascade-distinct``, ``random-distinct``, ``annealing-distinct``: the search for distinct
grasps only (``[env] distinct``, ``--distinct``). The continuous-pose methods (surface,
annealing) do not use the lattice and run under ``default`` only.

    python scripts/experiments/results_report.py --objects mug phone box bottle \\
        --seeds 0 1 2 --budget 10000 --jobs 2
    python scripts/experiments/results_report.py --quick --out runs/report-quick \\
        --report runs/report-quick.md
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from report_plots import plots
from report_tables import RATIO_MARKS, coverage, ratios_at, tables
from report_tasks import (
    CONTINUOUS,
    LATTICES,
    METHODS,
    base_method,
    load_tasks,
    task_name,
    thin_trace,
)

from grasp_rl.core.atomic import atomic_write

EPISODES_PER_TRIAL = 5
"""Episodes a run may take per grasp trial of its budget: a learner that circles without
grasping (the plain monolithic one on a small lattice, once its grasps are cut off) stops
there, at the trials it reached."""


# -- one task, in its own process ---------------------------------------------------------------
def run_task(
    obj: str, lattice: str, method: str, seed: int, budget: int, out: Path, work: Path
) -> None:
    import dataclasses
    import resource

    from grasp_rl.core.configio import from_dict
    from grasp_rl.graspset import load_h5, max_radius
    from grasp_rl.graspset.cluster import graspit_distinct
    from grasp_rl.training.config import ObjectConfig, TrainConfig
    from grasp_rl.training.run import start_run
    from grasp_rl.verify.verifier import verify_grasps

    def cpu() -> float:
        own = resource.getrusage(resource.RUSAGE_SELF)
        return own.ru_utime + own.ru_stime

    data: dict[str, Any] = {
        "method": "td-lambda" if method.startswith("td-lambda") else base_method(method),
        "object": {"name": obj},
        "budget": budget,
        "seed": seed,
        "episodes": budget * EPISODES_PER_TRIAL,
        "workers": 1,
    }
    if LATTICES[lattice] is not None:
        data["grid"] = LATTICES[lattice]
    if method.startswith("td-lambda-plain"):  # the paper's learner: no remedies
        data["tabular"] = {
            "move_reward": 0.0,
            "grasp_start_p": 0.0,
            "start_at_contacts": False,
            "random_start_p": 0.0,
        }
    if method.endswith("-nocut"):
        data["agent"] = {"cutoff": False}
    if method.endswith("-distinct"):
        data["env"] = {"distinct": True}
    config = from_dict(TrainConfig, data)
    config = dataclasses.replace(config, object=ObjectConfig(obj))
    folder = work / task_name(obj, lattice, method, seed)
    folder.mkdir(parents=True, exist_ok=True)
    trace: list[tuple[int, int, int, float]] = []  # episode, trials, physics, CPU s

    def record(run, rec) -> None:
        physics = sum(e.physics_evaluations for e in run._evaluators())
        trace.append((rec.episode, run._grasp_trials(), physics, cpu() - start))

    start = cpu()
    run = start_run(config, folder, on_episode=record)
    summary = run.run(progress=False).summary
    search_cpu = cpu() - start
    grasps = load_h5(folder / "grasps.h5")
    radius = max_radius(run.obj.mesh, run.obj.com)
    order = list(grasps)
    transforms = [g.transform for g in order]
    distinct = sorted(int(i) for i in graspit_distinct(transforms, radius)) if order else []
    # Only the distinct grasps are verified: the tables count held grasps among them.
    t0 = cpu()
    verified = verify_grasps(grasps, run.obj, indices=distinct, workers=1).results
    verify_cpu = cpu() - t0
    held_of = {i: bool(verified[i].object_in_gripper == 1.0) for i in distinct}
    record_out = {
        "task": task_name(obj, lattice, method, seed),
        "object": obj,
        "lattice": lattice,
        "method": method,
        "seed": seed,
        "budget": budget,
        "summary": summary,
        "search_cpu_s": search_cpu,
        "verify_cpu_s": verify_cpu,
        "trace": trace,
        "grasps": {  # one column per field, in the order found
            "trial": [int(g.trial) for g in order],
            "episode": [int(g.episode) for g in order],
            "distinct": [int(i in held_of) for i in range(len(order))],
            "held": [int(held_of.get(i, False)) for i in range(len(order))],
        },
    }
    record_out["trace"] = thin_trace(trace)
    with atomic_write(out / f"{record_out['task']}.json") as tmp:
        tmp.write_text(json.dumps(record_out, separators=(",", ":")) + "\n")


def write_report(
    tasks: list[dict], path: Path, command: str, note: str = "", planned: list[str] = ()
) -> None:
    objects = sorted({t["object"] for t in tasks})
    seeds = sorted({t["seed"] for t in tasks})
    budgets: dict[int, int] = {}
    for t in tasks:
        budget = t.get("budget", t["summary"]["grasp_trials"])
        budgets[budget] = budgets.get(budget, 0) + 1
    budget_text = ", ".join(
        f"{b:,} ({n} run{'s' if n != 1 else ''})" for b, n in sorted(budgets.items())
    )
    lines = [
        "# Results",
        "",
        "Written by `scripts/experiments/results_report.py` (its docstring says what is run and "
        "how it is counted) with:",
        "",
        f"    {command}",
        "",
        f"Objects: {', '.join(objects)}; seeds: {', '.join(map(str, seeds))}; {len(tasks)} "
        f"runs; budgets in grasp trials: {budget_text}. Every run on one core; CPU seconds are "
        "the run's own process, on a shared machine.",
        "",
        *([note, ""] if note else []),
        *coverage(tasks, list(planned)),
        "## Distinct grasps by budget",
        "",
        *tables(tasks),
        *[
            line
            for mark in RATIO_MARKS
            for line in (
                f"## The cascade against each method at {mark:,} physics evaluations "
                "(default lattice)",
                "",
                "Means over the seeds on which both runs reached the mark; the ratio per CPU "
                "second is that of the mean distinct grasps per CPU second of the search up to "
                "the mark.",
                "",
                *ratios_at(tasks, mark),
                "",
            )
        ],
        "## Plots",
        "",
        # docs/results.md names its plots plainly; another report prefixes them with its name.
        *plots(tasks, path.parent / "results", "" if path.stem == "results" else f"{path.stem}-"),
    ]
    with atomic_write(path) as tmp:
        tmp.write_text("\n".join(lines) + "\n")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--objects", nargs="+", default=["mug", "phone", "box", "bottle"])
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument("--lattices", nargs="+", default=list(LATTICES), choices=list(LATTICES))
    parser.add_argument("--methods", nargs="+", default=list(METHODS), choices=list(METHODS))
    parser.add_argument("--budget", type=int, default=10_000, help="grasp trials per run")
    parser.add_argument(
        "--cascade-factor", type=float, default=2.0, help="the cascade's trials per --budget trial"
    )
    parser.add_argument("--jobs", type=int, default=1, help="runs at the same time")
    parser.add_argument(
        "--out", type=Path, default=Path("docs/results/runs"), help="one JSON per finished run"
    )
    parser.add_argument(
        "--work", type=Path, default=Path("runs/report"), help="the runs' folders and logs"
    )
    parser.add_argument("--report", type=Path, default=Path("docs/results.md"))
    parser.add_argument("--quick", action="store_true", help="mug and phone, seed 0, 2000 trials")
    parser.add_argument("--report-only", action="store_true", help="write the report, run nothing")
    parser.add_argument("--note", default="", help="a paragraph for the top of the report")
    parser.add_argument("--task", nargs=4, help=argparse.SUPPRESS)  # a child: one task
    args = parser.parse_args()
    if args.quick:
        args.objects, args.seeds, args.budget = ["mug", "phone"], [0], 2000
    args.out.mkdir(parents=True, exist_ok=True)
    args.work.mkdir(parents=True, exist_ok=True)
    if args.task:
        obj, lattice, method, seed = args.task
        run_task(obj, lattice, method, int(seed), args.budget, args.out, args.work)
        return
    if "dqn" in args.methods:
        try:
            import torch  # noqa: F401
        except ImportError:
            print("dqn left out: torch is not installed (pip install -e '.[deep]')", flush=True)
            args.methods = [m for m in args.methods if m != "dqn"]
    planned = [
        (o, lat, m, s)
        for o in args.objects
        for lat in args.lattices
        for m in args.methods
        for s in args.seeds
        if not (lat != "default" and base_method(m) in CONTINUOUS)
    ]
    todo = [t for t in planned if not (args.out / f"{task_name(*t)}.json").exists()]
    total = len(todo)
    running: list[tuple[tuple, subprocess.Popen, float]] = []
    done = 0
    while not args.report_only and (todo or running):
        while todo and len(running) < args.jobs:
            task = todo.pop(0)
            log = open(args.work / f"{task_name(*task)}.log", "w")
            budget = args.budget
            if base_method(task[2]) == "cascade":
                budget = int(round(args.cascade_factor * budget))
            child = [sys.executable, __file__, "--budget", str(budget)]
            child += ["--out", str(args.out), "--work", str(args.work)]
            proc = subprocess.Popen([*child, "--task", *map(str, task)], stdout=log, stderr=log)
            running.append((task, proc, time.perf_counter()))
        for item in list(running):
            task, proc, started = item
            if proc.poll() is not None:
                running.remove(item)
                done += 1
                status = (
                    "done" if proc.returncode == 0 else f"FAILED (exit {proc.returncode}, see log)"
                )
                print(
                    f"[{done}/{total}] {task_name(*task)}: {status} in "
                    f"{time.perf_counter() - started:.0f} s",
                    flush=True,
                )
        time.sleep(0.5)
    tasks = load_tasks(args.out)
    if not tasks:
        sys.exit("no finished runs to report")
    shown = list(sys.argv[1:])
    if "--note" in shown:  # the note is not part of the command
        i = shown.index("--note")
        del shown[i : i + 2]
    command = "python scripts/experiments/results_report.py " + " ".join(shown)
    write_report(tasks, args.report, command, args.note, [task_name(*t) for t in planned])
    print(f"wrote {args.report} from {len(tasks)} runs", flush=True)


if __name__ == "__main__":
    main()
