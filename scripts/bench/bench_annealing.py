"""Speed of the annealing baseline's parts on one object: contact energies, legality checks
(the open hand's collision query) and whole annealing steps per CPU second, and what a run of
GraspIt!'s 40,000 steps costs at that rate.

    python scripts/bench/bench_annealing.py --object mug --steps 2000
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from grasp_rl.graspset import max_radius
from grasp_rl.objects import load_object
from grasp_rl.search.baselines.annealing import AnnealingConfig, SearchSpace, anneal
from grasp_rl.search.baselines.energy import HandContacts, SurfaceDistance, contact_energy
from grasp_rl.search.pose_evaluation import PoseEvaluator


def per_second(work, n: int) -> float:
    started = time.process_time()
    for i in range(n):
        work(i)
    return n / (time.process_time() - started)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--object", default="mug")
    parser.add_argument("--steps", type=int, default=2000, help="annealing steps to time")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    obj = load_object(args.object)
    evaluator, contacts = PoseEvaluator(obj), HandContacts()
    started = time.process_time()
    surface = SurfaceDistance(obj.mesh)
    build = time.process_time() - started
    config = AnnealingConfig(steps=args.steps)
    space = SearchSpace.around(obj.mesh.bounds, 0.2, config)
    rng = np.random.default_rng(args.seed)
    states = [space.pose(space.random_state(rng)) for _ in range(500)]

    def energy(pose: np.ndarray, spread: float) -> float:
        return contact_energy(*contacts.at(pose, spread), surface)

    energies = per_second(lambda i: energy(*states[i % 500]), 5000)
    checks = per_second(lambda i: evaluator.collides(*states[i % 500]), 5000)
    started = time.process_time()
    result = anneal(space, energy, evaluator.collides, config, rng, max_radius(obj.mesh, obj.com))
    cpu = time.process_time() - started
    steps = result.counts.steps / cpu
    print(f"{args.object}: surface index built in {build:.2f} CPU s")
    print(f"contact energies: {energies:,.0f} per CPU s")
    print(f"collision checks: {checks:,.0f} per CPU s")
    print(
        f"annealing: {result.counts.steps} steps, {result.counts.collision_checks} checks, "
        f"{len(result.best)} states kept in {cpu:.1f} CPU s: {steps:,.0f} steps per CPU s, "
        f"a 40,000-step run {40_000 / steps:.0f} CPU s"
    )


if __name__ == "__main__":
    main()
