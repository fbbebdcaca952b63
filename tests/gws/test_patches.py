"""The patch reduction of contacts before the L1 hull: exact where it should be, never raising
epsilon, insensitive to how a flat patch is sampled; and the tangent basis it relies on is
continuous in the normal."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial import ConvexHull, QhullError

from grasp_rl.core.configio import from_dict
from grasp_rl.core.errors import ConfigError
from grasp_rl.gws import (
    NO_REDUCTION,
    ContactReduction,
    contact_wrenches,
    grasp_quality,
    reduce_contacts,
    tangent_basis,
)
from grasp_rl.search.reward import RewardConfig, grasp_reward

RADIUS = 0.05
"""Contacts lie on (patches tangent to) a sphere of this radius about the origin, rho = it."""
SPHERE = {"mu": 0.5, "center": np.zeros(3), "torque_scale": RADIUS}


def unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def flat_patch(rng: np.random.Generator, direction: np.ndarray, corners: int) -> np.ndarray:
    """(corners, 3) vertices of a random convex polygon (an affine image of a circle's points,
    a few millimetres wide) on the plane tangent to the sphere at `direction`."""
    t1, t2 = tangent_basis(-direction)
    angles = np.sort(rng.uniform(0, 2 * np.pi, corners))
    a, b = rng.uniform(0.002, 0.008, 2)
    turn = rng.uniform(0, np.pi)
    u = a * np.cos(angles) * np.cos(turn) - b * np.sin(angles) * np.sin(turn)
    v = a * np.cos(angles) * np.sin(turn) + b * np.sin(angles) * np.cos(turn)
    return RADIUS * direction + u[:, None] * t1 + v[:, None] * t2


def spread_directions(rng: np.random.Generator, count: int) -> np.ndarray:
    """Unit directions spread around the sphere (a jittered azimuth ring, random heights)."""
    azimuth = 2 * np.pi * (np.arange(count) + rng.uniform(-0.3, 0.3, count)) / count
    height = rng.uniform(-0.6, 0.6, count)
    ring = np.sqrt(1 - height**2)[:, None] * np.column_stack([np.cos(azimuth), np.sin(azimuth)])
    return np.column_stack([ring, height])


def exact_patch_set(rng: np.random.Generator):
    """A grasp of 2-3 flat patches where the reduction is exact: every patch's points share one
    normal; besides its corners it reports interior points, exact duplicates and duplicates
    moved by 1e-13 * rho. Returns (points, normals, number of corners)."""
    points, normals, corners = [], [], 0
    for direction in spread_directions(rng, int(rng.integers(2, 4))):
        vertices = flat_patch(rng, direction, int(rng.integers(1, 6)))
        corners += len(vertices)
        extra = [vertices[rng.integers(len(vertices))]]  # an exact duplicate
        nudge = unit(rng.normal(size=3)) * 1e-13 * RADIUS
        extra.append(vertices[rng.integers(len(vertices))] + nudge)
        if len(vertices) >= 3:
            weights = rng.dirichlet(np.ones(len(vertices)), size=int(rng.integers(1, 6)))
            extra.extend(weights @ vertices)  # strictly inside
        patch = np.vstack([vertices, *extra])
        points.append(patch)
        normals.append(np.repeat(-direction[None, :], len(patch), axis=0))
    points, normals = np.vstack(points), np.vstack(normals)
    order = rng.permutation(len(points))
    return points[order], normals[order], corners


def inside_hull(hull_points: np.ndarray, queries: np.ndarray, rtol: float = 1e-9) -> bool:
    """Whether every query point lies in conv(hull_points) (all (K, 6))."""
    hull = ConvexHull(hull_points, qhull_options="Q12")
    scale = float(np.linalg.norm(hull_points, axis=1).max())
    height = queries @ hull.equations[:, :-1].T + hull.equations[:, -1]
    return bool(height.max() <= rtol * scale)


# --- exactness ------------------------------------------------------------------------------


@pytest.mark.slow
def test_reduction_is_exact_on_random_flat_patches():
    rng = np.random.default_rng(20240613)
    closed = 0
    for trial in range(100):
        points, normals, corners = exact_patch_set(rng)
        mu = rng.uniform(0.3, 1.0)
        options = {**SPHERE, "mu": mu}
        full = grasp_quality(points, normals, reduction=NO_REDUCTION, **options)
        reduced = grasp_quality(points, normals, **options)
        assert reduced.n_used == corners < reduced.n_contacts == len(points)
        assert reduced.epsilon == pytest.approx(full.epsilon, rel=1e-9, abs=1e-15)
        assert reduced.volume == pytest.approx(full.volume, rel=1e-9)
        closed += full.force_closure
        # Independently of the full set's hull: every dropped wrench is in the reduced hull.
        kept = reduce_contacts(points, normals, torque_scale=RADIUS)
        if reduced.volume > 0 and trial % 4 == 0:
            everything = contact_wrenches(points, normals, **options).reshape(-1, 6)
            fewer = contact_wrenches(kept.points, kept.normals, **options).reshape(-1, 6)
            assert inside_hull(fewer, everything)
    assert closed >= 50  # the sets exercise force-closure grasps, not only flat hulls


def test_reduction_is_exact_with_soft_fingers_and_without_friction():
    rng = np.random.default_rng(5)
    for _ in range(20):
        points, normals, _ = exact_patch_set(rng)
        for extra in ({"soft_finger_radius": 0.01}, {"mu": 0.0}, {"num_edges": 5}):
            options = {**SPHERE, **extra}
            full = grasp_quality(points, normals, reduction=NO_REDUCTION, **options)
            reduced = grasp_quality(points, normals, **options)
            assert reduced.epsilon == pytest.approx(full.epsilon, rel=1e-9, abs=1e-15)
            assert reduced.volume == pytest.approx(full.volume, rel=1e-9, abs=1e-300)


def test_reduced_set_is_the_patch_extremes_in_input_order():
    square = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float) * 0.004
    points = np.vstack([square[2], [0.002, 0.002, 0], square[0], square[0], square[1], square[3]])
    normals = np.repeat([[0.0, 0.0, -1.0]], len(points), axis=0)
    reduced = reduce_contacts(points, normals, torque_scale=RADIUS)
    assert reduced.kept.tolist() == [0, 2, 4, 5]  # the centre and the repeated corner go
    assert reduced.patch.tolist() == [0] * 6 and reduced.n_patches == 1
    assert np.array_equal(reduced.points, points[[0, 2, 4, 5]])
    # Collinear points keep their two ends; a lone point stays.
    line = np.array([[0, 0, 0], [0.001, 0, 0], [0.003, 0, 0], [0.002, 0, 0]], float)
    ends = reduce_contacts(line, np.repeat([[0, 0, 1.0]], 4, axis=0), torque_scale=RADIUS)
    assert ends.kept.tolist() == [0, 2]
    alone = reduce_contacts(line[:1], [[0, 0, 1.0]], torque_scale=RADIUS)
    assert alone.kept.tolist() == [0]


def test_different_normals_are_different_patches():
    corners = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0.3, 0.3, 0]], float) * 0.004
    normals = np.repeat([[0.0, 0.0, -1.0]], 4, axis=0)
    normals[3] = unit(np.array([1e-4, 0.0, -1.0]))  # another facet: not redundant
    reduced = reduce_contacts(corners, normals, torque_scale=RADIUS)
    assert reduced.kept.tolist() == [0, 1, 2, 3] and reduced.n_patches == 2
    # Within the tolerance it is the same patch, and the inner point goes.
    normals[3] = unit(np.array([1e-8, 0.0, -1.0]))
    assert reduce_contacts(corners, normals, torque_scale=RADIUS).kept.tolist() == [0, 1, 2]


# --- never above the full hull ------------------------------------------------------------------


def jittered_set(rng: np.random.Generator, jitter: float):
    """Flat patches whose points' normals are turned by up to `jitter` (not exact)."""
    points, normals, _ = exact_patch_set(rng)
    tilt = rng.normal(size=normals.shape)
    tilt -= np.sum(tilt * normals, axis=1, keepdims=True) * normals
    return points, unit(normals + jitter * rng.uniform(0, 1, (len(normals), 1)) * unit(tilt))


