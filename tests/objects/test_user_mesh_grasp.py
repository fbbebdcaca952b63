"""A user's mesh file behaves like the built-in of the same shape, through load and grasp."""

from __future__ import annotations

import math

import numpy as np
import pytest

from grasp_rl.collision.checker import HandCollisionChecker
from grasp_rl.core.pose import pose_matrix
from grasp_rl.objects import load_object
from grasp_rl.search.evaluation import score_outcome
from grasp_rl.sim.executor import GraspExecutor

POWER_GRASP = pose_matrix([-0.09, 0.0, 0.06], [0.0, math.pi / 2, 0.0])


@pytest.mark.parametrize("suffix", [".stl", ".obj"])
def test_user_cylinder_grasps_like_the_builtin(tmp_path, suffix):
    builtin = load_object("cylinder")
    path = tmp_path / f"my_cylinder{suffix}"
    builtin.mesh.export(path)
    # Loaded as it rests in the file (the default would turn it onto its most probable face,
    # here the equally likely top, which is the same cylinder turned over).
    user = load_object(path, mass=builtin.mass, friction=builtin.friction, keep_orientation=True)
    assert np.allclose(user.mesh.bounds, builtin.mesh.bounds, atol=1e-6)
    turned = load_object(path, mass=builtin.mass)
    assert np.allclose(np.sort(turned.extents), np.sort(builtin.extents), atol=1e-4)
    assert user.mass == pytest.approx(builtin.mass)
    assert np.allclose(user.com, builtin.com, atol=1e-6)

    outcomes = []
    for obj in (builtin, user):
        checker = HandCollisionChecker.for_object(obj)
        assert not checker.collides(POWER_GRASP, 0.0)
        outcome = GraspExecutor(obj, collision_checker=checker.collides).execute(
            POWER_GRASP, 0.0, lift=True
        )
        outcomes.append((outcome, score_outcome(outcome, obj)))
    (a, (_, ia)), (b, (_, ib)) = outcomes
    assert a.lift_ok and b.lift_ok
    assert a.fingers_in_contact == b.fingers_in_contact
    # MuJoCo's contact points on a mesh patch depend on its triangulation, which the file
    # format may change; the links that touch may not.
    assert {c.link for c in a.contacts} == {c.link for c in b.contacts}
    assert ia["outcome"] == ib["outcome"] == "closure"
    # The L1 GWS grows with the number of contact points, which follows the triangulation.
    assert ia["epsilon"] == pytest.approx(ib["epsilon"], rel=0.25)
    for joint, angle in a.joint_positions.items():
        assert b.joint_positions[joint] == pytest.approx(angle, abs=math.radians(2))
