"""How much ε moves when a grasp's pose moves by a hair: each grasp of a grasp file is closed
again at its pose and at the pose moved by `--shift` metres and turned by `--shift` radians
(random directions, seeded), and the relative change of ε is reported (the share of grasps
within 1 %, and the largest changes). A well-conditioned quality moves by about nothing; the
simulated closing can amplify the hair into another contact set.

    python scripts/experiments/epsilon_sensitivity.py RUN/grasps.h5 [--limit 200] [--shift 1e-9]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from scipy.spatial.transform import Rotation

from grasp_rl.graspset import load_grasp_file
from grasp_rl.search.evaluation import score_outcome
from grasp_rl.sim.executor import GraspExecutor
from grasp_rl.verify.verifier import verification_object


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("grasp_file")
    parser.add_argument("--limit", type=int, default=200)
    parser.add_argument("--shift", type=float, default=1e-9, help="metres and radians")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    grasp_set = load_grasp_file(args.grasp_file)
    grasps = list(grasp_set)[: args.limit]
    obj = verification_object(grasp_set)
    executor = GraspExecutor(obj)
    rng = np.random.default_rng(args.seed)
    change, contacts = [], []
    t0 = time.process_time()
    for g in grasps:
        before = executor.execute(g.transform, g.spread)
        moved = g.transform.copy()
        step, turn = rng.normal(size=3), rng.normal(size=3)
        moved[:3, 3] += args.shift * step / np.linalg.norm(step)
        rotation = Rotation.from_rotvec(args.shift * turn / np.linalg.norm(turn)).as_matrix()
        moved[:3, :3] = rotation @ moved[:3, :3]
        after = executor.execute(moved, g.spread)
        e0 = score_outcome(before, obj)[1]["epsilon"]
        e1 = score_outcome(after, obj)[1]["epsilon"]
        change.append(abs(e1 - e0) / max(e0, 1e-12))
        contacts.append(before.n_contacts != after.n_contacts)
    change = np.array(change)
    print(
        f"{len(grasps)} grasps, shift {args.shift:g} m and rad, {time.process_time() - t0:.0f} "
        f"CPU s: ε within 1 % for {100 * (change < 0.01).mean():.1f} %, within 10 % for "
        f"{100 * (change < 0.1).mean():.1f} %; contact count changed for "
        f"{100 * np.mean(contacts):.1f} %; largest relative changes "
        + ", ".join(f"{c:.3g}" for c in np.sort(change)[-5:])
    )


if __name__ == "__main__":
    main()
