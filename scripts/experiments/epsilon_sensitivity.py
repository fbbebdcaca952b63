"""How much ε moves when a grasp's pose moves by a hair: each grasp of a grasp file is closed
again at its pose and at the pose moved by `--shift` metres and turned by `--shift` radians
(random directions, seeded), and the relative change of ε is reported (the share of grasps
within 1 %, and the largest changes). A well-conditioned quality moves by about nothing; the
simulated closing can amplify the hair into another contact set.

Where the hair is amplified: the state of both closings is compared after every chunk of
physics steps, and for the grasps whose ε moved by 1 % or more the script reports the chunk at
which the two states first differ by more than 1e-6 (m or rad, any coordinate) and the median
growth of the difference per physics step while it grows from the shift to 1e-6. A growth
well above 1 per step, starting once the fingers touch, is the signature of a chaotic
closing (contacts switching on and off), not of a discontinuous quality.

``--tolerance`` and ``--iterations`` override MuJoCo's solver settings (``opt.tolerance``,
``opt.iterations``) to check whether an early stop of the solver is the amplifier;
``--contacts`` chooses how the contacts are read (`ExecutorSettings.contact_model`: MuJoCo's
``reported`` points or the ``regions`` of the touching faces):

    python scripts/experiments/epsilon_sensitivity.py RUN/grasps.h5 [--limit 200] [--shift 1e-9]
    python scripts/experiments/epsilon_sensitivity.py RUN/grasps.h5 --tolerance 0 --iterations 30
    python scripts/experiments/epsilon_sensitivity.py RUN/grasps.h5 --contacts regions
"""

from __future__ import annotations

import argparse
import time

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from grasp_rl.graspset import load_grasp_file
from grasp_rl.search.evaluation import score_outcome
from grasp_rl.sim.executor import ExecutorSettings, GraspExecutor
from grasp_rl.verify.verifier import verification_object

APART = 1e-6
"""A difference of states (largest coordinate of qpos) counted as macroscopic."""


def closing_trace(executor: GraspExecutor, pose: np.ndarray, spread: float):
    """The outcome of one grasp and qpos after each chunk of its physics steps."""
    states: list[np.ndarray] = []

    def record(_phase: str, data: mujoco.MjData) -> None:
        states.append(data.qpos.copy())

    executor.recorder = record
    try:
        outcome = executor.execute(pose, spread)
    finally:
        executor.recorder = None
    return outcome, states


def divergence(a: list[np.ndarray], b: list[np.ndarray], shift: float, chunk: int):
    """(first chunk apart by more than APART or None, growth per physics step)."""
    n = min(len(a), len(b))
    gaps = np.array([np.abs(a[k] - b[k]).max() for k in range(n)])
    apart = np.flatnonzero(gaps > APART)
    if not apart.size:
        return None, None
    first = int(apart[0])
    # From the last chunk still within a hundred shifts up to the first one apart.
    near = np.flatnonzero(gaps[:first] <= 100 * shift)
    start = int(near[-1]) if near.size else 0
    steps = max(first - start, 1) * chunk
    growth = (gaps[first] / max(gaps[start], shift)) ** (1.0 / steps)
    return first, float(growth)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("grasp_file")
    parser.add_argument("--limit", type=int, default=200)
    parser.add_argument("--shift", type=float, default=1e-9, help="metres and radians")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--tolerance", type=float, help="MuJoCo opt.tolerance (default: model's)")
    parser.add_argument("--iterations", type=int, help="MuJoCo opt.iterations (default: model's)")
    parser.add_argument(
        "--contacts", choices=("reported", "regions"), help="contact model (default: executor's)"
    )
    args = parser.parse_args()
    grasp_set = load_grasp_file(args.grasp_file)
    grasps = list(grasp_set)[: args.limit]
    obj = verification_object(grasp_set)
    settings = ExecutorSettings()
    if args.contacts is not None:
        settings = ExecutorSettings(contact_model=args.contacts)
    executor = GraspExecutor(obj, settings=settings)
    if args.tolerance is not None:
        executor.model.opt.tolerance = args.tolerance
    if args.iterations is not None:
        executor.model.opt.iterations = args.iterations
    opt = executor.model.opt
    chunk = executor.settings.closing.chunk_steps
    rng = np.random.default_rng(args.seed)
    change, contacts, firsts, growths = [], [], [], []
    t0 = time.process_time()
    for g in grasps:
        before, states_before = closing_trace(executor, g.transform, g.spread)
        moved = g.transform.copy()
        step, turn = rng.normal(size=3), rng.normal(size=3)
        moved[:3, 3] += args.shift * step / np.linalg.norm(step)
        rotation = Rotation.from_rotvec(args.shift * turn / np.linalg.norm(turn)).as_matrix()
        moved[:3, :3] = rotation @ moved[:3, :3]
        after, states_after = closing_trace(executor, moved, g.spread)
        e0 = score_outcome(before, obj)[1]["epsilon"]
        e1 = score_outcome(after, obj)[1]["epsilon"]
        change.append(abs(e1 - e0) / max(e0, 1e-12))
        contacts.append(before.n_contacts != after.n_contacts)
        if change[-1] >= 0.01:
            first, growth = divergence(states_before, states_after, args.shift, chunk)
            if first is not None:
                firsts.append(first)
                growths.append(growth)
    change = np.array(change)
    moved_1pc = int((change >= 0.01).sum())
    print(
        f"{len(grasps)} grasps, {settings.contact_model} contacts, shift {args.shift:g} m and "
        f"rad, solver tolerance "
        f"{opt.tolerance:g}, iterations {opt.iterations}, {time.process_time() - t0:.0f} CPU s: "
        f"ε within 1 % for {100 * (change < 0.01).mean():.1f} %, within 10 % for "
        f"{100 * (change < 0.1).mean():.1f} %; contact count changed for "
        f"{100 * np.mean(contacts):.1f} %; largest relative changes "
        + ", ".join(f"{c:.3g}" for c in np.sort(change)[-5:])
    )
    if moved_1pc:
        print(
            f"of the {moved_1pc} grasps whose ε moved by 1 % or more, {len(firsts)} closings were "
            f"apart by more than {APART:g} before they ended"
            + (
                f": first at chunk {int(np.median(firsts))} of {chunk} steps (median; range "
                f"{min(firsts)}-{max(firsts)}), the difference growing {np.median(growths):.2f}× "
                "per physics step (median) on its way there"
                if firsts
                else ""
            )
        )


if __name__ == "__main__":
    main()
