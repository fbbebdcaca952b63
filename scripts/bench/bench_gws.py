"""Benchmark of the GWS quality: qualities per second by contact count, norm and contact
layout, with the patch reduction off and on in the same run.

Two layouts of the ``count`` reported contact points:

- ``points``: one point per contact, as a closing hand places them: spread in azimuth around
  a sphere (radius 5 cm) or a capped cylinder (radius 4 cm, height 12 cm), with noise in
  position and normal. Nothing is redundant; the reduction can only cost.
- ``patches``: the points come in flat patches, as MuJoCo reports a link lying on a facet:
  ``max(2, ceil(count / 4))`` pads (2.5 x 0.8 cm) on the same surfaces, each reporting its
  share of points drawn from its corners, edge midpoints, centre and a repeated corner, with
  the normal rounded to single precision per point.

One core (BLAS limited to one thread), the process as it runs; "ratio" is on/off, measured on
the same contact sets, the two settings interleaved set by set.

    python scripts/bench/bench_gws.py                    # 3, 6, 12 contacts; L1, Linf; both layouts
    python scripts/bench/bench_gws.py --norms L1 --reduction both --budget 5
    python scripts/bench/bench_gws.py --sets 50 --repeat 3 --budget 20

``--grasps`` instead closes the hand in MuJoCo (grasp_rl.sim.executor) and reports epsilon with
and without the reduction: the side power grasp of tests/sim/test_executor.py on the built-in
cylinder and on the same cylinder exported to OBJ and loaded back, and side grasps on the mug
re-run with the pose moved by 1e-9 m and turned by 1e-9 rad.
"""

from __future__ import annotations

import argparse
import math
import os
import time

# One core: a multi-threaded BLAS spends more on waking its threads than on the small products
# here, and on a busy machine far more (set before numpy loads it).
for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_name, "1")

import numpy as np  # noqa: E402

from grasp_rl.gws import (  # noqa: E402
    MAX_MINKOWSKI_POINTS,
    NO_REDUCTION,
    ContactReduction,
    grasp_quality,
)

LAYOUTS = ("points", "patches")
PAD = (0.025, 0.008)
"""Length and width of a patch (a finger link's pad), metres."""


def surface(rng: np.random.Generator, count: int, shape: str):
    """(points, inward normals, center, rho) of `count` contacts spread over a sphere or a
    cylinder, without noise."""
    azimuth = 2 * np.pi * (np.arange(count) + rng.uniform(-0.3, 0.3, count)) / count
    azimuth += rng.uniform(0, 2 * np.pi)
    if shape == "sphere":
        elevation = rng.normal(0.0, 0.5, count)
        ring = np.stack([np.cos(azimuth), np.sin(azimuth)], axis=1) * np.cos(elevation)[:, None]
        normals = -np.column_stack([ring, np.sin(elevation)])
        return -0.05 * normals, normals, np.zeros(3), 0.05
    height = rng.uniform(0.01, 0.11, count)
    points = np.column_stack([0.04 * np.cos(azimuth), 0.04 * np.sin(azimuth), height])
    normals = -np.column_stack([np.cos(azimuth), np.sin(azimuth), np.zeros(count)])
    return points, normals, np.array([0.0, 0.0, 0.06]), float(np.hypot(0.04, 0.06))


def random_contacts(rng: np.random.Generator, count: int, shape: str):
    """(points, normals, center, rho) of one grasp of single-point contacts."""
    points, normals, center, rho = surface(rng, count, shape)
    return points, normals + 0.15 * rng.normal(size=(count, 3)), center, rho


