"""The deep Q-learner against the cascade and uniform random search, and transfer to new
objects, at equal physics evaluations.

Two experiments, each run through the command line in its own subprocess, as a user would:

1. **Search** (per test object and seed): ``grasp-rl bench --method M`` for M in ``dqn``
   (from a random network), ``cascade`` and ``random`` (uniformly random reachable cells,
   without replacement), on the default lattice.
2. **Transfer** (per seed): ``grasp-rl pretrain`` one network over the pretraining objects
   (``--pretrain``, default box, cylinder, bottle, sphere; ``--pretrain-budget`` trials each),
   then ``grasp-rl bench --method dqn`` on each test object starting from it (``dqn-init``,
   the weights given by ``[dqn] init`` in the run's config file): the same network and
   settings as ``dqn``, which is the from-scratch baseline.

Each run's grasps are then verified (``grasp-rl verify --robust-samples 0``: lift and the
six-direction hold) unless ``--no-verify``. For every run and every mark N of ``--evals``
(default 500 and 2000) the script reads, among the grasps found within the first N physics
evaluations (``curve.csv``: the last trial at which physics_evaluations <= N; the grasps
carry their trial): stable grasps, GraspIt!-distinct grasps (GraspIt!'s greedy count,
`grasp_rl.graspset.counts`), grasps held in all six directions and their GraspIt! count;
and per run the CPU seconds of the search (children's rusage, user + system) and of the
verification. A run that ended before N physics evaluations (its budget of trials spent:
the cascade repeats cells, whose outcome is cached) is reported at what it reached, marked.

Budgets: every search gets ``--trial-factor`` × max(evals) grasp trials (default 1.1; the
cascade ``--cascade-trial-factor``, default 2.0, as it tries cells again), so that each
reaches the last mark. The folders live under ``--out``
(``OBJECT-METHOD-sSEED/`` with ``search/``, ``result.json``; ``pretrain-sSEED.pt``); a run
whose ``result.json`` exists is skipped. ``--json FILE`` writes every row; ``--markdown FILE``
the mean ± sd table, the transfer ratios and the runs, as docs/results_dqn.md. Example (the
issue's reduced run: one seed, the mug and the phone)::

    python scripts/experiments/compare_dqn.py --objects mug phone --seeds 0 \\
        --evals 500 2000 --out /tmp/compare_dqn --json /tmp/compare_dqn.json
"""

from __future__ import annotations

import argparse
import json
import math
import resource
import shutil
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w

from grasp_rl.graspset import load_grasp_file, max_radius
from grasp_rl.graspset.counts import grasp_counts, held_all_six
from grasp_rl.training import rundir

METHODS = ("dqn", "cascade", "random")
RESULT = "result.json"


def cli(*args: object) -> list[str]:
    return [sys.executable, "-m", "grasp_rl.cli", *map(str, args)]


