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
import math
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

LATTICES = {
    "default": None,  # TrainConfig's grid
    "coarse": {
        "position_step": 0.02,
        "angle_step_deg": 90.0,
        "spread_levels_deg": [0.0, 90.0, 180.0],
    },
}
METHODS = (
    "cascade",
    "cascade-distinct",
    "td-lambda",
    "td-lambda-plain",
    "td-lambda-plain-nocut",
    "brute-force",
    "random",
    "random-distinct",
    "surface",
    "annealing",
    "annealing-distinct",
    "dqn",
)
CONTINUOUS = ("surface", "annealing")
"""Methods in continuous poses: the lattice does not change them, so they run on the default
one only."""
EPISODES_PER_TRIAL = 5
"""Episodes a run may take per grasp trial of its budget: a learner that circles without
grasping (the plain monolithic one on a small lattice, once its grasps are cut off) stops
there, at the trials it reached."""
CHECKPOINTS = (500, 1000, 2000, 5000, 10_000)
"""Physics evaluations at which the tables read the runs."""
RATIO_MARKS = (2000, 10_000)
"""Physics evaluations at which the cascade is set against each method."""


def base_method(method: str) -> str:
    """The registered method a report method runs (``-distinct``: with ``[env] distinct``)."""
    return method.removesuffix("-distinct")


def task_name(obj: str, lattice: str, method: str, seed: int) -> str:
    return f"{obj}-{lattice}-{method}-s{seed}"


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
    tmp = out / f".{record_out['task']}.json.tmp"
    tmp.write_text(json.dumps(record_out, separators=(",", ":")) + "\n")
    tmp.replace(out / f"{record_out['task']}.json")


TRACE_STEP = 25
"""The stored trace keeps the first row at or past every multiple of this many physics
evaluations (and the last row): exact at every checkpoint, fine enough for the plots."""