def patch_contacts(rng: np.random.Generator, count: int, shape: str):
    """(points, normals, center, rho) of one grasp of `count` points reported by flat pads."""
    pads = max(2, math.ceil(count / 4))
    centres, normals, center, rho = surface(rng, pads, shape)
    normals = normals + 0.15 * rng.normal(size=(pads, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    shares = np.full(pads, count // pads) + (np.arange(pads) < count % pads)
    points, reported = [], []
    for centre, normal, share in zip(centres, normals, shares, strict=True):
        helper = np.eye(3)[int(np.argmin(np.abs(normal)))]
        along = np.cross(normal, helper)
        along /= np.linalg.norm(along)
        across = np.cross(normal, along)
        turn = rng.uniform(0, np.pi)
        u = np.cos(turn) * along + np.sin(turn) * across
        v = np.cross(normal, u)
        corners = np.array(
            [
                centre + su * PAD[0] / 2 * u + sv * PAD[1] / 2 * v
                for su, sv in ((-1, -1), (1, -1), (1, 1), (-1, 1))
            ]
        )
        pool = np.vstack(
            [corners, 0.5 * (corners + np.roll(corners, 1, axis=0)), centre, corners[0]]
        )
        # Corners are the likelier report (MuJoCo clips the overlap polygon).
        weights = np.r_[np.full(4, 3.0), np.ones(6)]
        chosen = rng.choice(len(pool), size=share, replace=False, p=weights / weights.sum())
        points.append(pool[chosen])
        rounded = np.float32(normal).astype(float)
        reported.append(np.repeat((rounded / np.linalg.norm(rounded))[None], share, axis=0))
    return np.vstack(points), np.vstack(reported), center, rho


def make_grasps(args: argparse.Namespace, count: int, layout: str) -> list:
    rng = np.random.default_rng(args.seed + count + 1000 * LAYOUTS.index(layout))
    maker = random_contacts if layout == "points" else patch_contacts
    return [maker(rng, count, ("sphere", "cylinder")[i % 2]) for i in range(args.sets)]


def bench(
    grasps: list, norm: str, reductions: list[ContactReduction], args: argparse.Namespace
) -> list[dict[str, object]]:
    """Time grasp_quality over the contact sets of one configuration, once per reduction
    setting, the settings interleaved set by set so that a change in the machine's load
    touches all of them alike."""
    count = len(reductions)
    done, closed, used = [0] * count, [0] * count, [0.0] * count
    elapsed = [0.0] * count
    try:
        for _ in range(args.repeat):
            for points, normals, center, rho in grasps:
                for i, reduction in enumerate(reductions):
                    start = time.perf_counter()
                    quality = grasp_quality(
                        points,
                        normals,
                        mu=args.mu,
                        center=center,
                        torque_scale=rho,
                        num_edges=args.edges,
                        norm=norm,
                        max_minkowski_points=args.max_minkowski_points,
                        reduction=reduction,
                    )
                    elapsed[i] += time.perf_counter() - start
                    done[i] += 1
                    closed[i] += quality.force_closure
                    used[i] += quality.n_used if quality.n_used is not None else quality.n_contacts
                if sum(elapsed) > args.budget * count:
                    raise TimeoutError
    except ValueError as error:  # the L-infinity size guard
        return [{"status": f"refused: {error}"}] * count
    except TimeoutError:
        pass
    return [
        {
            "status": "ok",
            "rate": done[i] / elapsed[i],
            "ms": 1e3 * elapsed[i] / done[i],
            "done": done[i],
            "closure": closed[i] / done[i],
            "used": used[i] / done[i],
        }
        for i in range(count)
    ]


def run_benchmark(args: argparse.Namespace) -> None:
    modes = {"off": [NO_REDUCTION], "on": [ContactReduction()]}.get(
        args.reduction, [NO_REDUCTION, ContactReduction()]
    )
    print(f"edges={args.edges} mu={args.mu} sets={args.sets} repeat={args.repeat}")
    print(
        f"{'layout':>8} {'contacts':>8} {'norm':>5} {'reduce':>6} {'qualities/s':>12} "
        f"{'ms each':>9} {'runs':>5} {'fc':>5} {'used':>5} {'ratio':>6}"
    )
    for layout in args.layouts:
        for count in args.counts:
            grasps = make_grasps(args, count, layout)
            for norm in args.norms:
                # The reduction is for L1 only; L-infinity is timed once.
                settings = modes if norm == "L1" else modes[:1]
                rows = bench(grasps, norm, settings, args)
                off_rate = None
                for reduction, row in zip(settings, rows, strict=True):
                    label = "on" if reduction.enabled else "off"
                    head = f"{layout:>8} {count:>8} {norm:>5} {label:>6}"
                    if row["status"] != "ok":
                        print(f"{head} {row['status']}")
                        continue
                    ratio = ""
                    if reduction.enabled and off_rate:
                        ratio = f"{row['rate'] / off_rate:>6.2f}"
                    if not reduction.enabled:
                        off_rate = row["rate"]
                    print(
                        f"{head} {row['rate']:>12.1f} {row['ms']:>9.2f} {row['done']:>5} "
                        f"{row['closure']:>5.0%} {row['used']:>5.1f} {ratio}"
                    )


# --- real grasps ------------------------------------------------------------------------------


def _epsilons(outcome, obj) -> tuple[float, float, int]:
    """(epsilon reduced, epsilon unreduced, contacts kept) of an executed grasp."""
    points = np.array([c.position for c in outcome.contacts]).reshape(-1, 3)
    normals = np.array([c.normal for c in outcome.contacts]).reshape(-1, 3)
    options = {"mu": obj.friction, "center": obj.com, "torque_scale": obj.torque_scale}
    on = grasp_quality(points, normals, **options)
    off = grasp_quality(points, normals, reduction=NO_REDUCTION, **options)
    return on.epsilon, off.epsilon, on.n_used if on.n_used is not None else on.n_contacts


def run_grasps(args: argparse.Namespace) -> None:
    import tempfile
    from pathlib import Path

    from scipy.spatial.transform import Rotation

    from grasp_rl.core.pose import pose_matrix
    from grasp_rl.objects import load_object
    from grasp_rl.sim.executor import GraspExecutor

    power = pose_matrix([-0.09, 0.0, 0.06], [0.0, math.pi / 2, 0.0])
    builtin = load_object("cylinder")
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "cylinder.obj"
        builtin.mesh.export(path)
        exported = load_object(
            path, mass=builtin.mass, friction=builtin.friction, keep_orientation=True
        )
    print("cylinder side power grasp (lift=False)")
    print(f"{'object':>10} {'contacts':>8} {'kept':>5} {'eps reduced':>12} {'eps full':>12}")
    found = {}
    for name, obj in (("built-in", builtin), ("obj", exported)):
        outcome = GraspExecutor(obj).execute(power, 0.0, lift=False)
        on, off, kept = _epsilons(outcome, obj)
        found[name] = (on, off)
        print(f"{name:>10} {outcome.n_contacts:>8} {kept:>5} {on:>12.6f} {off:>12.6f}")
    (a_on, a_off), (b_on, b_off) = found["built-in"], found["obj"]
    print(
        f"obj / built-in: reduced {b_on / a_on - 1:+.2%}, full {b_off / a_off - 1:+.2%}"
        " (goal: within 2 %)"
    )

    mug = load_object("mug")
    executor = GraspExecutor(mug)
    rng = np.random.default_rng(args.seed)
    print(
        f"\nmug side grasps, pose moved by {args.perturbation:g} m / rad, {args.tries} tries each"
    )
    print(
        f"{'grasp':>5} {'contacts':>8} {'kept':>5} {'eps':>10} {'same links':>10} "
        f"{'max |d eps|/eps':>15} {'unreduced':>10}"
    )
    shown, attempts = 0, 0
    while shown < args.mug_grasps and attempts < 200 * args.mug_grasps:
        attempts += 1
        pose, spread = _side_grasp(executor, rng)
        if pose is None:
            continue
        base = executor.execute(pose, spread, lift=False)
        eps, eps_full, kept = _epsilons(base, mug)
        if eps <= 0:
            continue
        shown += 1
        links = sorted(c.link for c in base.contacts)
        same, change, change_full = 0, 0.0, 0.0
        for _ in range(args.tries):
            moved = pose.copy()
            shift, axis = rng.normal(size=3), rng.normal(size=3)
            moved[:3, 3] += args.perturbation * shift / np.linalg.norm(shift)
            turn = Rotation.from_rotvec(args.perturbation * axis / np.linalg.norm(axis))
            moved[:3, :3] = turn.as_matrix() @ moved[:3, :3]
            outcome = executor.execute(moved, spread, lift=False)
            same += sorted(c.link for c in outcome.contacts) == links
            on, off, _ = _epsilons(outcome, mug) if outcome.n_contacts >= 2 else (0.0, 0.0, 0)
            change = max(change, abs(on - eps) / eps)
            change_full = max(change_full, abs(off - eps_full) / eps_full)
        print(
            f"{shown:>5} {base.n_contacts:>8} {kept:>5} {eps:>10.4f} {same:>5}/{args.tries:<4} "
            f"{change:>15.1e} {change_full:>10.1e}"
        )


def _side_grasp(executor, rng: np.random.Generator):
    """A collision-free side grasp of the mug (as scripts/bench/bench_grasp.py draws them)."""
    from scipy.spatial.transform import Rotation

    extent = executor.obj.extents
    azimuth = rng.uniform(0.0, 2 * np.pi)
    approach = np.array([-np.cos(azimuth), -np.sin(azimuth), 0.0])
    wide = rng.random() < 0.5
    x_axis = np.array([0.0, 0.0, -1.0])
    rot = np.column_stack([x_axis, np.cross(approach, x_axis), approach])
    roll = rng.normal(0.0, 0.1) + (np.pi / 2 if wide else 0.0)
    rot = rot @ Rotation.from_rotvec([0.0, 0.0, roll]).as_matrix()
    pose = np.eye(4)
    pose[:3, :3] = rot
    radius = 0.5 * max(extent[0], extent[1])
    pose[:3, 3] = -approach * (radius + rng.uniform(0.02, 0.06)) + [
        0.0,
        0.0,
        rng.uniform(0.03, max(0.035, extent[2] - 0.02)),
    ]
    spread = float(np.clip(np.pi / 2 + rng.normal(0.0, 0.1), 0, np.pi)) if wide else 0.0
    if executor.penetration(pose, spread) > executor.settings.penetration_tolerance:
        return None, spread
    return pose, spread


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--counts", type=int, nargs="+", default=[3, 6, 12])
    parser.add_argument("--norms", nargs="+", default=["L1", "Linf"], choices=["L1", "Linf"])
    parser.add_argument("--layouts", nargs="+", default=list(LAYOUTS), choices=LAYOUTS)
    parser.add_argument(
        "--reduction",
        choices=["both", "on", "off"],
        default="both",
        help="time the L1 quality with the patch reduction off, on, or both (ratio on/off)",
    )
    parser.add_argument("--edges", type=int, default=8, help="friction cone edges")
    parser.add_argument("--mu", type=float, default=0.5, help="friction coefficient")
    parser.add_argument("--sets", type=int, default=20, help="random contact sets per config")
    parser.add_argument("--repeat", type=int, default=5, help="passes over the contact sets")
    parser.add_argument("--budget", type=float, default=10.0, help="seconds per config at most")
    parser.add_argument("--max-minkowski-points", type=int, default=MAX_MINKOWSKI_POINTS)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--grasps", action="store_true", help="epsilon of real MuJoCo grasps instead (see above)"
    )
    parser.add_argument("--mug-grasps", type=int, default=8, help="--grasps: mug grasps shown")
    parser.add_argument("--tries", type=int, default=4, help="--grasps: perturbed re-runs each")
    parser.add_argument("--perturbation", type=float, default=1e-9, help="--grasps: m and rad")
    args = parser.parse_args()
    if args.grasps:
        run_grasps(args)
    else:
        run_benchmark(args)


if __name__ == "__main__":
    main()
