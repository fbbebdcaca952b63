"""The grasp executor on a cylinder: a side power grasp that lifts, a miss, the collision gates,
determinism bit for bit, and contacts that lie on the surface with normals into the object."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import trimesh

from grasp_rl import hand
from grasp_rl.core.pose import pose_matrix
from grasp_rl.objects.model import GraspObject
from grasp_rl.sim.executor import ExecutorSettings, GraspExecutor, GraspOutcome, pose_from_rpy

RADIUS, HEIGHT = 0.035, 0.12

# The side power grasp of docs/design.md's example, with the palm 9 cm from the cylinder's axis
# instead of 10: the open Barrett's distal links are bent 40 degrees inward, and at 10 cm their
# inner faces would already sit ~3 mm inside a 35 mm cylinder (the executor reports that pose
# as a collision, see below). 9 cm is the standoff at which the open hand clears it by ~3 mm.
POWER_GRASP = pose_from_rpy([-0.09, 0.0, 0.06], [0.0, math.pi / 2, 0.0])


def cylinder(mass: float | None = None, friction: float = 0.8) -> GraspObject:
    mesh = trimesh.creation.cylinder(radius=RADIUS, height=HEIGHT, sections=64)
    mesh.apply_translation([0.0, 0.0, HEIGHT / 2])
    mesh.density = 1000.0 if mass is None else mass / mesh.volume
    return GraspObject(
        name="cylinder",
        mesh=mesh,
        convex_parts=(mesh,),
        mass=float(mesh.mass),
        com=np.asarray(mesh.center_mass),
        inertia=np.asarray(mesh.moment_inertia),
        friction=friction,
    )


@pytest.fixture(scope="module")
def executor() -> GraspExecutor:
    return GraspExecutor(cylinder())


@pytest.fixture(scope="module")
def power_grasp(executor) -> GraspOutcome:
    return executor.execute(POWER_GRASP, 0.0, lift=True)


def test_side_power_grasp_touches_with_every_finger_and_lifts(power_grasp):
    out = power_grasp
    assert not out.collision
    assert out.n_contacts >= 3
    assert out.n_fingers_in_contact >= 2
    assert all(c.force > 0 for c in out.contacts)
    assert out.lift_ok is True
    assert out.lift_displacement < 0.02
    # Every proximal link stopped on the object well before its limit, so the distal links
    # closed on past a third of the proximal angle (breakaway).
    for p, d in zip(hand.PROXIMAL_JOINTS, hand.DISTAL_JOINTS, strict=True):
        assert out.joint_positions[p] < 1.0
        assert out.joint_positions[d] > out.joint_positions[p] / 3 + 0.2
    assert 0 < out.steps < 1500


def test_contacts_are_read_at_rest_before_the_lift(executor, power_grasp):
    out = executor.execute(POWER_GRASP, 0.0, lift=False)
    # The lift happens after the contacts are read: with and without it they are the same.
    assert out.contacts == power_grasp.contacts and out.lift_ok is None
    assert out.steps < power_grasp.steps
    dof = executor.index.object_dof
    assert np.linalg.norm(executor.data.qvel[dof : dof + 3]) < executor.settings.rest_speed


def test_contacts_lie_on_the_surface_with_inward_normals(power_grasp):
    centre = np.array([0.0, 0.0, HEIGHT / 2])
    for c in power_grasp.contacts:
        assert np.isclose(np.linalg.norm(c.normal), 1.0)
        # Convex object: an inward normal points toward any interior point.
        assert np.dot(c.normal, centre - c.position) > 0
        radial = np.hypot(c.position[0], c.position[1])
        on_side = abs(radial - RADIUS) < 1e-3
        on_cap = min(abs(c.position[2]), abs(c.position[2] - HEIGHT)) < 1e-3
        assert on_side or on_cap, c
        if on_side and not on_cap:
            inward = -np.array([c.position[0], c.position[1], 0.0]) / radial
            assert np.dot(c.normal, inward) > 0.99


def test_repeated_runs_are_identical_bit_for_bit(executor, power_grasp):
    # Another grasp in between must leave no trace; a fresh executor must agree too.
    executor.execute(pose_from_rpy([-0.08, 0.0, 0.09], [0.0, math.pi / 2, 0.0]), 0.0, lift=True)
    again = executor.execute(POWER_GRASP, 0.0, lift=True)
    fresh = GraspExecutor(cylinder()).execute(POWER_GRASP, 0.0, lift=True)
    reference = json.dumps(power_grasp.to_dict())
    assert json.dumps(again.to_dict()) == reference
    assert json.dumps(fresh.to_dict()) == reference
    assert again.contacts == power_grasp.contacts


def test_a_pose_half_a_metre_away_touches_nothing(executor):
    far = pose_from_rpy([-0.5, 0.0, 0.06], [0.0, math.pi / 2, 0.0])
    out = executor.execute(far, 0.0, lift=True)
    assert not out.collision and out.n_contacts == 0 and out.fingers_in_contact == ()
    assert out.lift_ok is False
    # A miss closes fully: every proximal at its limit, every distal at a third of it.
    for p, d in zip(hand.PROXIMAL_JOINTS, hand.DISTAL_JOINTS, strict=True):
        assert abs(out.joint_positions[p] - hand.PROXIMAL_RANGE[1]) < 0.01
        assert abs(out.joint_positions[d] - hand.PROXIMAL_RANGE[1] / 3) < 0.02


def test_a_heavy_slippery_cylinder_fails_the_lift():
    out = GraspExecutor(cylinder(mass=3.0, friction=0.1)).execute(POWER_GRASP, 0.0, lift=True)
    assert not out.collision and out.n_contacts >= 3
    assert out.lift_ok is False


def test_open_hand_inside_the_object_is_a_collision(executor):
    # At 10 cm the open distal links already cut ~3 mm into the cylinder (see POWER_GRASP).
    out = executor.execute(pose_from_rpy([-0.10, 0.0, 0.06], [0.0, math.pi / 2, 0.0]), 0.0)
    assert out.collision and out.steps == 0 and out.contacts == ()
    # So is a hand facing down 2 cm above the table, 20 cm from the object: fingers in the table.
    out = executor.execute(pose_from_rpy([0.2, 0.0, 0.02], [math.pi, 0.0, 0.0]), 0.0)
    assert out.collision and out.steps == 0


def test_penetration_of_the_open_hand_matches_its_geometry(executor):
    # Distal joint 104 mm above the palm and 50 mm off-axis, link bent 40 deg inward, inner
    # face 9 mm from the link axis; cylinder axis 100 mm out: the face cuts in by
    # 9 + 35 - (50 cos 40 + 4 sin 40) = 3.13 mm (3.09 mm to the 64-gon's flats).
    expected = 0.009 + RADIUS - (0.050 * math.cos(0.698132) + 0.004 * math.sin(0.698132))
    depth = executor.penetration(pose_from_rpy([-0.10, 0.0, 0.06], [0, math.pi / 2, 0]), 0.0)
    assert depth == pytest.approx(expected, abs=1e-4)
    assert executor.penetration(POWER_GRASP, 0.0) == 0.0


def test_collision_checker_gates_before_any_physics():
    calls = []

    def always(pose, spread):
        calls.append((np.array(pose), spread))
        return True

    ex = GraspExecutor(cylinder(), collision_checker=always)
    out = ex.execute(POWER_GRASP, 0.3, lift=True)
    assert out.collision and out.steps == 0 and out.lift_ok is None
    assert ex.data.time == 0.0
    np.testing.assert_array_equal(calls[0][0], POWER_GRASP)
    assert calls[0][1] == 0.3
    assert out.joint_positions["f1_spread"] == out.joint_positions["f2_spread"] == 0.3


def test_a_passing_checker_changes_nothing(power_grasp):
    ex = GraspExecutor(cylinder(), collision_checker=lambda pose, spread: False)
    out = ex.execute(POWER_GRASP, 0.0, lift=True)
    assert json.dumps(out.to_dict()) == json.dumps(power_grasp.to_dict())


def test_to_dict_is_json_and_complete(power_grasp):
    data = json.loads(json.dumps(power_grasp.to_dict()))
    assert data["n_contacts"] == power_grasp.n_contacts == len(data["contacts"])
    assert data["fingers_in_contact"] == list(power_grasp.fingers_in_contact)
    assert set(data["joint_positions"]) == set(hand.FINGER_JOINTS)
    first = power_grasp.contacts[0]
    assert data["contacts"][0]["position"] == [float(v) for v in first.position]
    assert data["lift_ok"] is True and data["steps"] == power_grasp.steps


def test_pose_helper_and_bad_input(executor):
    position, rpy = [-0.09, 0.01, 0.05], [0.1, 1.2, -0.3]
    np.testing.assert_array_equal(pose_from_rpy(position, rpy), pose_matrix(position, rpy))
    with pytest.raises(ValueError, match="spread"):
        executor.execute(POWER_GRASP, 3.5)
    with pytest.raises(ValueError, match="rigid"):
        executor.execute(np.ones((4, 4)), 0.0)
    with pytest.raises(ValueError):
        ExecutorSettings(lift_steps=0)