@pytest.mark.slow
@pytest.mark.parametrize(
    "settings",
    [
        ContactReduction(),
        ContactReduction(normal_tolerance=0.02, position_tolerance=0.05),
    ],
    ids=["defaults", "loose"],
)
def test_reduction_never_raises_epsilon(settings):
    rng = np.random.default_rng(11)
    dropped = 0
    for trial in range(80):
        if trial % 2:
            points, normals = jittered_set(rng, jitter=0.01 if trial % 4 == 1 else 1e-7)
        else:  # unstructured contacts, the benchmark's kind
            directions = spread_directions(rng, int(rng.integers(3, 9)))
            points, normals = (
                RADIUS * directions,
                unit(-directions + 0.15 * rng.normal(size=(len(directions), 3))),
            )
        full = grasp_quality(points, normals, reduction=NO_REDUCTION, **SPHERE)
        reduced = grasp_quality(points, normals, reduction=settings, **SPHERE)
        assert reduced.epsilon <= full.epsilon * (1 + 1e-9) + 1e-15
        assert reduced.volume <= full.volume * (1 + 1e-9) + 1e-300
        dropped += reduced.n_used < reduced.n_contacts
    assert dropped >= 20


@pytest.mark.slow
def test_averaged_normals_move_epsilon_by_the_normal_spread_only():
    rng = np.random.default_rng(3)
    for _ in range(30):
        points, normals = jittered_set(rng, jitter=1e-7)
        full = grasp_quality(points, normals, reduction=NO_REDUCTION, **SPHERE)
        averaged = grasp_quality(
            points, normals, reduction=ContactReduction(average_normals=True), **SPHERE
        )
        assert averaged.epsilon == pytest.approx(full.epsilon, abs=1e-6)


