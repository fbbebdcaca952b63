"""The baselines' samplers and GraspIt!'s planner pieces, without physics: lattice indices, the
sparse shuffle, surface-normal poses, the contact energy against analytic values, the
annealing schedule, neighbours, the best list's duplicate rule and a run on a known optimum."""

from __future__ import annotations

import itertools
import math
from collections import Counter

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from grasp_rl.core.pose import is_rigid
from grasp_rl.search.baselines.annealing import (
    AnnealingConfig,
    BestList,
    PlannedGrasp,
    SearchSpace,
    acceptance,
    anneal,
    graspit_distance,
    ingber_steps,
    temperature,
)
from grasp_rl.search.baselines.energy import HandContacts, SurfaceDistance, contact_energy
from grasp_rl.search.baselines.surface import SurfaceConfig, SurfaceSampler, palm_facing
from grasp_rl.search.baselines.uniform import CellIndex, CellSampler
from grasp_rl.search.grid import Grid, GridConfig

BOUNDS = np.array([[-0.02, -0.02, 0.0], [0.02, 0.02, 0.04]])


def test_cell_index_follows_the_grid_order():
    grid = Grid.around(
        GridConfig(position_step=0.02, workspace_margin=0.02, spread_levels_deg=(0.0, 90.0)),
        BOUNDS,
    )
    index = CellIndex(grid)
    cells = list(grid.cells())
    assert len(index) == len(cells) == grid.n_cells()
    assert [index.cell(i) for i in range(len(cells))] == cells
    with pytest.raises(IndexError):
        index.cell(len(cells))


def test_the_sampler_draws_every_index_once_reproducibly_and_resumes():
    a, b = CellSampler(50, seed=3), CellSampler(50, seed=3)
    first = [a.draw() for _ in range(50)]
    assert sorted(first) == list(range(50)) and a.draw() is None and a.exhausted
    part = [b.draw() for _ in range(20)]
    resumed = CellSampler(50, seed=99)
    resumed.load_state_dict(b.state_dict())
    assert part + [resumed.draw() for _ in range(30)] == first
    assert [CellSampler(50, seed=4).draw() for _ in range(5)] != first[:5]


def test_the_sampler_is_uniform_over_orders():
    """Every order of 3 indices equally often: a uniform shuffle, not just a cover."""
    samplers = [CellSampler(3, seed=s) for s in range(6000)]
    counts = Counter(tuple(sampler.draw() for _ in range(3)) for sampler in samplers)
    assert set(counts) == set(itertools.permutations(range(3)))
    assert all(abs(n - 1000) < 150 for n in counts.values()), counts


def test_a_huge_lattice_is_sampled_without_listing_it():
    sampler = CellSampler(10**12, seed=0)
    draws = [sampler.draw() for _ in range(1000)]
    assert len(set(draws)) == 1000 and len(sampler.state_dict()["positions"]) <= 1000


def test_surface_samples_face_their_point_from_the_outward_normal():
    mesh = trimesh.creation.box(extents=(0.1, 0.1, 0.01))
    config = SurfaceConfig(standoff_min=0.02, standoff_max=0.05, spread_step_deg=45.0)
    sampler = SurfaceSampler(mesh, config)
    rng = np.random.default_rng(0)
    samples = [sampler.sample(rng) for _ in range(2000)]
    for s in samples[:200]:
        assert is_rigid(s.pose)
        assert np.allclose(s.pose[:3, 2], -s.normal)  # palm +z toward the point
        offset = s.pose[:3, 3] - s.point
        standoff = float(offset @ s.normal)
        assert np.allclose(offset, standoff * s.normal, atol=1e-12)
        assert 0.02 <= standoff <= 0.05
        assert math.degrees(s.spread) in (0.0, 45.0, 90.0, 135.0, 180.0)
    _, distance, _ = trimesh.proximity.closest_point(mesh, np.array([s.point for s in samples]))
    assert distance.max() < 1e-9  # on the surface
    # by area: the two large faces hold 0.02 of the 0.024 m^2
    large = np.mean([abs(s.normal[2]) > 0.5 for s in samples])
    assert abs(large - 0.02 / 0.024) < 0.03


def test_the_default_surface_samples_reach_a_flat_object_on_the_table():
    """The phone is lower than the open fingers are long: only stand-offs that clear the
    table are allowed there (with stand-offs of at most 6 cm, none of 400 draws was)."""
    from grasp_rl.objects.builtins import load_builtin
    from grasp_rl.search.pose_evaluation import PoseEvaluator

    phone = load_builtin("phone")
    evaluator = PoseEvaluator(phone)
    sampler, rng = SurfaceSampler(phone.mesh), np.random.default_rng(0)
    samples = [sampler.sample(rng) for _ in range(300)]
    allowed = [s for s in samples if evaluator.allowed(s.pose, s.spread, reachable_only=True)]
    assert len(allowed) >= 2
    near = SurfaceConfig(standoff_min=0.01, standoff_max=0.06)
    assert not any(
        evaluator.allowed(s.pose, s.spread, reachable_only=True)
        for s in (SurfaceSampler(phone.mesh, near).sample(rng) for _ in range(300))
    )


