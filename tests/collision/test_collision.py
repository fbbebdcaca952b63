"""Open-hand collision checks: analytic cases, spread dependence, and agreement with MuJoCo's
own collision detection on random poses (a small test hand, then the project's hand)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from grasp_rl import hand
from grasp_rl.collision.checker import HandCollisionChecker
from grasp_rl.core.pose import pose_matrix
from grasp_rl.objects.model import GraspObject
from grasp_rl.sim import scene

# A hand-like model with every supported geom type: box palm, mesh knuckles, capsule and
# sphere fingers, cylinder and ellipsoid on F3, a spread hinge per finger coupled by a joint
# equality, and a large visual sphere that must be ignored (it never collides).
TEST_HAND_XML = """
<mujoco model="test_hand">
  <compiler angle="radian"/>
  <asset>
    <mesh name="knuckle" vertex="-0.012 0 0.005  0.012 0 0.005  -0.012 -0.05 0.005
                                 0.012 -0.05 0.005  -0.012 0 0.025  0.012 0 0.025
                                 -0.012 -0.05 0.03  0.012 -0.05 0.03"/>
  </asset>
  <default>
    <default class="collision"><geom contype="2" conaffinity="1"/></default>
    <default class="visual"><geom contype="0" conaffinity="0"/></default>
  </default>
  <worldbody>
    <body name="palm" pos="0 0 0.5">
      <freejoint name="palm_free"/>
      <geom class="collision" type="box" size="0.045 0.045 0.02" pos="0 0 -0.02"/>
      <geom class="visual" type="sphere" size="0.2"/>
      <site name="palm_site" pos="0 0 0"/>
      <body name="f1_knuckle" pos="0.025 0 0">
        <joint name="f1_spread" axis="0 0 1" range="0 3.14159265"/>
        <geom class="collision" type="mesh" mesh="knuckle"/>
        <body name="f1_proximal" pos="0 -0.05 0.034">
          <joint name="f1_proximal" axis="1 0 0" range="0 2.44"/>
          <geom class="collision" type="capsule" fromto="0 0 0 0 0 0.07" size="0.012"/>
          <body name="f1_distal" pos="0 0 0.07">
            <joint name="f1_distal" axis="1 0 0" range="0 0.84"/>
            <geom class="collision" type="capsule" fromto="0 0 0 0 0 0.045" size="0.01"/>
            <geom class="collision" type="sphere" pos="0 0 0.05" size="0.009"/>
          </body>
        </body>
      </body>
      <body name="f2_knuckle" pos="-0.025 0 0">
        <joint name="f2_spread" axis="0 0 -1" range="0 3.14159265"/>
        <geom class="collision" type="mesh" mesh="knuckle"/>
        <body name="f2_proximal" pos="0 -0.05 0.034">
          <joint name="f2_proximal" axis="1 0 0" range="0 2.44"/>
          <geom class="collision" type="capsule" fromto="0 0 0 0 0 0.07" size="0.012"/>
          <body name="f2_distal" pos="0 0 0.07">
            <joint name="f2_distal" axis="1 0 0" range="0 0.84"/>
            <geom class="collision" type="capsule" fromto="0 0 0 0 0 0.045" size="0.01"/>
            <geom class="collision" type="sphere" pos="0 0 0.05" size="0.009"/>
          </body>
        </body>
      </body>
      <body name="f3_proximal" pos="0 0.05 0.034">
        <joint name="f3_proximal" axis="-1 0 0" range="0 2.44"/>
        <geom class="collision" type="cylinder" fromto="0 0 0 0 0 0.07" size="0.012"/>
        <body name="f3_distal" pos="0 0 0.07">
          <joint name="f3_distal" axis="-1 0 0" range="0 0.84"/>
          <geom class="collision" type="ellipsoid" pos="0 0 0.027" size="0.011 0.009 0.027"/>
        </body>
      </body>
    </body>
  </worldbody>
  <equality>
    <joint joint1="f2_spread" joint2="f1_spread" polycoef="0 1 0 0 0"/>
  </equality>