# --- resampling of one patch ----------------------------------------------------------------


def single_precision(normals: np.ndarray) -> np.ndarray:
    """Normals as a simulator in single precision might report them: rounded, renormalised."""
    return unit(np.asarray(normals, dtype=np.float32).astype(float))


@pytest.mark.parametrize("corners", [3, 4])
def test_resampling_a_flat_patch_keeps_epsilon(corners):
    """Corners only, or corners + edge midpoints + centre + a repeated corner, the extra points
    with the normal rounded as a single-precision simulator reports it: one epsilon."""
    rng = np.random.default_rng(corners)
    others = spread_directions(rng, 3)[1:]  # two single contacts opposite the patch
    patch_direction = unit(-others.sum(axis=0) + 0.3 * rng.normal(size=3))
    vertices = flat_patch(rng, patch_direction, corners)
    normal = unit(-patch_direction + 0.05 * rng.normal(size=3))  # not along an axis
    base_points = np.vstack([vertices, RADIUS * others])
    base_normals = np.vstack([np.repeat(normal[None], corners, axis=0), -others])
    midpoints = 0.5 * (vertices + np.roll(vertices, 1, axis=0))[:2]
    extra = np.vstack([midpoints, vertices.mean(axis=0), vertices[0]])
    resampled_points = np.vstack([base_points, extra])
    resampled_normals = np.vstack([base_normals, single_precision(np.repeat([normal], 4, 0))])
    assert np.abs(resampled_normals[-4:] - normal).max() > 0  # the rounding is real
    coarse = grasp_quality(base_points, base_normals, **SPHERE)
    fine = grasp_quality(resampled_points, resampled_normals, **SPHERE)
    assert coarse.force_closure
    assert fine.n_used == coarse.n_used == corners + 2
    # The same points are kept; which of the two copies of the repeated corner (and so which
    # rounding of its normal) is canonical, not the order of the input.
    assert fine.epsilon == pytest.approx(coarse.epsilon, rel=1e-12)
    assert fine.volume == pytest.approx(coarse.volume, rel=1e-6)
    # Without the repeated corner the reduced sets are identical, bit for bit.
    exact = grasp_quality(resampled_points[:-1], resampled_normals[:-1], **SPHERE)
    assert exact.epsilon == coarse.epsilon and exact.volume == coarse.volume


