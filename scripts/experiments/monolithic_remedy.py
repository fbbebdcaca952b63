"""Why the monolithic TD(λ) learner (``--method td-lambda``) finds few grasps on a large
lattice, and what its remedies within the method change.

Each variant is one ``td-lambda`` run (default lattice unless ``--config`` says otherwise,
seed 0, ``--budget`` grasp trials) with some settings changed:

- ``baseline``: the run's defaults;
- ``step-cost``: every move costs ``env.move_reward`` = ``--step-cost`` (−0.1);
- ``backstep``: a move back to a cell of the same episode adds ``--backstep`` (−1), the
  cascade's backstep punishment (`TabularOptions.backstep_reward`);
- ``optimistic``: ``agent.initial_q`` = ``--initial-q`` (1.0): untried actions look better
  than every tried one;
- ``move-prior``: moves start at ``--move-q`` (0.05) and the grasp at 0
  (``agent.initial_q`` and `TabularOptions.grasp_initial_q`): in a cell not seen before
  the greedy choice is a move;
- ``grasp-starts``: an episode starts at a stable grasp found so far with probability
  ``--grasp-start-p`` (0.5) (`TabularOptions.grasp_start_p`), as a cascade stage starts at
  the grasps of the stage before;
- ``contact-starts``: as ``grasp-starts``, and the trials that touched with two contacts or
  more without force closure are starts too (`TabularOptions.start_at_contacts`);
- ``exploring-starts``: an episode not started at a grasp starts at a uniformly random
  allowed cell with probability ``--random-start-p`` (0.5) (`TabularOptions.random_start_p`);
- combinations named by joining with ``+`` (e.g. ``backstep+grasp-starts``).

Besides the summary's figures (distinct grasps, GraspIt!-distinct, physics runs, trial
outcomes, table entries) it prints what the episodes did: how they ended (grasp, truncated
at ``env.max_steps``, dead end), moves per episode, how far the grasp cell lies from the
episode's start (lattice steps in position; changes of orientation and spread), how many
trials were at the start cell itself, and the values stored at the start cells at the end
(the share of negative ones). ``--json FILE`` keeps every result. Example::

    python scripts/experiments/monolithic_remedy.py --objects mug phone --budget 2000 \\
        --variants baseline backstep grasp-starts backstep+grasp-starts --json out.json
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from grasp_rl.agents.tabular import TabularOptions
from grasp_rl.core.configio import load_toml
from grasp_rl.objects import load_object
from grasp_rl.search.grid import GridConfig
from grasp_rl.training.config import ObjectConfig, TrainConfig
from grasp_rl.training.outcomes import outcome_of
from grasp_rl.training.run import start_run

REMEDIES = (
    "step-cost",
    "backstep",
    "optimistic",
    "move-prior",
    "grasp-starts",
    "contact-starts",
    "exploring-starts",
)


def with_rule(config: TrainConfig, args: argparse.Namespace) -> TrainConfig:
    """`config` with ``--min-epsilon`` as its stable rule's minimum, if given."""
    if getattr(args, "min_epsilon", None) is None:
        return config
    reward = dataclasses.replace(config.reward, min_epsilon=args.min_epsilon)
    return dataclasses.replace(config, reward=reward)


def variant_setup(variant: str, base: TrainConfig, args: argparse.Namespace):
    """(config, TabularOptions) of one variant."""
    parts = [] if variant == "baseline" else variant.split("+")
    unknown = [p for p in parts if p not in REMEDIES]
    if unknown:
        raise SystemExit(f"unknown remedy {unknown} (known: {', '.join(REMEDIES)})")
    config, options = base, TabularOptions()
    if "step-cost" in parts:
        config = dataclasses.replace(
            config, env=dataclasses.replace(config.env, move_reward=args.step_cost)
        )
    if "optimistic" in parts:
        config = dataclasses.replace(
            config, agent=dataclasses.replace(config.agent, initial_q=args.initial_q)
        )
    if "move-prior" in parts:
        config = dataclasses.replace(
            config, agent=dataclasses.replace(config.agent, initial_q=args.move_q)
        )
        options = dataclasses.replace(options, grasp_initial_q=0.0)
    if "backstep" in parts:
        options = dataclasses.replace(options, backstep_reward=args.backstep)
    if "grasp-starts" in parts or "contact-starts" in parts:
        options = dataclasses.replace(options, grasp_start_p=args.grasp_start_p)
    if "contact-starts" in parts:
        options = dataclasses.replace(options, start_at_contacts=True)
    if "exploring-starts" in parts:
        options = dataclasses.replace(options, random_start_p=args.random_start_p)
    return config, options


def trace_of(records: list[Any]) -> list[tuple[int, int, int]]:
    """(trials, grasps, table entries) after every episode that ended in a trial."""
    return [(r.trial, r.grasps, r.table_entries) for r in records if r.trial is not None]


