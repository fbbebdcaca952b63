"""The grasp search env: Gymnasium API, masks, counters, caching, start poses, prescreen."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from grasp_rl.env import EnvConfig, GraspSearchEnv
from grasp_rl.search.evaluation import GraspEvaluator
from grasp_rl.search.grid import GRASP, Grid, GridConfig


@pytest.fixture(scope="module")
def env(cylinder):
    return GraspSearchEnv(cylinder, config=EnvConfig(max_steps=10))


def test_check_env_passes(cylinder):
    check_env(GraspSearchEnv(cylinder, config=EnvConfig(max_steps=5)), skip_render_check=True)


def test_registered_env_makes_the_builtin():
    env = gym.make("grasp_rl/GraspSearch-v0", obj="cylinder", config=EnvConfig(max_steps=3))
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    assert info["action_mask"].dtype == np.int8
    env.close()


def test_masks_allow_exactly_the_reachable_free_moves(env):
    rng = np.random.default_rng(0)
    checked = 0
    for _ in range(40):
        _, info = env.reset(seed=int(rng.integers(1 << 30)))
        cell = env.cell
        assert env.evaluator.reaches(cell)
        mask = env.action_masks()
        assert np.array_equal(mask, info["action_mask"])
        for index, action in enumerate(env.actions):
            if action == GRASP:
                assert mask[index] == 1
                continue
            target = env.grid.move(cell, action)
            expected = target is not None and env.evaluator.reaches(target)
            # an independent check of the same rule: the collision checker and the sweep
            if target is not None:
                pose, spread = env.grid.pose(target), env.grid.spread(target)
                free = not env.evaluator.checker.collides(pose, spread)
                sweep = env.evaluator.checker.closing_sweep_hits(pose, spread)
                assert expected == (free and sweep)
            assert mask[index] == expected
            checked += 1
    assert checked > 100


def test_masked_moves_do_nothing_and_allowed_moves_move(env):
    env.reset(seed=3)
    mask = env.action_masks()
    blocked = [i for i, a in enumerate(env.actions) if a != GRASP and not mask[i]]
    allowed = [i for i, a in enumerate(env.actions) if a != GRASP and mask[i]]
    assert blocked and allowed
    before = env.cell
    obs, reward, terminated, truncated, info = env.step(blocked[0])
    assert info["invalid_action"] and env.cell == before and reward == 0.0
    obs, *_ = env.step(allowed[0])
    assert env.cell == env.grid.move(before, env.actions[allowed[0]])
    assert env.cell_of(obs) == env.cell and obs[7] == 0


def test_grasp_trials_and_physics_evaluations_are_counted_apart(cylinder):
    env = GraspSearchEnv(cylinder)
    env.reset(seed=1)
    start = env.cell
    rewards = []
    for _ in range(3):
        env.reset(options={"start_cell": start})
        obs, reward, terminated, truncated, info = env.step(env.grasp_action)
        assert terminated and not truncated and obs[7] == 1
        assert reward == pytest.approx(sum(info["reward_terms"].values()))
        rewards.append(reward)
    assert env.grasp_trials == 3
    assert env.evaluator.physics_evaluations == 1  # the same cell is simulated once
    assert len(set(rewards)) == 1
    with pytest.raises(RuntimeError):
        env.step(0)


def test_episode_is_truncated_after_max_steps(cylinder):
    env = GraspSearchEnv(cylinder, config=EnvConfig(max_steps=4))
    env.reset(seed=0)
    move = next(i for i, a in enumerate(env.actions) if a != GRASP)
    flags = [env.step(move)[3] for _ in range(4)]
    assert flags == [False, False, False, True]


def test_start_poses_face_the_object(env):
    for direction in env.config.approach_directions:
        for cell in env.start_cells(direction):
            axis = env.grid.rotation(cell)[:, 2]
            to_object = env.bounds.mean(axis=0) - env.grid.pose(cell)[:3, 3]
            assert axis @ to_object > 0  # the palm looks at the object


def test_stable_grasps_are_kept_once_per_cell(cylinder):
    env = GraspSearchEnv(cylinder)
    found = None
    for direction in env.config.approach_directions:
        for cell in env.start_cells(direction):
            evaluation = env.evaluator.evaluate(cell)
            if evaluation.stable:
                found = cell
                break
        if found:
            break
    assert found is not None, "the cylinder has a stable grasp at some start pose"
    for _ in range(2):
        env.reset(options={"start_cell": found})
        _, reward, *_, info = env.step(env.grasp_action)
    assert env.distinct_grasps == 1 and len(env.grasp_set) == 1
    grasp = env.grasp_set[0]
    assert grasp.state == found and grasp.epsilon == pytest.approx(reward) and grasp.epsilon > 0
    assert np.allclose(grasp.transform, env.grid.pose(found))
    assert grasp.episode == 1 and grasp.trial == 1


def test_prescreened_misses_are_misses_in_physics(cylinder):
    grid = Grid.around(GridConfig(), np.asarray(cylinder.mesh.bounds))
    screened = GraspEvaluator(cylinder, grid)
    physical = GraspEvaluator(cylinder, grid, prescreen=False)
    rng = np.random.default_rng(5)
    cells = list(grid.cells())
    compared = 0
    for index in rng.permutation(len(cells)):
        cell = cells[index]
        if screened.collides(cell):
            continue
        fast = screened.evaluate(cell)
        if fast.source != "prescreen":
            continue
        slow = physical.evaluate(cell)
        assert slow.source == "physics" and slow.n_contacts == 0
        assert slow.reward == fast.reward
        compared += 1
        if compared == 25:
            break
    assert compared == 25 and physical.physics_evaluations == 25


def test_bad_env_configs_are_refused():
    from grasp_rl.core.errors import ConfigError

    for kwargs in (
        {"actions": ("+x", "-x")},
        {"actions": ("+x", "fly", "grasp")},
        {"approach_directions": ("below",)},
        {"max_steps": 0},
    ):
        with pytest.raises(ConfigError):
            EnvConfig(**kwargs)