# A real power grasp on the cylinder exported to OBJ and loaded back (grasp_rl.sim.executor,
# the pose of tests/sim/test_executor.py): 14 contacts in 3 facet patches, with collinear
# corners and two knuckles on one facet. Qhull's merging fails on all of their wrenches, and
# the hull it returns with wide merges allowed misses some of them (its volume is 0.13 % low).
OBJ_GRASP_POINTS = [
    [-0.03499566806724351, -4.4395224835124837e-07, 0.022080864068860027],
    [-0.03478176452787066, 0.003425507189493873, 0.022101746313987793],
    [-0.03479768867996216, 0.0034271390984703426, 0.0471021882177491],
    [0.034795315578953316, -0.0034267440207427506, 0.04568192629345929],
    [0.034805895945856806, -0.0034278727569287313, 0.02368152197482128],
    [0.03432637221976976, -0.006828041744317749, 0.04566084383781731],
    [-0.034813612149946105, 0.00342877093754435, 0.07210155923309633],
    [-0.03482953625707016, 0.0034304028419125496, 0.09710193053926981],
    [0.03479462181308555, -0.003426602218560342, 0.09568251506689862],
    [0.0348054135877224, -0.003427773366930817, 0.07368217371480154],
    [0.03432411369586345, -0.006827794603831066, 0.09566308749800513],
    [0.03496776600369072, 3.7792644563719956e-07, 0.07070194566645889],
    [0.034984708762083164, 1.7928254194941105e-07, 0.048701611499395746],
    [0.03483135020370594, -0.0034305987513235754, 0.07068229315722444],
]
OBJ_GRASP_NORMALS = [
    [0.9987953847097566, -0.04906912962839879, -1.3629874917411425e-13],
    [0.9987953847097567, -0.04906912962839594, -1.0224645594020667e-14],
    [0.9987953847097569, -0.04906912962839337, -4.138533225127524e-14],
    [-0.9891765434124352, 0.14673024896941336, 2.167823066676971e-14],
    [-0.9891765434124352, 0.1467302489694138, -7.660029426186154e-15],
    [-0.9891765434124472, 0.14673024896933254, 9.666591648394887e-13],
    [0.9987953847097566, -0.04906912962839994, -1.1391398600490282e-13],
    [0.9987953847097538, -0.04906912962845356, 1.4641565237446154e-12],
    [-0.9891765434124353, 0.14673024896941272, 5.4898457810394976e-14],
    [-0.989176543412435, 0.14673024896941406, -4.778225413589172e-14],
    [-0.9891765434124361, 0.14673024896940792, -6.518805122865566e-13],
    [-0.9987953847097566, 0.04906912962839892, 1.0645687960945233e-13],
    [-0.9987953847097566, 0.04906912962839765, 3.837711955111111e-14],
    [-0.9987953847097496, 0.04906912962853869, -2.1653045172102553e-11],
]
OBJ_GRASP = {"mu": 0.8, "center": np.array([0.0, 0.0, 0.06]), "torque_scale": 0.06946222350166024}


def test_real_grasp_reduces_to_a_sound_hull():
    reduced = reduce_contacts(OBJ_GRASP_POINTS, OBJ_GRASP_NORMALS, torque_scale=0.0694622235)
    assert reduced.n_patches == 3 and len(reduced.kept) == 12
    quality = grasp_quality(OBJ_GRASP_POINTS, OBJ_GRASP_NORMALS, **OBJ_GRASP)
    everything = contact_wrenches(OBJ_GRASP_POINTS, OBJ_GRASP_NORMALS, **OBJ_GRASP).reshape(-1, 6)
    fewer = contact_wrenches(reduced.points, reduced.normals, **OBJ_GRASP).reshape(-1, 6)
    assert inside_hull(fewer, everything)  # the reduced hull is the full hull
    hull = ConvexHull(fewer)
    assert quality.volume == pytest.approx(hull.volume, rel=1e-9)
    assert quality.epsilon == pytest.approx(-hull.equations[:, -1].max(), rel=1e-9)
    # Without the reduction the hull is found too, after Qhull's merging has failed.
    full = grasp_quality(OBJ_GRASP_POINTS, OBJ_GRASP_NORMALS, reduction=NO_REDUCTION, **OBJ_GRASP)
    assert full.epsilon == pytest.approx(quality.epsilon, rel=1e-9)
    assert full.volume == pytest.approx(quality.volume, rel=1e-9)
    with pytest.raises(QhullError):
        ConvexHull(everything)
    assert not inside_hull(everything, everything)  # 'Q12' alone: a hull that misses wrenches


# --- invariances, norms, configuration ------------------------------------------------------


def test_reduced_epsilon_ignores_the_order_of_contacts():
    rng = np.random.default_rng(8)
    for _ in range(10):
        points, normals = jittered_set(rng, jitter=1e-8)
        base = grasp_quality(points, normals, **SPHERE)
        order = rng.permutation(len(points))
        turned = grasp_quality(points[order], normals[order], **SPHERE)
        assert turned.n_used == base.n_used
        assert turned.epsilon == pytest.approx(base.epsilon, rel=1e-12, abs=1e-15)