def found_before(records: list[Any], record: Any) -> set:
    """The stable grasp cells found before `record`'s episode (cached per list)."""
    cache = _FOUND.get(id(records))
    if cache is None:
        cache, found = {}, set()
        for r in records:
            cache[id(r)] = frozenset(found)
            if r.evaluation is not None and r.evaluation.stable:
                found.add(tuple(r.evaluation.cell))
        _FOUND[id(records)] = cache
    return cache[id(record)]


_FOUND: dict[int, dict[int, frozenset]] = {}


def diagnose(records: list[Any], run: Any) -> dict[str, Any]:
    """What the episodes did (see the module text)."""
    ends = Counter(r.outcome for r in records)
    moves = [len(r.path) - 1 for r in records]
    grasp = [r for r in records if r.evaluation is not None]
    pos_dist = [int(np.abs(np.subtract(r.path[-1][:3], r.path[0][:3])).sum()) for r in grasp]
    turned = [r.path[-1][3:6] != r.path[0][3:6] for r in grasp]
    spread = [r.path[-1][6] != r.path[0][6] for r in grasp]
    stable = [r for r in grasp if r.evaluation.stable]
    by_distance: dict[str, Counter] = {}
    for r, dist in zip(grasp, pos_dist, strict=True):
        band = str(dist) if dist < 4 else "4+"
        by_distance.setdefault(band, Counter())[outcome_of(r.evaluation)] += 1
    env, table = run.env, run.agent.table
    starts = {c for d in env.config.approach_directions for c in env.start_cells(d)}
    values = [v for c in starts if c in table for v in table.values(c)]
    first = next((i for i, r in enumerate(grasp, 1) if r.evaluation.stable), None)
    from_grasp = [r for r in grasp if r.path[0] in found_before(records, r)]
    return {
        "first_stable_trial": first,
        "trials_from_grasp_starts": len(from_grasp),
        "stable_from_grasp_starts": sum(r.evaluation.stable for r in from_grasp),
        "episode_ends": dict(ends),
        "moves_mean": round(statistics.fmean(moves), 2) if moves else 0.0,
        "moves_median": statistics.median(moves) if moves else 0,
        "grasp_moves_mean": round(statistics.fmean(len(r.path) - 1 for r in grasp), 2)
        if grasp
        else 0.0,
        "trials_at_start_cell": sum(len(r.path) == 1 for r in grasp),
        "grasp_position_steps_mean": round(statistics.fmean(pos_dist), 2) if pos_dist else 0.0,
        "grasp_position_steps_max": max(pos_dist, default=0),
        "grasp_turned_share": round(statistics.fmean(turned), 3) if turned else 0.0,
        "grasp_spread_changed_share": round(statistics.fmean(spread), 3) if spread else 0.0,
        "stable_position_steps_mean": round(
            statistics.fmean(
                int(np.abs(np.subtract(r.path[-1][:3], r.path[0][:3])).sum()) for r in stable
            ),
            2,
        )
        if stable
        else None,
        "outcomes_by_position_steps": {k: dict(v) for k, v in sorted(by_distance.items())},
        "start_cells": len(starts),
        "start_cells_in_table": sum(c in table for c in starts),
        "start_values": len(values),
        "start_values_negative_share": round(float(np.mean(np.asarray(values) < 0)), 3)
        if values
        else None,
        "start_values_mean": round(float(np.mean(values)), 3) if values else None,
    }


def run_one(
    variant: str, name: str, args: argparse.Namespace, grid: GridConfig | None = None
) -> dict[str, Any]:
    """One run of `variant` on `name`; `grid` replaces the lattice of ``--config``."""
    base = load_toml(TrainConfig, args.config) if getattr(args, "config", None) else TrainConfig()
    if grid is not None:
        base = dataclasses.replace(base, grid=grid)
    base = with_rule(base, args)
    base = dataclasses.replace(
        base,
        method="td-lambda",
        object=ObjectConfig(name=name),
        budget=args.budget,
        episodes=args.budget * 50,
        seed=args.seed,
        workers=1,
        checkpoint_every=10**9,
    )
    config, options = variant_setup(variant, base, args)
    records: list[Any] = []
    with tempfile.TemporaryDirectory() as tmp:
        cpu, started = time.process_time(), time.perf_counter()
        config = dataclasses.replace(config, tabular=options)
        run = start_run(config, Path(tmp), on_episode=lambda run, rec: records.append(rec))
        summary = run.run(progress=False).summary
        summary["cpu_s"] = round(time.process_time() - cpu, 1)
        summary["wall_s"] = round(time.perf_counter() - started, 1)
        summary["diagnosis"] = diagnose(records, run)
        summary["trace"] = trace_of(records)
    summary["variant"] = variant
    summary["options"] = dataclasses.asdict(options)
    summary["move_reward"] = config.env.move_reward
    summary["initial_q"] = config.agent.initial_q
    summary["min_epsilon"] = config.reward.min_epsilon
    return summary