def test_the_turn_about_the_normal_keeps_the_approach():
    point, normal = np.array([0.1, 0.0, 0.0]), np.array([1.0, 0.0, 0.0])
    a, b = palm_facing(point, normal, 0.03, 0.0), palm_facing(point, normal, 0.03, math.pi / 2)
    assert np.allclose(a[:3, 3], [0.13, 0, 0]) and np.allclose(a[:3, 3], b[:3, 3])
    assert np.allclose(a[:3, 2], b[:3, 2]) and np.allclose(a[:3, 0] @ b[:3, 0], 0.0)


# -- the contact energy --------------------------------------------------------------------
@pytest.fixture(scope="module", params=["sphere", "box"])
def mesh(request):
    if request.param == "sphere":
        return trimesh.creation.icosphere(subdivisions=3, radius=0.05)
    return trimesh.creation.box(extents=(0.08, 0.05, 0.12))


def test_surface_distances_match_trimesh(mesh):
    rng = np.random.default_rng(1)
    points = rng.uniform(-0.15, 0.15, (400, 3))
    points = points[~mesh.contains(points)]
    distance, toward = SurfaceDistance(mesh).query(points)
    closest, expected, _ = trimesh.proximity.closest_point(mesh, points)
    assert np.abs(distance - expected).max() < 1.5e-3
    far = expected > 0.01
    direction = (closest - points)[far] / expected[far, None]
    assert np.all(np.einsum("ij,ij->i", toward[far], direction) > 0.99)


def test_the_energy_is_zero_on_the_surface_with_aligned_normals_and_grows_with_distance(mesh):
    surface = SurfaceDistance(mesh)
    faces = np.random.default_rng(2).choice(len(mesh.faces), 7, replace=False)
    points, inward = mesh.triangles_center[faces], -mesh.face_normals[faces]
    assert contact_energy(points, inward, surface) == pytest.approx(0.0, abs=1e-9)
    energies = [contact_energy(points - d * inward, inward, surface) for d in (0.001, 0.004, 0.01)]
    assert energies == pytest.approx([1.0, 4.0, 10.0], abs=1e-6)  # millimetres
    # a normal turned by 60 degrees about an axis in the face costs 50 (1 - cos 60) = 25
    axis = np.cross(inward, np.roll(inward, 1, axis=1))
    axis /= np.linalg.norm(axis, axis=1)[:, None]
    turned = Rotation.from_rotvec(axis * math.radians(60)).apply(inward)
    assert contact_energy(points, turned, surface) == pytest.approx(25.0, abs=1e-6)
    assert contact_energy(points, -inward, surface) == pytest.approx(100.0, abs=1e-6)


def test_the_hand_contacts_are_the_inner_pads_of_the_open_hand():
    contacts = HandContacts()
    points, normals = contacts.in_palm(0.0)
    assert len(contacts) == 7 and np.allclose(points[0], 0) and np.allclose(normals[0], [0, 0, 1])
    assert np.allclose(np.linalg.norm(normals, axis=1), 1.0)
    # every finger pad faces the palm's axis, F1 and F2 mirror each other in x
    assert np.all(np.einsum("ij,ij->i", normals[1:, :2], -points[1:, :2]) > 0)
    assert np.allclose(points[1] * [-1, 1, 1], points[3]) and np.allclose(
        points[2] * [-1, 1, 1], points[4]
    )
    spread, _ = contacts.in_palm(math.pi)  # F1 and F2 turned to F3's side
    assert spread[1, 1] > 0 and spread[3, 1] > 0 and np.allclose(spread[5:], points[5:])
    pose = np.eye(4)
    pose[:3, :3] = Rotation.from_euler("z", 90, degrees=True).as_matrix()
    pose[:3, 3] = [0.1, 0.2, 0.3]
    moved, turned = contacts.at(pose, 0.0)
    assert np.allclose(moved, points @ pose[:3, :3].T + pose[:3, 3])
    assert np.allclose(turned, normals @ pose[:3, :3].T)


# -- the annealing planner ------------------------------------------------------------------
def test_graspits_schedule_and_acceptance():
    c = AnnealingConfig()
    t = temperature(c.t0, c.neighbour_cooling, c.start_step, c.dimensions)
    assert t == pytest.approx(1e6 * math.exp(-7.0 * 30000 ** (1 / 8)))
    assert temperature(1e6, 7.0, 70000, 8) < t
    assert acceptance(5.0, 4.0, t) == 1.0
    assert acceptance(4.0, 5.0, 0.5) == pytest.approx(math.exp(-2.0))