def timed(command: list[str], log: Path) -> dict[str, float]:
    """Run `command` (output to `log`); its CPU seconds (children's rusage) and wall."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    with log.open("w", encoding="utf-8") as out:
        done = subprocess.run(command, stdout=out, stderr=subprocess.STDOUT, cwd=log.parent)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode != 0:
        sys.exit(f"failed (exit {done.returncode}): {' '.join(command)}\nsee {log}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {"cpu_s": round(cpu, 2), "wall_s": round(wall, 2)}


def marks_of(run: Path, evals: list[int]) -> dict[int, dict[str, Any]]:
    """Per mark N: the grasps found within the first N physics evaluations, counted."""
    rows = rundir.read_curve(run)
    grasp_set = load_grasp_file(run / rundir.GRASPS)
    radius = max_radius(grasp_set.load_mesh(), grasp_set.com)
    verified = any(g.verified for g in grasp_set)
    out = {}
    for n in evals:
        within = [r for r in rows if r["physics_evaluations"] <= n]
        last = within[-1] if within else {"grasp_trials": 0, "physics_evaluations": 0}
        trial = last["grasp_trials"]
        found = [g for g in grasp_set if g.trial is not None and g.trial <= trial]
        counts = grasp_counts(found, radius)
        held = held_all_six(found)
        out[n] = {
            "physics_evaluations": last["physics_evaluations"],
            "reached": last["physics_evaluations"] >= n,
            "grasp_trials": trial,
            "stable": counts.grasps,
            "graspit_distinct": counts.graspit_distinct,
            "held": len(held) if verified else None,
            "held_graspit_distinct": grasp_counts(held, radius).graspit_distinct
            if verified
            else None,
        }
    return out


def search(
    root: Path,
    obj: str,
    method: str,
    seed: int,
    budget: int,
    evals: list[int],
    init: Path | None,
    verify_workers: int | None,
) -> dict[str, Any]:
    """One bench run (from the weights `init`, if given) and its verification (with
    `verify_workers` processes; None: none); its result row (cached in result.json)."""
    label = "dqn-init" if init is not None else method
    run_dir = root / f"{obj}-{label}-s{seed}"
    result_file = run_dir / RESULT
    if result_file.is_file():
        print(f"{run_dir.name}: done before, skipped", flush=True)
        return json.loads(result_file.read_text(encoding="utf-8"))
    if run_dir.exists():
        shutil.rmtree(run_dir)
    run_dir.mkdir(parents=True)
    out = run_dir / "search"
    command = cli(
        "bench", "--object", obj, "--method", method, "--budget", budget, "--seed", seed,
        "--out", out, "--quiet", "--no-rerun",
    )  # fmt: skip
    if init is not None:
        config = run_dir / "config.toml"
        config.write_text(tomli_w.dumps({"dqn": {"init": str(init.resolve())}}))
        command += ["--config", str(config)]
    print(f"{run_dir.name}: search ({budget} trials) ...", flush=True)
    searched = timed(command, run_dir / "search.log")
    summary = json.loads((out / rundir.SUMMARY).read_text(encoding="utf-8"))
    checked = None
    if verify_workers is not None and summary["distinct_grasps"]:
        print(f"{run_dir.name}: verify {summary['distinct_grasps']} grasps ...", flush=True)
        verify = cli(
            "verify", out / rundir.GRASPS, "--workers", verify_workers, "--robust-samples", 0,
            "--quiet",
        )  # fmt: skip
        checked = timed(verify, run_dir / "verify.log")
    result = {
        "object": obj,
        "method": label,
        "seed": seed,
        "budget": budget,
        "search_cpu_s": searched["cpu_s"],
        "search_wall_s": searched["wall_s"],
        "verify_cpu_s": None if checked is None else checked["cpu_s"],
        "grasp_trials": summary["grasp_trials"],
        "physics_evaluations": summary["physics_evaluations"],
        "marks": {str(n): v for n, v in marks_of(out, evals).items()},
        "init": None if init is None else str(init),
        "command": " ".join(command),
    }
    result_file.write_text(json.dumps(result, indent=2), encoding="utf-8")
    return result


def pretrain(root: Path, objects: list[str], seed: int, budget: int) -> tuple[Path, dict]:
    weights = root / f"pretrain-s{seed}.pt"
    done = root / f"pretrain-s{seed}.json"
    if weights.is_file() and done.is_file():
        print(f"{weights.name}: done before, skipped", flush=True)
        return weights, json.loads(done.read_text(encoding="utf-8"))
    command = cli(
        "pretrain", *objects, "--budget", budget, "--seed", seed, "--out", weights, "--force",
        "--quiet",
    )  # fmt: skip
    print(f"{weights.name}: pretrain on {' '.join(objects)} ({budget} trials each) ...", flush=True)
    timing = timed(command, root / f"pretrain-s{seed}.log")
    record = {"objects": objects, "budget": budget, "seed": seed, **timing}
    done.write_text(json.dumps(record, indent=2), encoding="utf-8")
    return weights, record


def table(rows: list[dict[str, Any]], evals: list[int]) -> str:
    head = f"{'object':8s} {'method':9s} {'seed':>4s} {'cpu_s':>7s}"
    for n in evals:
        head += f" | @{n}: {'stable':>6s} {'gdist':>5s} {'held':>4s} {'hgd':>4s}"
    lines = [head, "-" * len(head)]
    for r in rows:
        line = f"{r['object']:8s} {r['method']:9s} {r['seed']:4d} {r['search_cpu_s']:7.1f}"
        for n in evals:
            m = r["marks"][str(n)]
            short = "" if m["reached"] else "*"
            held = "-" if m["held"] is None else m["held"]
            hgd = "-" if m["held_graspit_distinct"] is None else m["held_graspit_distinct"]
            line += (
                f" | {'':>{len(str(n)) + 2}s}{m['stable']:>5d}{short:1s} "
                f"{m['graspit_distinct']:>5d} {held!s:>4s} {hgd!s:>4s}"
            )
        lines.append(line)
    lines.append("* ended before the mark (at its last physics evaluation)")
    return "\n".join(lines)


def mean_sd(values: list[float]) -> str:
    """'mean ± sd' over seeds (sample sd; '-' where nothing was measured)."""
    v = np.array([x for x in values if x is not None], dtype=float)
    if not v.size:
        return "-"
    sd = float(v.std(ddof=1)) if v.size > 1 else 0.0
    return f"{v.mean():.1f} ± {sd:.1f}"


def summary_table(rows: list[dict[str, Any]], evals: list[int]) -> str:
    """Markdown: per object and method, mean ± sd over the seeds of stable, GraspIt!-distinct
    and held grasps at each mark, and of the search's CPU seconds."""
    head = "| object | method | seeds |"
    rule = "|---|---|---:|"
    for n in evals:
        head += f" stable @{n} | distinct @{n} | held @{n} |"
        rule += "---:|---:|---:|"
    head += " search CPU s |"
    rule += "---:|"
    lines = [head, rule]
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault((r["object"], r["method"]), []).append(r)
    for (obj, method), group in sorted(groups.items()):
        line = f"| {obj} | {method} | {len(group)} |"
        for n in evals:
            marks = [r["marks"][str(n)] for r in group]
            line += (
                f" {mean_sd([m['stable'] for m in marks])} |"
                f" {mean_sd([m['graspit_distinct'] for m in marks])} |"
                f" {mean_sd([m['held'] for m in marks])} |"
            )
        line += f" {mean_sd([r['search_cpu_s'] for r in group])} |"
        lines.append(line)
    return "\n".join(lines)


