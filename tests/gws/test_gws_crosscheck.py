"""Epsilon cross-checked by linear programmes, with wrenches re-derived here.

Nothing of grasp_rl's hull code is used: the wrenches are rebuilt from the documented
conventions contact by contact, the L-infinity sum is enumerated by brute force, and the
checks are LP feasibility tests (scipy.optimize.linprog, HiGHS) and support-function bounds.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.optimize import linprog

from grasp_rl.gws import contact_wrenches, grasp_quality


def reference_tangents(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The documented frame: the smallest rotation carrying -z onto n (Rodrigues' formula),
    applied to x and -y; at n = +z, (-x, -y)."""
    down = np.array([0.0, 0.0, -1.0])
    axis = np.cross(down, n)
    sin, cos = np.linalg.norm(axis), float(down @ n)
    if sin == 0.0:  # n = -z: no turn; n = +z: the limit from the +x side
        first = 1.0 if cos > 0 else -1.0
        return np.array([first, 0.0, 0.0]), np.array([0.0, -1.0, 0.0])
    k = axis / sin
    cross = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    rotation = np.eye(3) + sin * cross + (1 - cos) * cross @ cross
    return rotation @ [1.0, 0, 0], rotation @ [0, -1.0, 0]


def reference_wrenches(points, normals, mu, center, rho, edges, soft_radius=0.0):
    """One contact at a time, as the module documents it."""
    rows = []
    for p, n in zip(points, normals, strict=True):
        n = n / np.linalg.norm(n)
        t1, t2 = reference_tangents(n)
        contact = []
        for k in range(edges):
            angle = 2 * np.pi * k / edges
            f = n + mu * (np.cos(angle) * t1 + np.sin(angle) * t2)
            contact.append(np.concatenate([f, np.cross(p - center, f) / rho]))
        for sign in (1.0, -1.0) if soft_radius > 0 else ():
            torque = np.cross(p - center, n) + sign * mu * soft_radius * n
            contact.append(np.concatenate([n, torque / rho]))
        rows.append(np.array(contact))
    return rows  # list of (k, 6)


def in_hull(wrenches: np.ndarray, x: np.ndarray) -> bool:
    """LP feasibility: lambda >= 0, sum lambda = 1, W^T lambda = x."""
    k = len(wrenches)
    a_eq = np.vstack([wrenches.T, np.ones((1, k))])
    b_eq = np.concatenate([x, [1.0]])
    result = linprog(np.zeros(k), A_eq=a_eq, b_eq=b_eq, bounds=(0, None), method="highs")
    return result.status == 0


def ray_length(wrenches: np.ndarray, direction: np.ndarray) -> float:
    """LP: the largest t with t * direction in the hull."""
    k = len(wrenches)
    cost = np.zeros(k + 1)
    cost[-1] = -1.0
    a_eq = np.vstack(
        [np.hstack([wrenches.T, -direction[:, None]]), np.concatenate([np.ones(k), [0.0]])]
    )
    b_eq = np.concatenate([np.zeros(6), [1.0]])
    result = linprog(cost, A_eq=a_eq, b_eq=b_eq, bounds=(0, None), method="highs")
    assert result.status == 0
    return float(result.x[-1])


def interior_margin(wrenches: np.ndarray) -> float:
    """LP: the largest s with lambda_i >= s, sum lambda = 1, W^T lambda = 0. With full rank,
    s > 0 exactly when the origin is strictly inside the hull; -inf when it is outside."""
    k = len(wrenches)
    cost = np.zeros(k + 1)
    cost[-1] = -1.0
    a_ub = np.hstack([-np.eye(k), np.ones((k, 1))])  # s - lambda_i <= 0
    a_eq = np.vstack(
        [np.hstack([wrenches.T, np.zeros((6, 1))]), np.concatenate([np.ones(k), [0.0]])]
    )
    b_eq = np.concatenate([np.zeros(6), [1.0]])
    bounds = [(0, None)] * k + [(None, None)]
    result = linprog(cost, A_ub=a_ub, b_ub=np.zeros(k), A_eq=a_eq, b_eq=b_eq, bounds=bounds)
    if result.status == 2:
        return -np.inf
    assert result.status == 0
    return float(result.x[-1])


