"""Where a default search's time goes, and its throughput in physics evaluations per CPU second.

Runs the default main job's search (`grasp-rl train` with no arguments: the cascade on the mug,
the default lattice and budget; ``--budget`` and ``--object`` change it) twice in this process,
without writing anything a user would keep (a temporary run folder, no Rerun log, no
verification):

1. plain, for the throughput: physics evaluations (MuJoCo grasp executions) per CPU second of
   the search (`time.process_time`, this process and its workers' children), and the share
   of that CPU time spent inside ``mj_step`` (each call timed; with one worker only, as the
   workers' calls are not seen);
2. under cProfile, for the shares of the time, by where it is spent:

   - ``mj_step``: MuJoCo's stepping (the physics the search exists for);
   - ``physics, other``: the rest of the grasp executor (placing the hand, the controller,
     reading contacts);
   - ``collision and masks``: the open-hand collision check and the closing sweep
     (python-fcl and the numpy around it) — what the action masks and start poses cost;
   - ``GWS``: the grasp-wrench-space reward (hulls, ε);
   - ``Python``: everything else (the learners, the env, the loop).

   The profile counts this process's CPU time. cProfile slows Python code more than native
   code, so the Python share reads high; the plain run's throughput and ``mj_step`` share are
   the figures to compare.
   With ``--workers`` > 1 the physics runs in other processes and is missing from the
   profile: profile with one worker.

    python scripts/bench/profile_search.py [--budget 3500] [--object mug] [--seed 0]
        [--workers 1] [--top 15]
"""

from __future__ import annotations

import argparse
import contextlib
import cProfile
import dataclasses
import pstats
import resource
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import mujoco

from grasp_rl.training.config import TrainConfig
from grasp_rl.training.loop import run_episodes
from grasp_rl.training.run import start_run

#: Entry points whose inclusive time makes up each share (cProfile's cumulative time;
#: they do not call one another). Matched on (file suffix, function name).
_SHARES: dict[str, tuple[tuple[str, str], ...]] = {
    "physics": (("grasp_rl/sim/executor.py", "execute"),),
    "collision and masks": (
        ("grasp_rl/collision/checker.py", "collides"),
        ("grasp_rl/collision/checker.py", "closing_sweep_hits"),
        ("grasp_rl/collision/checker.py", "for_object"),
    ),
    "GWS": (("grasp_rl/search/reward.py", "grasp_reward"),),
}


def cpu_seconds() -> float:
    """CPU time of this process and of its finished children (worker pools)."""
    own = time.process_time()
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own + children.ru_utime + children.ru_stime


@contextlib.contextmanager
def timed_mj_step() -> Iterator[list[float]]:
    """Every `mujoco.mj_step` call of this process timed (CPU seconds, summed into the list's
    one element); the callers look the function up on the module at each call."""
    spent = [0.0]
    step = mujoco.mj_step

    def timed(*args, **kwargs):
        t0 = time.process_time()
        try:
            return step(*args, **kwargs)
        finally:
            spent[0] += time.process_time() - t0

    mujoco.mj_step = timed
    try:
        yield spent
    finally:
        mujoco.mj_step = step


def run_search(config: TrainConfig, profile: cProfile.Profile | None) -> tuple[dict, float]:
    with tempfile.TemporaryDirectory() as tmp:
        run_dir = Path(tmp) / "run"
        run_dir.mkdir()
        run = start_run(config, run_dir)
        t0 = cpu_seconds()
        if profile is not None:
            profile.enable()
        result = run_episodes(run, progress=False)
        if profile is not None:
            profile.disable()
        return result.summary, cpu_seconds() - t0


def shares(stats: pstats.Stats) -> dict[str, float]:
    table = stats.stats  # type: ignore[attr-defined]
    total = max(ct for (_, _, _, ct, _) in table.values())
    out = dict.fromkeys(("mj_step", "physics, other", "collision and masks", "GWS"), 0.0)
    for (file, _, name), (_, _, tt, ct, _) in table.items():
        if name.endswith("mj_step>") or name == "mj_step":
            out["mj_step"] += tt
        for share, points in _SHARES.items():
            if any(file.endswith(f) and name == n for f, n in points):
                key = "physics, other" if share == "physics" else share
                out[key] += ct
    out["physics, other"] -= out["mj_step"]
    out["Python"] = total - sum(out.values())
    return {k: v / total for k, v in out.items()} | {"total_s": total}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--budget", type=int, default=None, help="Grasp trials (default: 3500).")
    parser.add_argument("--object", default=None, help="Built-in object (default: mug).")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--workers", type=int, default=None, help="Evaluation workers.")
    parser.add_argument("--top", type=int, default=15, help="Functions by own time to list.")
    parser.add_argument("--no-plain", action="store_true", help="Skip the unprofiled run.")
    args = parser.parse_args()

    config = TrainConfig(seed=args.seed)
    changes: dict = {}
    if args.budget is not None:
        changes["budget"] = args.budget
    if args.object is not None:
        changes["object"] = dataclasses.replace(config.object, name=args.object)
    if args.workers is not None and hasattr(config, "workers"):
        changes["workers"] = args.workers
    config = dataclasses.replace(config, **changes)
    print(
        f"search: {config.method} on {config.object.name}, budget {config.budget} trials, "
        f"seed {config.seed}"
    )

    if not args.no_plain:
        with timed_mj_step() as stepping:
            summary, cpu = run_search(config, None)
        physics = summary["physics_evaluations"]
        print(
            f"plain: {summary['distinct_grasps']} grasps, {summary['grasp_trials']} trials, "
            f"{physics} physics evaluations in {cpu:.1f} CPU s: "
            f"{physics / cpu:.1f} physics evaluations per CPU second"
        )
        if config.workers == 1:
            print(f"plain: mj_step {stepping[0]:.1f} CPU s, {100 * stepping[0] / cpu:.1f} % of it")

    profile = cProfile.Profile(time.process_time)  # CPU time: a busy machine shifts less
    summary, cpu = run_search(config, profile)
    stats = pstats.Stats(profile)
    print(f"profiled: {summary['physics_evaluations']} physics evaluations, {cpu:.1f} CPU s")
    part = shares(stats)
    print(f"where the profiled {part.pop('total_s'):.1f} s went:")
    for name, share in part.items():
        print(f"  {name:<20} {100 * share:5.1f} %")
    print(f"functions by own time (top {args.top}):")
    stats.sort_stats("tottime").print_stats(args.top)


if __name__ == "__main__":
    main()
