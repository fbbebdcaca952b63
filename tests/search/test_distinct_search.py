"""The search for distinct grasps only (``[env] distinct``): GraspIt!'s duplicate test against
a growing grasp set, the evaluators' ``duplicate`` answer, and runs that use it."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from conftest import grasp_rl
from scipy.spatial.transform import Rotation

from grasp_rl.graspset import Grasp, GraspItDuplicates, GraspSet, graspit_distinct
from grasp_rl.graspset.cluster import max_radius
from grasp_rl.objects import load_object
from grasp_rl.search.evaluation import GraspEvaluator, duplicate_rule
from grasp_rl.search.grid import GridConfig
from grasp_rl.search.pose_evaluation import PoseEvaluator
from grasp_rl.search.reward import RewardConfig
from grasp_rl.training.outcomes import outcome_of

POWER = (-9, 0, 6, 0, 3, 0, 0)
"""The cylinder's side power grasp (docs/design.md)."""


def _pose(position, rotvec=(0.0, 0.0, 0.0)) -> np.ndarray:
    t = np.eye(4)
    t[:3, :3] = Rotation.from_rotvec(rotvec).as_matrix()
    t[:3, 3] = position
    return t


def _grasp(transform: np.ndarray) -> Grasp:
    return Grasp(transform=transform, spread=0.0, joint_positions=np.zeros(8))


def _set(*transforms: np.ndarray) -> GraspSet:
    return GraspSet(name="test", grasps=[_grasp(t) for t in transforms])


@pytest.mark.parametrize(
    ("position", "angle", "duplicate"),
    [
        ((0.019, 0.0, 0.0), 0.0, True),  # |dt| / R = 0.19
        ((0.0, 0.0, 0.021), 0.0, False),  # 0.21
        ((0.0, 0.0, 0.0), 0.39 * math.pi, True),  # 0.5 angle / pi = 0.195
        ((0.0, 0.0, 0.0), 0.41 * math.pi, False),  # 0.205
        ((0.019, 0.0, 0.0), 0.41 * math.pi, False),  # the larger of the two decides
    ],
)
def test_graspit_rule_on_both_sides_of_0_2(position, angle, duplicate):
    base = _pose((0.3, -0.2, 0.1), (0.2, 0.4, -0.1))
    other = base @ _pose(position, (0.0, angle, 0.0))
    assert GraspItDuplicates(_set(base), max_radius=0.1).covers(other) is duplicate


def test_it_sees_grasps_added_later_and_a_set_swapped_in_its_holder():
    class Holder:
        grasp_set = _set()

    holder = Holder()
    rule = GraspItDuplicates(holder, max_radius=0.1)
    pose = _pose((0.0, 0.0, 0.0))
    assert not rule.covers(pose)
    holder.grasp_set.add(_grasp(_pose((0.005, 0.0, 0.0))))
    assert rule.covers(pose)
    holder.grasp_set = _set(_pose((0.5, 0.0, 0.0)))  # as a run does on resume
    assert not rule.covers(pose)
    with pytest.raises(ValueError, match="max_radius"):
        GraspItDuplicates(holder, max_radius=0.0)


def test_covering_greedily_keeps_what_graspit_distinct_keeps():
    # Two implementations of the rule: the greedy count, and a set grown with covers().
    rng = np.random.default_rng(3)
    poses = [
        _pose(rng.uniform(-0.04, 0.04, 3), Rotation.random(random_state=int(s)).as_rotvec() * 0.6)
        for s in rng.integers(0, 10**6, 300)
    ]
    kept = _set()
    rule = GraspItDuplicates(kept, max_radius=0.1)
    mine = []
    for i, pose in enumerate(poses):
        if not rule.covers(pose):
            kept.add(_grasp(pose))
            mine.append(i)
    expected = graspit_distinct(poses, 0.1).tolist()
    assert mine == expected
    assert 20 < len(mine) < 300  # both sides of the rule were exercised


