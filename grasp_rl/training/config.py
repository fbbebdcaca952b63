"""The full configuration of a training or benchmark run (written to ``DIR/config.toml``)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

from grasp_rl.agents import EpsilonSchedule, TDLambdaConfig
from grasp_rl.env import EnvConfig
from grasp_rl.errors import ConfigError
from grasp_rl.grid import GridConfig
from grasp_rl.reward import RewardConfig

Method = Literal["td-lambda", "brute-force"]
METHODS: tuple[str, ...] = ("td-lambda", "brute-force")


@dataclass(frozen=True)
class ObjectConfig:
    """Which object, and how to load it (grasp_rl.objects.load_object)."""

    name: str = "mug"
    """A built-in name (``grasp-rl objects``) or the path of a mesh file."""
    scale: float = 1.0
    """Scale of a mesh file (e.g. 0.001 for millimetres)."""
    mass: float | None = None
    """Mass in kg; default: the built-in's mass, or from the density."""
    density: float | None = None
    """Density in kg/m^3 (instead of mass)."""


def default_agent() -> TDLambdaConfig:
    """Hyperparameters that find grasps on the built-ins within the default budget."""
    return TDLambdaConfig(
        alpha=0.5,
        gamma=0.9,
        lam=0.8,
        epsilon=EpsilonSchedule.linear(0.3, 0.05, 1000),
    )


@dataclass(frozen=True)
class TrainConfig:
    """Everything a run depends on; the same config and seed give the same run."""

    object: ObjectConfig = field(default_factory=ObjectConfig)
    grid: GridConfig = field(default_factory=GridConfig)
    env: EnvConfig = field(default_factory=EnvConfig)
    agent: TDLambdaConfig = field(default_factory=default_agent)
    reward: RewardConfig = field(default_factory=RewardConfig)
    method: Method = "td-lambda"
    """Search method: ``td-lambda`` (the agent) or ``brute-force`` (every cell in order)."""
    episodes: int = 1500
    """Episodes to train (td-lambda)."""
    budget: int | None = None
    """Stop after this many grasp trials (None: no limit; brute force: every cell)."""
    seed: int = 0
    """Seeds the agent's choices and the env's start poses."""
    checkpoint_every: int = 250
    """Episodes between checkpoints (and on finish or Ctrl-C)."""

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ConfigError(f"unknown method {self.method!r}; known: {', '.join(METHODS)}")
        if self.episodes < 1:
            raise ConfigError(f"episodes must be >= 1, got {self.episodes}")
        if self.budget is not None and self.budget < 1:
            raise ConfigError(f"budget must be >= 1 grasp trial, got {self.budget}")
        if self.checkpoint_every < 1:
            raise ConfigError(f"checkpoint_every must be >= 1, got {self.checkpoint_every}")
        if self.seed < 0:
            raise ConfigError(f"seed must be >= 0, got {self.seed}")
        obj = self.object
        for name in ("scale", "mass", "density"):
            value = getattr(obj, name)
            if value is not None and not (math.isfinite(value) and value > 0):
                raise ConfigError(f"object.{name} must be > 0, got {value}")
