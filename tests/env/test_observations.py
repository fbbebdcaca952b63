"""The env's two observations: the cell as ``MultiDiscrete`` from 0, and the cell's features as
a ``Box``; both pass Gymnasium's checker, and the agents read the cell from ``info``."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium import spaces
from gymnasium.utils.env_checker import check_env

from grasp_rl.env import EnvConfig, GraspSearchEnv
from grasp_rl.objects import load_object
from grasp_rl.search.grid import GRASP


@pytest.fixture(scope="module")
def box():
    return load_object("box")


@pytest.mark.parametrize("observation", ["cell", "features"])
def test_both_observations_pass_check_env(box, observation):
    env = GraspSearchEnv(box, config=EnvConfig(max_steps=5, observation=observation))
    check_env(env, skip_render_check=True)


def walk(env: GraspSearchEnv, seed: int, steps: int = 8):
    """(observation, info) along a random walk of allowed moves (fewer than the env's
    max_steps), then the grasp."""
    rng = np.random.default_rng(seed)
    obs, info = env.reset(seed=seed)
    yield obs, info
    for _ in range(steps):
        moves = [i for i in np.flatnonzero(info["action_mask"]) if env.actions[i] != GRASP]
        if not moves:
            break
        obs, _, _, truncated, info = env.step(int(rng.choice(moves)))
        assert not truncated
        yield obs, info
    obs, *_, info = env.step(env.grasp_action)
    yield obs, info


def test_the_cell_observation_starts_at_zero_and_maps_back_to_the_cell(box):
    env = GraspSearchEnv(box, config=EnvConfig(max_steps=12))
    space = env.observation_space
    assert isinstance(space, spaces.MultiDiscrete)
    assert np.all(space.start == 0) and space.nvec[-1] == 2
    for seed in range(3):
        for obs, info in walk(env, seed):
            assert space.contains(obs) and obs.min() >= 0
            assert env.cell_of(obs) == info["cell"] == env.cell
            # one-hot encoding from 0, as RL libraries do it, has every index in range
            for value, n in zip(obs, space.nvec, strict=True):
                assert np.eye(n)[value].sum() == 1
    assert obs[-1] == 1  # tried, after the grasp


def test_the_features_observation_is_the_cells_features(box):
    env = GraspSearchEnv(box, config=EnvConfig(max_steps=12, observation="features"))
    space = env.observation_space
    assert isinstance(space, spaces.Box) and space.dtype == np.float32
    assert space.shape == (len(env.feature_names),) and np.all(np.isfinite(space.low))
    tried = env.feature_names.index("tried")
    for seed in range(3):
        for obs, info in walk(env, seed):
            assert space.contains(obs)
            assert np.array_equal(obs, env.features(info["cell"], tried=env.tried))
    assert obs[tried] == 1.0
    with pytest.raises(ValueError):
        env.cell_of(obs)


def test_the_learners_see_the_same_cells_whatever_the_observation(box):
    """The tabular agent keys its table by ``info["cell"]``: the same seed gives the same
    table with either observation."""
    from grasp_rl.agents.tabular import TabularAgent
    from grasp_rl.training.loop import agent_episode

    tables = []
    for observation in ("cell", "features"):
        env = GraspSearchEnv(box, config=EnvConfig(max_steps=8, observation=observation))
        agent = TabularAgent(env.action_space.n, {env.grasp_action}, seed=0)
        paths = [agent_episode(env, agent, seed=0 if i == 0 else None).path for i in range(6)]
        tables.append((sorted(agent.table.states()), paths))
    assert tables[0] == tables[1]
    assert all(isinstance(c, tuple) and len(c) == 7 for c in tables[0][0])


def test_an_unknown_observation_is_refused():
    from grasp_rl.core.errors import ConfigError

    with pytest.raises(ConfigError, match="env.observation"):
        EnvConfig(observation="pixels")  # type: ignore[arg-type]
