"""ε-greedy choice among the selectable actions of one state, reading the mask lazily.

A choice draws from the random stream the same way every time, whatever the mask: one
uniform draw for the ε test, then one uniform *key* per action. Exploring takes the
selectable action with the smallest key (uniform among the selectable ones); exploiting
takes the selectable action of largest value, ties going to the smallest key (uniform among
the tied ones). Both walk a fixed order of preference and stop at the first action the mask
allows, so a mask that works out its entries on demand (the env's `LazyMask`) is read only
as far as needed, and a run is the same deterministic function of the seed whether the
masks are read lazily or whole.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np


def draw(n_actions: int, epsilon: float, rng: np.random.Generator) -> tuple[bool, np.ndarray]:
    """(explore, keys (n_actions,)): one step's draws."""
    explore = bool(rng.random() < epsilon)
    return explore, rng.random(n_actions)


def greedy_order(values: np.ndarray, keys: np.ndarray) -> np.ndarray:
    """Actions by decreasing value, ties by increasing key."""
    return np.lexsort((keys, -values))


def explore_order(keys: np.ndarray) -> np.ndarray:
    """Actions by increasing key (a uniformly random order)."""
    return np.argsort(keys, kind="stable")


def first_allowed(order: np.ndarray, allowed: Callable[[int], bool]) -> int | None:
    """The first action of `order` that `allowed` accepts (None: none)."""
    for a in order:
        if allowed(int(a)):
            return int(a)
    return None


def greedy_index(values: np.ndarray) -> int:
    """Index of the largest of `values` (k,), k ≥ 1; ties go to the first (no randomness)."""
    return int(np.argmax(values))
