"""The monolithic learner as an `Agent`: one `TDLambdaAgent` over whole lattice cells.

The state is the env's lattice cell, ``info["cell"]`` (position, orientation, spread; the
``tried`` flag is implied, as a tried cell ends the episode), whatever the observation, the
mask is ``info["action_mask"]``. At truncation the last move is learned from with its bootstrap
(the episode was cut, not ended) and the episode is closed.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np

from grasp_rl.agents.config import TDLambdaConfig
from grasp_rl.agents.protocol import CutoffEvent, TableStats
from grasp_rl.agents.td_lambda import EpisodeContext, TDLambdaAgent


def cell_of(info: Mapping[str, Any]) -> tuple[int, ...]:
    """The lattice cell of a step of `grasp_rl.env.GraspSearchEnv` (its ``info["cell"]``)."""
    return tuple(int(v) for v in info["cell"])


class TabularAgent:
    """TD(λ) with a dynamic Q-table and the value cutoff, keyed by the env's cell.

    n_actions: the env's action count; grasp_actions: the terminal action(s) the cutoff
    applies to; config, seed: as `TDLambdaAgent`.
    """

    def __init__(
        self,
        n_actions: int,
        grasp_actions: Iterable[int],
        config: TDLambdaConfig | None = None,
        *,
        seed: int | None = None,
    ) -> None:
        self.learner = TDLambdaAgent(n_actions, grasp_actions, config, seed=seed)

    @property
    def table(self):  # the learner's QTable
        return self.learner.table

    # -- the Agent protocol -------------------------------------------------------------
    def begin_episode(self, observation: np.ndarray, info: Mapping[str, Any]) -> int | None:
        return self.learner.begin_episode(cell_of(info), info["action_mask"])

    def step(
        self,
        reward: float,
        observation: np.ndarray,
        info: Mapping[str, Any],
        terminated: bool,
        truncated: bool,
    ) -> int | None:
        if terminated:
            return self.learner.step(reward, None, None, True)
        action = self.learner.step(reward, cell_of(info), info["action_mask"], False)
        if truncated and action is not None:
            self.learner.end_episode()
            return None
        return action

    def end_episode(self) -> None:
        if self.learner.in_episode:
            self.learner.end_episode()

    def suspend_episode(self) -> EpisodeContext:
        """Set the episode aside at its grasp (see `CascadeAgent.suspend_episode`)."""
        return self.learner.detach_episode()

    def resume_episode(self, token: EpisodeContext) -> None:
        self.learner.attach_episode(token)

    @property
    def exploration(self) -> float:
        return self.learner.epsilon

    @property
    def last_cutoff(self) -> CutoffEvent | None:
        return self.learner.last_cutoff

    def tables(self) -> dict[str, TableStats]:
        t = self.learner.table
        return {"monolithic": TableStats(t.entries, t.n_states, t.nbytes)}

    def counters(self) -> dict[str, Any]:
        return {"cutoffs": self.learner.counters.cutoffs}

    def state_dict(self) -> dict[str, Any]:
        return self.learner.state_dict()

    def load_state_dict(self, data: dict[str, Any]) -> None:
        self.learner.load_state_dict(data)
