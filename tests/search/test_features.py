"""Cell features: hand-made poses against the box, ray casts against trimesh's, the hand's
ray origins against its constants, invariance to the lattice, and the bounds."""

from __future__ import annotations

import math

import numpy as np
import pytest

from grasp_rl import hand
from grasp_rl.objects import load_object
from grasp_rl.search.features import FEATURE_NAMES, RAYS, CellFeatures, ConvexRays, hand_rays
from grasp_rl.search.grid import Grid, GridConfig


@pytest.fixture(scope="module")
def box():
    return load_object("box")  # 5 x 8 x 12 cm, x in [-0.025, 0.025], z in [0, 0.12]


@pytest.fixture(scope="module")
def box_features(box):
    return CellFeatures(box, Grid.around(GridConfig(), np.asarray(box.mesh.bounds)))


def named(vector: np.ndarray) -> dict[str, float]:
    return dict(zip(FEATURE_NAMES, map(float, vector), strict=True))


def test_the_open_hands_rays_start_where_the_constants_put_the_fingers():
    origins, directions = hand_rays(0.0)
    assert np.allclose(origins[0], 0) and np.allclose(directions[0], [0, 0, 1])
    # at spread 0 the distal links, bent 40 degrees inward, put the tips at
    # y = -/+ (knuckle - distal sin 40°), z = axis height + proximal + distal cos 40°
    y = hand.KNUCKLE_LENGTH - hand.DISTAL_LENGTH * math.sin(hand.DISTAL_BEND)
    z = (
        hand.PROXIMAL_AXIS_HEIGHT
        + hand.PROXIMAL_LENGTH
        + hand.DISTAL_LENGTH * math.cos(hand.DISTAL_BEND)
    )
    tips = origins[1:4]
    assert np.allclose(tips, [[0.025, -y, z], [-0.025, -y, z], [0.0, y, z]], atol=1e-6)
    assert np.allclose(np.linalg.norm(directions, axis=1), 1.0)
    # F1 and F2 close toward +y, F3 toward -y, all back toward the palm (z falls)
    assert directions[1, 1] > 0 and directions[2, 1] > 0 and directions[3, 1] < 0
    assert np.all(directions[1:4, 2] < 0)
    # at spread 90°, F1 and F2 face each other across x
    origins, directions = hand_rays(math.pi / 2)
    assert directions[1, 0] < -0.9 and directions[2, 0] > 0.9
    inward = hand.DISTAL_LENGTH * math.sin(hand.DISTAL_BEND)
    assert origins[1, 0] == pytest.approx(0.025 + hand.KNUCKLE_LENGTH - inward, abs=1e-6)


def test_a_palm_facing_the_box_sees_its_face_at_the_right_distance(box_features):
    # palm at x = -10 cm, mid-height, turned by pitch 90° so that its +z is object +x
    cell = (-5, 0, 3, 0, 1, 0, 0)
    f = named(box_features.vector(cell))
    assert f["palm_hit"] == 1.0
    assert f["palm_distance"] * box_features.max_range == pytest.approx(0.075, abs=1e-6)
    # the face's outward normal (-x) is -z seen from the palm
    assert (f["palm_normal_x"], f["palm_normal_y"], f["palm_normal_z"]) == pytest.approx(
        (0.0, 0.0, -1.0), abs=1e-6
    )
    assert (f["approach_x"], f["approach_y"], f["approach_z"]) == pytest.approx((1, 0, 0), abs=1e-6)
    assert (f["centre_x"], f["centre_y"], f["centre_z"]) == pytest.approx((0, 0, 1), abs=1e-6)
    assert f["centre_distance"] * box_features.max_range == pytest.approx(0.10, abs=1e-6)
    assert f["gap_x"] * box_features.max_range == pytest.approx(0.075, abs=1e-6)
    assert f["rel_x"] == pytest.approx(-0.10 / 0.12, abs=1e-6)  # over the largest extent
    assert f["height"] * box_features.max_range == pytest.approx(0.06, abs=1e-6)
    assert f["table_ahead"] == 1.0 and f["spread"] == 0.0 and f["tried"] == 0.0
    # the fingertips, 14.6 cm out, reach past the far face and close back onto it (+x)
    for finger in ("f1_tip", "f2_tip", "f3_tip"):
        assert f[f"{finger}_hit"] == 1.0 and f[f"{finger}_normal_z"] == pytest.approx(1.0)
    assert box_features.vector(cell, tried=True)[FEATURE_NAMES.index("tried")] == 1.0


