"""Menagerie-style asset checks: layout, every scene compiles and steps 1 s under random control
without a MuJoCo warning, names and classes the rest of the package relies on, and the object
composed into the scene with exactly the GraspObject's mass properties."""

from __future__ import annotations

import itertools

import mujoco
import numpy as np
import pytest
import trimesh

from grasp_rl import hand
from grasp_rl.core.paths import HAND_DIR, SCENES_DIR
from grasp_rl.objects.model import GraspObject
from grasp_rl.sim import scene

SCENE_FILES = sorted(HAND_DIR.glob("*.xml")) + sorted(SCENES_DIR.glob("*.xml"))


def box_object() -> GraspObject:
    # A box with an off-centre mass and a non-diagonal inertia, to check that the scene copies
    # the object's inertial exactly rather than computing one from the geoms.
    mesh = trimesh.creation.box(extents=[0.06, 0.04, 0.10])
    mesh.apply_translation([0.0, 0.0, 0.05])
    rot = trimesh.transformations.rotation_matrix(0.3, [1.0, 1.0, 0.0])[:3, :3]
    inertia = rot @ np.diag([2e-4, 3e-4, 1e-4]) @ rot.T
    return GraspObject(
        name="box",
        mesh=mesh,
        convex_parts=(mesh,),
        mass=0.37,
        com=np.array([0.005, -0.002, 0.048]),
        inertia=inertia,
        friction=0.6,
    )


def _models() -> dict[str, mujoco.MjModel]:
    models = {path.name: mujoco.MjModel.from_xml_path(str(path)) for path in SCENE_FILES}
    models["tabletop+object"] = scene.build_model(box_object())
    return models


MODELS = _models()


def test_hand_folder_layout():
    for name in ("barrett_hand.xml", "scene.xml", "README.md", "LICENSE", "CHANGELOG.md"):
        assert (HAND_DIR / name).is_file(), name
    assert "Apache License" in (HAND_DIR / "LICENSE").read_text()
    assert {p.name for p in SCENE_FILES} >= {"barrett_hand.xml", "scene.xml", "tabletop.xml"}


@pytest.mark.parametrize("name", sorted(MODELS))
def test_compiles_and_steps_one_second_without_warnings(name):
    model = MODELS[name]
    data = mujoco.MjData(model)
    rng = np.random.default_rng(0)
    low, high = model.actuator_ctrlrange.T
    for _ in range(int(1.0 / model.opt.timestep)):
        data.ctrl[:] = rng.uniform(low, high)
        mujoco.mj_step(model, data)
    assert [w.number for w in data.warning] == [0] * len(data.warning)
    assert np.all(np.isfinite(data.qpos))


@pytest.mark.parametrize("name", sorted(MODELS))
def test_options_and_names(name):
    model = MODELS[name]
    assert model.opt.timestep == hand.TIMESTEP
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
    assert model.opt.impratio == hand.IMPRATIO
    assert model.opt.noslip_iterations == hand.NOSLIP_ITERATIONS
    for body in (hand.MOCAP_BODY, *hand.HAND_BODIES):
        assert model.body(body).id >= 0
    assert model.body(hand.MOCAP_BODY).mocapid[0] >= 0
    for joint in (hand.PALM_FREE_JOINT, *hand.FINGER_JOINTS):
        assert model.joint(joint).id >= 0
    for site in (hand.PALM_SITE, *hand.TIP_SITES):
        assert model.site(site).id >= 0
    assert [model.actuator(i).name for i in range(model.nu)] == list(hand.ACTUATORS)
    weld = model.equality(hand.HAND_WELD)
    assert weld.type[0] == mujoco.mjtEq.mjEQ_WELD
    for lock in hand.LOCK_EQUALITIES:
        assert model.equality(lock).active0[0] == 0
    assert model.equality(hand.SPREAD_COUPLING).active0[0] == 1