def mean_stable(rows: list[dict[str, Any]], obj: str, method: str, mark: int) -> float:
    """Mean over seeds of the stable grasps of `method` on `obj` at `mark` (nan: no run)."""
    values = [
        r["marks"][str(mark)]["stable"]
        for r in rows
        if r["object"] == obj and r["method"] == method
    ]
    return float(np.mean(values)) if values else float("nan")


def transfer_ratios(rows: list[dict[str, Any]], evals: list[int]) -> list[str]:
    """Per test object and mark: mean stable grasps from pretrained weights ÷ from scratch,
    and the cascade's."""
    lines = []
    for obj in sorted({r["object"] for r in rows if r["method"] == "dqn-init"}):
        for n in evals:
            init, scratch = mean_stable(rows, obj, "dqn-init", n), mean_stable(rows, obj, "dqn", n)
            if math.isnan(scratch):
                ratio = "no from-scratch run"
            elif scratch > 0:
                ratio = f"{init / scratch:.2f}×"
            else:
                ratio = "no ratio: from scratch found none"
            lines.append(
                f"- {obj} @{n}: pretrained {init:.1f} against from scratch {scratch:.1f} "
                f"stable grasps ({ratio}); the cascade {mean_stable(rows, obj, 'cascade', n):.1f}"
            )
    return lines


