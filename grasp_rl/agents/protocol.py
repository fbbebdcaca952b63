"""What the training loop needs of a search agent: the `Agent` protocol.

An agent acts on what the Gymnasium env gives it, the observation and ``info`` (whose
``action_mask`` says which actions are allowed), one episode at a time:

    action = agent.begin_episode(obs, info)          # None: nothing to do this episode
    while action is not None:
        obs, reward, terminated, truncated, info = env.step(action)
        action = agent.step(reward, obs, info, terminated, truncated)

`step` learns from the outcome of the last action and returns the next one, or None when the
episode is over for the agent (after the grasp, at truncation, or at a dead end); the agent
closes its own episode then. `end_episode` is for a loop that abandons an episode early.

Optional: ``episode_series() -> dict[str, float]``, the agent's own figures of the episode
just played (e.g. a deep learner's loss), which the run's Rerun log records as series.

Checkpoints: `state_dict` returns plain data (dicts, lists, scalars, numpy arrays: see
`grasp_rl.core.checkpoint`), and `load_state_dict` into an agent built the same way continues
exactly where the saved one stood.
"""

from __future__ import annotations

from collections.abc import Hashable, Mapping
from typing import Any, NamedTuple, Protocol, runtime_checkable

import numpy as np


class CutoffEvent(NamedTuple):
    """A (state, action) pair the automatic value cutoff removed, with what removed it."""

    state: Hashable
    action: int
    reward: float
    q: float
    """Q(s, a) just before the removal."""


class TableStats(NamedTuple):
    """Size of one learner's value table."""

    entries: int
    """(state, action) values held."""
    states: int
    bytes: int
    """Estimated memory of the table."""


@runtime_checkable
class Agent(Protocol):
    """A search agent driven by `grasp_rl.training.loop` (see the module docstring)."""

    def begin_episode(self, observation: np.ndarray, info: Mapping[str, Any]) -> int | None:
        """Start an episode; the first action, or None when nothing is selectable."""
        ...

    def step(
        self,
        reward: float,
        observation: np.ndarray,
        info: Mapping[str, Any],
        terminated: bool,
        truncated: bool,
    ) -> int | None:
        """Learn from the last action's outcome; the next action, or None (episode over)."""
        ...

    def end_episode(self) -> None:
        """Close an episode the loop abandons (safe to call when none is running)."""
        ...

    @property
    def exploration(self) -> float:
        """The exploration rate of the current (or last) episode, e.g. the policy's ε."""
        ...

    @property
    def last_cutoff(self) -> CutoffEvent | None:
        """The grasp action the value cutoff removed in the last step (None: none, or an
        agent without a cutoff)."""
        ...

    def tables(self) -> dict[str, TableStats]:
        """Table sizes per learner (empty for an agent without tables)."""
        ...

    def counters(self) -> dict[str, Any]:
        """The agent's own figures for the run summary (plain data)."""
        ...

    def state_dict(self) -> dict[str, Any]: ...

    def load_state_dict(self, data: dict[str, Any]) -> None: ...