def test_hand_geoms_are_visual_or_collision_and_never_collide_with_each_other():
    model = MODELS["barrett_hand.xml"]
    hand_bodies = {model.body(b).id for b in hand.HAND_BODIES}
    collision = []
    for g in range(model.ngeom):
        if model.geom_bodyid[g] not in hand_bodies:
            continue
        if model.geom_contype[g] == 0 and model.geom_conaffinity[g] == 0:
            assert model.geom_group[g] == 2  # visual
        else:
            assert (model.geom_contype[g], model.geom_conaffinity[g]) == (
                hand.HAND_CONTYPE,
                hand.HAND_CONAFFINITY,
            )
            assert model.geom_group[g] == 3 and model.geom_condim[g] >= 4
            collision.append(g)
    assert len(collision) >= 11
    for a, b in itertools.combinations(collision, 2):
        ta, ca = model.geom_contype[a], model.geom_conaffinity[a]
        tb, cb = model.geom_contype[b], model.geom_conaffinity[b]
        assert not (ta & cb or tb & ca)
    # ...but they do collide with the world's geoms.
    assert hand.HAND_CONTYPE & hand.WORLD_CONAFFINITY and hand.WORLD_CONTYPE & hand.HAND_CONAFFINITY


def test_hand_masses_follow_the_published_figures():
    model = MODELS["barrett_hand.xml"]
    assert model.body(hand.PALM_BODY).mass[0] == pytest.approx(0.6)
    for finger in ("f1", "f2"):
        bodies = hand.FINGER_BODIES[finger]
        assert sum(model.body(b).mass[0] for b in bodies) == pytest.approx(0.18)


def test_table_top_is_world_z_zero():
    model = MODELS["tabletop.xml"]
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    table = model.geom(scene.TABLE_GEOM)
    top = data.geom_xpos[table.id][2] + table.size[2]
    assert top == pytest.approx(0.0, abs=1e-12)
    assert model.camera("front").id >= 0 and model.camera("top").id >= 0 and model.nlight >= 1


def test_object_is_composed_with_its_own_inertial_and_friction():
    obj = box_object()
    model = MODELS["tabletop+object"]
    body = model.body(scene.OBJECT_BODY)
    assert body.mass[0] == pytest.approx(obj.mass)
    np.testing.assert_allclose(body.ipos, obj.com, atol=1e-12)
    # MuJoCo stores the principal moments and the principal frame: rebuild the tensor.
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, body.iquat)
    rot = rot.reshape(3, 3)
    np.testing.assert_allclose(rot @ np.diag(body.inertia) @ rot.T, obj.inertia, atol=1e-10)
    assert model.joint(scene.OBJECT_JOINT).type[0] == mujoco.mjtJoint.mjJNT_FREE
    geoms = [g for g in range(model.ngeom) if model.geom_bodyid[g] == body.id]
    colliding = [g for g in geoms if model.geom_contype[g] or model.geom_conaffinity[g]]
    assert len(colliding) == len(obj.convex_parts)
    assert len(geoms) == len(obj.convex_parts) + 1  # plus the visual mesh
    for g in colliding:
        assert model.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH
        assert model.geom_friction[g][0] == pytest.approx(obj.friction)
        # The object's parameters win against the hand's, the table's against the object's.
        assert model.geom_priority[g] > model.geom_priority[model.geom("f1_distal").id]
        assert model.geom_priority[g] < model.geom_priority[model.geom(scene.TABLE_GEOM).id]
    # The object at qpos0 rests on the table: object frame == world frame.
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    np.testing.assert_allclose(data.xpos[body.id], 0.0, atol=1e-12)
    np.testing.assert_allclose(data.xmat[body.id], np.eye(3).ravel(), atol=1e-12)


def test_bad_objects_are_refused():
    good = box_object()
    for field, value in (("mass", 0.0), ("convex_parts", ()), ("friction", -1.0)):
        fields = {k: getattr(good, k) for k in ("name", "mesh", "convex_parts", "mass", "com")}
        fields |= {"inertia": good.inertia, "friction": good.friction, field: value}
        with pytest.raises(ValueError):
            scene.build_model(GraspObject(**fields))
