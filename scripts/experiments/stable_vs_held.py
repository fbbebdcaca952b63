"""How many of the search's stable grasps hold in all six directions, and what a stricter rule
for "stable" (a minimum ε, a minimum number of contacts) would keep.

Per object: a run of the default method (the cascade) with `--budget` grasp trials, then every
grasp it found verified (lift, six-direction hold; no pose noise unless `--robust-samples`),
on all cores. Reported: the grasps, those holding in all six directions and their share, the
CPU time of search and verification and held grasps per CPU-minute; then, for each threshold,
the grasps a rule "ε >= t" or "contacts >= k" would keep, how many of those hold, and the
share. The rules are applied to the grasps found, not fed back into the search's reward, so
they show which grasps a rule would drop, not what a search under the rule would find (that
is `stable_rule.py measure`). The search runs under `--min-epsilon` (default 0, the paper's
rule, where every ε > 0 is stable; the reward's own default is `RewardConfig.min_epsilon`).

    python scripts/experiments/stable_vs_held.py --objects mug phone --budget 1000 --out /tmp/x
"""

from __future__ import annotations

import argparse
import json
import resource
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from grasp_rl.graspset import Grasp, load_h5
from grasp_rl.training.config import TrainConfig
from grasp_rl.training.run import start_run
from grasp_rl.verify.verifier import (
    RobustSettings,
    VerifySettings,
    apply_verifications,
    default_workers,
    verification_object,
    verify_grasps,
)

EPSILON_THRESHOLDS = (0.0, 0.02, 0.05, 0.1, 0.15, 0.2)
CONTACT_THRESHOLDS = (2, 3, 4, 5, 6)


def _cpu_s() -> float:
    """CPU seconds of this process and its finished children."""
    me = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def _row(name: str, kept: list[Grasp]) -> dict:
    held = sum(g.object_in_gripper == 1.0 for g in kept)
    share = held / len(kept) if kept else float("nan")
    print(f"  {name:<14} kept {len(kept):4d}  held {held:4d}  share {share:6.1%}")
    return {"rule": name, "kept": len(kept), "held": held, "share": share}


def measure(
    name: str, budget: int, seed: int, samples: int, out: Path, min_epsilon: float = 0.0
) -> dict:
    # The trial budget ends the run, as in `grasp-rl bench`.
    base = TrainConfig(budget=budget, episodes=budget * 50, seed=seed, checkpoint_every=10**9)
    config = replace(
        base,
        object=replace(base.object, name=name),
        reward=replace(base.reward, min_epsilon=min_epsilon),
    )
    run_dir = out / f"{name}-b{budget}-s{seed}"
    run_dir.mkdir(parents=True, exist_ok=True)
    cpu0, t0 = _cpu_s(), time.perf_counter()
    run = start_run(config, run_dir)
    run.run(progress=False)
    search_cpu, search_wall = _cpu_s() - cpu0, time.perf_counter() - t0
    grasp_set = run.grasp_set
    settings = VerifySettings(robust=RobustSettings(samples=samples))
    cpu1 = _cpu_s()
    result = verify_grasps(
        grasp_set,
        verification_object(load_h5(run_dir / "grasps.h5")),
        workers=default_workers(),
        settings=settings,
    )
    verify_cpu = _cpu_s() - cpu1
    verified = list(apply_verifications(grasp_set, result.results))
    held = sum(g.object_in_gripper == 1.0 for g in verified)
    total_min = (search_cpu + verify_cpu) / 60.0
    print(
        f"{name}: {len(verified)} stable grasps, {held} hold in all six directions "
        f"({held / max(len(verified), 1):.1%}); search {search_cpu:.0f} CPU-s "
        f"({search_wall:.0f} s wall), verification {verify_cpu:.0f} CPU-s "
        f"({result.wall_time_s:.0f} s wall, {result.workers} workers); "
        f"{held / total_min:.2f} held grasps per CPU-minute (search + verification), "
        f"{held / (search_cpu / 60.0):.2f} per search CPU-minute"
    )
    rows = [
        _row(f"eps >= {t:g}", [g for g in verified if g.epsilon >= t and g.epsilon > 0])
        for t in EPSILON_THRESHOLDS
    ]
    rows += [
        _row(f"contacts >= {k}", [g for g in verified if len(g.contacts) >= k])
        for k in CONTACT_THRESHOLDS
    ]
    per_direction = np.sum([g.hold for g in verified], axis=0).astype(int).tolist()
    print(f"  held per direction (+x -x +y -y +z -z): {per_direction}")
    return {
        "object": name,
        "budget": budget,
        "seed": seed,
        "grasps": len(verified),
        "held": held,
        "search_cpu_s": search_cpu,
        "verify_cpu_s": verify_cpu,
        "verify_wall_s": result.wall_time_s,
        "held_per_direction": per_direction,
        "rules": rows,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--objects", nargs="+", default=["mug", "phone"])
    parser.add_argument("--budget", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--robust-samples", type=int, default=0)
    parser.add_argument("--min-epsilon", type=float, default=0.0)
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    results = [
        measure(name, args.budget, args.seed, args.robust_samples, args.out, args.min_epsilon)
        for name in args.objects
    ]
    (args.out / "stable_vs_held.json").write_text(json.dumps(results, indent=2) + "\n")


if __name__ == "__main__":
    main()