def test_a_duplicate_cell_is_answered_without_physics_as_a_miss(cylinder, cylinder_grid):
    found = GraspSet.from_object(cylinder)
    config = RewardConfig(no_closure=-3.0)
    evaluator = GraspEvaluator(cylinder, cylinder_grid, reward_config=config)
    evaluator.duplicates = duplicate_rule(cylinder, found)
    first = evaluator.evaluate(POWER)
    assert first.source == "physics" and first.stable
    found.add(_grasp(cylinder_grid.pose(POWER)))
    step = cylinder_grid.config.position_step / max_radius(cylinder.mesh, cylinder.com)
    assert step < 0.2  # one lattice step along the palm's axis is the same grasp
    neighbour = (POWER[0], POWER[1], POWER[2] + 1, *POWER[3:])
    assert evaluator.allowed(neighbour, reachable_only=True)
    assert not evaluator.needs_physics(neighbour)
    answer = evaluator.evaluate(neighbour)
    assert answer.source == "duplicate" and not answer.stable
    assert answer.reward == -3.0 and answer.terms["no_closure"] == -3.0
    assert sum(answer.terms.values()) == answer.reward
    assert outcome_of(answer) == "duplicate"
    assert (evaluator.physics_evaluations, evaluator.duplicate_answers) == (1, 1)
    # Without the rule the same cell runs physics; the checkpoint keeps the answer.
    assert GraspEvaluator(cylinder, cylinder_grid).needs_physics(neighbour)
    again = GraspEvaluator(cylinder, cylinder_grid)
    again.load_state_dict(evaluator.state_dict())
    assert again.evaluate(neighbour).source == "duplicate"
    assert (again.physics_evaluations, again.duplicate_answers) == (1, 1)


def test_the_pose_evaluator_answers_duplicates_alike(cylinder, cylinder_grid):
    found = GraspSet.from_object(cylinder)
    evaluator = PoseEvaluator(cylinder, duplicates=duplicate_rule(cylinder, found))
    pose = cylinder_grid.pose(POWER)
    assert evaluator.evaluate(pose, 0.0).stable
    found.add(_grasp(pose))
    shifted = pose.copy()
    shifted[:3, 3] += 1e-3 * pose[:3, 2]
    answer = evaluator.evaluate(shifted, 0.0)
    assert answer.source == "duplicate"
    assert (evaluator.physics_evaluations, evaluator.duplicate_answers) == (1, 1)


@pytest.mark.parametrize("method", ["surface", "cascade"])
def test_a_distinct_run_keeps_only_graspit_distinct_grasps_also_resumed(tmp_path, method):
    from grasp_rl.graspset import load_h5

    out = tmp_path / "run"
    code, _, err = grasp_rl(
        "bench", "--object", "cylinder", "--method", method, "--budget", 80, "--distinct",
        "--out", out, "--quiet", "--no-rerun",
    )  # fmt: skip
    assert code == 0, err
    first = len(load_h5(out / "grasps.h5"))
    # Resumed, the test stands against the grasps saved before (the set is reloaded).
    code, _, err = grasp_rl(
        "train", "--resume", out, "--budget", 150, "--no-verify", "--quiet", "--no-rerun"
    )
    assert code == 0, err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["grasp_trials"] == 150
    grasps = load_h5(out / "grasps.h5")
    cylinder = load_object("cylinder")
    radius = max_radius(cylinder.mesh, cylinder.com)
    transforms = [g.transform for g in grasps]
    assert len(grasps) > first >= 2
    assert len(graspit_distinct(transforms, radius)) == len(grasps)  # no two the same grasp
    assert summary["graspit_distinct_grasps"] == len(grasps)
    outcomes = summary["trial_outcomes"]
    assert sum(v for k, v in outcomes.items() if k != "held") == summary["grasp_trials"]
    assert outcomes["duplicate"] == summary["duplicate_answers"] > 0
    assert "distinct = true" in (out / "config.toml").read_text()


def test_distinct_is_a_setting_of_the_run_not_of_a_resume(tmp_path):
    code, _, err = grasp_rl("train", "--resume", tmp_path, "--distinct")
    assert code == 2 and "drop --distinct" in err


def test_a_grasp_simulated_elsewhere_is_tested_again_when_it_returns(cylinder):
    # As `InFlightGrasps` does with workers: two neighbouring grasps sent off before either
    # result is in, then stored in order. The second has become a duplicate of the first.
    from grasp_rl.env.search_env import EnvConfig, GraspSearchEnv

    config = GridConfig(position_step=0.01, angle_step_deg=30.0, spread_levels_deg=(0.0,))
    env = GraspSearchEnv(cylinder, config=EnvConfig(distinct=True), grid_config=config)
    neighbour = (POWER[0], POWER[1], POWER[2] + 1, *POWER[3:])
    pending = []
    for cell in (POWER, neighbour):
        env.reset(options={"start_cell": cell})
        assert env.grasp_needs_physics()
        pending.append(env.begin_grasp())
    answers = []
    for grasp in pending:
        simulated = env.evaluator._physics(grasp.cell)
        assert simulated.stable
        answers.append(env.finish_grasp(grasp, simulated)[4])
    assert [a["evaluation"].source for a in answers] == ["physics", "duplicate"]
    assert [a["new_grasp"] for a in answers] == [True, False]
    assert len(env.grasp_set) == 1
    assert (env.evaluator.physics_evaluations, env.evaluator.duplicate_answers) == (2, 1)