def thin_trace(trace: list) -> list:
    kept, next_mark = [], 0
    for row in trace:
        if row[2] >= next_mark:
            kept.append(list(row))
            next_mark = (row[2] // TRACE_STEP + 1) * TRACE_STEP
    if trace and (not kept or kept[-1] != list(trace[-1])):
        kept.append(list(trace[-1]))
    return kept


# -- reading the tasks -----------------------------------------------------------------------------
def at_physics(task: dict, physics: int) -> dict[str, float] | None:
    """Counts of `task` once it had spent `physics` evaluations (None: it never got there)."""
    trace = task["trace"]
    if not trace or trace[-1][2] < physics:
        return None
    row = next(r for r in trace if r[2] >= physics)
    trials, cpu = row[1], row[3]
    found = [g for g in task["grasps"] if g["trial"] <= trials]
    return {
        "stable": len(found),
        "distinct": sum(g["distinct"] for g in found),
        "held": sum(g["held"] for g in found),
        "held_distinct": sum(g["held"] and g["distinct"] for g in found),
        "cpu_s": cpu,
        "trials": trials,
    }


def mean_spread(values: list[float]) -> str:
    if not values:
        return "—"
    mean = sum(values) / len(values)
    if len(values) == 1:
        return f"{mean:.0f}"
    sd = math.sqrt(sum((v - mean) ** 2 for v in values) / (len(values) - 1))
    return f"{mean:.0f} ± {sd:.0f}"


def load_task(path: Path) -> dict:
    """One finished task; its grasps as a list of records (stored one column per field)."""
    task = json.loads(path.read_text())
    columns = task["grasps"]
    if isinstance(columns, dict):
        keys = list(columns)
        task["grasps"] = [
            {k: bool(v) if k in ("distinct", "held") else v for k, v in zip(keys, row, strict=True)}
            for row in zip(*(columns[k] for k in keys), strict=True)
        ]
    return task


def load_tasks(out: Path) -> list[dict]:
    return [load_task(p) for p in sorted(out.glob("*.json"))]


def tables(tasks: list[dict]) -> list[str]:
    lines: list[str] = []
    groups = sorted({(t["object"], t["lattice"]) for t in tasks})
    for obj, lattice in groups:
        mine = [t for t in tasks if t["object"] == obj and t["lattice"] == lattice]
        seeds = sorted({t["seed"] for t in mine})
        lines += [
            f"### {obj}, {lattice} lattice ({len(seeds)} seed{'s' if len(seeds) > 1 else ''})",
            "",
            "GraspIt!-distinct grasps (held in all six among them) at each budget of physics "
            "evaluations, and at the end of the run; mean ± standard deviation over seeds; CPU "
            "seconds of the search to the end of the run.",
            "",
        ]
        reached = [c for c in CHECKPOINTS if any(at_physics(t, c) for t in mine)]
        columns = [f"{c:,} evals" for c in reached]
        columns += ["end of run: distinct (held)", "physics evals", "CPU s", "distinct / CPU min"]
        head = "| method | " + " | ".join(columns) + " |"
        lines += [head, "|---" * (len(reached) + 5) + "|"]
        for method in METHODS:
            runs = [t for t in mine if t["method"] == method]
            if not runs:
                continue
            cells = []
            last = None
            for c in reached:
                points = [p for p in (at_physics(t, c) for t in runs) if p is not None]
                if not points:
                    cells.append("—")
                    continue
                last = points
                cells.append(
                    f"{mean_spread([p['distinct'] for p in points])} "
                    f"({mean_spread([p['held_distinct'] for p in points])})"
                    + (f" [{len(points)} of {len(runs)}]" if len(points) < len(runs) else "")
                )
            distinct = [sum(g["distinct"] for g in t["grasps"]) for t in runs]
            held = [sum(g["distinct"] and g["held"] for g in t["grasps"]) for t in runs]
            cells.append(f"{mean_spread(distinct)} ({mean_spread(held)})")
            cells.append(mean_spread([t["summary"]["physics_evaluations"] for t in runs]))
            ends = [
                {"distinct": sum(g["distinct"] for g in t["grasps"]), "cpu_s": t["search_cpu_s"]}
                for t in runs
            ]
            last = ends
            cpu = mean_spread([p["cpu_s"] for p in last]) if last else "—"
            rate = (
                mean_spread([60 * p["distinct"] / max(p["cpu_s"], 1e-9) for p in last])
                if last
                else "—"
            )
            lines.append(f"| {method} | " + " | ".join(cells) + f" | {cpu} | {rate} |")
        lines.append("")
    return lines


def ratios_at(tasks: list[dict], mark: int) -> list[str]:
    """The cascade (and the cascade for distinct grasps) ÷ each method at `mark` physics
    evaluations, default lattice: mean distinct grasps, and mean distinct grasps per CPU
    second of the search to that mark, over the seeds on which both runs reached the mark."""
    lines = [
        f"| object | cascade | method | seeds | distinct at {mark:,}: cascade, method | "
        "cascade ÷ method, distinct per physics evaluation | per CPU second |",
        "|---|---|---|---|---|---|---|",
    ]

    def reached(runs: list[dict]) -> dict[int, dict]:
        points = {t["seed"]: at_physics(t, mark) for t in runs}
        return {seed: p for seed, p in points.items() if p is not None}

    def means(points: list[dict]) -> tuple[float, float]:
        distinct = sum(p["distinct"] for p in points) / len(points)
        rate = sum(p["distinct"] / max(p["cpu_s"], 1e-9) for p in points) / len(points)
        return distinct, rate

    for obj in sorted({t["object"] for t in tasks}):
        mine = [t for t in tasks if t["object"] == obj and t["lattice"] == "default"]
        by_method = {m: reached([t for t in mine if t["method"] == m]) for m in METHODS}
        for ref in ("cascade", "cascade-distinct"):
            for method in METHODS:
                seeds = sorted(by_method[ref].keys() & by_method[method].keys())
                if method == ref or not seeds:
                    continue
                ours = means([by_method[ref][s] for s in seeds])
                theirs = means([by_method[method][s] for s in seeds])
                fp = f"{ours[0] / theirs[0]:.1f}" if theirs[0] else "∞"
                fc = f"{ours[1] / theirs[1]:.1f}" if theirs[1] else "∞"
                lines.append(
                    f"| {obj} | {ref} | {method} | {len(seeds)} | {ours[0]:.0f}, {theirs[0]:.0f}"
                    f" | {fp} | {fc} |"
                )
    return lines


def plots(tasks: list[dict], folder: Path, prefix: str = "") -> list[str]:
    """SVG plots beside the report (matplotlib), their names starting with `prefix`; the
    Markdown lines that show them."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return [
            "(No plots: matplotlib is not installed; `pip install matplotlib` and run again.)",
            "",
        ]
    folder.mkdir(parents=True, exist_ok=True)
    shown = []
    for obj in sorted({t["object"] for t in tasks}):
        for lattice in ("default", "coarse"):
            mine = [t for t in tasks if t["object"] == obj and t["lattice"] == lattice]
            if not mine:
                continue
            fig, axes = plt.subplots(1, 2, figsize=(11, 4))
            for method in METHODS:
                runs = [t for t in mine if t["method"] == method]
                if not runs:
                    continue
                t = runs[0]  # first seed: one curve per method
                xs, ys, cs = [], [], []
                distinct_trials = sorted(g["trial"] for g in t["grasps"] if g["distinct"])
                k = 0
                for _, trials, physics, cpu in t["trace"]:
                    while k < len(distinct_trials) and distinct_trials[k] <= trials:
                        k += 1
                    xs.append(physics)
                    cs.append(cpu)
                    ys.append(k)
                axes[0].plot(xs, ys, label=method)
                axes[1].plot(cs, ys, label=method)
            axes[0].set_xlabel("physics evaluations")
            axes[1].set_xlabel("CPU seconds of the search")
            for ax in axes:
                ax.set_ylabel("GraspIt!-distinct grasps")
                ax.grid(alpha=0.3)
            axes[0].legend(fontsize=8)
            fig.suptitle(f"{obj}, {lattice} lattice, seed {mine[0]['seed']}")
            fig.tight_layout()
            name = f"{prefix}distinct-{obj}-{lattice}.svg"
            fig.savefig(folder / name)
            plt.close(fig)
            shown.append(f"![{obj}, {lattice} lattice]({folder.name}/{name})")
    # The paper's two figures: found grasps against episodes, on the coarse lattice.
    for title, methods, name in (
        (
            "found grasps against episodes: value cutoff and none",
            ("td-lambda-plain", "td-lambda-plain-nocut"),
            "paper-cutoff",
        ),
        (
            "found grasps against episodes: RL and brute force",
            ("td-lambda-plain", "td-lambda", "cascade", "brute-force"),
            "paper-rl-vs-brute",
        ),
    ):
        objs = sorted(
            {t["object"] for t in tasks if t["lattice"] == "coarse" and t["method"] in methods}
        )
        if not objs:
            continue
        fig, axes = plt.subplots(1, len(objs), figsize=(5.5 * len(objs), 4), squeeze=False)
        for ax, obj in zip(axes[0], objs, strict=True):
            for method in methods:
                runs = [
                    t
                    for t in tasks
                    if t["object"] == obj and t["lattice"] == "coarse" and t["method"] == method
                ]
                if not runs:
                    continue
                t = runs[0]
                episodes = sorted(g["episode"] for g in t["grasps"])
                ax.step(episodes, range(1, len(episodes) + 1), where="post", label=method)
            ax.set_xlabel("episodes")
            ax.set_ylabel("stable grasps found")
            ax.set_title(obj)
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8)
        fig.suptitle(title)
        fig.tight_layout()
        fig.savefig(folder / f"{prefix}{name}.svg")
        plt.close(fig)
        shown.append(f"![{title}]({folder.name}/{prefix}{name}.svg)")
    return [*shown, ""]


def coverage(tasks: list[dict], planned: list[str]) -> list[str]:
    """Which of the `planned` task names have no finished run yet, grouped by object, lattice
    and method."""
    done = {t["task"] for t in tasks}
    missing = [name for name in planned if name not in done]
    if not missing:
        return [f"All {len(planned)} runs this command plans are done.", ""]
    groups: dict[str, list[str]] = {}
    for name in missing:
        head, seed = name.rsplit("-s", 1)
        groups.setdefault(head, []).append(seed)
    return [
        f"Not run yet: {len(missing)} of the {len(planned)} runs this command plans "
        "(object-lattice-method: seeds):",
        "",
        *(f"- {head}: {', '.join(seeds)}" for head, seeds in groups.items()),
        "",
    ]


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
    tmp = path.with_suffix(".md.tmp")
    tmp.write_text("\n".join(lines) + "\n")
    tmp.replace(path)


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
