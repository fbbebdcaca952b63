"""Hyperparameters of the deep Q-learner (``method = "dqn"``, the ``[dqn]`` config section).

Plain data, importable without torch, so that a config naming the method loads anywhere.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

from grasp_rl.agents.schedules import EpsilonSchedule
from grasp_rl.core.errors import ConfigError

RewardScale = Literal["symlog", "clip", "raw"]


@dataclass(frozen=True)
class DQNConfig:
    """Masked double DQN with a replay buffer and a target network (`grasp_rl.agents.deep`)."""

    hidden: tuple[int, ...] = (128, 128)
    """Widths of the hidden layers of the Q-network (ReLU), input: the cell's features."""
    learning_rate: float = 1e-3
    """Adam step size."""
    gamma: float = 0.9
    """Discount γ (as the tabular learners' default)."""
    epsilon: EpsilonSchedule = field(default_factory=lambda: EpsilonSchedule.linear(0.5, 0.05, 500))
    """Exploration rate per episode (ε-greedy among the allowed actions)."""
    batch_size: int = 64
    """Transitions per gradient step."""
    buffer_size: int = 20_000
    """Transitions the replay buffer keeps (the oldest go first)."""
    learn_start: int = 200
    """Transitions in the buffer before the first gradient step."""
    train_every: int = 1
    """Env steps between gradient steps."""
    target_every: int = 250
    """Gradient steps between copies of the online network into the target network."""
    double: bool = True
    """Double DQN: the online network picks the next action, the target network values it
    (False: the target network's own maximum, the original DQN)."""
    huber: float = 1.0
    """Huber loss threshold on the TD error (the DQN paper's error clipping)."""
    grad_clip: float = 10.0
    """Largest gradient norm per step (0: no clipping)."""
    reward_scale: RewardScale = "symlog"
    """How rewards are squashed for learning (the env's reward is unchanged): ``symlog``
    sign(r)·ln(1 + |r|) keeps their order but brings a miss (-100 → -4.6) near a grasp
    without force closure (-1 → -0.69) and a good grasp (ε ≈ 0.1 → 0.095), so one network
    can fit all three; ``clip`` clips into [-1, 1] as Atari DQN does (a miss then weighs like
    a grasp without force closure); ``raw`` learns the rewards as they are."""
    move_cost: float = 0.2
    """Subtracted from the reward of every move for learning. Moves are free in the env, so
    without it wandering until the episode is cut (value 0) beats any grasp that is not
    known to be good, and the greedy policy would never grasp on its own: with it, wandering
    for good is worth -move_cost/(1-γ) (-2 at the defaults, between a miss and a grasp
    without force closure after symlog), so the policy goes to the most promising cell
    within reach and grasps there (on the mug, 300 trials: 5 stable grasps at 0.2, 1 at
    0.05, scripts/experiments/compare_dqn.py for the comparison)."""
    threads: int = 1
    """torch CPU threads (a small network runs fastest on one; runs are one core each)."""
    init: str | None = None
    """Start from these weights (a weights file of `grasp-rl pretrain`, or a dqn run folder)
    instead of a random network; ``grasp-rl train --init``."""

    def __post_init__(self) -> None:
        if isinstance(self.epsilon, int | float):
            object.__setattr__(self, "epsilon", EpsilonSchedule.constant(float(self.epsilon)))
        if not self.hidden or any(int(w) < 1 for w in self.hidden):
            raise ConfigError(f"dqn.hidden must be widths >= 1, got {list(self.hidden)}")
        for name in ("learning_rate", "huber"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ConfigError(f"dqn.{name} must be > 0, got {value}")
        for name in ("grad_clip", "move_cost"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ConfigError(f"dqn.{name} must be >= 0, got {value}")
        if self.reward_scale not in ("symlog", "clip", "raw"):
            raise ConfigError(
                f"dqn.reward_scale must be symlog, clip or raw, got {self.reward_scale!r}"
            )
        if not 0.0 <= self.gamma <= 1.0:
            raise ConfigError(f"dqn.gamma must lie in [0, 1], got {self.gamma}")
        for name in ("batch_size", "buffer_size", "train_every", "target_every", "threads"):
            if getattr(self, name) < 1:
                raise ConfigError(f"dqn.{name} must be >= 1, got {getattr(self, name)}")
        if self.learn_start < 0:
            raise ConfigError(f"dqn.learn_start must be >= 0, got {self.learn_start}")
        if self.buffer_size < self.batch_size:
            raise ConfigError(
                f"dqn.buffer_size ({self.buffer_size}) must hold a batch ({self.batch_size})"
            )
