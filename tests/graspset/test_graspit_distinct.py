"""GraspIt!'s duplicate rule: greedy counting of grasps by max(|dt| / r, 0.5 angle / pi) < 0.2."""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from grasp_rl.graspset import (
    Grasp,
    GraspSet,
    graspit_distinct,
    max_radius,
    n_graspit_distinct,
)

RADIUS = 0.1
"""Object size of the hand-made cases: |dt| = 0.02 m is exactly the 0.2 threshold."""


def _pose(position=(0.0, 0.0, 0.0), rotvec=(0.0, 0.0, 0.0)) -> np.ndarray:
    t = np.eye(4)
    t[:3, :3] = Rotation.from_rotvec(rotvec).as_matrix()
    t[:3, 3] = position
    return t


def _count(*poses: np.ndarray, radius: float = RADIUS) -> int:
    return int(graspit_distinct(np.array(poses), radius).size)


def _naive(transforms: np.ndarray, radius: float, threshold: float = 0.2) -> list[int]:
    """The rule written out one pair at a time, as the reference."""
    kept: list[int] = []
    for i, t in enumerate(transforms):
        for k in kept:
            dt = np.linalg.norm(t[:3, 3] - transforms[k][:3, 3])
            rel = transforms[k][:3, :3].T @ t[:3, :3]
            angle = np.linalg.norm(Rotation.from_matrix(rel).as_rotvec())
            if max(dt / radius, 0.5 * angle / math.pi) < threshold:
                break
        else:
            kept.append(i)
    return kept


def _random_poses(rng: np.random.Generator, n: int, spread: float) -> np.ndarray:
    out = np.tile(np.eye(4), (n, 1, 1))
    out[:, :3, :3] = Rotation.random(n, random_state=rng).as_matrix()
    out[:, :3, 3] = rng.uniform(-spread, spread, size=(n, 3))
    return out


@pytest.mark.parametrize(
    ("dx", "expected"),
    [(0.0, 1), (0.019, 1), (0.0199, 1), (0.0201, 2), (0.021, 2), (0.05, 2)],
)
def test_translation_only(dx, expected):
    # |dt| / r against 0.2 with r = 0.1 m: 2 cm is the border.
    assert _count(_pose(), _pose((dx, 0.0, 0.0))) == expected
    # Along any direction, and from anywhere.
    direction = np.array([1.0, -2.0, 0.5]) / np.linalg.norm([1.0, -2.0, 0.5])
    start = np.array([0.3, -0.2, 0.1])
    assert _count(_pose(start), _pose(start + dx * direction)) == expected


@pytest.mark.parametrize(
    ("fraction", "expected"),
    [(0.0, 1), (0.3, 1), (0.39, 1), (0.399, 1), (0.401, 2), (0.41, 2), (1.0, 2)],
)
def test_rotation_only(fraction, expected):
    # 0.5 angle / pi against 0.2: a rotation of 0.4 pi (72 degrees) is the border.
    angle = fraction * math.pi
    axis = np.array([0.2, 1.0, -0.7]) / np.linalg.norm([0.2, 1.0, -0.7])
    base = _pose((0.01, 0.02, 0.03), [0.4, -1.1, 2.0])
    other = base.copy()
    other[:3, :3] = base[:3, :3] @ Rotation.from_rotvec(angle * axis).as_matrix()
    assert _count(base, other) == expected


@pytest.mark.parametrize(
    ("dx", "fraction", "expected"),
    [
        (0.019, 0.39, 1),  # both below the threshold: the same grasp
        (0.019, 0.41, 2),  # the rotation alone separates them
        (0.021, 0.39, 2),  # the translation alone separates them
        (0.021, 0.41, 2),
        (0.0, 0.0, 1),
    ],
)
def test_translation_and_rotation(dx, fraction, expected):
    a = _pose((0.05, 0.0, -0.02), [0.0, 0.3, 0.0])
    b = _pose((0.05 + dx, 0.0, -0.02))
    b[:3, :3] = a[:3, :3] @ Rotation.from_rotvec([0.0, 0.0, fraction * math.pi]).as_matrix()
    assert _count(a, b) == expected
    assert _count(b, a) == expected


def test_threshold_is_strict_and_adjustable():
    a, b = _pose(), _pose((0.03, 0.0, 0.0))  # distance 0.3 in GraspIt!'s units
    assert _count(a, b) == 2
    assert graspit_distinct(np.array([a, b]), RADIUS, threshold=0.31).tolist() == [0]
    assert graspit_distinct(np.array([a, b]), RADIUS, threshold=0.29).tolist() == [0, 1]
    # The radius scales the translation part: a larger object makes the same gap smaller.
    assert graspit_distinct(np.array([a, b]), 0.2).tolist() == [0]
    # Threshold 0 keeps everything, even repeats; above 0.5 no rotation separates two grasps.
    assert graspit_distinct(np.array([a, a]), RADIUS, threshold=0.0).tolist() == [0, 1]
    flipped = _pose(rotvec=[math.pi, 0.0, 0.0])
    assert graspit_distinct(np.array([a, flipped]), RADIUS, threshold=0.5).tolist() == [0, 1]
    assert graspit_distinct(np.array([a, flipped]), RADIUS, threshold=0.51).tolist() == [0]


