"""Verification speed: CPU time and physics steps per grasp, and wall time by worker count.

For a grasp file (a run folder's grasps.h5, or an export), the script first verifies every
grasp in this process and reports, per grasp, the CPU time (`time.process_time`, best of
`--repeat` passes, so that other processes on a shared machine disturb it less) and the
physics steps (the closing, the lift, six holds) of the default verification, the one of
`grasp-rl verify` and `grasp-rl train`. It then runs `verify_grasps` with each worker count in
`--workers` and reports the wall time, start of the worker processes included, and checks
that every count gives the same results. Nothing is written.

With `--compare-full` every grasp is also verified, in the same pass, by

- ``two closings``: the verification as it was before the lift and the holds shared one
  closing: `GraspExecutor.execute(..., lift=True)`, then `hold_test` with `FULL_HOLD` (a
  second closing, every held direction pulled for the whole second);
- ``full``: `FULL_PROTOCOL`, one closing and every held direction the whole second;

and the script reports the CPU time and steps of each, their ratio to the default, and which
verdicts (lift_ok, the six per-direction hold flags, held in all six) of the default differ
from the ``two closings`` ones, grasp by grasp. ``full`` must give the ``two closings``
verdicts exactly (it is the same simulation without the repeated closing).

    python scripts/bench/bench_verify.py GRASP_FILE [--workers 1 2] [--repeat 2] [--limit N]
    python scripts/bench/bench_verify.py GRASP_FILE --compare-full --repeat 1 --workers 1
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import numpy as np

from grasp_rl.graspset import HOLD_DIRECTIONS, load_grasp_file
from grasp_rl.search.evaluation import score_outcome
from grasp_rl.sim.hold import FULL_HOLD, hold_test
from grasp_rl.verify.verifier import (
    DIRECTIONS,
    FULL_PROTOCOL,
    GraspVerifier,
    verification_object,
    verify_grasps,
)

Verdict = tuple[bool, tuple[bool, ...], int]
"""lift_ok, the six hold flags, physics steps."""


def verdicts(results: dict) -> list[tuple]:
    return [(i, v.lift_ok, tuple(v.hold.tolist())) for i, v in sorted(results.items())]


def two_closings(verifier: GraspVerifier) -> Callable[[np.ndarray, float], Verdict]:
    """The verification with a closing for the lift and another for the full-second holds."""

    def run(transform: np.ndarray, spread: float) -> Verdict:
        ex = verifier.executor
        lifted = ex.execute(transform, spread, lift=True)
        score_outcome(lifted, verifier.obj)
        held = hold_test(ex, transform, spread, DIRECTIONS, FULL_HOLD)
        steps = lifted.steps + held.outcome.steps + held.steps
        return bool(lifted.lift_ok), tuple(held.held.tolist()), steps

    return run


def of_verifier(verifier: GraspVerifier) -> Callable[[np.ndarray, float], Verdict]:
    def run(transform: np.ndarray, spread: float) -> Verdict:
        v = verifier.verify(transform, spread)
        return v.lift_ok, tuple(v.hold.tolist()), v.steps

    return run


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("grasp_file")
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--repeat", type=int, default=2)
    parser.add_argument("--limit", type=int, default=None, help="Verify the first N grasps.")
    parser.add_argument(
        "--compare-full",
        action="store_true",
        help="Also verify with two closings and with the full protocol; compare the verdicts.",
    )
    args = parser.parse_args()

    grasp_set = load_grasp_file(args.grasp_file)
    grasps = list(grasp_set)[: args.limit]
    obj = verification_object(grasp_set)
    print(f"{grasp_set.name}: {len(grasps)} grasps, {len(obj.convex_parts)} convex parts")

    fast = GraspVerifier(obj)
    runs = {"default": of_verifier(fast)}
    if args.compare_full:
        runs["full"] = of_verifier(GraspVerifier(obj, FULL_PROTOCOL))
        runs["two closings"] = two_closings(GraspVerifier(obj, FULL_PROTOCOL))
    best = {name: np.full(len(grasps), np.inf) for name in runs}
    steps = {name: np.zeros(len(grasps), dtype=int) for name in runs}
    found: dict[str, list[Verdict]] = {name: [] for name in runs}
    for r in range(args.repeat):
        for i, g in enumerate(grasps):
            # The protocols take turns grasp by grasp, so a busy spell hits all of them.
            for name, run in runs.items():
                t0 = time.process_time()
                verdict = run(g.transform, g.spread)
                best[name][i] = min(best[name][i], time.process_time() - t0)
                steps[name][i] = verdict[2]
                if r == 0:
                    found[name].append(verdict)
    for name in runs:
        b, s = best[name], steps[name]
        print(
            f"{name}: {b.mean() * 1e3:.1f} ms CPU per grasp (min {b.min() * 1e3:.0f}, "
            f"max {b.max() * 1e3:.0f}), {s.mean():.0f} physics steps per grasp, "
            f"{s.sum() / b.sum():.0f} steps/s"
        )
    if args.compare_full:
        compare(grasps, best, steps, found)

    reference = None
    for workers in args.workers:
        t0 = time.perf_counter()
        result = verify_grasps(grasps, obj, workers=workers)
        wall = time.perf_counter() - t0
        same = reference is None or verdicts(result.results) == reference
        reference = reference or verdicts(result.results)
        print(
            f"{result.workers} worker(s): {wall:.2f} s wall for {len(grasps)} grasps "
            f"({len(grasps) / wall:.2f} grasps/s, worker start included); "
            f"results {'identical' if same else 'DIFFER'}"
        )


def compare(
    grasps: list,
    best: dict[str, np.ndarray],
    steps: dict[str, np.ndarray],
    found: dict[str, list[Verdict]],
) -> None:
    n = len(grasps)
    for name in ("full", "two closings"):
        print(
            f"{name} / default: {best[name].sum() / best['default'].sum():.2f}x the CPU time, "
            f"{steps[name].sum() / steps['default'].sum():.2f}x the physics steps"
        )
    ref, new = found["two closings"], found["default"]
    same_full = [v[:2] for v in found["full"]] == [v[:2] for v in ref]
    print(f"full protocol verdicts {'identical to' if same_full else 'DIFFER from'} two closings")
    lift = np.array([a[0] != b[0] for a, b in zip(ref, new, strict=True)])
    hold_ref = np.array([a[1] for a in ref], dtype=bool)  # (n, 6)
    hold_new = np.array([b[1] for b in new], dtype=bool)
    dirs = hold_ref != hold_new
    six = hold_ref.all(axis=1) != hold_new.all(axis=1)
    changed = lift | dirs.any(axis=1)
    print(
        f"verdicts changed by the default against two closings: {changed.sum()} of {n} grasps "
        f"({100 * changed.mean():.1f} %; {100 * (1 - changed.mean()):.1f} % unchanged); "
        f"lift_ok {lift.sum()}, hold directions {dirs.sum()} of {dirs.size}, "
        f"held in all six {six.sum()}"
    )
    print(
        f"held in all six: {hold_ref.all(axis=1).sum()} (two closings), "
        f"{hold_new.all(axis=1).sum()} (default); directions held "
        f"{hold_ref.sum()} / {hold_new.sum()}"
    )
    for i in np.flatnonzero(changed):
        what = [f"{HOLD_DIRECTIONS[k]} {hold_ref[i, k]}->{hold_new[i, k]}" for k in range(6)]
        what = [w for k, w in enumerate(what) if dirs[i, k]]
        if lift[i]:
            what.insert(0, f"lift_ok {ref[i][0]}->{new[i][0]}")
        print(f"  grasp {i}: " + ", ".join(what))


if __name__ == "__main__":
    main()
