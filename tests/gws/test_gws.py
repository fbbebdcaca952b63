"""GWS quality: analytic values, the hull routine on known polytopes, invariances,
monotonicity, soft fingers, degenerate grasps and bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from grasp_rl.gws import (
    contact_wrenches,
    grasp_quality,
    hull_measure,
    minkowski_points,
    tangent_basis,
)

AXES = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)
ORIGIN = np.zeros(3)


def sphere_contacts(rng: np.random.Generator, count: int, jitter: float = 0.2):
    """Random contacts on the unit sphere, normals roughly inward."""
    points = rng.normal(size=(count, 3))
    points /= np.linalg.norm(points, axis=1, keepdims=True)
    normals = -points + jitter * rng.normal(size=(count, 3))
    return points, normals


def eps(points, normals, **kw) -> float:
    kw = {"mu": 0.5, "center": ORIGIN, "torque_scale": 1.0, **kw}
    return grasp_quality(points, normals, **kw).epsilon


# --- analytic values ------------------------------------------------------------------------


@pytest.mark.parametrize("mu", [0.2, 0.5, 1.0])
def test_six_contact_sphere_exact_with_axis_edges(mu):
    # Normals along coordinate axes get axis-aligned tangents, so 8 edges contain the tangent
    # axes and their diagonals: the linearisation is exact for this grasp.
    assert np.allclose(np.abs(tangent_basis(AXES)[0]).max(axis=1), 1.0)
    quality = grasp_quality(AXES, -AXES, mu=mu, center=ORIGIN, torque_scale=1.0, num_edges=8)
    assert quality.epsilon == pytest.approx(mu * math.sqrt(2 / 3), rel=1e-9)
    assert quality.force_closure and quality.volume > 0


@pytest.mark.parametrize("mu", [0.2, 0.5, 1.0])
def test_six_contact_sphere_four_axis_edges(mu):
    # The weakest wrench of this grasp needs tangential forces along the tangent diagonals;
    # a square cone on the axes reaches only cos(pi/4) of mu there: eps = mu sqrt(2/3) / sqrt 2.
    e = eps(AXES, -AXES, mu=mu, num_edges=4)
    assert e == pytest.approx(mu / math.sqrt(3), rel=1e-9)


@pytest.mark.parametrize("mu", [0.2, 0.5, 1.0])
def test_six_contact_sphere_many_edges_any_rotation(mu):
    # A polygon of m edges lies between the circular cones of mu cos(pi/m) and mu, and for
    # this grasp eps is linear in mu, so eps lies in [cos(pi/m), 1] x mu sqrt(2/3): within
    # 0.86 % for m = 24 (the 6-D hull's facets grow fast with m: 48 edges take seconds).
    m = 24
    exact = mu * math.sqrt(2 / 3)
    rotation = Rotation.random(random_state=int(mu * 10)).as_matrix()
    e = eps(AXES @ rotation.T, -AXES @ rotation.T, mu=mu, num_edges=m)
    assert exact * math.cos(math.pi / m) * (1 - 1e-9) <= e <= exact * (1 + 1e-9)
    assert e < exact * (1 - 1e-6)  # a rotated 24-gon is genuinely an inner approximation


def test_sphere_radius_equal_to_rho_any_size():
    for radius in (0.01, 0.3, 7.0):
        e = eps(radius * AXES, -AXES, torque_scale=radius, mu=0.5, num_edges=8)
        assert e == pytest.approx(0.5 * math.sqrt(2 / 3), rel=1e-9)


# --- the hull routine on known polytopes ----------------------------------------------------


def test_hull_cross_polytope():
    points = np.concatenate([np.eye(6), -np.eye(6)])
    measure = hull_measure(points)
    assert measure.epsilon == pytest.approx(1 / math.sqrt(6), rel=1e-12)
    assert measure.volume == pytest.approx(2**6 / math.factorial(6), rel=1e-12)
    assert np.allclose(np.abs(measure.nearest_normal), 1 / math.sqrt(6))


def test_hull_hypercube_centred_and_shifted():
    cube = np.array(np.meshgrid(*[[-1.0, 1.0]] * 6)).reshape(6, -1).T  # (64, 6)
    measure = hull_measure(cube)
    assert measure.epsilon == pytest.approx(1.0, rel=1e-12)
    assert measure.volume == pytest.approx(64.0, rel=1e-12)
    assert measure.num_vertices == 64
    off_centre = hull_measure(cube * 0.5 + np.array([0.2, 0, 0, 0, 0, 0]))
    assert off_centre.epsilon == pytest.approx(0.3, rel=1e-12)
    outside = hull_measure(cube + np.array([1.0, 0, 0, 0, 0, 0]))  # origin on a facet
    assert outside.epsilon == 0.0 and outside.volume == pytest.approx(64.0)
    assert hull_measure(cube + 3.0).epsilon == 0.0


def test_hull_flat_sets_are_zero():
    cube = np.array(np.meshgrid(*[[-1.0, 1.0]] * 6)).reshape(6, -1).T
    flat = cube.copy()
    flat[:, 5] = 0.0
    assert hull_measure(flat).epsilon == 0.0 and hull_measure(flat).volume == 0.0
    assert hull_measure(cube[:6]).volume == 0.0  # too few points for a 6-D hull


def test_minkowski_sum_of_segments_is_cube():
    segments = [np.stack([-e, e]) for e in np.eye(6)]
    vertices = minkowski_points(segments)
    assert len(vertices) == 64
    assert hull_measure(vertices).volume == pytest.approx(64.0)


# --- invariances ----------------------------------------------------------------------------


def test_rigid_motion_invariance():
    rng = np.random.default_rng(3)
    m = 24
    for seed in range(3):
        points, normals = sphere_contacts(rng, 5, jitter=0.1)
        center = rng.normal(size=3) * 0.1
        base = eps(points, normals, center=center, num_edges=m)
        # Translation keeps the tangent bases: exact.
        shift = rng.normal(size=3)
        moved = eps(points + shift, normals, center=center + shift, num_edges=m)
        assert moved == pytest.approx(base, rel=1e-9, abs=1e-12)
        # Rotation changes the cone edges' phase; both values lie between the polygonal
        # GWS at mu cos(pi/m) (inside the circular cone of mu cos(pi/m)) and at mu / cos(pi/m).
        r = Rotation.random(random_state=seed).as_matrix()
        turned = eps((points - center) @ r.T + shift, normals @ r.T, center=shift, num_edges=m)
        shrink = math.cos(math.pi / m)
        low = eps(points, normals, center=center, num_edges=m, mu=0.5 * shrink)
        high = eps(points, normals, center=center, num_edges=m, mu=0.5 / shrink)
        assert low - 1e-12 <= turned <= high + 1e-12
        assert low - 1e-12 <= base <= high + 1e-12
        assert base > 0 and high - low < 0.25 * base  # a narrow, non-vacuous band


def test_scale_invariance_with_rho():
    rng = np.random.default_rng(4)
    points, normals = sphere_contacts(rng, 5)
    center = np.array([0.05, -0.02, 0.1])
    q = grasp_quality(points, normals, mu=0.4, center=center, torque_scale=1.3)
    for s in (1e-3, 0.25, 40.0):
        qs = grasp_quality(s * points, normals, mu=0.4, center=s * center, torque_scale=1.3 * s)
        assert qs.epsilon == pytest.approx(q.epsilon, rel=1e-9)
        assert qs.volume == pytest.approx(q.volume, rel=1e-9)


def test_rho_scales_torque_axes_of_volume():
    # Torques / (s rho) are the torques / rho shrunk by s on three axes: volume / s^3.
    rng = np.random.default_rng(5)
    points, normals = sphere_contacts(rng, 4)
    v1 = grasp_quality(points, normals, mu=0.5, center=ORIGIN, torque_scale=1.0).volume
    v2 = grasp_quality(points, normals, mu=0.5, center=ORIGIN, torque_scale=2.0).volume
    assert v1 > 0 and v2 == pytest.approx(v1 / 8.0, rel=1e-9)


def test_permutation_invariance():
    rng = np.random.default_rng(6)
    points, normals = sphere_contacts(rng, 5)
    q = grasp_quality(points, normals, mu=0.5, center=ORIGIN, torque_scale=1.0)
    for _ in range(3):
        order = rng.permutation(5)
        qp = grasp_quality(points[order], normals[order], mu=0.5, center=ORIGIN, torque_scale=1)
        assert qp.epsilon == pytest.approx(q.epsilon, rel=1e-12, abs=1e-15)
        assert qp.volume == pytest.approx(q.volume, rel=1e-9)


# --- monotonicity ---------------------------------------------------------------------------


def test_adding_a_contact_never_lowers_l1_epsilon():
    rng = np.random.default_rng(7)
    raised = 0
    for _ in range(8):
        points, normals = sphere_contacts(rng, 6, jitter=0.4)
        values = [eps(points[:k], normals[:k]) for k in range(1, 7)]
        assert all(b >= a - 1e-12 for a, b in zip(values, values[1:], strict=False))
        raised += values[-1] > values[2]
    assert raised > 0  # the property is not vacuous


def test_epsilon_non_decreasing_in_mu():
    # Edges at mu' > mu contain those at mu (the polygon scales about n): the hull only grows.
    rng = np.random.default_rng(8)
    closed = 0
    for _ in range(4):
        points, normals = sphere_contacts(rng, 4, jitter=0.3)
        values = [eps(points, normals, mu=mu) for mu in np.linspace(0.0, 1.5, 8)]
        assert values[0] == 0.0  # four frictionless contacts cannot be in force closure
        assert all(b >= a - 1e-12 for a, b in zip(values, values[1:], strict=False))
        closed += values[-1] > values[1]
    assert closed >= 2


def test_linf_at_least_l1():
    rng = np.random.default_rng(9)
    for count in (2, 3):
        for _ in range(3):
            points, normals = sphere_contacts(rng, count)
            l1 = grasp_quality(points, normals, mu=0.6, center=ORIGIN, torque_scale=1, num_edges=4)
            li = grasp_quality(
                points, normals, mu=0.6, center=ORIGIN, torque_scale=1, num_edges=4, norm="Linf"
            )
            assert li.epsilon >= l1.epsilon - 1e-12
            assert li.volume >= l1.volume - 1e-12
    # On the six-contact sphere the sum is strictly larger.
    three = AXES[[0, 1, 2, 3]]
    l1 = eps(three, -three, num_edges=4)
    li = eps(three, -three, num_edges=4, norm="Linf")
    assert li > l1 > 0


# --- soft fingers and degenerate grasps -----------------------------------------------------


def test_two_antipodal_contacts_hard_zero_soft_positive():
    points = np.array([[0.0, 0.0, 0.04], [0.0, 0.0, -0.04]])
    normals = -points
    for norm in ("L1", "Linf"):
        hard = grasp_quality(points, normals, mu=0.5, center=ORIGIN, torque_scale=0.04, norm=norm)
        assert hard.epsilon == 0.0 and not hard.force_closure
        soft = grasp_quality(
            points,
            normals,
            mu=0.5,
            center=ORIGIN,
            torque_scale=0.04,
            norm=norm,
            soft_finger_radius=0.005,
        )
        assert soft.force_closure and soft.epsilon > 0.0
    # Torsion mu r / rho bounds the moment about the contact line, and with it epsilon.
    small = eps(points, normals, torque_scale=0.04, soft_finger_radius=0.001)
    large = eps(points, normals, torque_scale=0.04, soft_finger_radius=0.004)
    assert 0 < small < large <= 0.5 * 0.004 / 0.04 + 1e-12


def test_soft_fingers_never_lower_epsilon():
    rng = np.random.default_rng(10)
    for _ in range(4):
        points, normals = sphere_contacts(rng, 3)
        assert eps(points, normals, soft_finger_radius=0.05) >= eps(points, normals) - 1e-12


def test_degenerate_grasps_give_zero():
    assert grasp_quality(np.zeros((0, 3)), [], mu=0.5, center=ORIGIN, torque_scale=1).epsilon == 0
    assert eps(AXES[:1], -AXES[:1]) == 0.0
    # Collinear contacts cannot resist torque about their line.
    line = np.array([[-1.0, 0, 0], [0.2, 0, 0], [1.0, 0, 0]])
    assert eps(line, np.array([[1.0, 0.3, 0], [0, 1, 1], [-1, -0.2, 0.1]])) == 0.0
    # Coplanar, frictionless, normals in the plane: forces span a plane only (flat hull).
    ring = np.array([[1.0, 0, 0], [-0.5, 0.8, 0], [-0.5, -0.8, 0], [0.3, 0.3, 0]])
    q = grasp_quality(ring, -ring, mu=0.0, center=ORIGIN, torque_scale=1.0)
    assert q.epsilon == 0.0 and q.volume == 0.0
    # Coplanar contacts all pushing down on a top face: with parallel normals every edge has
    # f_z = -1 (flat); tilted normals give a full hull, but nothing pulls up.
    top = np.array([[0.1, 0.1, 1], [-0.1, 0.1, 1], [0.1, -0.1, 1], [-0.1, -0.1, 1]])
    q = grasp_quality(top, np.tile([0, 0, -1.0], (4, 1)), mu=0.8, center=ORIGIN, torque_scale=1)
    assert q.epsilon == 0.0 and q.volume == 0.0
    tilted = np.array([[0.3, 0, -1], [0, 0.3, -1], [-0.3, 0.1, -1], [0.1, -0.3, -1]])
    q = grasp_quality(top, tilted, mu=0.8, center=ORIGIN, torque_scale=1)
    assert q.epsilon == 0.0 and q.volume > 0.0
    # mu = 0 on the six-contact sphere: no torque at all.
    assert eps(AXES, -AXES, mu=0.0) == 0.0
    # Duplicates: one contact twice is still one contact; duplicating a good grasp changes nothing.
    assert eps(np.repeat(AXES[:1], 2, axis=0), -np.repeat(AXES[:1], 2, axis=0)) == 0.0
    doubled = np.concatenate([AXES, AXES])
    assert eps(doubled, -doubled) == pytest.approx(eps(AXES, -AXES), rel=1e-12)


def test_mu_zero_keeps_one_edge_per_contact():
    w = contact_wrenches(AXES, -AXES, mu=0.0, center=ORIGIN, torque_scale=1.0, num_edges=8)
    assert w.shape == (6, 1, 6)


def test_linf_size_guard():
    rng = np.random.default_rng(11)
    points, normals = sphere_contacts(rng, 12)
    with pytest.raises(ValueError, match="Minkowski sum of 12 contacts"):
        grasp_quality(points, normals, mu=0.5, center=ORIGIN, torque_scale=1, norm="Linf")
    with pytest.raises(ValueError, match="over the limit of 100"):
        grasp_quality(
            points[:3],
            normals[:3],
            mu=0.5,
            center=ORIGIN,
            torque_scale=1,
            norm="Linf",
            max_minkowski_points=100,
        )


# --- bad input ------------------------------------------------------------------------------


GOOD = {"mu": 0.5, "center": ORIGIN, "torque_scale": 1.0}


@pytest.mark.parametrize(
    ("points", "normals", "overrides", "message"),
    [
        (AXES[:3], AXES[:2], {}, "same shape"),
        (AXES[:3, :2], AXES[:3, :2], {}, r"shape \(N, 3\)"),
        (AXES[:3].ravel(), AXES[:3].ravel(), {}, r"shape \(N, 3\)"),
        (np.where(AXES == 1, np.nan, AXES), -AXES, {}, "NaN or infinite"),
        (AXES, np.where(AXES == 1, np.inf, AXES), {}, "NaN or infinite"),
        (AXES, np.zeros((6, 3)), {}, "zero-length"),
        (AXES, -AXES, {"mu": -0.1}, "mu must be >= 0"),
        (AXES, -AXES, {"mu": float("nan")}, "mu must be finite"),
        (AXES, -AXES, {"torque_scale": 0.0}, "torque_scale must be > 0"),
        (AXES, -AXES, {"torque_scale": -1.0}, "torque_scale must be > 0"),
        (AXES, -AXES, {"torque_scale": float("inf")}, "torque_scale must be finite"),
        (AXES, -AXES, {"center": np.zeros(2)}, r"center must have shape \(3,\)"),
        (AXES, -AXES, {"center": np.array([0, np.nan, 0])}, "center contains NaN"),
        (AXES, -AXES, {"num_edges": 2}, "num_edges must be an integer >= 3"),
        (AXES, -AXES, {"num_edges": 4.5}, "num_edges must be an integer >= 3"),
        (AXES, -AXES, {"soft_finger_radius": -0.01}, "soft_finger_radius must be >= 0"),
        (AXES, -AXES, {"norm": "L2"}, "norm must be one of"),
    ],
)
def test_bad_input_raises(points, normals, overrides, message):
    with pytest.raises(ValueError, match=message):
        grasp_quality(points, normals, **{**GOOD, **overrides})


# The contacts of a real power grasp on the 7 cm cylinder (grasp_rl.sim.executor): MuJoCo reports
# them in near-duplicate pairs, and the wrenches make Qhull's default merging fail with a
# topology error on this solid set. The quality must not read that failure as "no closure".
POWER_GRASP_POINTS = [
    [-0.034994198835911025, -4.3546799175855044e-07, 0.046755985850137134],
    [-0.034978234757982375, -1.6337906534579234e-06, 0.021755816620607923],
    [-0.03478757659339257, 0.0034273054397403143, 0.021769196793716278],
    [-0.034803540671321215, 0.0034285037624020125, 0.046769366023245496],
    [0.03479354152519872, -0.0034276022969646006, 0.045348907338558786],
    [0.03480540581675814, -0.0034285400818782684, 0.023348748012077862],
    [-0.03481950469448909, 0.003429702080953166, 0.07176944949598249],
    [0.03479252393538318, -0.003427446597094762, 0.09534931393786501],
    [0.03480436068168346, -0.0034284050837235566, 0.07334915709357943],
    [0.03496771282398758, -5.306697120024075e-07, 0.0703622468568842],
    [0.03498373998981328, -2.672495783545138e-07, 0.04836211260119316],
]
POWER_GRASP_NORMALS = [
    [0.9987954377018592, -0.049068050969536134, -1.6348579921980472e-13],
    [0.9987954377018592, -0.049068050969532234, 1.0790070554467099e-14],
    [0.9987954377018592, -0.049068050969535135, 1.0094455359690414e-14],
    [0.9987954377018591, -0.04906805096953639, -2.7626618142366855e-14],
    [-0.989176553628504, 0.14673018009813993, -3.366198972739653e-14],
    [-0.989176553628504, 0.1467301800981401, 3.182010134245153e-16],
    [0.9987954377018595, -0.049068050969530534, 1.0179595502933758e-13],
    [-0.9891765536285042, 0.14673018009813985, -2.1867757584537773e-14],
    [-0.9891765536285041, 0.1467301800981395, 2.0068639337525077e-14],
    [-0.9987954377018594, 0.049068050969535044, 4.111391844828038e-14],
    [-0.9987954377018593, 0.0490680509695322, -5.9589282422991236e-15],
]


def test_near_duplicate_contacts_of_a_real_grasp_keep_their_closure():
    from scipy.optimize import linprog

    from grasp_rl.gws.cones import contact_wrenches

    options = dict(mu=0.8, center=[0.0, 0.0, 0.06], torque_scale=0.06946221920432279)
    quality = grasp_quality(POWER_GRASP_POINTS, POWER_GRASP_NORMALS, **options)
    assert quality.force_closure and quality.epsilon > 0.25 and quality.volume > 0.0
    # Independent of the hull: the support bound, and small wrenches inside by an LP.
    wrenches = contact_wrenches(POWER_GRASP_POINTS, POWER_GRASP_NORMALS, **options).reshape(-1, 6)
    rng = np.random.default_rng(0)
    directions = rng.normal(size=(4000, 6))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    assert quality.epsilon <= (directions @ wrenches.T).max(axis=1).min() + 1e-12
    for u in directions[:10]:
        target = 0.999 * quality.epsilon * u
        a_eq = np.vstack([wrenches.T, np.ones(len(wrenches))])
        result = linprog(
            np.zeros(len(wrenches)), A_eq=a_eq, b_eq=np.r_[target, 1.0], method="highs"
        )
        assert result.status == 0