def test_greedy_chain_depends_on_order():
    # a ~ b and b ~ c (0.15 apart), a !~ c (0.3 apart).
    a, b, c = _pose(), _pose((0.015, 0.0, 0.0)), _pose((0.03, 0.0, 0.0))
    assert graspit_distinct(np.array([a, b, c]), RADIUS).tolist() == [0, 2]
    assert graspit_distinct(np.array([c, b, a]), RADIUS).tolist() == [0, 2]
    # Counted from the middle, b absorbs both ends.
    assert graspit_distinct(np.array([b, a, c]), RADIUS).tolist() == [0]
    assert n_graspit_distinct(np.array([a, b, c]), RADIUS) == 2
    assert n_graspit_distinct(np.array([b, a, c]), RADIUS) == 1


def test_a_rotation_chain_too():
    axis = np.array([0.0, 0.0, 1.0])
    a, b, c = (_pose(rotvec=f * math.pi * axis) for f in (0.0, 0.3, 0.6))
    assert graspit_distinct(np.array([a, b, c]), RADIUS).tolist() == [0, 2]
    assert graspit_distinct(np.array([b, c, a]), RADIUS).tolist() == [0]


def test_invariant_under_a_common_rigid_motion():
    rng = np.random.default_rng(7)
    poses = _random_poses(rng, 400, 0.06)
    kept = graspit_distinct(poses, RADIUS)
    assert 1 < kept.size < poses.shape[0]
    for _ in range(3):
        motion = _pose(rng.uniform(-1.0, 1.0, 3), Rotation.random(random_state=rng).as_rotvec())
        moved = motion @ poses  # the object (and every palm pose on it) moved as one
        np.testing.assert_array_equal(graspit_distinct(moved, RADIUS), kept)


def test_matches_the_pairwise_rule_across_blocks():
    # More grasps than one block of the vectorised loop, crowded so that many are duplicates.
    rng = np.random.default_rng(3)
    poses = _random_poses(rng, 700, 0.05)
    kept = graspit_distinct(poses, RADIUS)
    assert kept.dtype == np.int64
    assert kept.tolist() == _naive(poses, RADIUS)
    assert 20 < kept.size < 700


def test_a_grasp_that_repeats_is_counted_once():
    t = _pose((0.01, 0.0, 0.0), [0.1, 0.2, 0.3])
    assert graspit_distinct(np.array([t] * 5), RADIUS).tolist() == [0]


def test_empty_and_bad_input():
    assert graspit_distinct(np.zeros((0, 4, 4)), RADIUS).tolist() == []
    assert n_graspit_distinct([], RADIUS) == 0
    for radius in (0.0, -1.0, math.nan, math.inf):
        with pytest.raises(ValueError, match="max_radius"):
            graspit_distinct(np.array([_pose()]), radius)
    bad = _pose()
    bad[0, 3] = math.nan
    with pytest.raises(ValueError, match="finite"):
        graspit_distinct(np.array([bad]), RADIUS)


def test_n_graspit_distinct_takes_grasps_grasp_sets_and_transforms():
    poses = [_pose(), _pose((0.015, 0.0, 0.0)), _pose((0.03, 0.0, 0.0)), _pose((0.2, 0.0, 0.0))]
    grasps = [Grasp(transform=t, spread=0.0, joint_positions=np.zeros(8)) for t in poses]
    grasp_set = GraspSet(name="test", grasps=grasps)
    assert n_graspit_distinct(grasp_set, RADIUS) == 3
    assert n_graspit_distinct(grasps, RADIUS) == 3
    assert n_graspit_distinct(iter(grasps), RADIUS) == 3
    assert n_graspit_distinct(np.array(poses), RADIUS) == 3
    assert n_graspit_distinct(poses, RADIUS) == 3


def test_max_radius_of_a_box():
    box = trimesh.creation.box(extents=(0.2, 0.1, 0.06))  # centred on the origin
    com = np.array([0.01, 0.0, 0.005])
    # The farthest corner from com is (-0.1, +-0.05, -0.03).
    expected = math.sqrt(0.11**2 + 0.05**2 + 0.035**2)
    assert max_radius(box, com) == pytest.approx(expected, rel=1e-12)
    assert max_radius(box.vertices, com) == pytest.approx(expected, rel=1e-12)
    assert max_radius(box.vertices.tolist(), tuple(com)) == pytest.approx(expected, rel=1e-12)
    assert max_radius(box, np.zeros(3)) == pytest.approx(math.sqrt(0.1**2 + 0.05**2 + 0.03**2))
    # Moving mesh and com together changes nothing.
    moved = box.copy()
    moved.apply_translation([1.0, 2.0, 3.0])
    assert max_radius(moved, com + [1.0, 2.0, 3.0]) == pytest.approx(expected, rel=1e-9)
    with pytest.raises(ValueError):
        max_radius(np.zeros((0, 3)), com)