def test_looking_away_sees_nothing_and_down_sees_the_table(box_features):
    away = named(box_features.vector((-5, 0, 3, 0, -1, 0, 0)))  # palm +z is object -x
    assert all(away[f"{ray}_hit"] == 0.0 and away[f"{ray}_distance"] == 1.0 for ray in RAYS)
    assert away["table_ahead"] == 1.0
    down = named(box_features.vector((-5, 0, 2, 2, 0, 0, 0)))  # roll 180°: palm +z is -z
    assert down["approach_z"] == pytest.approx(-1.0)
    assert down["table_ahead"] * box_features.max_range == pytest.approx(0.04, abs=1e-6)


def test_convex_ray_casts_agree_with_trimesh():
    cylinder = load_object("cylinder")  # one convex part, so its mesh is the union
    rays = ConvexRays(cylinder)
    rng = np.random.default_rng(0)
    origins = rng.uniform([-0.15, -0.15, 0.0], [0.15, 0.15, 0.2], size=(400, 3))
    targets = rng.uniform([-0.03, -0.03, 0.01], [0.03, 0.03, 0.11], size=(400, 3))
    directions = targets - origins
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    outside = ~cylinder.mesh.contains(origins)
    origins, directions = origins[outside], directions[outside]
    hit, distance, normal = rays.cast(origins, directions)
    locations, index, faces = cylinder.mesh.ray.intersects_location(
        origins, directions, multiple_hits=True
    )
    checked = 0
    for r in range(len(origins)):
        mine = index == r
        if not mine.any():
            assert not hit[r]
            continue
        dist = np.linalg.norm(locations[mine] - origins[r], axis=1)
        first = int(np.argmin(dist))
        assert hit[r] and distance[r] == pytest.approx(dist[first], abs=1e-6)
        face = faces[mine][first]
        assert normal[r] == pytest.approx(cylinder.mesh.face_normals[face], abs=1e-6)
        assert normal[r] @ directions[r] < 0  # entering: the normal faces the ray
        checked += 1
    assert checked > 100


def test_features_depend_on_the_pose_not_on_the_lattice(box):
    coarse = CellFeatures(box, Grid.around(GridConfig(position_step=0.02), box.mesh.bounds))
    fine = CellFeatures(box, Grid.around(GridConfig(position_step=0.01), box.mesh.bounds))
    a = coarse.vector((-5, 1, 3, 0, 1, 1, 1))
    b = fine.vector((-10, 2, 6, 0, 1, 1, 1))
    assert np.allclose(a, b, atol=1e-6)


def test_every_vector_lies_within_the_bounds(box_features):
    grid = box_features.grid
    cells = list(grid.cells())
    rng = np.random.default_rng(1)
    low, high = box_features.low, box_features.high
    assert np.all(low < high) and np.all(np.isfinite(low)) and np.all(np.isfinite(high))
    for index in rng.choice(len(cells), 300, replace=False):
        v = box_features.vector(cells[index])
        assert v.dtype == np.float32 and np.all(v >= low) and np.all(v <= high)
    # the position bounds are tight: the workspace's corners reach them
    corner = box_features.vector((*grid.lower, 0, 0, 0, 0))
    rel = [FEATURE_NAMES.index(n) for n in ("rel_x", "rel_y", "rel_z")]
    assert np.allclose(corner[rel], low[rel], atol=1e-6)
