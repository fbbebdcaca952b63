"""The continuous-pose evaluator against the lattice one: the same sources, rewards, ε and
counters at the same poses, its checkpoint, and the grasps it records."""

from __future__ import annotations

import math

import numpy as np
import pytest

from grasp_rl.graspset import GraspSet
from grasp_rl.search.evaluation import GraspEvaluator
from grasp_rl.search.pose_evaluation import PoseCollector, PoseEvaluator, snap_spread

# The cylinder's side power grasp (docs/design.md), a pose in the object, one far away.
POWER = (-9, 0, 6, 0, 3, 0, 0)
INSIDE = (0, 0, 6, 0, 3, 0, 0)
AWAY = (-25, 0, 6, 0, 3, 0, 0)


def test_it_answers_as_the_lattice_evaluator_at_the_same_poses(cylinder, cylinder_grid):
    lattice, poses = GraspEvaluator(cylinder, cylinder_grid), PoseEvaluator(cylinder)
    for cell in (POWER, INSIDE, AWAY):
        pose, spread = cylinder_grid.pose(cell), cylinder_grid.spread(cell)
        a, b = lattice.evaluate(cell), poses.evaluate(pose, spread)
        assert (a.source, a.reward, a.epsilon, a.volume, a.n_contacts, a.terms) == (
            b.source, b.reward, b.epsilon, b.volume, b.n_contacts, b.terms,
        )  # fmt: skip
        assert poses.allowed(pose, spread, reachable_only=True) == lattice.allowed(
            cell, reachable_only=True
        )
    assert [lattice.evaluate(c).source for c in (POWER, INSIDE, AWAY)] == [
        "physics", "collision", "prescreen",
    ]  # fmt: skip
    assert lattice.evaluate(POWER).stable
    for name in ("physics_evaluations", "prescreen_answers", "collision_answers"):
        assert getattr(poses, name) == getattr(lattice, name) == 1, name
    # every evaluation has its own key, even at a pose seen before (nothing is cached)
    again = poses.evaluate(cylinder_grid.pose(POWER), 0.0)
    assert again.cell == (3,) and poses.physics_evaluations == 2 and len(poses.table) == 4


def test_its_checkpoint_and_the_grasps_it_records(cylinder, cylinder_grid):
    poses = PoseEvaluator(cylinder)
    collector = PoseCollector(poses.table, GraspSet.from_object(cylinder))
    for trial, cell in enumerate((AWAY, POWER), start=1):
        evaluation = poses.evaluate(cylinder_grid.pose(cell), cylinder_grid.spread(cell))
        assert collector.record(evaluation, episode=trial, trial=trial) == (cell == POWER)
    (grasp,) = collector.grasp_set.grasps
    assert np.array_equal(grasp.transform, cylinder_grid.pose(POWER)) and grasp.state is None
    assert grasp.trial == 2 and grasp.epsilon > 0

    restored = PoseEvaluator(cylinder)
    table = restored.table
    restored.load_state_dict(poses.state_dict())
    assert restored.table is table and len(table) == 2  # collectors keep their table
    assert np.array_equal(table.pose((1,)), cylinder_grid.pose(POWER)) and table.spread((1,)) == 0.0
    assert (restored.physics_evaluations, restored.prescreen_answers) == (1, 1)


def test_snap_spread_rounds_to_the_step_within_the_range():
    assert snap_spread(math.radians(90.9), 2.0) == pytest.approx(math.radians(90))
    assert snap_spread(math.radians(91.1), 2.0) == pytest.approx(math.radians(92))
    assert snap_spread(math.pi + 0.01, 2.0) == pytest.approx(math.pi)
    assert snap_spread(-0.01, 2.0) == 0.0
