"""Grasp sets with known grasps, executed and verified in MuJoCo, for the replay's tests."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np

from grasp_rl.graspset import JOINT_NAMES, Contacts, Grasp, GraspSet, export_grasp_set, load_h5
from grasp_rl.objects import load_object
from grasp_rl.search.evaluation import score_outcome
from grasp_rl.sim.executor import pose_from_rpy
from grasp_rl.verify.verifier import GraspVerifier

CYLINDER_GRASPS = {
    # name: palm position (m), roll/pitch/yaw (deg), spread (rad); found by the cascade
    "side": ([-0.09, 0.0, 0.07], [0.0, 90.0, 0.0], 0.0),  # held in all six directions
    # lost when pulled one way, held the five others (a grasp this near the edge may change
    # class with the floating point of the machine: the closing is chaotic, docs/gws.md)
    "some": ([0.0, 0.085, 0.12], [120.0, 70.0, 30.0], math.pi),
    "dropped": ([0.02, 0.08, 0.12], [60.0, 90.0, 0.0], 0.75 * math.pi),  # lost in all six
}
MUG_GRASPS = {
    "side": ([-0.08, 0.0, 0.06], [0.0, 90.0, 0.0], 0.0),  # from the side, held
    "top": ([0.0, -0.04, 0.2], [180.0, 0.0, 180.0], 0.25 * math.pi),  # from above, on the rim
}


def executed_grasp(verifier: GraspVerifier, position, rpy_deg, spread: float) -> Grasp:
    """The grasp at a pose as the search records it (contacts, joints, ε), then verified."""
    pose = pose_from_rpy(position, np.radians(rpy_deg))
    outcome = verifier.executor.execute(pose, spread)
    assert not outcome.collision and outcome.n_contacts >= 2, (position, rpy_deg)
    _, info = score_outcome(outcome, verifier.obj)
    c = outcome.contacts
    grasp = Grasp(
        transform=pose,
        spread=spread,
        joint_positions=np.array([outcome.joint_positions[n] for n in JOINT_NAMES]),
        contacts=Contacts(
            positions=np.array([x.position for x in c]).reshape(-1, 3),
            normals=np.array([x.normal for x in c]).reshape(-1, 3),
            forces=np.array([x.force for x in c], dtype=float),
            links=tuple(x.link for x in c),
        ),
        epsilon=float(info["epsilon"]),
        volume=float(info["volume"]),
        reward=float(info["epsilon"]),
        episode=1,
        trial=1,
    )
    return verifier.verify(pose, spread).applied_to(grasp)


def grasp_file(folder: Path, object_name: str, cases: dict, *, unverified: bool = False) -> Path:
    """A grasp file of `cases` on a built-in object, verified; with `unverified` one more
    grasp 1 cm above the first, never verified (GraspIt!'s rule counts it as the same)."""
    obj = load_object(object_name)
    verifier = GraspVerifier(obj)
    grasps = [executed_grasp(verifier, *case) for case in cases.values()]
    if unverified:
        first = grasps[0]
        lifted = first.transform.copy()
        lifted[2, 3] += 0.01
        grasps.append(
            dataclasses.replace(
                first,
                transform=lifted,
                epsilon=0.5 * first.epsilon,
                lift_ok=None,
                hold=None,
                object_in_gripper=math.nan,
            )
        )
    path = folder / f"{object_name}.h5"
    export_grasp_set(GraspSet.from_object(obj, grasps=grasps), path, obj.mesh)
    assert len(load_h5(path)) == len(grasps)
    return path
