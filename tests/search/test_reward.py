"""The reward rule: each branch, the terms summing to the reward, configurable constants."""

from __future__ import annotations

import math

import numpy as np
import pytest

from grasp_rl.core.errors import ConfigError
from grasp_rl.gws import grasp_quality
from grasp_rl.search.reward import TERMS, RewardConfig, grasp_reward, reward_from_quality

AXES = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)
SPHERE = {"mu": 0.5, "center": np.zeros(3), "torque_scale": 1.0}
EPS_SPHERE = 0.5 * math.sqrt(2 / 3)  # six axis contacts on a sphere, 8 edges: exact
ANTIPODAL = AXES[:2]  # two hard contacts: no force closure


def assert_terms_sum(reward: float, info: dict) -> None:
    assert set(TERMS) <= info.keys()
    assert reward == pytest.approx(sum(info[name] for name in TERMS), abs=0)
    assert sum(info[name] != 0.0 for name in TERMS) <= 1


def test_force_closure_reward_is_epsilon():
    reward, info = grasp_reward(AXES, -AXES, **SPHERE)
    assert_terms_sum(reward, info)
    assert info["outcome"] == "closure" and info["force_closure"]
    assert reward == pytest.approx(EPS_SPHERE, rel=1e-9)
    assert info["quality"] == reward and info["epsilon"] == pytest.approx(EPS_SPHERE)
    assert info["volume"] > 0 and info["n_contacts"] == 6
    assert info["gws"].epsilon == info["epsilon"]


def test_no_closure_reward():
    reward, info = grasp_reward(ANTIPODAL, -ANTIPODAL, **SPHERE)
    assert_terms_sum(reward, info)
    assert reward == -1.0 and info["outcome"] == "no_closure" and info["no_closure"] == -1.0
    assert info["epsilon"] == 0.0 and not info["force_closure"]


@pytest.mark.parametrize("count", [0, 1])
def test_miss_reward(count):
    reward, info = grasp_reward(AXES[:count], -AXES[:count], **SPHERE)
    assert_terms_sum(reward, info)
    assert reward == -100.0 and info["outcome"] == "miss" and info["miss"] == -100.0
    assert info["n_contacts"] == count


def test_collision_reward_wins_over_contacts():
    reward, info = grasp_reward(AXES, -AXES, collision=True, **SPHERE)
    assert_terms_sum(reward, info)
    assert reward == -100.0 and info["outcome"] == "collision" and info["collision"] == -100.0
    assert info["gws"] is None and info["quality"] == 0.0


def test_configurable_constants():
    config = RewardConfig(miss=-7.0, no_closure=-0.5, collision=-3.0, epsilon_scale=10.0)
    cases = [
        ({"points": AXES, "normals": -AXES}, 10.0 * EPS_SPHERE, "closure"),
        ({"points": ANTIPODAL, "normals": -ANTIPODAL}, -0.5, "no_closure"),
        ({"points": AXES[:1], "normals": -AXES[:1]}, -7.0, "miss"),
        ({"points": AXES, "normals": -AXES, "collision": True}, -3.0, "collision"),
    ]
    for kwargs, expected, outcome in cases:
        reward, info = grasp_reward(**kwargs, config=config, **SPHERE)
        assert_terms_sum(reward, info)
        assert reward == pytest.approx(expected, rel=1e-9) and info["outcome"] == outcome


def test_min_contacts_sets_the_miss_threshold():
    config = RewardConfig(min_contacts=3)
    reward, info = grasp_reward(ANTIPODAL, -ANTIPODAL, config=config, **SPHERE)
    assert reward == -100.0 and info["outcome"] == "miss"


def test_gws_options_reach_the_quality():
    # A soft finger turns the antipodal pair into force closure.
    reward, info = grasp_reward(ANTIPODAL, -ANTIPODAL, soft_finger_radius=0.1, **SPHERE)
    assert info["outcome"] == "closure" and reward > 0
    l1, _ = grasp_reward(AXES[:4], -AXES[:4], num_edges=4, **SPHERE)
    linf, _ = grasp_reward(AXES[:4], -AXES[:4], num_edges=4, norm="Linf", **SPHERE)
    assert linf > l1 > 0


def test_reward_from_precomputed_quality_matches():
    quality = grasp_quality(AXES, -AXES, **SPHERE)
    direct, _ = grasp_reward(AXES, -AXES, **SPHERE)
    reward, info = reward_from_quality(quality, n_contacts=6)
    assert reward == direct and info["gws"] is quality
    with pytest.raises(ValueError, match="needs its GraspQuality"):
        reward_from_quality(None, n_contacts=3)


def test_bad_contacts_raise_even_for_collisions():
    with pytest.raises(ValueError, match="NaN"):
        grasp_reward(AXES * np.nan, -AXES, collision=True, **SPHERE)
    with pytest.raises(ValueError, match="torque_scale"):
        grasp_reward(AXES, -AXES, mu=0.5, center=np.zeros(3), torque_scale=0.0, collision=True)
    with pytest.raises(ValueError, match="norm"):
        grasp_reward(AXES, -AXES, norm="L2", collision=True, **SPHERE)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"miss": float("nan")},
        {"no_closure": float("inf")},
        {"collision": "-100"},
        {"epsilon_scale": 0.0},
        {"min_contacts": 0},
        {"min_contacts": 2.5},
    ],
)
def test_bad_config_raises(kwargs):
    with pytest.raises(ConfigError):
        RewardConfig(**kwargs)
