"""Grasp executions per second, and the share of that time spent inside `mj_step`.

For each object (the built-in cylinder and mug when `grasp_rl.objects.load_object` has them; a
trimesh cylinder of radius 3.5 cm and height 12 cm otherwise) the script samples side grasps
that the open hand can take without touching the object or the table (the executor's own
MuJoCo collision gate picks them), then times `GraspExecutor.execute` on them without and with
the lift test. The time inside `mj_step` is measured by timing every `mj_step` call the
executor and its TorqueSwitch make (the rest is Python: placing the hand, the controller
between chunks, reading contacts). Times are this process's CPU time (`time.process_time`),
best of `--repeat` passes, so that other processes on a shared machine disturb them less.

    python scripts/bench/bench_grasp.py [--grasps 40] [--repeat 3] [--seed 0] [--noslip N]
"""

from __future__ import annotations

import argparse
import time

import mujoco
import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

from grasp_rl.objects.model import GraspObject
from grasp_rl.sim.executor import ExecutorSettings, GraspExecutor


def fallback_cylinder() -> GraspObject:
    mesh = trimesh.creation.cylinder(radius=0.035, height=0.12, sections=64)
    mesh.apply_translation([0.0, 0.0, 0.06])
    mesh.density = 1000.0
    return GraspObject(
        name="cylinder",
        mesh=mesh,
        convex_parts=(mesh,),
        mass=float(mesh.mass),
        com=np.asarray(mesh.center_mass),
        inertia=np.asarray(mesh.moment_inertia),
    )


def objects() -> list[GraspObject]:
    try:
        from grasp_rl.objects import load_object
    except ImportError:
        print("grasp_rl.objects.load_object is not available: trimesh cylinder only, no mug")
        return [fallback_cylinder()]
    found = []
    for name in ("cylinder", "mug"):
        try:
            found.append(load_object(name))
        except Exception as error:  # a missing built-in is reported, not fatal
            print(f"skipping {name!r}: {error}")
    return found or [fallback_cylinder()]


def side_grasps(ex: GraspExecutor, n: int, rng: np.random.Generator) -> list:
    """`n` collision-free side grasps: the palm facing the object's vertical axis from a random
    azimuth, either with palm x vertical and spread 0 (power grasp), or rolled 90 deg with
    spread ~90 deg (F1 and F2 wide apart, for objects wider than the closed spread)."""
    extent = ex.obj.extents
    radius = 0.5 * max(extent[0], extent[1])
    poses, tries = [], 0
    while len(poses) < n:
        tries += 1
        if tries > 200 * n:
            raise RuntimeError(f"found only {len(poses)} collision-free grasps")
        azimuth = rng.uniform(0.0, 2 * np.pi)
        approach = np.array([-np.cos(azimuth), -np.sin(azimuth), 0.0])  # palm z
        wide = rng.random() < 0.5
        x_axis = np.array([0.0, 0.0, -1.0])
        rot = np.column_stack([x_axis, np.cross(approach, x_axis), approach])
        roll = rng.normal(0.0, 0.1) + (np.pi / 2 if wide else 0.0)
        rot = rot @ Rotation.from_rotvec([0.0, 0.0, roll]).as_matrix()
        standoff = radius + rng.uniform(0.02, 0.06)
        height = rng.uniform(0.03, max(0.035, extent[2] - 0.02))
        pose = np.eye(4)
        pose[:3, :3] = rot
        pose[:3, 3] = -approach * standoff + [0.0, 0.0, height]
        spread = float(np.clip(np.pi / 2 + rng.normal(0.0, 0.1), 0, np.pi)) if wide else 0.0
        if ex.penetration(pose, spread) <= ex.settings.penetration_tolerance:
            poses.append((pose, spread))
    return poses


class StepTimer:
    """Wraps `mujoco.mj_step` (the executor and the TorqueSwitch call it through the module)."""

    def __init__(self) -> None:
        self.seconds = 0.0
        self.steps = 0
        self._step = mujoco.mj_step

    def __enter__(self) -> StepTimer:
        def timed(model, data, nstep=1):
            t0 = time.process_time()
            self._step(model, data, nstep=nstep)
            self.seconds += time.process_time() - t0
            self.steps += nstep

        mujoco.mj_step = timed
        return self

    def __exit__(self, *exc) -> None:
        mujoco.mj_step = self._step


def bench(ex: GraspExecutor, grasps: list, lift: bool, repeat: int) -> dict[str, float]:
    """Best of `repeat` passes over `grasps` (the least disturbed by other processes)."""
    ex.execute(*grasps[0], lift=lift)  # warm up
    best = None
    for _ in range(repeat):
        with StepTimer() as timer:
            t0 = time.process_time()
            outcomes = [ex.execute(pose, spread, lift=lift) for pose, spread in grasps]
            wall = time.process_time() - t0
        if best is None or wall < best[0]:
            best = (wall, timer.seconds, timer.steps)
    wall, step_seconds, n_steps = best
    steps = [o.steps for o in outcomes]  # identical in every pass: the executor is deterministic
    return {
        "grasps_per_s": len(grasps) / wall,
        "ms_per_grasp": 1e3 * wall / len(grasps),
        "steps_per_grasp": float(np.mean(steps)),
        "step_share": step_seconds / wall,
        "steps_per_s": n_steps / step_seconds,
        "contacts": float(np.mean([o.n_contacts for o in outcomes])),
        "lift_ok": float(np.mean([bool(o.lift_ok) for o in outcomes])) if lift else float("nan"),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--grasps", type=int, default=40, help="grasps per object")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--repeat", type=int, default=3, help="passes; the fastest counts")
    parser.add_argument("--noslip", type=int, default=None, help="override noslip iterations")
    args = parser.parse_args()
    settings = ExecutorSettings(noslip_iterations=args.noslip)
    print(f"mujoco {mujoco.__version__}, {args.grasps} collision-free side grasps per object")
    header = (
        f"{'object':<10}{'parts':>6}{'lift':>6}{'grasps/s':>10}{'ms/grasp':>10}"
        f"{'steps':>7}{'steps/s':>9}{'in mj_step':>12}{'contacts':>10}"
        f"{'lift ok':>9}"
    )
    print(header)
    for obj in objects():
        t0 = time.process_time()
        ex = GraspExecutor(obj, settings=settings)
        build_ms = 1e3 * (time.process_time() - t0)
        grasps = side_grasps(ex, args.grasps, np.random.default_rng(args.seed))
        for lift in (False, True):
            r = bench(ex, grasps, lift, args.repeat)
            print(
                f"{obj.name:<10}{len(obj.convex_parts):>6}{'yes' if lift else 'no':>6}"
                f"{r['grasps_per_s']:>10.1f}{r['ms_per_grasp']:>10.1f}{r['steps_per_grasp']:>7.0f}"
                f"{r['steps_per_s']:>9.0f}{r['step_share']:>12.1%}{r['contacts']:>10.1f}"
                f"{'' if not lift else format(r['lift_ok'], '.0%'):>9}"
            )
        print(f"{'':<10}model build (once per object): {build_ms:.1f} ms")


if __name__ == "__main__":
    main()
