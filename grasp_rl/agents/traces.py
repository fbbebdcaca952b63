"""Eligibility traces e(s, a) over the (state, action) pairs visited in an episode.

Only non-zero traces are stored (a dict, in the order pairs were first marked), so the
cost of a TD(λ) step is proportional to the number of recently visited pairs, not to the
table. Marking a pair:

- replacing traces: e(s, a) ← 1;
- accumulating traces: e(s, a) ← e(s, a) + 1.

After each step all traces decay, e ← γλ·e, and traces below `min_trace` are dropped
(0 keeps every non-zero trace, which is exact TD(λ)).
"""

from __future__ import annotations

from collections.abc import Hashable, ItemsView
from typing import Any, Literal

from grasp_rl.agents.serialize import decode_pairs, encode_pairs
from grasp_rl.core.errors import ConfigError

TraceKind = Literal["replacing", "accumulating"]
Pair = tuple[Hashable, int]


class EligibilityTraces:
    """Sparse eligibility traces."""

    def __init__(self, kind: TraceKind = "replacing", min_trace: float = 0.0) -> None:
        if kind not in ("replacing", "accumulating"):
            raise ConfigError(f"unknown trace kind {kind!r} (replacing or accumulating)")
        if not 0.0 <= min_trace < 1.0:
            raise ConfigError(f"min_trace must lie in [0, 1), got {min_trace}")
        self.kind: TraceKind = kind
        self.min_trace = float(min_trace)
        self._e: dict[Pair, float] = {}

    def __len__(self) -> int:
        return len(self._e)

    def __contains__(self, pair: Pair) -> bool:
        return pair in self._e

    def get(self, state: Hashable, action: int) -> float:
        return self._e.get((state, int(action)), 0.0)

    def items(self) -> ItemsView[Pair, float]:
        return self._e.items()

    def as_dict(self) -> dict[Pair, float]:
        """A copy, for inspection."""
        return dict(self._e)

    def mark(self, state: Hashable, action: int) -> None:
        """Record a visit of (state, action)."""
        pair = (state, int(action))
        if self.kind == "replacing":
            self._e[pair] = 1.0
        else:
            self._e[pair] = self._e.get(pair, 0.0) + 1.0

    def decay(self, factor: float) -> None:
        """e ← factor·e for every pair; drop those below `min_trace` (and zeros)."""
        floor = self.min_trace
        self._e = {p: v * factor for p, v in self._e.items() if v * factor > floor}

    def drop(self, state: Hashable, action: int) -> None:
        """Forget the trace of one pair (its value was removed)."""
        self._e.pop((state, int(action)), None)

    def clear(self) -> None:
        self._e.clear()

    # -- checkpoints --------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "min_trace": self.min_trace, **encode_pairs(self._e)}

    @classmethod
    def from_state_dict(cls, data: dict[str, Any]) -> EligibilityTraces:
        traces = cls(data["kind"], float(data["min_trace"]))
        traces._e = decode_pairs(data)
        return traces
