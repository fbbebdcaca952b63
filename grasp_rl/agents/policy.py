"""ε-greedy choice among the selectable actions of one state.

The random stream is used the same way on every call (one uniform draw for the ε test,
then one integer draw when there is more than one candidate), so a run is a deterministic
function of the generator's seed.
"""

from __future__ import annotations

import numpy as np


def epsilon_greedy_index(values: np.ndarray, epsilon: float, rng: np.random.Generator) -> int:
    """Index into `values` (k,), k ≥ 1: uniform with probability ε, else a greedy one.

    Ties among the greedy values are broken uniformly at random.
    """
    if rng.random() < epsilon:
        return int(rng.integers(values.size)) if values.size > 1 else 0
    best = np.flatnonzero(values == values.max())
    return int(best[rng.integers(best.size)]) if best.size > 1 else int(best[0])


def greedy_index(values: np.ndarray) -> int:
    """Index of the largest of `values` (k,), k ≥ 1; ties go to the first (no randomness)."""
    return int(np.argmax(values))
