"""Exploration rate ε as a function of the episode index (0 for the first episode)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

from grasp_rl.core.errors import ConfigError

ScheduleKind = Literal["constant", "linear", "exponential"]


@dataclass(frozen=True)
class EpsilonSchedule:
    """ε per episode k (k = 0, 1, ...).

    - ``constant``: ε_k = start.
    - ``linear``: ε_k = start + (end − start)·min(k / episodes, 1).
    - ``exponential``: ε_k = max(end, start·rate^k)  (for start ≥ end, 0 < rate ≤ 1).

    Build one with `constant`, `linear` or `exponential`.
    """

    kind: ScheduleKind = "constant"
    """Which of the three rules."""
    start: float = 0.1
    """ε of the first episode."""
    end: float = 0.1
    """ε that the decaying rules approach (linear: reach after `episodes`; exponential: floor)."""
    episodes: int = 0
    """Linear: episodes from `start` to `end`."""
    rate: float = 1.0
    """Exponential: factor per episode."""

    def __post_init__(self) -> None:
        if self.kind not in ("constant", "linear", "exponential"):
            raise ConfigError(f"unknown epsilon schedule {self.kind!r}")
        for name in ("start", "end"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ConfigError(f"epsilon {name} must lie in [0, 1], got {value}")
        if self.kind == "linear" and self.episodes < 1:
            raise ConfigError(f"a linear epsilon schedule needs episodes >= 1, got {self.episodes}")
        if self.kind == "exponential" and not 0.0 < self.rate <= 1.0:
            raise ConfigError(f"epsilon decay rate must lie in (0, 1], got {self.rate}")

    @classmethod
    def constant(cls, epsilon: float) -> EpsilonSchedule:
        return cls("constant", epsilon, epsilon)

    @classmethod
    def linear(cls, start: float, end: float, episodes: int) -> EpsilonSchedule:
        return cls("linear", start, end, episodes=episodes)

    @classmethod
    def exponential(cls, start: float, end: float, rate: float) -> EpsilonSchedule:
        return cls("exponential", start, end, rate=rate)

    def __call__(self, episode: int) -> float:
        if episode < 0:
            raise ValueError(f"episode index must be >= 0, got {episode}")
        if self.kind == "constant":
            return self.start
        if self.kind == "linear":
            if episode >= self.episodes:
                return self.end
            return self.start + (self.end - self.start) * episode / self.episodes
        return max(self.end, self.start * self.rate**episode)

    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "start": self.start,
            "end": self.end,
            "episodes": self.episodes,
            "rate": self.rate,
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> EpsilonSchedule:
        return cls(
            data["kind"],
            float(data["start"]),
            float(data["end"]),
            int(data["episodes"]),
            float(data["rate"]),
        )
