"""Memory of the learner cascade against the monolithic learner: Q-table entries per grasp
found at the same budget of grasp trials.

The method splits the search into a translation and a rotation learner so that the tables
stay small; this measures it. For each lattice (the default 1 cm / 30° / five spreads, and
``coarse``: 2 cm / 90° / spreads 0°, 90°, 180°, the lattice of the former default and of the
paper-style comparison) it runs, at ``--budget`` grasp trials, seed 0, one process:

- ``cascade``: the run's cascade (3 stages, coarse to fine), entries per learner and stage;
- ``cascade-2`` (coarse lattice only): 2 stages (4 cm, then 2 cm), the paper-style cascade;
- the ``td-lambda`` variants of `monolithic_remedy` given by ``--monolithic`` (default: the
  plain learner and its best remedies).

It prints distinct grasps, Q-table entries (all learners and stages), entries per grasp, and
the ratio of the cascade's entries per grasp to each monolithic run's, also at the trial
count where the runs are compared if one stopped early. ``--json FILE`` appends every
summary. Example::

    python scripts/experiments/cascade_memory.py --object mug --budget 2000 --json mem.jsonl
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

import monolithic_remedy  # noqa: E402

from grasp_rl.search.grid import GridConfig  # noqa: E402
from grasp_rl.training.config import CascadeConfig, ObjectConfig, TrainConfig  # noqa: E402
from grasp_rl.training.run import start_run  # noqa: E402

LATTICES = {
    "default": TrainConfig().grid,
    "coarse": GridConfig(
        position_step=0.02, angle_step_deg=90.0, spread_levels_deg=(0.0, 90.0, 180.0)
    ),
}


def cascade_run(
    name: str, grid: GridConfig, cascade: CascadeConfig, args: argparse.Namespace
) -> dict[str, Any]:
    budget, seed = args.budget, args.seed
    config = TrainConfig(
        method="cascade",
        object=ObjectConfig(name=name),
        grid=grid,
        cascade=cascade,
        budget=budget,
        episodes=budget * 50,
        seed=seed,
        workers=1,
        checkpoint_every=10**9,
    )
    config = monolithic_remedy.with_rule(config, args)
    records: list[Any] = []
    with tempfile.TemporaryDirectory() as tmp:
        cpu = time.process_time()
        run = start_run(config, Path(tmp), on_episode=lambda run, rec: records.append(rec))
        summary = run.run(progress=False).summary
        summary["cpu_s"] = round(time.process_time() - cpu, 1)
    summary["trace"] = monolithic_remedy.trace_of(records)
    return summary


def at_trials(s: dict[str, Any], trials: int) -> tuple[int, int, int]:
    """(trials, grasps, entries) of a run when it had spent `trials` (or at its end)."""
    trace = s.get("trace") or [(s["grasp_trials"], s["distinct_grasps"], s["q_table_entries"])]
    return next((row for row in trace if row[0] >= trials), tuple(trace[-1]))


def per_grasp(s: dict[str, Any]) -> float:
    return s["q_table_entries"] / max(1, s["distinct_grasps"])


def learners(s: dict[str, Any]) -> str:
    return " ".join(f"{k}={v['entries']}" for k, v in s.get("learners", {}).items())


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--object", default="mug")
    parser.add_argument("--budget", type=int, default=2000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--lattices", nargs="+", default=list(LATTICES), choices=list(LATTICES))
    parser.add_argument(
        "--monolithic", nargs="*", default=["baseline"], help="monolithic_remedy variants"
    )
    parser.add_argument(
        "--min-epsilon",
        type=float,
        help="reward.min_epsilon of every run (default: the run's; 0: the paper's rule)",
    )
    parser.add_argument("--json", type=Path, help="append every summary to this JSON-lines file")
    monolithic_remedy.add_remedy_arguments(parser)
    args = parser.parse_args(argv)

    print(
        f"{'lattice':8} {'run':30} {'trials':>6} {'grasps':>6} {'GI-d':>5} {'physics':>7} "
        f"{'entries':>8} {'ent/grasp':>9} {'cpu s':>6}  learners",
        flush=True,
    )
    for lattice in args.lattices:
        grid = LATTICES[lattice]
        runs: list[tuple[str, dict[str, Any]]] = []
        cascades = [("cascade", CascadeConfig())]
        if lattice == "coarse":
            cascades.append(("cascade-2", CascadeConfig(stages=2)))
        for label, cascade in cascades:
            runs.append((label, cascade_run(args.object, grid, cascade, args)))
            _report(lattice, *runs[-1], args)
        for variant in args.monolithic:
            s = monolithic_remedy.run_one(variant, args.object, args, grid=grid)
            runs.append((f"td-lambda {variant}", s))
            _report(lattice, *runs[-1], args)
        for label, s in runs:
            if not label.startswith("cascade"):
                continue
            for other, m in runs:
                if other.startswith("td-lambda"):
                    ratio = per_grasp(s) / per_grasp(m)
                    print(
                        f"{lattice:8} {label} / {other}: entries per grasp {ratio:.1%}, "
                        f"grasps {s['distinct_grasps']} vs {m['distinct_grasps']}",
                        flush=True,
                    )
                    n = m["grasp_trials"]
                    if n < s["grasp_trials"]:  # the monolithic run stopped early
                        t, g, e = at_trials(s, n)
                        ratio = (e / max(1, g)) / per_grasp(m)
                        print(
                            f"{lattice:8}   at {n} trials: {label} {g} grasps, {e} entries, "
                            f"{e / max(1, g):.1f} per grasp ({ratio:.1%} of {other}'s)",
                            flush=True,
                        )
    return 0


def _report(lattice: str, label: str, s: dict[str, Any], args: argparse.Namespace) -> None:
    print(
        f"{lattice:8} {label:30} {s['grasp_trials']:6d} {s['distinct_grasps']:6d} "
        f"{s['graspit_distinct_grasps']:5d} {s['physics_evaluations']:7d} "
        f"{s['q_table_entries']:8d} {per_grasp(s):9.1f} {s.get('cpu_s', 0):6.1f}  {learners(s)}",
        flush=True,
    )
    for st in s.get("stages", []):
        print(
            f"{'':8}   stage {st['stage']}: {st['position_step'] * 100:.0f} cm / "
            f"{st['angle_step_deg']:.0f} deg, {st['grasp_trials']} trials, "
            f"{st['new_grasps']} new grasps, {st['q_table_entries']} entries",
            flush=True,
        )
    if args.json:
        with args.json.open("a") as f:
            f.write(json.dumps({"lattice": lattice, "run": label, **s}) + "\n")


if __name__ == "__main__":
    sys.exit(main())
