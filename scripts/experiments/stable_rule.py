"""Which stable grasps fail the hold test, and what a minimum in the reward rule changes.

Two parts:

``causes``: for verified grasp files (`grasp-rl train` or `grasp-rl verify` output), the grasps
and the share holding in all six directions per epsilon band, per number of fingers touching
(of the three; the palm is no finger), per number of hand links touching and per contact
count, and what a cut "epsilon >= t" or "fingers >= k" applied afterwards would keep::

    python scripts/experiments/stable_rule.py causes runs/mug/grasps.h5

``measure``: the main job (`grasp-rl train`, the cascade, verification included) per object
and per rule, the rule set in the reward (``[reward] min_epsilon``, ``min_fingers``), so the
search itself steers by it; same seed, budget and workers for every run. Reported per run:
grasps found, those holding in all six directions, the share, the CPU time of the whole
command (user + sys of it and its worker processes, as ``/usr/bin/time`` gives them) and held
grasps per CPU-minute::

    python scripts/experiments/stable_rule.py measure --objects mug phone \\
        --rules off eps=0.02 --out /tmp/stable_rule

A rule is ``off`` (min_epsilon = 0, min_fingers = 0), or comma-separated ``eps=T`` and
``fingers=K``. ``--reuse`` reads a run folder that already has its summary.json and a
``cpu.txt`` instead of running it again.
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from grasp_rl.graspset import load_h5
from grasp_rl.search.reward import fingers_touching

EPSILON_BANDS = (0.0, 0.005, 0.01, 0.015, 0.02, 0.03, 0.05, 0.1, 0.2, np.inf)
EPSILON_CUTS = (0.0, 0.005, 0.01, 0.015, 0.02, 0.025, 0.03, 0.05)


def _line(name: str, kept: np.ndarray, held: np.ndarray) -> dict:
    n, h = int(kept.sum()), int((kept & held).sum())
    share = h / n if n else float("nan")
    print(f"  {name:<26} {n:5d} grasps  {h:5d} held  {share:6.1%}")
    return {"group": name, "grasps": n, "held": h, "share": share}


def causes(paths: list[Path]) -> list[dict]:
    """Held share per feature of the verified grasps in each file."""
    out = []
    for path in paths:
        grasps = [g for g in load_h5(path) if np.isfinite(g.object_in_gripper)]
        held = np.array([g.object_in_gripper == 1.0 for g in grasps])
        eps = np.array([g.epsilon for g in grasps])
        fingers = np.array([fingers_touching(g.contacts.links) for g in grasps])
        links = np.array([len(set(g.contacts.links)) for g in grasps])
        contacts = np.array([len(g.contacts.links) for g in grasps])
        lifted = np.array([bool(g.lift_ok) for g in grasps])
        print(f"{path}: {len(grasps)} verified grasps, {held.sum()} held in all six")
        rows = []
        print(" epsilon band")
        for lo, hi in zip(EPSILON_BANDS[:-1], EPSILON_BANDS[1:], strict=True):
            rows.append(_line(f"{lo:g} <= eps < {hi:g}", (eps >= lo) & (eps < hi), held))
        print(" fingers touching")
        rows += [_line(f"fingers = {k}", fingers == k, held) for k in range(4)]
        print(" hand links touching")
        rows += [_line(f"links = {k}", links == k, held) for k in range(1, 9)]
        print(" contact points")
        for lo, hi in ((0, 4), (4, 6), (6, 8), (8, 10), (10, 10**6)):
            rows.append(_line(f"{lo} <= contacts < {hi}", (contacts >= lo) & (contacts < hi), held))
        print(" cut afterwards (kept, held, share)")
        for t in EPSILON_CUTS:
            rows.append(_line(f"eps >= {t:g}", eps >= t, held))
        for k in (2, 3):
            rows.append(_line(f"fingers >= {k}", fingers >= k, held))
        for t in (0.01, 0.015, 0.02):
            rows.append(_line(f"eps >= {t:g} and fingers >= 2", (eps >= t) & (fingers >= 2), held))
        lost = ~held
        low, one = lost & (eps < 0.02), lost & (fingers < 2)
        print(
            f"  lost {lost.sum()}: eps < 0.02 {low.sum()}, one finger or none {one.sum()}, "
            f"either {(low | one).sum()}; dropped in the lift {(lost & ~lifted).sum()}"
        )
        out.append(
            {"file": str(path), "grasps": len(grasps), "held": int(held.sum()), "rows": rows}
        )
    return out


def _rule_toml(rule: str) -> str:
    """The ``[reward]`` table of a rule name (see the module docstring)."""
    values = {"min_epsilon": 0.0, "min_fingers": 0}
    if rule != "off":
        for part in rule.split(","):
            key, _, value = part.partition("=")
            if key == "eps":
                values["min_epsilon"] = float(value)
            elif key == "fingers":
                values["min_fingers"] = int(value)
            else:
                raise SystemExit(f"unknown rule part {part!r} (eps=T or fingers=K)")
    eps, fingers = values["min_epsilon"], values["min_fingers"]
    return f"[reward]\nmin_epsilon = {eps!r}\nmin_fingers = {fingers}\n"


def _children_cpu_s() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def run_job(obj: str, rule: str, args: argparse.Namespace) -> dict:
    """One main job (search and verification) under `rule`; its summary and CPU time."""
    folder = args.out / f"{obj}-{rule.replace('=', '').replace(',', '-')}"
    cpu_file = folder / "cpu.txt"
    if not (args.reuse and cpu_file.exists() and (folder / "summary.json").exists()):
        folder.mkdir(parents=True, exist_ok=True)
        config = folder.parent / f"{folder.name}.toml"
        config.write_text(_rule_toml(rule))
        command = [
            sys.executable, "-m", "grasp_rl.cli", "train", "--object", obj,
            "--workers", str(args.workers), "--seed", str(args.seed), "--config", str(config),
            "--out", str(folder), "--no-rerun", "--quiet",
        ]  # fmt: skip
        if args.budget is not None:
            command += ["--budget", str(args.budget)]
        cpu0, t0 = _children_cpu_s(), time.perf_counter()
        subprocess.run(command, check=True)
        cpu, wall = _children_cpu_s() - cpu0, time.perf_counter() - t0
        cpu_file.write_text(f"{cpu:.2f} {wall:.2f}\n")
    cpu, wall = (float(v) for v in cpu_file.read_text().split())
    summary = json.loads((folder / "summary.json").read_text())
    grasps, held = summary["distinct_grasps"], summary["held_grasps"]
    row = {
        "object": obj,
        "rule": rule,
        "grasps": grasps,
        "held": held,
        "share": held / grasps if grasps else float("nan"),
        "cpu_s": cpu,
        "wall_s": wall,
        "search_wall_s": summary["wall_time_s"],
        "verify_wall_s": summary["verification"]["wall_time_s"],
        "held_per_cpu_min": held / (cpu / 60.0),
        "graspit_distinct": summary["graspit_distinct_grasps"],
        "graspit_distinct_held": summary["held_all_six"]["graspit_distinct"],
    }
    print(
        f"{obj:<6} {rule:<18} {grasps:4d} grasps  {held:4d} held  {row['share']:6.1%}  "
        f"{cpu / 60:5.2f} CPU-min  {row['held_per_cpu_min']:6.1f} held/CPU-min  "
        f"(wall {wall:.0f} s: search {row['search_wall_s']:.0f}, "
        f"verify {row['verify_wall_s']:.0f})",
        flush=True,
    )
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="part", required=True)
    c = sub.add_parser("causes", help="held share per feature of verified grasp files")
    c.add_argument("files", nargs="+", type=Path)
    c.add_argument("--json", type=Path)
    m = sub.add_parser("measure", help="the main job per object and rule")
    m.add_argument("--objects", nargs="+", default=["mug", "phone"])
    m.add_argument("--rules", nargs="+", default=["off", "eps=0.02"])
    m.add_argument("--workers", type=int, default=2)
    m.add_argument("--seed", type=int, default=0)
    m.add_argument("--budget", type=int)
    m.add_argument("--out", type=Path, required=True)
    m.add_argument("--reuse", action="store_true")
    args = parser.parse_args()
    if args.part == "causes":
        result = causes(args.files)
        if args.json:
            args.json.write_text(json.dumps(result, indent=2) + "\n")
        return
    args.out.mkdir(parents=True, exist_ok=True)
    rows = [run_job(obj, rule, args) for obj in args.objects for rule in args.rules]
    (args.out / "stable_rule.json").write_text(json.dumps(rows, indent=2) + "\n")


if __name__ == "__main__":
    main()