def test_ingber_steps_shrink_with_the_temperature():
    u = np.random.default_rng(0).random(20_000)
    hot, cold = ingber_steps(1.0, u), ingber_steps(1e-5, u)
    assert np.all(np.abs(hot) <= 1) and np.all(np.abs(cold) <= 1)
    assert np.mean(np.abs(cold)) < 0.2 * np.mean(np.abs(hot))
    assert abs(np.mean(cold > 0) - 0.5) < 0.02  # symmetric
    assert ingber_steps(1e-5, np.array([0.5]))[0] == pytest.approx(0.0)  # v = 0: no step


def test_the_axis_angle_state_is_the_pose():
    space = SearchSpace.around(BOUNDS, 0.2, AnnealingConfig(spread_step_deg=2.0))
    state = np.array([0.01, -0.02, 0.05, 1.0, 0.5, 2.0, math.radians(91)])
    pose, spread = space.pose(state)
    axis = [math.sin(1.0) * math.cos(0.5), math.sin(1.0) * math.sin(0.5), math.cos(1.0)]
    expected = Rotation.from_rotvec(np.array(axis) * 2.0).as_matrix()
    assert np.allclose(pose[:3, :3], expected) and np.allclose(pose[:3, 3], state[:3])
    assert spread == pytest.approx(math.radians(92))  # at 2-degree resolution
    rng = np.random.default_rng(0)
    for _ in range(200):
        moved = space.neighbour(state, 1.0, rng)
        assert np.all(moved >= space.lower) and np.all(moved <= space.upper)
        assert space.lower[2] == 0.0  # never below the table


def _at(x: float, angle: float = 0.0, energy: float = 1.0) -> PlannedGrasp:
    pose = np.eye(4)
    pose[:3, :3] = Rotation.from_rotvec([0, 0, angle]).as_matrix()
    pose[0, 3] = x
    return PlannedGrasp(pose, 0.0, energy, 0)


def test_graspits_distance_on_both_sides_of_the_threshold():
    radius = 0.1
    assert graspit_distance(_at(0).pose, _at(0.019).pose, radius) == pytest.approx(0.19)
    assert graspit_distance(_at(0).pose, _at(0.021).pose, radius) == pytest.approx(0.21)
    # 0.5 angle / pi: 72 degrees is 0.2
    assert graspit_distance(_at(0).pose, _at(0, math.radians(70)).pose, radius) < 0.2
    assert graspit_distance(_at(0).pose, _at(0, math.radians(74)).pose, radius) > 0.2


def test_the_best_list_keeps_the_better_of_near_states_and_at_most_its_size():
    best = BestList(size=3, radius=0.1)
    assert best.offer(_at(0.0, energy=5.0)) and best.worst == 1e5  # room left
    assert not best.offer(_at(0.01, energy=6.0))  # near and worse: refused
    assert best.offer(_at(0.01, energy=4.0))  # near and better: replaces
    assert [s.energy for s in best.states] == [4.0]
    for x, e in ((0.1, 3.0), (0.2, 7.0), (0.3, 1.0)):
        assert best.offer(_at(x, energy=e))
    assert [s.energy for s in best.states] == [1.0, 3.0, 4.0] and best.worst == 4.0


def test_an_annealing_run_finds_a_known_optimum_reproducibly():
    """Energy: millimetres from the palm to a target point; nothing collides."""
    config = AnnealingConfig(steps=3000, best_list=5)
    space = SearchSpace.around(BOUNDS, 0.2, config)
    target = np.array([0.05, -0.03, 0.1])

    def energy(pose, spread):
        return 1000.0 * float(np.linalg.norm(pose[:3, 3] - target))

    def run(seed):
        return anneal(space, energy, lambda p, s: False, config, np.random.default_rng(seed), 0.1)

    result = run(0)
    counts = result.counts
    assert counts.steps == counts.energy_evaluations == 3000 and counts.failed_steps == 0
    assert 1 <= len(result.best) <= 5 and result.best[0].energy < 5.0  # within 5 mm
    energies = [s.energy for s in result.best]
    assert energies == sorted(energies)
    for a, b in itertools.combinations(result.best, 2):
        assert graspit_distance(a.pose, b.pose, 0.1) >= 0.2
    again = run(0)
    assert [s.energy for s in again.best] == energies
    # where every neighbour collides, every step fails and nothing is kept
    calls = iter(range(10**6))
    blocked = anneal(
        space,
        energy,
        lambda p, s: next(calls) > 0,  # only the start state is free
        AnnealingConfig(steps=5, attempts=3),
        np.random.default_rng(0),
        0.1,
    )
    assert blocked.best == [] and (blocked.counts.failed_steps, blocked.counts.steps) == (5, 0)
    assert blocked.counts.collision_checks == 1 + 5 * 3
    assert blocked.counts.energy_evaluations == 0
