"""The reward's minimums for a stable grasp (`RewardConfig.min_epsilon`, `min_fingers`): the
boundary, what a weak grasp is rewarded and whether it is collected, the rule off as the
paper's rule, and the settings through a config file."""

from __future__ import annotations

import math

import numpy as np
import pytest

from grasp_rl.core.configio import load_toml, save_toml
from grasp_rl.core.errors import ConfigError
from grasp_rl.graspset import GraspSet
from grasp_rl.gws import grasp_quality
from grasp_rl.search.evaluation import Evaluation, GraspCollector, GraspEvaluator, score_outcome
from grasp_rl.search.reward import (
    TERMS,
    RewardConfig,
    fingers_touching,
    grasp_reward,
    reward_from_quality,
)
from grasp_rl.training.config import TrainConfig
from grasp_rl.training.outcomes import outcome_of

AXES = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)
SPHERE = {"mu": 0.5, "center": np.zeros(3), "torque_scale": 1.0}
THREE_FINGERS = ("f1_distal", "f2_distal", "f3_distal", "f1_proximal", "f2_proximal", "palm")
# The cylinder's side power grasp (docs/design.md) on a one-spread lattice.
POWER = (-9, 0, 6, 0, 3, 0, 0)


def _eps() -> float:
    return grasp_quality(AXES, -AXES, **SPHERE).epsilon


def _evaluation(reward: float, info: dict) -> Evaluation:
    terms = {name: float(info[name]) for name in TERMS}
    return Evaluation((0,) * 7, "physics", reward, terms, info["epsilon"], info["volume"], 6)


def test_a_grasp_just_below_min_epsilon_is_weak_and_not_stable():
    eps = _eps()
    below = RewardConfig(min_epsilon=math.nextafter(eps, math.inf))
    reward, info = grasp_reward(AXES, -AXES, config=below, **SPHERE)
    assert reward == -1.0 and info["outcome"] == "weak" and info["no_closure"] == -1.0
    assert info["quality"] == 0.0 and info["force_closure"] and info["epsilon"] == eps
    evaluation = _evaluation(reward, info)
    assert not evaluation.stable
    assert outcome_of(evaluation) == "no_force_closure"


def test_a_grasp_at_or_just_above_min_epsilon_is_rewarded_epsilon():
    eps = _eps()
    for threshold in (eps, math.nextafter(eps, -math.inf)):
        reward, info = grasp_reward(
            AXES, -AXES, config=RewardConfig(min_epsilon=threshold), **SPHERE
        )
        assert info["outcome"] == "closure" and reward == eps and info["quality"] == eps
        evaluation = _evaluation(reward, info)
        assert evaluation.stable and outcome_of(evaluation) == "stable"


def test_the_default_needs_epsilon_0_015_and_no_fingers():
    default = RewardConfig()
    assert default.min_epsilon == 0.015 and default.min_fingers == 0
    points = AXES * 1.0
    # six axis contacts with a weak friction: epsilon = mu * sqrt(2/3)
    for mu, outcome in ((0.018, "weak"), (0.0185, "closure")):
        options = {**SPHERE, "mu": mu}
        eps = grasp_quality(points, -points, **options).epsilon
        assert (eps < 0.015) == (outcome == "weak")
        reward, info = grasp_reward(points, -points, **options)
        assert info["outcome"] == outcome and reward == (-1.0 if outcome == "weak" else eps)


def test_a_weak_grasp_takes_the_configured_no_closure_reward():
    config = RewardConfig(no_closure=-0.5, min_epsilon=1.0)
    reward, info = grasp_reward(AXES, -AXES, config=config, **SPHERE)
    assert reward == -0.5 and info["outcome"] == "weak"
    # without force closure the rule is unchanged: min_epsilon does not turn it into a miss
    reward, info = grasp_reward(AXES[:2], -AXES[:2], config=config, **SPHERE)
    assert reward == -0.5 and info["outcome"] == "no_closure"


def test_min_fingers_boundary():
    config = RewardConfig(min_fingers=3)
    two = ("f1_distal", "f1_proximal", "f2_distal", "palm", "palm", "f2_knuckle")
    reward, info = grasp_reward(AXES, -AXES, links=two, config=config, **SPHERE)
    assert reward == -1.0 and info["outcome"] == "weak" and info["n_fingers"] == 2
    reward, info = grasp_reward(AXES, -AXES, links=THREE_FINGERS, config=config, **SPHERE)
    assert reward == _eps() and info["outcome"] == "closure" and info["n_fingers"] == 3
    with pytest.raises(ValueError, match="min_fingers needs the links"):
        grasp_reward(AXES, -AXES, config=config, **SPHERE)
    # a miss or a collision does not need the links
    assert grasp_reward(AXES[:1], -AXES[:1], config=config, **SPHERE)[0] == -100.0