def report(
    rows: list[dict[str, Any]],
    pretrained: list[dict[str, Any]],
    evals: list[int],
    args: argparse.Namespace,
) -> str:
    seeds = " ".join(str(s) for s in args.seeds)
    command = (
        f"python scripts/experiments/compare_dqn.py --objects {' '.join(args.objects)} "
        f"--seeds {seeds} --evals {' '.join(str(n) for n in evals)} --out DIR "
        f"--markdown docs/results_dqn.md"
    )
    parts = [
        "# The deep Q-learner against the cascade and random search, and transfer",
        "",
        f"Written by `{command}` (runs cached in DIR; the seeds may run side by side as "
        "separate commands on one DIR, then this one prints and writes them all). Default "
        "lattice; every figure at the given number of physics evaluations; mean ± sample sd "
        "over the seeds; *distinct*: GraspIt!'s rule; *held*: held in all six directions "
        "(`grasp-rl verify`). `dqn-init` is the same network and settings as `dqn`, started "
        f"from weights pretrained on {', '.join(args.pretrain)} ({args.pretrain_budget} trials "
        "each, `grasp-rl pretrain`). Search CPU is the whole budget's (the cascade's budget is "
        f"{args.cascade_trial_factor:g}× the last mark in trials, as it tries cells again).",
        "",
        summary_table(rows, evals),
        "",
        "## Transfer",
        "",
        *transfer_ratios(rows, evals),
        "",
        *(f"- pretraining, seed {r['seed']}: {r['cpu_s']:.0f} s CPU" for r in pretrained),
        "",
        "## Every run",
        "",
        "```",
        table(rows, evals),
        "```",
        "",
    ]
    return "\n".join(parts)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--objects", nargs="+", default=["mug", "phone"])
    ap.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    ap.add_argument("--evals", nargs="+", type=int, default=[500, 2000])
    ap.add_argument("--methods", nargs="+", default=list(METHODS), choices=METHODS)
    ap.add_argument("--pretrain", nargs="*", default=["box", "cylinder", "bottle", "sphere"])
    ap.add_argument("--pretrain-budget", type=int, default=1000, help="trials per object")
    ap.add_argument("--trial-factor", type=float, default=1.1)
    ap.add_argument("--cascade-trial-factor", type=float, default=2.0)
    ap.add_argument("--verify-workers", type=int, default=2)
    ap.add_argument("--no-verify", action="store_true")
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--json", type=Path)
    ap.add_argument("--markdown", type=Path, help="write the report (docs/results_dqn.md)")
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    evals = sorted(args.evals)
    budgets = {m: int(round(args.trial_factor * evals[-1])) for m in METHODS}
    budgets["cascade"] = int(round(args.cascade_trial_factor * evals[-1]))
    workers = None if args.no_verify else args.verify_workers
    rows, pretrained = [], []
    for seed in args.seeds:
        for obj in args.objects:
            for method in args.methods:
                budget = budgets[method]
                rows.append(search(args.out, obj, method, seed, budget, evals, None, workers))
        if args.pretrain:
            weights, record = pretrain(args.out, args.pretrain, seed, args.pretrain_budget)
            pretrained.append(record)
            for obj in args.objects:
                budget = budgets["dqn"]
                rows.append(search(args.out, obj, "dqn", seed, budget, evals, weights, workers))
    print(table(rows, evals))
    print()
    print(summary_table(rows, evals))
    for record in pretrained:
        print(f"pretrain seed {record['seed']}: {record['cpu_s']:.1f} s CPU")
    if args.markdown:
        args.markdown.write_text(report(rows, pretrained, evals, args), encoding="utf-8")
    if args.json:
        args.json.write_text(
            json.dumps({"rows": rows, "pretrain": pretrained}, indent=2), encoding="utf-8"
        )


if __name__ == "__main__":
    main()
