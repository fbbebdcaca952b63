"""Compare the search methods at the same budget of grasp trials (the method's claim).

For each object: TD(lambda) with the value cutoff, without it, and brute force (a full pass,
from whose curve any budget can be read). Prints distinct grasps at several trial counts,
physics evaluations, Q-table entries against the lattice's cells, and wall time; with
matplotlib installed also writes OUT/comparison.png.

    python scripts/experiments/compare_search.py --objects mug phone --budget 2000 \
        --out runs/compare

Runs that already exist in OUT are reused (delete them to rerun).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

from grasp_rl.training import rundir

METHODS = {
    "td-cutoff": ["--method", "td-lambda"],
    "td-no-cutoff": ["--method", "td-lambda", "--no-cutoff"],
    "brute-force": ["--method", "brute-force"],
}


def bench(obj: str, method: str, budget: int, seed: int, out: Path) -> Path:
    path = out / f"{obj}-{method}"
    if (path / rundir.SUMMARY).is_file():
        return path
    # brute force: a full pass (its curve answers every smaller budget)
    spend = 10**9 if method == "brute-force" else budget
    cmd = [sys.executable, "-c", "from grasp_rl.cli import main; main()", "bench",
           "--object", obj, *METHODS[method], "--budget", str(spend), "--seed", str(seed),
           "--out", str(path), "-q"]  # fmt: skip
    subprocess.run(cmd, check=True)
    return path


def grasps_at(curve: list[dict[str, int]], trials: int) -> int:
    """Distinct grasps after `trials` grasp trials (the last row at or before it)."""
    found = 0
    for row in curve:
        if row["grasp_trials"] > trials:
            break
        found = row["distinct_grasps"]
    return found


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--objects", nargs="+", default=["mug", "phone"])
    parser.add_argument("--budget", type=int, default=2000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("runs/compare"))
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    marks = sorted({args.budget // 8, args.budget // 4, args.budget // 2, args.budget})
    curves: dict[tuple[str, str], list[dict[str, int]]] = {}
    print(f"{'object':7s} {'method':13s} " + " ".join(f"@{m:<6d}" for m in marks)
          + "  physics  q_entries  cells    time_s")  # fmt: skip
    for obj in args.objects:
        for method in METHODS:
            path = bench(obj, method, args.budget, args.seed, args.out)
            summary = json.loads((path / rundir.SUMMARY).read_text())
            curve = rundir.read_curve(path)
            curves[obj, method] = curve
            within = [r for r in curve if r["grasp_trials"] <= args.budget]
            physics = within[-1]["physics_evaluations"] if within else 0
            counts = " ".join(f"{grasps_at(curve, m):<7d}" for m in marks)
            print(
                f"{obj:7s} {method:13s} {counts} {physics:7d}  "
                f"{summary['q_table_entries']:9d}  {summary['state_space_cells']:7d}  "
                f"{summary['wall_time_s']:7.1f}"
            )
        bf = curves[obj, "brute-force"]
        print(f"{obj:7s} full brute-force pass: {bf[-1]['distinct_grasps']} grasps in "
              f"{bf[-1]['grasp_trials']} trials")  # fmt: skip
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("(install matplotlib for a plot)")
        return
    fig, axes = plt.subplots(1, len(args.objects), figsize=(5 * len(args.objects), 4))
    for ax, obj in zip(list(getattr(axes, "flat", [axes])), args.objects, strict=True):
        for method in METHODS:
            rows = [r for r in curves[obj, method] if r["grasp_trials"] <= args.budget]
            ax.plot([r["grasp_trials"] for r in rows], [r["distinct_grasps"] for r in rows],
                    label=method)  # fmt: skip
        ax.set(title=obj, xlabel="grasp trials", ylabel="distinct stable grasps")
        ax.legend()
    fig.tight_layout()
    fig.savefig(args.out / "comparison.png", dpi=100)
    print(f"plot: {args.out / 'comparison.png'}")


if __name__ == "__main__":
    main()
