"""Hyperparameters of the tabular TD(λ) agent."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

from grasp_rl.agents.schedules import EpsilonSchedule
from grasp_rl.agents.traces import TraceKind
from grasp_rl.core.errors import ConfigError

Algorithm = Literal["sarsa", "watkins"]


@dataclass(frozen=True)
class TDLambdaConfig:
    """Everything that defines a `TDLambdaAgent`'s learning rule (see `td_lambda`)."""

    alpha: float = 0.1
    """Step size α, in (0, 1]."""
    gamma: float = 0.95
    """Discount γ, in [0, 1]."""
    lam: float = 0.8
    """Trace decay λ, in [0, 1]."""
    epsilon: EpsilonSchedule = field(default_factory=lambda: EpsilonSchedule.constant(0.1))
    """Exploration rate per episode; a float means a constant ε."""
    algorithm: Algorithm = "sarsa"
    """``sarsa``: on-policy SARSA(λ); ``watkins``: Watkins' Q(λ) (max target, traces cut
    after a non-greedy action)."""
    traces: TraceKind = "replacing"
    """``replacing`` (e ← 1 on a visit) or ``accumulating`` (e ← e + 1)."""
    cutoff: bool = True
    """Apply the automatic value cutoff to the grasp actions."""
    beta: float = 0.95
    """Cutoff parameter β in [0, 1]: a grasp is removed once Q ≥ β·r (or at once if r ≤ 0)."""
    initial_q: float = 0.0
    """Value of a (state, action) pair when it enters the table."""
    min_trace: float = 1e-6
    """Traces below this are dropped (bounds the cost of a step); 0 keeps all (exact)."""
    offline: bool = False
    """Accumulate the value increments of an episode and apply them when it ends (the
    offline backward view, equal to the offline λ-return with accumulating traces)."""

    def __post_init__(self) -> None:
        if isinstance(self.epsilon, int | float):
            object.__setattr__(self, "epsilon", EpsilonSchedule.constant(float(self.epsilon)))
        if not isinstance(self.epsilon, EpsilonSchedule):
            raise ConfigError(f"epsilon must be a number or an EpsilonSchedule: {self.epsilon!r}")
        if not 0.0 < self.alpha <= 1.0:
            raise ConfigError(f"alpha must lie in (0, 1], got {self.alpha}")
        if not 0.0 <= self.gamma <= 1.0:
            raise ConfigError(f"gamma must lie in [0, 1], got {self.gamma}")
        if not 0.0 <= self.lam <= 1.0:
            raise ConfigError(f"lam must lie in [0, 1], got {self.lam}")
        if self.algorithm not in ("sarsa", "watkins"):
            raise ConfigError(f"unknown algorithm {self.algorithm!r} (sarsa or watkins)")
        if self.traces not in ("replacing", "accumulating"):
            raise ConfigError(f"unknown trace kind {self.traces!r} (replacing or accumulating)")
        if not 0.0 <= self.beta <= 1.0:
            raise ConfigError(f"cutoff beta must lie in [0, 1], got {self.beta}")
        if not 0.0 <= self.min_trace < 1.0:
            raise ConfigError(f"min_trace must lie in [0, 1), got {self.min_trace}")

    def to_dict(self) -> dict[str, Any]:
        return {
            "alpha": self.alpha,
            "gamma": self.gamma,
            "lam": self.lam,
            "epsilon": self.epsilon.to_dict(),
            "algorithm": self.algorithm,
            "traces": self.traces,
            "cutoff": self.cutoff,
            "beta": self.beta,
            "initial_q": self.initial_q,
            "min_trace": self.min_trace,
            "offline": self.offline,
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TDLambdaConfig:
        fields = dict(data)
        fields["epsilon"] = EpsilonSchedule.from_dict(fields["epsilon"])
        return cls(**fields)
