"""What `grasp-rl replay` costs: time and size of the review recording, and of recording motion.

    python scripts/bench/bench_replay.py RUN_DIR                 # the run's grasps
    python scripts/bench/bench_replay.py RUN_DIR --grasps 2000   # padded to 2000 grasps
    python scripts/bench/bench_replay.py RUN_DIR --motion 5      # and 5 grasps in motion

`--grasps N` above the set's size pads it with copies of its grasps whose palm poses are
perturbed (up to 1 cm and 5°; contacts and verification copied), which is what the replay's
cost depends on: the number of grasps and their contacts. Reports the best of `--repeats`
writes without motion (seconds, MB), then per grasp in motion the seconds of
`record_motion` against a plain `GraspVerifier.verify` of the same grasp (alternating, so
that load changes on the machine hit both alike), and what the motion adds to the file.
"""

from __future__ import annotations

import argparse
import dataclasses
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from grasp_rl.graspset import GraspSet
from grasp_rl.verify.verifier import GraspVerifier, verification_object
from grasp_rl.viz.motion import record_motion
from grasp_rl.viz.replay import load_grasp_set, write_replay


def padded(grasps: GraspSet, n: int, seed: int = 0) -> GraspSet:
    """`grasps` with perturbed copies of its grasps appended, up to `n` grasps."""
    rng = np.random.default_rng(seed)
    out = list(grasps.grasps)
    while len(out) < n:
        g = out[int(rng.integers(len(grasps)))]
        t = g.transform.copy()
        turn = Rotation.from_rotvec(np.radians(5.0) * rng.uniform(-1, 1, 3)).as_matrix()
        t[:3, :3] = turn @ t[:3, :3]
        t[:3, 3] += rng.uniform(-0.01, 0.01, 3)
        out.append(dataclasses.replace(g, transform=t, epsilon=g.epsilon * rng.uniform(0.9, 1.0)))
    return grasps.with_grasps(out)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("source", type=Path, help="A run folder or a grasp file.")
    parser.add_argument("--grasps", type=int, default=0, help="Pad the set to this many.")
    parser.add_argument("--motion", type=int, default=0, help="Grasps to record in motion.")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    grasps = load_grasp_set(args.source)
    if args.grasps > len(grasps):
        grasps = padded(grasps, args.grasps)
    with tempfile.TemporaryDirectory() as tmp:
        times, size = [], 0
        for i in range(args.repeats):
            out = Path(tmp) / f"replay{i}.rrd"
            t0 = time.perf_counter()
            write_replay(grasps, out)
            times.append(time.perf_counter() - t0)
            size = out.stat().st_size
        print(
            f"{len(grasps)} grasps: replay {min(times):.2f} s (best of {args.repeats}: "
            f"{', '.join(f'{t:.2f}' for t in times)}), {size / 1e6:.2f} MB"
        )
        if not args.motion:
            return
        verifier = GraspVerifier(verification_object(grasps))
        ranked = grasps.sorted_by_epsilon().grasps[: args.motion]
        plain, recorded, frames = [], [], 0
        for g in ranked:
            t0 = time.perf_counter()
            verifier.verify(g.transform, g.spread)
            plain.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            frames += len(record_motion(verifier, g))
            recorded.append(time.perf_counter() - t0)
        p, r = float(np.mean(plain)), float(np.mean(recorded))
        print(
            f"motion: {r:.3f} s per grasp recorded vs {p:.3f} s verified alone "
            f"(x{r / p:.2f}, +{r - p:.3f} s), {frames / len(ranked):.0f} frames per grasp"
        )
        out = Path(tmp) / "motion.rrd"
        t0 = time.perf_counter()
        summary = write_replay(grasps, out, motion=args.motion)
        total = time.perf_counter() - t0
        print(
            f"replay with {summary.motions} in motion: {total:.2f} s ({summary.motion_s:.2f} s "
            f"simulating), {out.stat().st_size / 1e6:.2f} MB "
            f"(+{(out.stat().st_size - size) / 1e6 / summary.motions:.3f} MB per grasp)"
        )


if __name__ == "__main__":
    main()