def test_linf_uses_every_contact():
    points = np.array([[1, 0, 0], [1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0]], float)
    options = {"mu": 0.5, "center": np.zeros(3), "torque_scale": 1.0, "num_edges": 4}
    default = grasp_quality(points, -points, norm="Linf", **options)
    every = grasp_quality(points, -points, norm="Linf", reduction=NO_REDUCTION, **options)
    assert default.n_used is None
    assert default.epsilon == every.epsilon and default.volume == every.volume


def test_reward_reduces_by_default_and_the_config_turns_it_off():
    points, normals, corners = exact_patch_set(np.random.default_rng(1))
    _, info = grasp_reward(points, normals, **SPHERE)
    assert info["gws"].n_used == corners
    config = from_dict(RewardConfig, {"reduction": {"enabled": False}})
    _, off = grasp_reward(points, normals, config=config, **SPHERE)
    assert off["gws"].n_used is None
    assert off["epsilon"] == pytest.approx(info["epsilon"], rel=1e-9, abs=1e-15)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"enabled": 1},
        {"average_normals": "yes"},
        {"normal_tolerance": -1e-6},
        {"normal_tolerance": math.nan},
        {"position_tolerance": 1.0},
        {"position_tolerance": "small"},
    ],
)
def test_bad_reduction_settings_raise_config_errors(kwargs):
    with pytest.raises(ConfigError, match="reduction"):
        ContactReduction(**kwargs)


def test_reduction_checks_its_input():
    with pytest.raises(ValueError, match="torque_scale must be > 0"):
        reduce_contacts([[0, 0, 0]], [[0, 0, 1]], torque_scale=0.0)
    with pytest.raises(ValueError, match="zero-length normal"):
        reduce_contacts([[0, 0, 0]], [[0, 0, 0]], torque_scale=1.0)


# --- the tangent basis --------------------------------------------------------------------


def test_tangent_basis_is_orthonormal_right_handed_and_axis_aligned_on_axes():
    rng = np.random.default_rng(0)
    normals = np.vstack([unit(rng.normal(size=(2000, 3))), np.eye(3), -np.eye(3)])
    normals = np.vstack([normals, unit(np.array([[1e-12, 0, 1], [0, -1e-300, 1], [0, 0, -1]]))])
    t1, t2 = tangent_basis(normals)
    for a, b in ((t1, t1), (t2, t2)):
        assert np.allclose(np.sum(a * b, axis=1), 1.0, atol=1e-15)
    assert np.allclose(np.sum(t1 * t2, axis=1), 0.0, atol=1e-15)
    assert np.allclose(np.cross(t1, t2), normals, atol=1e-15)
    axes = slice(2000, 2006)
    assert np.allclose(np.abs(t1[axes]).max(axis=1), 1.0)
    assert np.allclose(np.abs(t2[axes]).max(axis=1), 1.0)


def test_tangent_basis_is_continuous_where_an_axis_switch_used_to_be():
    """Two components of the normal tie: a basis built on "the least aligned axis" switches
    axes there, turning the cone polygon (and epsilon, by up to 43 % on these grasps) under a
    1e-9 change of one normal."""
    rng = np.random.default_rng(3)
    worst_basis, worst_epsilon = 0.0, 0.0
    for _ in range(100):
        directions = unit(rng.normal(size=(int(rng.integers(3, 7)), 3)))
        normals = unit(-directions + 0.2 * rng.normal(size=directions.shape))
        n = normals[0].copy()
        small, second = np.argsort(np.abs(n))[:2]
        n[second] = math.copysign(abs(n[small]), n[second])
        pair = []
        for step in (-1e-9, 1e-9):
            moved = n.copy()
            moved[second] += math.copysign(step, moved[second])
            pair.append(unit(moved))
        t_a, t_b = tangent_basis(np.array(pair))
        worst_basis = max(worst_basis, float(np.abs(t_a[0] - t_a[1]).max()))
        eps = []
        for m in pair:
            normals[0] = m
            eps.append(grasp_quality(RADIUS * directions, normals, **SPHERE).epsilon)
        if eps[0] > 0:
            worst_epsilon = max(worst_epsilon, abs(eps[1] - eps[0]) / eps[0])
    assert worst_basis < 1e-8
    assert worst_epsilon < 1e-7