</mujoco>
"""

# Only a palm plate (half sizes 40 x 30 x 10 mm, under the palm surface z = 0) for cases
# whose answer is worked out by hand.
PALM_ONLY_XML = """
<mujoco>
  <compiler angle="radian"/>
  <worldbody>
    <body name="palm">
      <freejoint/>
      <geom type="box" size="0.04 0.03 0.01" pos="0 0 -0.01"/>
      <site name="palm_site"/>
      <body name="f1_knuckle">
        <joint name="f1_spread" axis="0 0 1" range="0 3.1416"/>
        <inertial pos="0 0 0" mass="0.01" diaginertia="1e-6 1e-6 1e-6"/>
      </body>
      <body name="f2_knuckle">
        <joint name="f2_spread" axis="0 0 -1" range="0 3.1416"/>
        <inertial pos="0 0 0" mass="0.01" diaginertia="1e-6 1e-6 1e-6"/>
      </body>
    </body>
  </worldbody>
</mujoco>
"""
PALM_CORNERS = np.array(
    [[x, y, z] for x in (-0.04, 0.04) for y in (-0.03, 0.03) for z in (-0.02, 0)]
)
FACE_DOWN = np.pi  # roll that turns the palm's +z to the object's -z


def make_object(name: str, *parts: trimesh.Trimesh) -> GraspObject:
    mesh = trimesh.util.concatenate(parts)
    return GraspObject(name, mesh, tuple(parts), 0.2, mesh.centroid, 1e-4 * np.eye(3))


def box_object(size=(0.1, 0.1, 0.1)) -> GraspObject:
    box = trimesh.creation.box(extents=size)
    box.apply_translation([0.0, 0.0, size[2] / 2])
    return make_object("box", box)


def cylinder_object(radius=0.035, height=0.12) -> GraspObject:
    cyl = trimesh.creation.cylinder(radius=radius, height=height, sections=32)
    cyl.apply_translation([0.0, 0.0, height / 2])
    return make_object("cylinder", cyl)


@pytest.fixture(scope="module")
def palm_model() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_string(PALM_ONLY_XML)


def lowest_corner(pose: np.ndarray) -> float:
    return float((PALM_CORNERS @ pose[:3, :3].T + pose[:3, 3])[:, 2].min())


# -- analytic cases ---------------------------------------------------------------------------


@pytest.mark.parametrize("tilt", [0.0, 0.3])
def test_palm_over_box_collides_exactly_when_gap_closes(palm_model, tilt):
    checker = HandCollisionChecker(palm_model, box_object())
    rotation = pose_matrix([0, 0, 0], [FACE_DOWN + tilt, 0.0, 0.4])
    for gap in (0.001, -0.001, 0.02):
        pose = rotation.copy()
        pose[:3, 3] = [0.01, -0.005, 0.0]
        pose[2, 3] = 0.1 + gap - lowest_corner(pose)  # lowest palm corner `gap` above the top
        assert checker.collides(pose, 0.0) == (gap < 0)
        assert checker.distance(pose, 0.0) == pytest.approx(gap, abs=1e-6)


def test_far_inside_and_below_table(palm_model):
    checker = HandCollisionChecker(palm_model, box_object())
    assert not checker.collides(pose_matrix([0.5, 0.0, 0.2], [0.3, 0.2, 0.1]), 0.0)
    # Wholly inside the object: a triangle mesh would see no crossing faces, a convex part does.
    inside = pose_matrix([0.0, 0.0, 0.06], [0.2, 0.1, 0.0])
    assert checker.collides(inside, 0.0)
    assert checker.distance(inside, 0.0) < -0.02
    below = pose_matrix([0.3, 0.0, 0.005], [0.0, 0.0, 0.0])  # plate spans z in [-0.015, 0.005]
    assert checker.collides(below, 0.0)
    assert checker.contact_pairs(below, 0.0) == [("palm", "table")]
    assert checker.distance(below, 0.0) == pytest.approx(-0.015)
    no_table = HandCollisionChecker(palm_model, box_object(), table=False)
    assert not no_table.collides(below, 0.0)
    # Upright plate (z in [-0.002, 0.018]) 2 mm into the table and 10 mm into the object's
    # side (x in [0.04, 0.12]): the signed distance is the deeper penetration.
    both = pose_matrix([0.08, 0.0, 0.018], [0.0, 0.0, 0.0])
    assert checker.distance(both, 0.0) == pytest.approx(-0.01, abs=1e-6)
    assert no_table.distance(both, 0.0) == pytest.approx(-0.01, abs=1e-6)
    assert checker.contact_pairs(both, 0.0) == [("palm", "table"), ("palm", "part 0")]


@pytest.mark.parametrize("tilt", [0.0, 0.5])
def test_table_clearance_is_exact(palm_model, tilt):
    checker = HandCollisionChecker(palm_model, box_object())
    pose = pose_matrix([0.4, 0.1, 0.0], [tilt, -0.3 * tilt, 0.2])
    for gap in (0.001, -0.001):
        pose[2, 3] += gap - lowest_corner(pose)
        assert checker.collides(pose, 0.0) == (gap < 0)
        assert checker.distance(pose, 0.0) == pytest.approx(gap, abs=1e-9)


def test_margin(palm_model):
    obj = box_object()
    pose = pose_matrix([0.0, 0.0, 0.0], [FACE_DOWN, 0.0, 0.0])
    pose[2, 3] = 0.1 + 0.003  # 3 mm above the object
    assert not HandCollisionChecker(palm_model, obj, margin=0.002).collides(pose, 0.0)
    assert HandCollisionChecker(palm_model, obj, margin=0.004).collides(pose, 0.0)
    beside = pose_matrix([0.4, 0.0, 0.023], [0.0, 0.0, 0.0])  # 3 mm above the table
    assert not HandCollisionChecker(palm_model, obj, margin=0.002).collides(beside, 0.0)
    assert HandCollisionChecker(palm_model, obj, margin=0.004).collides(beside, 0.0)
    for method in ("pairwise", "broadphase"):
        assert HandCollisionChecker(palm_model, obj, margin=0.004, method=method).collides(pose, 0)
        assert not HandCollisionChecker(palm_model, obj, margin=0.002, method=method).collides(
            pose, 0.0
        )


def test_contact_pairs_name_parts(palm_model):
    low = trimesh.creation.box(extents=(0.1, 0.1, 0.05))
    low.apply_translation([0.0, 0.0, 0.025])
    tower = trimesh.creation.box(extents=(0.04, 0.04, 0.1))
    tower.apply_translation([0.2, 0.0, 0.05])
    checker = HandCollisionChecker(palm_model, make_object("two", low, tower))
    on_tower = pose_matrix([0.2, 0.0, 0.095], [FACE_DOWN, 0.0, 0.0])  # 5 mm into the tower
    assert checker.contact_pairs(on_tower, 0.0) == [("palm", "part 1")]
    assert checker.distance(on_tower, 0.0) == pytest.approx(-0.005, abs=1e-6)


def test_bad_input(palm_model):
    checker = HandCollisionChecker(palm_model, box_object())
    with pytest.raises(ValueError, match="shape"):
        checker.collides(np.eye(3), 0.0)
    with pytest.raises(ValueError, match="range"):
        checker.collides(np.eye(4), 4.0)
    with pytest.raises(ValueError, match="margin"):
        HandCollisionChecker(palm_model, box_object(), margin=-0.001)
    with pytest.raises(ValueError, match="closing joint"):
        checker.closing_sweep_hits(np.eye(4), 0.0)  # the plate has no fingers to close
    no_site = mujoco.MjModel.from_xml_string(PALM_ONLY_XML.replace('<site name="palm_site"/>', ""))
    with pytest.raises(ValueError, match="palm_site"):
        HandCollisionChecker(no_site, box_object())


# -- spread dependence ------------------------------------------------------------------------


@pytest.mark.parametrize("source", ["test_hand", "project_hand"])
def test_spread_moves_the_fingers(source):
    cube = trimesh.creation.box(extents=(0.01, 0.01, 0.01))
    cube.apply_translation([0.0, 0.0, 0.005])
    obj = make_object("cube", cube)
    if source == "test_hand":
        checker = HandCollisionChecker(_test_hand(), obj, table=False)
        axis_x, knuckle = 0.025, 0.05
    else:
        checker = HandCollisionChecker.for_object(obj, table=False)
        axis_x, knuckle = hand.SPREAD_AXES["f1"][0], hand.KNUCKLE_LENGTH
    bodies = checker.hand_bodies
    f1, f2 = bodies.index("f1_proximal"), bodies.index("f2_proximal")
    for spread in (0.0, 0.5, np.pi / 2, 2.0, np.pi):
        centres = checker.geom_transforms(spread)[:, :3, 3]
        # The knuckle carries the proximal joint `knuckle` out from the spread axis, toward -y
        # at spread 0, turning outward (+x for F1) as the spread opens; F2 mirrors F1.
        expected = [axis_x + knuckle * np.sin(spread), -knuckle * np.cos(spread)]
        np.testing.assert_allclose(centres[f1, :2], expected, atol=1e-9)
        np.testing.assert_allclose(centres[f2], centres[f1] * [-1, 1, 1], atol=1e-9)
    # Face down with the cube where F1's proximal link stands at spread 0 (palm frame
    # (axis_x, -knuckle, 60 mm)): hit at spread 0, free once the spread has moved F1 away.
    pose = pose_matrix([-axis_x, -knuckle, 0.065], [FACE_DOWN, 0.0, 0.0])
    assert checker.collides(pose, 0.0)
    assert ("f1_proximal", "part 0") in checker.contact_pairs(pose, 0.0)
    assert not checker.collides(pose, np.pi / 2)
    assert not checker.collides(pose, np.pi)


# -- agreement with MuJoCo's collision detection ---------------------------------------------


def _test_hand() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_string(TEST_HAND_XML)


def _test_hand_scene(obj: GraspObject) -> mujoco.MjModel:
    """The test hand over a table plane, with `obj` as a static body at the origin."""
    spec = mujoco.MjSpec.from_string(TEST_HAND_XML)
    spec.worldbody.add_geom(
        type=mujoco.mjtGeom.mjGEOM_PLANE, size=[2, 2, 0.1], contype=1, conaffinity=3
    )
    body = spec.worldbody.add_body(name="object")
    for i, part in enumerate(obj.convex_parts):
        mesh = spec.add_mesh(name=f"part_{i}")
        mesh.uservert = np.asarray(part.vertices, dtype=float).ravel().tolist()
        mesh.userface = np.asarray(part.faces, dtype=np.int32).ravel().tolist()
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname=mesh.name, contype=1, conaffinity=3)
    return spec.compile()


def random_poses(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(n, 4, 4) palm poses around an object at the origin and (n,) spreads."""
    rng = np.random.default_rng(seed)
    poses = np.tile(np.eye(4), (n, 1, 1))
    poses[:, :3, :3] = Rotation.random(n, random_state=rng).as_matrix()
    poses[:, :3, 3] = rng.uniform([-0.15, -0.15, 0.0], [0.15, 0.15, 0.25], size=(n, 3))
    return poses, rng.choice([0.0, 0.7, np.pi / 2, np.pi], size=n)