def test_fingers_touching_counts_fingers_not_links_nor_the_palm():
    assert fingers_touching([]) == 0
    assert fingers_touching(["palm", "palm"]) == 0
    assert fingers_touching(["f3_distal", "f3_proximal", "palm"]) == 1
    assert fingers_touching(THREE_FINGERS) == 3


def _old_rule(points: np.ndarray, normals: np.ndarray) -> float:
    """The paper's rule as it was before the minimums: -100 / -1 / epsilon."""
    quality = grasp_quality(points, normals, **SPHERE)
    if quality.n_contacts < 2:
        return -100.0
    return float(quality.epsilon) if quality.force_closure else -1.0


def test_the_rule_off_is_the_papers_rule_exactly():
    rng = np.random.default_rng(3)
    off = RewardConfig(min_epsilon=0.0, min_fingers=0)
    assert RewardConfig(min_epsilon=0.0, min_fingers=0) == off
    seen = set()
    for _ in range(60):
        n = int(rng.integers(0, 7))
        normals = rng.normal(size=(n, 3))
        normals /= np.linalg.norm(normals, axis=1, keepdims=True)
        points = -normals
        links = tuple(rng.choice(["palm", "f1_distal", "f2_proximal"], size=n))
        expected = _old_rule(points, -points)
        for config in (off,):
            reward, info = grasp_reward(points, -points, links=links, config=config, **SPHERE)
            assert reward == expected
            seen.add(info["outcome"])
            no_links, _ = grasp_reward(points, -points, config=config, **SPHERE)
            assert no_links == expected
    assert {"miss", "no_closure", "closure"} <= seen and "weak" not in seen


def test_reward_from_quality_with_the_rule_off_ignores_the_fingers():
    quality = grasp_quality(AXES, -AXES, **SPHERE)
    off = RewardConfig(min_epsilon=0.0, min_fingers=0)
    for n_fingers in (None, 0, 1, 3):
        reward, info = reward_from_quality(quality, n_contacts=6, n_fingers=n_fingers, config=off)
        assert reward == quality.epsilon and info["outcome"] == "closure"


def test_the_settings_go_through_a_config_file(tmp_path):
    config = TrainConfig(reward=RewardConfig(min_epsilon=0.02, min_fingers=2))
    save_toml(config, tmp_path / "config.toml")
    text = (tmp_path / "config.toml").read_text()
    assert "min_epsilon = 0.02" in text and "min_fingers = 2" in text
    assert load_toml(TrainConfig, tmp_path / "config.toml") == config
    (tmp_path / "part.toml").write_text("[reward]\nmin_epsilon = 0.015\n")
    part = load_toml(TrainConfig, tmp_path / "part.toml")
    assert part.reward == RewardConfig(min_epsilon=0.015)
    (tmp_path / "bad.toml").write_text("[reward]\nmin_fingers = 4\n")
    with pytest.raises(ConfigError, match="min_fingers"):
        load_toml(TrainConfig, tmp_path / "bad.toml")


@pytest.mark.parametrize(
    "kwargs",
    [
        {"min_epsilon": -0.01},
        {"min_epsilon": float("nan")},
        {"min_epsilon": True},
        {"min_fingers": -1},
        {"min_fingers": 4},
        {"min_fingers": 1.0},
    ],
)
def test_bad_minimums_raise(kwargs):
    with pytest.raises(ConfigError):
        RewardConfig(**kwargs)


def test_a_weak_physics_grasp_is_not_collected(cylinder, cylinder_grid):
    off = RewardConfig(min_epsilon=0.0)
    plain = GraspEvaluator(cylinder, cylinder_grid, reward_config=off).evaluate(POWER)
    assert plain.stable and plain.epsilon > 0  # the power grasp holds force closure
    outcome = plain.outcome
    fingers = fingers_touching(c.link for c in outcome.contacts)
    assert fingers >= 1
    strict = RewardConfig(min_epsilon=math.nextafter(plain.epsilon, math.inf))
    at = GraspEvaluator(
        cylinder, cylinder_grid, reward_config=RewardConfig(min_epsilon=plain.epsilon)
    )
    assert at.evaluate(POWER).reward == plain.reward == plain.epsilon
    weak = GraspEvaluator(cylinder, cylinder_grid, reward_config=strict).evaluate(POWER)
    assert weak.epsilon == plain.epsilon and weak.reward == -1.0 and not weak.stable
    collector = GraspCollector(cylinder_grid, GraspSet(name="cylinder"))
    assert not collector.record(weak, episode=0, trial=0) and len(collector) == 0
    assert collector.record(plain, episode=0, trial=0) and len(collector) == 1
    # the finger rule reads the executor's links
    _, info = score_outcome(outcome, cylinder, RewardConfig(min_epsilon=0.0, min_fingers=fingers))
    assert info["outcome"] == "closure" and info["n_fingers"] == fingers
    if fingers < 3:
        stricter = RewardConfig(min_epsilon=0.0, min_fingers=fingers + 1)
        _, info = score_outcome(outcome, cylinder, stricter)
        assert info["outcome"] == "weak"