def random_grasp(rng: np.random.Generator, count: int, shape: str):
    """Contacts spread around a sphere (radius 0.05) or a capped cylinder (radius 0.04,
    height 0.12, centre at z 0.06), as fingers wrapping an object place them: azimuths
    roughly evenly spaced, with noise in azimuth, height and normal direction."""
    azimuth = 2 * np.pi * (np.arange(count) + rng.uniform(-0.3, 0.3, count)) / count
    azimuth += rng.uniform(0, 2 * np.pi)
    if shape == "sphere":
        elevation = rng.normal(0.0, 0.5, count)
        points = 0.05 * np.stack(
            [
                np.cos(elevation) * np.cos(azimuth),
                np.cos(elevation) * np.sin(azimuth),
                np.sin(elevation),
            ],
            axis=1,
        )
        normals = -points / 0.05
        center, rho = np.zeros(3), 0.05
    else:
        height = rng.uniform(0.01, 0.11, count)
        points = np.stack([0.04 * np.cos(azimuth), 0.04 * np.sin(azimuth), height], axis=1)
        normals = -np.stack([np.cos(azimuth), np.sin(azimuth), np.zeros(count)], axis=1)
        cap = rng.random(count) < 0.25  # some contacts on the caps
        points[cap, 2] = np.where(rng.random(cap.sum()) < 0.5, 0.0, 0.12)
        normals[cap] = np.where(points[cap, 2:3] > 0.06, [0, 0, -1.0], [0, 0, 1.0])
        center, rho = np.array([0.0, 0.0, 0.06]), float(np.hypot(0.04, 0.06))
    normals = normals + 0.15 * rng.normal(size=normals.shape)  # imperfect normals
    return points, normals, center, rho


def unit_vectors(rng: np.random.Generator, count: int) -> np.ndarray:
    u = rng.normal(size=(count, 6))
    return u / np.linalg.norm(u, axis=1, keepdims=True)


def check_epsilon(wrenches: np.ndarray, quality, rng: np.random.Generator) -> None:
    eps = quality.epsilon
    # Support bound: a ball of radius eps inside the hull has h(u) >= eps for every u (and
    # h(u) < 0 for some u proves the origin outside, where eps must be 0).
    support = (unit_vectors(rng, 4000) @ wrenches.T).max(axis=1)
    assert eps <= max(support.min(), 0.0) + 1e-12
    if eps == 0.0:
        rank = np.linalg.matrix_rank(wrenches)
        assert rank < 6 or interior_margin(wrenches) < 1e-9
        return
    assert interior_margin(wrenches) > 0
    # The nearest facet supports the hull at distance eps along its normal.
    u = quality.nearest_facet_normal
    assert np.linalg.norm(u) == pytest.approx(1.0)
    assert (wrenches @ u).max() == pytest.approx(eps, rel=1e-7)
    assert ray_length(wrenches, u) == pytest.approx(eps, rel=1e-6)
    assert not in_hull(wrenches, 1.001 * eps * u)
    # The ball of radius eps (shrunk by 0.1 %) is inside, in random directions.
    for direction in unit_vectors(rng, 40):
        assert in_hull(wrenches, 0.999 * eps * direction)


CASES = [(count, shape) for count in (3, 4, 6) for shape in ("sphere", "cylinder")]


@pytest.mark.parametrize(("count", "shape"), CASES)
def test_l1_epsilon_against_linear_programmes(count, shape):
    rng = np.random.default_rng(100 + count + (shape == "cylinder"))
    closed = 0
    for _ in range(3):
        points, normals, center, rho = random_grasp(rng, count, shape)
        mu = rng.uniform(0.3, 1.0)
        rows = reference_wrenches(points, normals, mu, center, rho, edges=8)
        ours = contact_wrenches(points, normals, mu=mu, center=center, torque_scale=rho)
        assert np.allclose(ours, np.array(rows), atol=1e-12)
        quality = grasp_quality(points, normals, mu=mu, center=center, torque_scale=rho)
        check_epsilon(np.concatenate(rows), quality, rng)
        closed += quality.force_closure
    assert closed > 0  # the checks above covered force-closure grasps


@pytest.mark.parametrize("count", [2, 3])
def test_linf_epsilon_against_brute_force_sum(count):
    rng = np.random.default_rng(200 + count)
    for soft in (0.0, 0.01):
        points, normals, center, rho = random_grasp(rng, count, "sphere")
        rows = reference_wrenches(points, normals, 0.6, center, rho, edges=4, soft_radius=soft)
        options = [np.vstack([np.zeros((1, 6)), r]) for r in rows]  # normal force in [0, 1]
        total = np.array([sum(choice) for choice in itertools.product(*options)])
        quality = grasp_quality(
            points,
            normals,
            mu=0.6,
            center=center,
            torque_scale=rho,
            num_edges=4,
            norm="Linf",
            soft_finger_radius=soft,
        )
        assert quality.force_closure or count == 2
        check_epsilon(total, quality, rng)


@pytest.mark.parametrize("norm", ["L1", "Linf"])
def test_soft_antipodal_pair_against_linear_programmes(norm):
    rng = np.random.default_rng(300)
    points = np.array([[0.03, 0.0, 0.0], [-0.03, 0.0, 0.0]])
    center, rho = np.zeros(3), 0.03
    rows = reference_wrenches(points, -points, 0.5, center, rho, edges=8, soft_radius=0.004)
    if norm == "L1":
        cloud = np.concatenate(rows)
    else:
        options = [np.vstack([np.zeros((1, 6)), r]) for r in rows]
        cloud = np.array([a + b for a, b in itertools.product(*options)])
    quality = grasp_quality(
        points,
        -points,
        mu=0.5,
        center=center,
        torque_scale=rho,
        soft_finger_radius=0.004,
        norm=norm,
    )
    assert quality.force_closure
    check_epsilon(cloud, quality, rng)