def mujoco_collides(
    model: mujoco.MjModel, poses: np.ndarray, spreads: np.ndarray, flexion: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """(n,) each: whether MuJoCo finds a penetrating hand-object, and a hand-table, contact with
    the hand's palm site at each pose, both spread joints at the spread, and every proximal
    joint at `flexion`, every distal one at a third of it (0: the open hand). The object's
    geoms are those of the body `object`; every other non-hand geom is table."""
    data = mujoco.MjData(model)
    palm = model.body("palm").id
    inside = np.zeros(model.nbody, dtype=bool)
    for b in range(model.nbody):
        inside[b] = b == palm or (b > palm and inside[model.body_parentid[b]])
    hand_geom = inside[model.geom_bodyid]
    object_geom = model.geom_bodyid == model.body("object").id
    site = model.site("palm_site")
    assert site.bodyid[0] == palm
    site_in_body = pose_matrix(site.pos, [0, 0, 0])
    site_in_body[:3, :3] = Rotation.from_quat(site.quat, scalar_first=True).as_matrix()
    free = model.jnt_qposadr[model.body_jntadr[palm]]
    fingers = [model.jnt_qposadr[j] for j in range(model.njnt) if inside[model.jnt_bodyid[j]]]
    spread_adr = [model.joint(name).qposadr[0] for name in hand.SPREAD_JOINTS]
    proximal_adr = [model.joint(name).qposadr[0] for name in hand.PROXIMAL_JOINTS]
    distal_adr = [model.joint(name).qposadr[0] for name in hand.DISTAL_JOINTS]
    hits = np.zeros((2, len(poses)), dtype=bool)  # object, table
    bodies = poses @ np.linalg.inv(site_in_body)  # (n, 4, 4) palm body frames
    quats = Rotation.from_matrix(bodies[:, :3, :3]).as_quat(scalar_first=True)  # (n, 4)
    for k, spread in enumerate(spreads):
        data.qpos[:] = model.qpos0
        data.qpos[fingers[1:]] = 0.0  # fingers[0] is the palm's free joint
        data.qpos[spread_adr] = spread
        data.qpos[proximal_adr] = flexion
        data.qpos[distal_adr] = min(flexion / 3.0, 0.84)
        data.qpos[free : free + 3] = bodies[k, :3, 3]
        data.qpos[free + 3 : free + 7] = quats[k]
        mujoco.mj_kinematics(model, data)
        mujoco.mj_collision(model, data)
        for i in range(data.ncon):
            g1, g2 = data.contact.geom[i]
            if hand_geom[g1] != hand_geom[g2] and data.contact.dist[i] < 0.0:
                hits[0 if object_geom[g1] or object_geom[g2] else 1, k] = True
    return hits[0], hits[1]


def assert_agrees_with_mujoco(checker, model, n=300, seed=0, band=5e-4):
    """100 % agreement with MuJoCo outside the band |distance| < `band` of near-touching poses,
    for hand-object contacts alone and for any contact (object or table)."""
    poses, spreads = random_poses(n, seed)
    mj_object, mj_table = mujoco_collides(model, poses, spreads)
    pairs = list(zip(poses, spreads, strict=True))
    got = np.array([checker.collides(p, s) for p, s in pairs])
    distance = np.array([checker.distance(p, s) for p, s in pairs])
    to_object = np.array([checker.distance(p, s, table=False) for p, s in pairs])
    clear = (np.abs(distance) >= band) & (np.abs(to_object) >= band)
    assert clear.mean() > 0.95
    # Every outcome well represented: object hits, table-only hits, free poses.
    assert 0.2 < mj_object[clear].mean() < 0.8
    assert (mj_table & ~mj_object)[clear].mean() > 0.05
    assert (~mj_table & ~mj_object)[clear].mean() > 0.15
    np.testing.assert_array_equal(to_object[clear] < 0.0, mj_object[clear])
    np.testing.assert_array_equal(got[clear], (mj_object | mj_table)[clear])
    np.testing.assert_array_equal(got[clear], distance[clear] < 0.0)
    return poses, spreads, got


@pytest.mark.parametrize("make", [cylinder_object, box_object], ids=["cylinder", "box"])
def test_agrees_with_mujoco_test_hand(make):
    obj = make()
    checker = HandCollisionChecker(_test_hand(), obj)
    assert len(checker.hand_bodies) == 11  # the visual sphere is not a collision geom
    poses, spreads, got = assert_agrees_with_mujoco(checker, _test_hand_scene(obj), seed=1)
    pairwise = HandCollisionChecker(_test_hand(), obj, method="pairwise")
    broad = HandCollisionChecker(_test_hand(), obj, method="broadphase")
    for spread in np.unique(spreads):
        at = spreads == spread
        np.testing.assert_array_equal(pairwise.collides_many(poses[at], spread), got[at])
        np.testing.assert_array_equal(broad.collides_many(poses[at], spread), got[at])


def test_margin_matches_distance():
    """With a margin, `collides` is exactly `distance < margin`, for both methods."""
    obj, margin = cylinder_object(), 0.01
    plain = HandCollisionChecker(_test_hand(), obj)
    poses, spreads = random_poses(300, seed=3)
    distance = np.array([plain.distance(p, s) for p, s in zip(poses, spreads, strict=True)])
    clear = np.abs(distance - margin) >= 1e-6
    assert ((distance > 0) & (distance < margin)).sum() > 10  # poses the margin turns into hits
    for method in ("pairwise", "broadphase"):
        checker = HandCollisionChecker(_test_hand(), obj, margin=margin, method=method)
        got = np.array([checker.collides(p, s) for p, s in zip(poses, spreads, strict=True)])
        np.testing.assert_array_equal(got[clear], distance[clear] < margin)


@pytest.mark.parametrize("make", [cylinder_object, box_object], ids=["cylinder", "box"])
def test_agrees_with_mujoco_project_hand(make):
    obj = make()
    checker = HandCollisionChecker.for_object(obj)
    model = scene.build_model(obj)
    # The hand inside the tabletop scene has the same geoms at the same palm-frame poses.
    in_scene = HandCollisionChecker.from_model(model, obj)
    assert in_scene.hand_bodies == checker.hand_bodies
    for spread in (0.0, 1.0, np.pi):
        np.testing.assert_allclose(
            in_scene.geom_transforms(spread), checker.geom_transforms(spread), atol=1e-12
        )
    assert_agrees_with_mujoco(checker, model, seed=2)


# -- closing sweep ----------------------------------------------------------------------------


def approach_poses(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(n, 4, 4) palm poses 10-25 cm from the point (0, 0, 6 cm), the palm roughly facing it
    (within ~30 degrees), random roll about the approach; and (n,) spreads."""
    rng = np.random.default_rng(seed)
    target = np.array([0.0, 0.0, 0.06])
    poses = np.tile(np.eye(4), (n, 1, 1))
    for k in range(n):
        out = rng.normal(size=3)
        out[2] = abs(out[2])
        out /= np.linalg.norm(out)
        approach = -out + 0.3 * rng.normal(size=3)
        z = approach / np.linalg.norm(approach)
        x = np.cross(z, rng.normal(size=3))
        x /= np.linalg.norm(x)
        poses[k, :3, :3] = np.column_stack([x, np.cross(z, x), z])
        poses[k, :3, 3] = target + rng.uniform(0.1, 0.25) * out
    return poses, rng.choice([0.0, 0.7, np.pi / 2, np.pi], size=n)


@pytest.mark.parametrize("source", ["test_hand", "project_hand"])
def test_closing_sweep_is_conservative(source):
    """Wherever MuJoCo finds a finger in the object at any of 123 configurations along the
    closing path, the sweep check says hit, even with no safety margin; and it says miss for
    many poses where the open hand is free."""
    obj = cylinder_object()
    if source == "test_hand":
        checker = HandCollisionChecker(_test_hand(), obj, table=False)
        model = _test_hand_scene(obj)
    else:
        checker = HandCollisionChecker.for_object(obj, table=False)
        model = scene.build_model(obj)
    poses, spreads = approach_poses(400, seed=4)
    free = np.array([not checker.collides(p, s) for p, s in zip(poses, spreads, strict=True)])
    poses, spreads = poses[free], spreads[free]
    touched = np.zeros(len(poses), dtype=bool)
    for flexion in np.linspace(0.0, 2.44, 123):
        touched |= mujoco_collides(model, poses, spreads, flexion)[0]
    pairs = list(zip(poses, spreads, strict=True))
    sweep = np.array([checker.closing_sweep_hits(p, s, margin=0.0) for p, s in pairs])
    assert len(poses) > 150 and touched.sum() >= 10
    assert np.all(sweep[touched])
    assert (~sweep).mean() > 0.5
    # A safety margin only adds hits.
    wide = np.array([checker.closing_sweep_hits(p, s, margin=0.02) for p, s in pairs])
    assert np.all(wide[sweep]) and wide.sum() > sweep.sum()


def test_closing_sweep_misses_only_where_physics_misses():
    """Against the real thing: the executor closes the hand in MuJoCo at free poses within 3 cm
    of the object; wherever the sweep check says miss, physics finds no contact."""
    from grasp_rl.sim.executor import GraspExecutor

    obj = cylinder_object()
    checker = HandCollisionChecker.for_object(obj)
    executor = GraspExecutor(obj)
    poses, spreads = random_poses(1500, seed=12)
    tried = misses = touches = 0
    for pose, spread in zip(poses, spreads, strict=True):
        if checker.collides(pose, spread) or checker.distance(pose, spread, table=False) > 0.03:
            continue
        touched = executor.execute(pose, float(spread)).n_contacts > 0
        if not checker.closing_sweep_hits(pose, spread):
            assert not touched
            misses += 1
        tried, touches = tried + 1, touches + touched
        if tried == 100:
            break
    assert tried == 100 and misses >= 40 and touches >= 3
