"""Verification speed: CPU time and physics steps per grasp, and wall time by worker count.

For a grasp file (a run folder's grasps.h5, or an export), the script first verifies every
grasp in this process and reports, per grasp, the CPU time (`time.process_time`, best of
`--repeat` passes, so that other processes on a shared machine disturb it less) and the
physics steps (two closings, the lift, six holds). It then runs `verify_grasps` with each
worker count in `--workers` and reports the wall time, start of the worker processes
included, and checks that every count gives the same results. Nothing is written.

    python scripts/bench/bench_verify.py GRASP_FILE [--workers 1 2] [--repeat 2] [--limit N]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from grasp_rl.graspset import load_grasp_file
from grasp_rl.verify.verifier import GraspVerifier, verification_object, verify_grasps


def verdicts(results: dict) -> list[tuple]:
    return [(i, v.lift_ok, tuple(v.hold.tolist())) for i, v in sorted(results.items())]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("grasp_file")
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--repeat", type=int, default=2)
    parser.add_argument("--limit", type=int, default=None, help="Verify the first N grasps.")
    args = parser.parse_args()

    grasp_set = load_grasp_file(args.grasp_file)
    grasps = list(grasp_set)[: args.limit]
    obj = verification_object(grasp_set)
    verifier = GraspVerifier(obj)
    print(f"{grasp_set.name}: {len(grasps)} grasps, {len(obj.convex_parts)} convex parts")

    best = np.full(len(grasps), np.inf)
    steps = np.zeros(len(grasps), dtype=int)
    for _ in range(args.repeat):
        for i, g in enumerate(grasps):
            t0 = time.process_time()
            v = verifier.verify(g.transform, g.spread)
            best[i] = min(best[i], time.process_time() - t0)
            steps[i] = v.steps
    print(
        f"in process: {best.mean() * 1e3:.0f} ms CPU per grasp (min {best.min() * 1e3:.0f}, "
        f"max {best.max() * 1e3:.0f}), {steps.mean():.0f} physics steps per grasp, "
        f"{steps.sum() / best.sum():.0f} steps/s"
    )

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


if __name__ == "__main__":
    main()