def depth_profile(name: str, args: argparse.Namespace, limit: int = 12) -> dict[str, Any]:
    """Grasp outcomes along the approach: from every start cell of the run's env, the cells
    reached by +z moves (toward the object) while allowed, each grasped (physics). Says at
    how many steps from the start the stable grasps lie."""
    from grasp_rl.env import GraspSearchEnv

    base = load_toml(TrainConfig, args.config) if getattr(args, "config", None) else TrainConfig()
    base = with_rule(base, args)
    env = GraspSearchEnv(
        load_object(name), config=base.env, grid_config=base.grid, reward_config=base.reward
    )
    plus_z = env.actions.index("+z")
    bands: dict[int, Counter] = {}
    depths = []
    starts = [c for d in env.config.approach_directions for c in env.start_cells(d)]
    for start in starts:
        cell, depth = start, 0
        while True:
            outcome = outcome_of(env.evaluator.evaluate(cell))
            bands.setdefault(depth, Counter())[outcome] += 1
            if depth >= limit or not env.mask(cell)[plus_z]:
                break
            cell, depth = env.grid.move(cell, "+z"), depth + 1
        depths.append(depth)
    return {
        "object": name,
        "starts": len(starts),
        "allowed_depth_mean": round(statistics.fmean(depths), 2),
        "outcomes_by_depth": {k: dict(v) for k, v in sorted(bands.items())},
    }


def line(s: dict[str, Any]) -> str:
    o, d = s["trial_outcomes"], s["diagnosis"]
    per = s["q_table_entries"] / max(1, s["distinct_grasps"])
    return (
        f"{s['object']:6} {s['variant']:28} {s['grasp_trials']:6d} {s['distinct_grasps']:6d} "
        f"{s['graspit_distinct_grasps']:6d} {s['physics_evaluations']:7d} "
        f"{o['miss']:5d}/{o['collision']}/{o['no_force_closure']}/{o['stable']:<4d} "
        f"{s['q_table_entries']:8d} {per:9.1f} {s['episodes']:7d} "
        f"{d['episode_ends'].get('truncated', 0):6d} {d['grasp_moves_mean']:6.1f} "
        f"{d['grasp_position_steps_mean']:5.1f} {d['trials_at_start_cell']:5d} "
        f"{d['start_values_negative_share']!s:>6} {s['cpu_s']:6.1f}"
    )


HEADER = (
    f"{'object':6} {'variant':28} {'trials':>6} {'grasps':>6} {'GI-d':>6} {'physics':>7} "
    f"{'miss/col/nfc/stable':19} {'entries':>8} {'ent/grasp':>9} {'eps':>7} {'trunc':>6} "
    f"{'moves':>6} {'dist':>5} {'@start':>5} {'neg@s':>6} {'cpu s':>6}"
)


def add_remedy_arguments(parser: argparse.ArgumentParser) -> None:
    """The remedies' settings (`variant_setup`), shared with cascade_memory.py."""
    parser.add_argument("--step-cost", type=float, default=-0.1)
    parser.add_argument("--backstep", type=float, default=-1.0)
    parser.add_argument("--initial-q", type=float, default=1.0)
    parser.add_argument("--move-q", type=float, default=0.05)
    parser.add_argument("--random-start-p", type=float, default=0.5)
    parser.add_argument("--grasp-start-p", type=float, default=0.5)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--objects", nargs="+", default=["mug", "phone"])
    parser.add_argument("--budget", type=int, default=2000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--config", type=Path, help="TOML settings (e.g. another lattice)")
    parser.add_argument("--variants", nargs="+", default=["baseline", *REMEDIES])
    add_remedy_arguments(parser)
    parser.add_argument(
        "--min-epsilon",
        type=float,
        help="reward.min_epsilon of every run (default: the run's; 0: the paper's rule)",
    )
    parser.add_argument("--json", type=Path, help="append every result to this JSON-lines file")
    parser.add_argument(
        "--depth-profile", action="store_true", help="only the outcomes along the approach"
    )
    args = parser.parse_args(argv)
    if args.depth_profile:
        for name in args.objects:
            profile = depth_profile(name, args)
            print(json.dumps(profile), flush=True)
            if args.json:
                with args.json.open("a") as f:
                    f.write(json.dumps(profile) + "\n")
        return 0
    print(HEADER, flush=True)
    for name in args.objects:
        for variant in args.variants:
            s = run_one(variant, name, args)
            print(line(s), flush=True)
            if args.json:
                with args.json.open("a") as f:
                    f.write(json.dumps(s) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
