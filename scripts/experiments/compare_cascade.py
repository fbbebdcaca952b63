"""Compare the learner cascade with the monolithic TD(λ) agent at one budget of grasp trials.

For each object and seed it runs, at the same trial budget and with the same finest lattice
(2 cm / 90°, the lattice of the paper-style comparison; ``--default-lattice``: that of
`grasp-rl train`):

- ``monolithic``: method ``td-lambda`` (one learner over whole cells);
- ``cascade``: method ``cascade``, translation and rotation learners, 2 stages (4 cm, then 2 cm);
- ``cascade-1``: the two learners on the finest lattice only (no coarse stage);
- ``staged-monolithic``: the 2 stages around the monolithic learner (``cascade.split =
  false``), which separates the effect of the stages from that of the split.

and prints, per run, distinct grasps (stable lattice cells), grasp regions (grasps that
are lattice neighbours with the same orientation and spread merged), Q-table entries (all
learners and stages), physics evaluations, episodes and time. A learner may stall before
it has spent the budget (no grasp trial left within reach of its starts); so a second
table compares every run at the trial count the monolithic run reached (grasps and
entries recorded after each trial). ``--json FILE`` keeps every summary. Example::

    python scripts/experiments/compare_cascade.py --objects mug phone --budget 2000 --json out.json
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

from grasp_rl.graspset import load_h5, n_distinct
from grasp_rl.search.grid import GridConfig
from grasp_rl.training import rundir
from grasp_rl.training.config import CascadeConfig, ObjectConfig, TrainConfig
from grasp_rl.training.run import start_run

VARIANTS = ("monolithic", "cascade", "cascade-1", "staged-monolithic")


def config_for(
    variant: str, name: str, budget: int, seed: int, default_lattice: bool = False
) -> TrainConfig:
    base = TrainConfig(
        object=ObjectConfig(name=name),
        grid=TrainConfig().grid if default_lattice else GridConfig(),
        budget=budget,
        episodes=budget * 50,  # the trial budget is what ends the run (as `grasp-rl bench`)
        seed=seed,
        checkpoint_every=10**9,
    )
    if variant == "monolithic":
        return replace(base, method="td-lambda")
    cascade = {
        "cascade": CascadeConfig(stages=2, position_factor=0.5, angle_factor=1.0),
        "cascade-1": CascadeConfig(stages=1),
        "staged-monolithic": CascadeConfig(stages=2, split=False),
    }[variant]
    return replace(base, method="cascade", cascade=cascade)


def regions(path: Path, step: float) -> int:
    """Grasps chained by lattice neighbours (one step apart, same orientation and spread)."""
    grasps = load_h5(path / rundir.GRASPS)
    if not len(grasps):
        return 0
    return n_distinct(
        grasps, position_tol=1.01 * step, angle_tol=math.radians(1), spread_tol=math.radians(1)
    )


def run_one(variant: str, name: str, budget: int, seed: int, default_lattice: bool = False) -> dict:
    config = config_for(variant, name, budget, seed, default_lattice)
    trace: list[tuple[int, int, int]] = []  # (trials, grasps, entries) after each trial

    def on_episode(run, record) -> None:
        if record.trial is None:
            return
        trace.append((record.trial, record.grasps, record.table_entries))

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp)
        started = time.perf_counter()
        run = start_run(config, path, on_episode=on_episode)
        summary = run.run(progress=False).summary
        summary["wall_time_s"] = round(time.perf_counter() - started, 1)
        summary["grasp_regions"] = regions(path, config.grid.position_step)
    summary["variant"] = variant
    summary["trace"] = trace
    return summary


def at_trials(summary: dict, trials: int) -> tuple[int, int, int]:
    """(trials, grasps, entries) of a run when it had spent `trials` (or its last)."""
    trace = summary["trace"]
    return next((row for row in trace if row[0] >= trials), trace[-1] if trace else (0, 0, 0))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--objects", nargs="+", default=["mug", "phone"])
    parser.add_argument("--budget", type=int, default=2000, help="grasp trials per run")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0])
    parser.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=VARIANTS)
    parser.add_argument("--json", type=Path, help="write every summary to this file")
    parser.add_argument(
        "--default-lattice", action="store_true", help="the lattice of grasp-rl train (1 cm / 30°)"
    )
    args = parser.parse_args(argv)

    header = (
        f"{'object':8} {'seed':>4} {'variant':18} {'trials':>6} {'grasps':>6} {'regions':>7} "
        f"{'entries':>8} {'ent/grasp':>9} {'physics':>7} {'episodes':>8} {'time s':>7}  learners"
    )
    print(header)
    results = []
    for name in args.objects:
        for seed in args.seeds:
            for variant in args.variants:
                s = run_one(variant, name, args.budget, seed, args.default_lattice)
                results.append(s)
                learners = s.get("learners", {"monolithic": {"entries": s["q_table_entries"]}})
                split = " ".join(f"{k}={v['entries']}" for k, v in learners.items())
                per_grasp = s["q_table_entries"] / max(1, s["distinct_grasps"])
                print(
                    f"{name:8} {seed:4d} {variant:18} {s['grasp_trials']:6d} "
                    f"{s['distinct_grasps']:6d} {s['grasp_regions']:7d} "
                    f"{s['q_table_entries']:8d} {per_grasp:9.1f} {s['physics_evaluations']:7d} "
                    f"{s['episodes']:8d} {s['wall_time_s']:7.1f}  {split}",
                    flush=True,
                )
                for st in s.get("stages", []):
                    print(
                        f"{'':14} stage {st['stage']}: {st['position_step'] * 100:.0f} cm / "
                        f"{st['angle_step_deg']:.0f} deg, starts {st['start_poses']}, "
                        f"{st['grasp_trials']} trials, {st['physics_evaluations']} physics, "
                        f"{st['new_grasps']} new grasps, {st['q_table_entries']} entries, "
                        f"{st['episodes']} episodes",
                        flush=True,
                    )
    print("\nat the trial count of the monolithic run:")
    print(f"{'object':8} {'seed':>4} {'variant':18} {'trials':>6} {'grasps':>6} {'entries':>8}")
    for name in args.objects:
        for seed in args.seeds:
            runs = [s for s in results if s["object"] == name and s["seed"] == seed]
            mono = next((s for s in runs if s["variant"] == "monolithic"), None)
            if mono is None:
                continue
            for s in runs:
                trials, grasps, entries = at_trials(s, mono["grasp_trials"])
                print(f"{name:8} {seed:4d} {s['variant']:18} {trials:6d} {grasps:6d} {entries:8d}")
    if args.json is not None:
        args.json.write_text(json.dumps(results, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
