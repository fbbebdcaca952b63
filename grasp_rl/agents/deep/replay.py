"""The replay buffer of the deep Q-learner: a ring of transitions in numpy arrays.

A transition is (features of s, action, reward, features of s', mask of s', terminal): the
mask of s' is the one the learner itself would apply there (the env's mask with the grasp of
a tried cell removed), so that the target maximises over the actions it could take.
Sampling draws from a numpy generator the learner owns, so a run is reproducible and a
checkpoint (`state_dict`: the filled rows as arrays) continues exactly.
"""

from __future__ import annotations

from typing import Any

import numpy as np


class ReplayBuffer:
    """`capacity` transitions of `n_features` features and `n_actions` actions."""

    def __init__(self, capacity: int, n_features: int, n_actions: int) -> None:
        if capacity < 1:
            raise ValueError(f"capacity must be >= 1, got {capacity}")
        self.capacity = capacity
        self.features = np.zeros((capacity, n_features), dtype=np.float32)
        self.actions = np.zeros(capacity, dtype=np.int64)
        self.rewards = np.zeros(capacity, dtype=np.float32)
        self.next_features = np.zeros((capacity, n_features), dtype=np.float32)
        self.next_masks = np.zeros((capacity, n_actions), dtype=bool)
        self.terminal = np.zeros(capacity, dtype=bool)
        self.size = 0
        self.position = 0
        """Row the next transition goes to."""

    def __len__(self) -> int:
        return self.size

    def push(
        self,
        features: np.ndarray,
        action: int,
        reward: float,
        next_features: np.ndarray,
        next_mask: np.ndarray,
        terminal: bool,
    ) -> None:
        i = self.position
        self.features[i] = features
        self.actions[i] = action
        self.rewards[i] = reward
        self.next_features[i] = next_features
        self.next_masks[i] = next_mask
        self.terminal[i] = terminal
        self.position = (i + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def sample(self, rng: np.random.Generator, n: int) -> dict[str, np.ndarray]:
        """`n` transitions drawn uniformly with replacement."""
        if self.size == 0:
            raise ValueError("the replay buffer is empty")
        rows = rng.integers(self.size, size=n)
        return {
            "features": self.features[rows],
            "actions": self.actions[rows],
            "rewards": self.rewards[rows],
            "next_features": self.next_features[rows],
            "next_masks": self.next_masks[rows],
            "terminal": self.terminal[rows],
        }

    @property
    def nbytes(self) -> int:
        return sum(
            a.nbytes
            for a in (
                self.features,
                self.actions,
                self.rewards,
                self.next_features,
                self.next_masks,
                self.terminal,
            )
        )

    def state_dict(self) -> dict[str, Any]:
        n = self.size
        return {
            "size": n,
            "position": self.position,
            "features": self.features[:n].copy(),
            "actions": self.actions[:n].copy(),
            "rewards": self.rewards[:n].copy(),
            "next_features": self.next_features[:n].copy(),
            "next_masks": self.next_masks[:n].copy(),
            "terminal": self.terminal[:n].copy(),
        }

    def load_state_dict(self, data: dict[str, Any]) -> None:
        n = int(data["size"])
        if n > self.capacity or np.shape(data["features"])[1:] != self.features.shape[1:]:
            raise ValueError("the saved replay buffer does not fit this one")
        self.size, self.position = n, int(data["position"])
        for name in ("features", "actions", "rewards", "next_features", "next_masks", "terminal"):
            getattr(self, name)[:n] = np.asarray(data[name])
