"""Automatic value cutoff (Baier-Löwenstein & Zhang, IROS 2007).

On the update of a grasp action (s, a) that received reward r::

    Q(s, a) ← Q(s, a) + α[r + γQ(s', a') − Q(s, a)]   if 0 ≤ Q(s, a) < r·β
    remove Q(s, a) from the table                      otherwise

with 0 ≤ β ≤ 1. The test uses Q(s, a) *before* the update. Since Q ≥ 0 is required and
r·β ≤ 0 for r ≤ 0, a grasp with a non-positive reward is removed at its first trial; a
grasp with r > 0 keeps learning until its value has reached β·r (it has been propagated
to the states that lead to it) and is removed at the next trial. A removed action is
never selectable again in that state, so the search moves on to new grasps.
"""

from __future__ import annotations

from dataclasses import dataclass

from grasp_rl.core.errors import ConfigError


@dataclass(frozen=True)
class ValueCutoff:
    """The cutoff rule with parameter β."""

    beta: float = 0.95
    """Fraction of the reward a grasp value must reach before the grasp counts as known."""

    def __post_init__(self) -> None:
        if not 0.0 <= self.beta <= 1.0:
            raise ConfigError(f"cutoff beta must lie in [0, 1], got {self.beta}")

    def keeps(self, q: float, reward: float) -> bool:
        """True when (s, a) with value `q` and reward `reward` is updated, False: removed."""
        return 0.0 <= q < reward * self.beta
