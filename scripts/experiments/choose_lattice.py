"""Choose the default lattice of the cascade: held grasps per CPU-minute of search and verify.

For each object, seed, trial budget and candidate lattice (finest position step, angle step,
spread levels; ``[cascade] stages = 3``, ``method = "cascade"``) it runs, each in its own
subprocess through the command line, exactly as a user would:

1. the search: ``grasp-rl bench --method cascade --config CFG.toml --budget N --out DIR``;
2. the check: ``grasp-rl verify --workers W`` on a copy of the grasp file (and the mesh
   beside it), which re-simulates every grasp: lift, then hold against gravity along +-x,
   +-y, +-z; ``object_in_gripper == 1`` marks a grasp held in all six directions.

and measures per run: stable grasps (``distinct_grasps`` of summary.json), grasps held in all
six directions, the GraspIt! count of distinct grasps (greedy, in the order of the grasp
file, with GraspIt!'s 0.2 threshold on max(|dt| / max_radius, 0.5 angle / pi), max_radius
from the object's mesh and centre of mass) among the stable and among the held grasps,
physics evaluations, the CPU seconds of the search and of the verification (the children's
resource usage before and after each subprocess: user + system, worker processes included),
and wall seconds; derived: held grasps per CPU-minute (search + verify). ``--no-verify``
runs the search only (to size a budget by its CPU time).

The run folders live under ``--out``: ``OBJECT-LATTICE-bBUDGET-sSEED/`` with ``search/`` (the
bench run folder), ``verify/`` (the verified copy) and ``result.json``; a run whose
``result.json`` exists is skipped, one that stopped half-way is redone from the step that
did not finish. Example::

    python scripts/experiments/choose_lattice.py --objects mug phone --out /tmp/lattice \\
        --json lattice.json
    python scripts/experiments/choose_lattice.py --objects mug --lattices B --no-verify \\
        --budgets 3000 4000 --out /tmp/lattice --json budget.json
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import shutil
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from grasp_rl.graspset import load_grasp_file, max_radius, n_graspit_distinct

SPREADS_DEG = (0.0, 45.0, 90.0, 135.0, 180.0)
LATTICES: dict[str, dict[str, Any]] = {
    "A": {"position_step": 0.01, "angle_step_deg": 30.0, "spread_levels_deg": SPREADS_DEG},
    "B": {"position_step": 0.01, "angle_step_deg": 45.0, "spread_levels_deg": SPREADS_DEG},
    "C": {"position_step": 0.015, "angle_step_deg": 30.0, "spread_levels_deg": SPREADS_DEG},
}
STAGES = 3
RESULT = "result.json"
SEARCH_DONE = "search.json"


def config_toml(lattice: dict[str, Any]) -> str:
    """The settings file of one lattice: everything else stays at its default."""
    spreads = ", ".join(f"{s:.1f}" for s in lattice["spread_levels_deg"])
    return (
        'method = "cascade"\n\n'
        "[grid]\n"
        f"position_step = {lattice['position_step']!r}\n"
        f"angle_step_deg = {lattice['angle_step_deg']!r}\n"
        f"spread_levels_deg = [{spreads}]\n\n"
        "[cascade]\n"
        f"stages = {STAGES}\n"
    )


def cli(*args: object) -> list[str]:
    return [sys.executable, "-m", "grasp_rl.cli", *map(str, args)]


def timed(command: list[str], log: Path) -> dict[str, float]:
    """Run `command` (output to `log`); its CPU seconds (children's rusage delta) and wall."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    with log.open("w", encoding="utf-8") as out:
        # From the log's folder: `python -m` puts the working folder first on sys.path, and a
        # checkout there would shadow the grasp_rl that PYTHONPATH or the environment names.
        done = subprocess.run(
            command, stdout=out, stderr=subprocess.STDOUT, cwd=log.parent, check=False
        )
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode != 0:
        sys.exit(f"failed (exit {done.returncode}): {' '.join(command)}\nsee {log}")
    user = after.ru_utime - before.ru_utime
    system = after.ru_stime - before.ru_stime
    return {"cpu_s": user + system, "user_s": user, "sys_s": system, "wall_s": wall}


def search(run_dir: Path, obj: str, lattice: str, budget: int, seed: int) -> dict[str, Any]:
    """The bench run (redone if an earlier one did not finish); its timing and summary."""
    done = run_dir / SEARCH_DONE
    if done.is_file():
        return json.loads(done.read_text(encoding="utf-8"))
    out = run_dir / "search"
    if out.exists():
        shutil.rmtree(out)
    cfg = run_dir / "config.toml"
    cfg.write_text(config_toml(LATTICES[lattice]), encoding="utf-8")
    command = cli(
        "bench", "--object", obj, "--method", "cascade", "--config", cfg,
        "--budget", budget, "--seed", seed, "--out", out, "--quiet",
    )  # fmt: skip
    timing = timed(command, run_dir / "search.log")
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    record = {"command": command, **timing, "summary": summary}
    done.write_text(json.dumps(record, indent=2), encoding="utf-8")
    return record


def verify(run_dir: Path, workers: int) -> dict[str, Any]:
    """Verify a fresh copy of the grasp file and its mesh (so a rerun starts clean)."""
    src, dest = run_dir / "search", run_dir / "verify"
    if dest.exists():
        shutil.rmtree(dest)
    dest.mkdir()
    grasps = load_grasp_file(src / "grasps.h5")
    shutil.copy2(src / "grasps.h5", dest / "grasps.h5")
    shutil.copy2(grasps.mesh_path(), dest / grasps.mesh_path().name)
    command = cli("verify", dest / "grasps.h5", "--workers", workers, "--quiet")
    return {"command": command, **timed(command, run_dir / "verify.log")}


def count(path: Path) -> dict[str, Any]:
    """Stable and held grasps of a grasp file, and the GraspIt! count of each (file order)."""
    grasp_set = load_grasp_file(path)
    radius = max_radius(grasp_set.load_mesh(), grasp_set.com)
    held = [g for g in grasp_set if g.object_in_gripper == 1.0]
    trials = np.array([-1 if g.trial is None else g.trial for g in grasp_set])
    return {
        "grasps_in_file": len(grasp_set),
        "verified": sum(g.verified for g in grasp_set),
        "held_all_six": len(held),
        "graspit_distinct_stable": n_graspit_distinct(grasp_set, radius),
        "graspit_distinct_held": n_graspit_distinct(held, radius),
        "max_radius_m": radius,
        "file_in_trial_order": bool(np.all(np.diff(trials) >= 0)),
    }


def run_one(
    root: Path, obj: str, lattice: str, budget: int, seed: int, workers: int, do_verify: bool
) -> dict[str, Any]:
    name = f"{obj}-{lattice}-b{budget}-s{seed}"
    run_dir = root / name
    result_file = run_dir / RESULT
    if result_file.is_file():
        result = json.loads(result_file.read_text(encoding="utf-8"))
        if result["verified"] or not do_verify:
            print(f"{name}: done before, skipped", flush=True)
            return result
    run_dir.mkdir(parents=True, exist_ok=True)
    print(f"{name}: search ...", flush=True)
    found = search(run_dir, obj, lattice, budget, seed)
    summary = found["summary"]
    print(
        f"{name}: search {found['cpu_s']:.1f} s CPU, {summary['distinct_grasps']} stable grasps",
        flush=True,
    )
    result: dict[str, Any] = {
        "run": name,
        "object": obj,
        "lattice": lattice,
        **LATTICES[lattice],
        "stages": STAGES,
        "budget": budget,
        "seed": seed,
        "grasp_trials": summary["grasp_trials"],
        "episodes": summary["episodes"],
        "stable": summary["distinct_grasps"],
        "physics_evaluations": summary["physics_evaluations"],
        "search_cpu_s": found["cpu_s"],
        "search_wall_s": found["wall_s"],
        "search_command": " ".join(map(str, found["command"])),
        "verified": False,
    }
    if do_verify:
        print(f"{name}: verify {summary['distinct_grasps']} grasps ...", flush=True)
        checked = verify(run_dir, workers)
        counts = count(run_dir / "verify" / "grasps.h5")
        assert counts["grasps_in_file"] == summary["distinct_grasps"], counts
        cpu = found["cpu_s"] + checked["cpu_s"]
        result |= {
            **counts,
            "verified": True,
            "verify_workers": workers,
            "verify_cpu_s": checked["cpu_s"],
            "verify_wall_s": checked["wall_s"],
            "verify_command": " ".join(map(str, checked["command"])),
            "cpu_s": cpu,
            "wall_s": found["wall_s"] + checked["wall_s"],
            "held_per_cpu_min": counts["held_all_six"] / (cpu / 60.0),
        }
        print(
            f"{name}: verify {checked['cpu_s']:.1f} s CPU, {counts['held_all_six']} held, "
            f"{result['held_per_cpu_min']:.2f} held per CPU-minute",
            flush=True,
        )
    else:
        counts = count(run_dir / "search" / "grasps.h5")
        result |= {
            "graspit_distinct_stable": counts["graspit_distinct_stable"],
            "max_radius_m": counts["max_radius_m"],
            "cpu_s": found["cpu_s"],
            "wall_s": found["wall_s"],
        }
    result_file.write_text(json.dumps(result, indent=2), encoding="utf-8")
    return result


def _fmt(value: Any, digits: int = 1) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "-"
    return f"{value:.{digits}f}" if isinstance(value, float) else str(value)


def table(results: list[dict[str, Any]]) -> str:
    columns = [
        ("object", "object", 0),
        ("lattice", "lattice", 0),
        ("budget", "trials budget", 0),
        ("grasp_trials", "trials spent", 0),
        ("stable", "stable", 0),
        ("held_all_six", "held (6 dirs)", 0),
        ("graspit_distinct_stable", "GraspIt!-distinct stable", 0),
        ("graspit_distinct_held", "GraspIt!-distinct held", 0),
        ("physics_evaluations", "physics evals", 0),
        ("search_cpu_s", "search CPU s", 1),
        ("verify_cpu_s", "verify CPU s", 1),
        ("wall_s", "wall s", 1),
        ("held_per_cpu_min", "held / CPU-min", 2),
    ]
    lines = [
        "| " + " | ".join(title for _, title, _ in columns) + " |",
        "|" + "|".join("---" for _ in columns) + "|",
    ]
    for r in results:
        lines.append("| " + " | ".join(_fmt(r.get(key), d) for key, _, d in columns) + " |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--objects", nargs="+", default=["mug", "phone"])
    parser.add_argument("--lattices", nargs="+", default=list(LATTICES), choices=list(LATTICES))
    parser.add_argument("--budgets", nargs="+", type=int, default=[2000])
    parser.add_argument("--seeds", nargs="+", type=int, default=[0])
    parser.add_argument("--out", type=Path, required=True, help="folder of the run folders")
    parser.add_argument("--workers", type=int, default=1, help="verify worker processes")
    parser.add_argument("--no-verify", action="store_true", help="the search only")
    parser.add_argument("--json", type=Path, help="write the results here")
    args = parser.parse_args()

    args.out = args.out.resolve()
    args.out.mkdir(parents=True, exist_ok=True)
    results = []
    plan = [
        (obj, lattice, budget, seed)
        for obj in args.objects
        for budget in args.budgets
        for seed in args.seeds
        for lattice in args.lattices
    ]
    for k, (obj, lattice, budget, seed) in enumerate(plan, 1):
        print(f"[{k}/{len(plan)}]", end=" ", flush=True)
        results.append(
            run_one(args.out, obj, lattice, budget, seed, args.workers, not args.no_verify)
        )
        if args.json:
            args.json.write_text(json.dumps(results, indent=2), encoding="utf-8")
    print()
    print(table(results))
    if not args.no_verify:
        groups = sorted({(r["object"], r["budget"], r["seed"]) for r in results})
        for obj, budget, seed in groups:
            mine = [
                r for r in results if (r["object"], r["budget"], r["seed"]) == (obj, budget, seed)
            ]
            best = max(mine, key=lambda r: r["held_per_cpu_min"])
            print(
                f"{obj} (budget {budget}, seed {seed}): lattice {best['lattice']} has the most "
                f"held grasps per CPU-minute ({best['held_per_cpu_min']:.2f})"
            )
    if os.environ.get("PYTHONPATH"):
        print(f"(grasp_rl from PYTHONPATH={os.environ['PYTHONPATH']})")


if __name__ == "__main__":
    main()
