"""Benchmark of the GWS quality: qualities per second by contact count and norm.

Contacts are drawn as a closing hand places them: spread in azimuth around a sphere
(radius 5 cm) or a capped cylinder (radius 4 cm, height 12 cm), with noise in position and
normal. One core, the process as it runs.

    python scripts/bench/bench_gws.py                    # 3, 6, 12 contacts; L1 and Linf; 8 edges
    python scripts/bench/bench_gws.py --sets 50 --repeat 3 --budget 20
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from grasp_rl.gws import MAX_MINKOWSKI_POINTS, grasp_quality


def random_contacts(rng: np.random.Generator, count: int, shape: str):
    """(points, normals, center, rho) of one grasp on a sphere or a cylinder."""
    azimuth = 2 * np.pi * (np.arange(count) + rng.uniform(-0.3, 0.3, count)) / count
    azimuth += rng.uniform(0, 2 * np.pi)
    if shape == "sphere":
        elevation = rng.normal(0.0, 0.5, count)
        ring = np.stack([np.cos(azimuth), np.sin(azimuth)], axis=1) * np.cos(elevation)[:, None]
        normals = -np.column_stack([ring, np.sin(elevation)])
        points, center, rho = -0.05 * normals, np.zeros(3), 0.05
    else:
        height = rng.uniform(0.01, 0.11, count)
        points = np.column_stack([0.04 * np.cos(azimuth), 0.04 * np.sin(azimuth), height])
        normals = -np.column_stack([np.cos(azimuth), np.sin(azimuth), np.zeros(count)])
        center, rho = np.array([0.0, 0.0, 0.06]), float(np.hypot(0.04, 0.06))
    return points, normals + 0.15 * rng.normal(size=(count, 3)), center, rho


def bench(count: int, norm: str, args: argparse.Namespace) -> dict[str, object]:
    """Time grasp_quality over the contact sets of one configuration."""
    rng = np.random.default_rng(args.seed + count)
    grasps = [random_contacts(rng, count, ("sphere", "cylinder")[i % 2]) for i in range(args.sets)]
    done, closed, start = 0, 0, time.perf_counter()
    try:
        for _ in range(args.repeat):
            for points, normals, center, rho in grasps:
                quality = grasp_quality(
                    points,
                    normals,
                    mu=args.mu,
                    center=center,
                    torque_scale=rho,
                    num_edges=args.edges,
                    norm=norm,
                    max_minkowski_points=args.max_minkowski_points,
                )
                done += 1
                closed += quality.force_closure
                if time.perf_counter() - start > args.budget:
                    raise TimeoutError
    except ValueError as error:  # the L-infinity size guard
        return {"status": f"refused: {error}"}
    except TimeoutError:
        pass
    elapsed = time.perf_counter() - start
    return {
        "status": "ok",
        "rate": done / elapsed,
        "ms": 1e3 * elapsed / done,
        "done": done,
        "closure": closed / done,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--counts", type=int, nargs="+", default=[3, 6, 12])
    parser.add_argument("--norms", nargs="+", default=["L1", "Linf"], choices=["L1", "Linf"])
    parser.add_argument("--edges", type=int, default=8, help="friction cone edges")
    parser.add_argument("--mu", type=float, default=0.5, help="friction coefficient")
    parser.add_argument("--sets", type=int, default=20, help="random contact sets per config")
    parser.add_argument("--repeat", type=int, default=5, help="passes over the contact sets")
    parser.add_argument("--budget", type=float, default=10.0, help="seconds per config at most")
    parser.add_argument("--max-minkowski-points", type=int, default=MAX_MINKOWSKI_POINTS)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    print(f"edges={args.edges} mu={args.mu} sets={args.sets} repeat={args.repeat}")
    print(f"{'contacts':>8} {'norm':>5} {'qualities/s':>12} {'ms each':>9} {'runs':>5} {'fc':>5}")
    for count in args.counts:
        for norm in args.norms:
            row = bench(count, norm, args)
            if row["status"] != "ok":
                print(f"{count:>8} {norm:>5} {row['status']}")
                continue
            print(
                f"{count:>8} {norm:>5} {row['rate']:>12.1f} {row['ms']:>9.2f} "
                f"{row['done']:>5} {row['closure']:>5.0%}"
            )


if __name__ == "__main__":
    main()
