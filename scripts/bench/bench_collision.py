"""Queries per second of the open-hand collision check (`grasp_rl.collision.checker`) on the
project's hand, against a cylinder, a sphere of ~2k triangles and the mug (CoACD parts), for both
query methods (pairwise with a bounds prefilter, fcl's broadphase manager) and with a safety margin.
MuJoCo's own collision pass over the compiled scene is timed too, for reference, and the
closing-sweep prescreen (`closing_sweep_hits`, 42 finger configurations per query).

Pose sets: "around" = random poses (uniform rotation, palm within 15 cm of the axis, 0-25 cm
up), a mix of free, object and table hits; "near" = the free ones among those within 2 cm of
the object, the costly case (many pairs survive the prefilter). Spreads: 4 levels, cached.

    python scripts/bench/bench_collision.py [--poses 2000] [--repeat 3]
"""

from __future__ import annotations

import argparse
import time

import mujoco
import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

from grasp_rl import hand
from grasp_rl.collision.checker import HandCollisionChecker
from grasp_rl.objects import load_object
from grasp_rl.objects.model import GraspObject
from grasp_rl.sim import scene

SPREADS = (0.0, 0.7, np.pi / 2, np.pi)


def sphere_2k() -> GraspObject:
    mesh = trimesh.creation.uv_sphere(radius=0.04, count=[32, 33])
    mesh.apply_translation([0.0, 0.0, 0.04])
    return GraspObject("sphere2k", mesh, (mesh,), 0.1, np.array([0, 0, 0.04]), 6.4e-5 * np.eye(3))


def poses_around(n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    poses = np.tile(np.eye(4), (n, 1, 1))
    poses[:, :3, :3] = Rotation.random(n, random_state=rng).as_matrix()
    poses[:, :3, 3] = rng.uniform([-0.15, -0.15, 0.0], [0.15, 0.15, 0.25], size=(n, 3))
    return poses, rng.choice(SPREADS, size=n)


def rate(fn, poses, spreads, repeat: int) -> float:
    """Best-of-`repeat` calls per second of fn(pose, spread) over the pose set."""
    best = np.inf
    pairs = list(zip(poses, spreads, strict=True))
    for _ in range(repeat):
        start = time.perf_counter()
        for pose, spread in pairs:
            fn(pose, spread)
        best = min(best, time.perf_counter() - start)
    return len(pairs) / best


def rate_many(checker, poses, spreads, repeat: int) -> float:
    best = np.inf
    groups = [(poses[spreads == s], s) for s in SPREADS]
    for _ in range(repeat):
        start = time.perf_counter()
        for group, spread in groups:
            checker.collides_many(group, spread)
        best = min(best, time.perf_counter() - start)
    return len(poses) / best


def mujoco_rate(obj: GraspObject, poses, spreads, repeat: int) -> float:
    """mj_kinematics + mj_collision on the tabletop scene, the hand placed by qpos."""
    model = scene.build_model(obj)
    data = mujoco.MjData(model)
    free = model.joint(hand.PALM_FREE_JOINT).qposadr[0]
    spread_adr = [model.joint(j).qposadr[0] for j in hand.SPREAD_JOINTS]
    quats = Rotation.from_matrix(poses[:, :3, :3]).as_quat(scalar_first=True)
    best = np.inf
    for _ in range(repeat):
        start = time.perf_counter()
        for pose, quat, spread in zip(poses, quats, spreads, strict=True):
            data.qpos[free : free + 3] = pose[:3, 3]  # palm_site is the palm body's origin
            data.qpos[free + 3 : free + 7] = quat
            data.qpos[spread_adr] = spread
            mujoco.mj_kinematics(model, data)
            mujoco.mj_collision(model, data)
        best = min(best, time.perf_counter() - start)
    return len(poses) / best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--poses", type=int, default=2000, help="poses per set")
    parser.add_argument("--repeat", type=int, default=3, help="best of this many passes")
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    objects = [load_object("cylinder"), sphere_2k(), load_object("mug")]
    print(
        "| object (parts, hull faces) | method | margin | set (collide %) "
        "| collides /s | collides_many /s | distance /s |"
    )
    print("|---|---|---|---|---|---|---|")
    for obj in objects:
        faces = sum(len(p.convex_hull.faces) for p in obj.convex_parts)
        label = f"{obj.name} ({len(obj.convex_parts)}, {faces})"
        probe = HandCollisionChecker.for_object(obj)
        around, around_s = poses_around(args.poses, rng)
        extra, extra_s = poses_around(8 * args.poses, rng)
        gap = np.array([probe.distance(p, s) for p, s in zip(extra, extra_s, strict=True)])
        keep = np.flatnonzero((gap > 0) & (gap < 0.02))[: args.poses]
        sets = {"around": (around, around_s), "near": (extra[keep], extra_s[keep])}
        for method in ("pairwise", "broadphase"):
            for margin in (0.0, 0.005):
                checker = HandCollisionChecker.for_object(obj, method=method, margin=margin)
                for name, (poses, spreads) in sets.items():
                    hits = checker.collides_many(poses[:1], spreads[0])  # warm the cache
                    hits = np.array(
                        [checker.collides(p, s) for p, s in zip(poses, spreads, strict=True)]
                    )
                    qps = rate(checker.collides, poses, spreads, args.repeat)
                    many = rate_many(checker, poses, spreads, args.repeat)
                    dist = rate(checker.distance, poses, spreads, 1) if margin == 0 else 0
                    print(
                        f"| {label} | {method} | {margin * 1e3:.0f} mm "
                        f"| {name} ({100 * hits.mean():.0f} %) | {qps:,.0f} | {many:,.0f} "
                        f"| {dist:,.0f} |".replace("| 0 |", "| - |")
                    )
        mj = mujoco_rate(obj, around, around_s, args.repeat)
        print(f"| {label} | MuJoCo mj_collision | 0 mm | around | {mj:,.0f} | - | - |")
        for name, (poses, spreads) in sets.items():
            sweep = rate(probe.closing_sweep_hits, poses, spreads, args.repeat)
            print(f"| {label} | closing_sweep_hits | 5 mm | {name} | {sweep:,.0f} | - | - |")


if __name__ == "__main__":
    main()
