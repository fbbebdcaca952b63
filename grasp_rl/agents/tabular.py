"""The monolithic learner as an `Agent`: one `TDLambdaAgent` over whole lattice cells.

The state is the env's lattice cell, ``info["cell"]`` (position, orientation, spread; the
``tried`` flag is implied, as a tried cell ends the episode), whatever the observation, the
mask is ``info["action_mask"]``. At truncation the last move is learned from with its bootstrap
(the episode was cut, not ended) and the episode is closed.

Remedies for large lattices (`TabularOptions`, all off by default, which is the plain
method exactly; docs/results_monolithic.md has the measurements and the best combination):

- **Step cost** (``move_reward`` ≤ 0): added to the reward of every move, as
  ``env.move_reward`` is (the same learning, kept with the learner's other settings): with
  a start at a found grasp, circling among the used-up cells around it at reward 0 would
  beat every negative value around, and the episodes there would end truncated.
- **Backstep punishment** (``backstep_reward`` ≤ 0, as the cascade's): a move into a cell
  the hand was already in during this episode gets that reward added, so circling among
  used-up cells is worth less than moving on.
- **Episode starts at found grasps** (``grasp_start_p``): with this probability an episode
  starts at a stable grasp found so far (uniform among them, by the agent's own generator)
  instead of an approach pose, as a cascade stage starts at the grasps of the one before:
  stable grasps lie in clusters, and the approach poses lie where the closing fingers only
  just reach the object. The run asks for the start through `episode_options`. With
  ``start_at_contacts``, until the first stable grasp is found the starts are the trials
  that touched with two contacts or more but had no force closure (reward −1 by the
  method's rule: near grasps), so that a search that has found nothing yet leaves the
  approach poses too; from then on only the stable grasps are.
- **Exploring starts** (``random_start_p``): with this probability (when no grasp start
  was drawn) an episode starts at a uniformly random allowed cell of the lattice, without
  replacement, which the run draws (`grasp_rl.training.agent_run.AgentRun`): the textbook
  remedy when the fixed starts do not reach the states that matter.
- **A prior for the grasp** (``grasp_initial_q``): the grasp's value in a cell seen for the
  first time, instead of the table's initial value (``agent.initial_q``). With
  ``initial_q`` > ``grasp_initial_q`` (optimistic moves) the greedy choice in a new cell is a
  move, so the hand goes on into cells not seen before and grasps where exploration (ε) or
  the values send it, instead of about one new cell in every action count, near the start.
  It stores the grasp's value when the cell enters the table (one entry more per cell).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from grasp_rl.agents.config import TDLambdaConfig
from grasp_rl.agents.protocol import CutoffEvent, TableStats
from grasp_rl.agents.td_lambda import EpisodeContext, TDLambdaAgent
from grasp_rl.core.checkpoint import restore_rng
from grasp_rl.core.errors import ConfigError


def cell_of(info: Mapping[str, Any]) -> tuple[int, ...]:
    """The lattice cell of a step of `grasp_rl.env.GraspSearchEnv` (its ``info["cell"]``)."""
    return tuple(int(v) for v in info["cell"])


@dataclass(frozen=True)
class TabularOptions:
    """Remedies of the monolithic learner on large lattices (see the module text); the
    defaults turn all of them off and give the plain method."""

    move_reward: float = 0.0
    """Added to the reward of every move (≤ 0; a step cost, as ``env.move_reward``)."""
    backstep_reward: float = 0.0
    """Added to the reward of a move into a cell already visited in the episode (≤ 0)."""
    grasp_start_p: float = 0.0
    """Probability in [0, 1] that an episode starts at a stable grasp found so far."""
    start_at_contacts: bool = False
    """Until a stable grasp is found, start at trials with two contacts or more instead."""
    random_start_p: float = 0.0
    """Probability in [0, 1] that an episode (not started at a grasp) starts at a random
    allowed cell (exploring starts)."""
    grasp_initial_q: float | None = None
    """The grasp's value in a cell entering the table (None: the table's initial value)."""

    def __post_init__(self) -> None:
        for name in ("move_reward", "backstep_reward"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value <= 0):
                raise ConfigError(f"{name} must be <= 0, got {value}")
        if not 0.0 <= self.grasp_start_p <= 1.0:
            raise ConfigError(f"grasp_start_p must lie in [0, 1], got {self.grasp_start_p}")
        if not 0.0 <= self.random_start_p <= 1.0:
            raise ConfigError(f"random_start_p must lie in [0, 1], got {self.random_start_p}")
        if self.grasp_initial_q is not None and not math.isfinite(self.grasp_initial_q):
            raise ConfigError(f"grasp_initial_q must be finite, got {self.grasp_initial_q}")


class TabularAgent:
    """TD(λ) with a dynamic Q-table and the value cutoff, keyed by the env's cell.

    n_actions: the env's action count; grasp_actions: the terminal action(s) the cutoff
    applies to; config, seed: as `TDLambdaAgent`; options: the remedies (`TabularOptions`).
    """

    def __init__(
        self,
        n_actions: int,
        grasp_actions: Iterable[int],
        config: TDLambdaConfig | None = None,
        *,
        seed: int | None = None,
        options: TabularOptions | None = None,
    ) -> None:
        self.learner = TDLambdaAgent(n_actions, grasp_actions, config, seed=seed)
        self.grasp_actions = sorted(self.learner.grasp_actions)
        self.options = options or TabularOptions()
        self.grasp_cells: list[tuple[int, ...]] = []
        """The stable grasps found, in the order found: the starts for ``grasp_start_p``."""
        self.contact_cells: list[tuple[int, ...]] = []
        """With ``start_at_contacts``: the trials that touched (≥ 2 contacts) without being
        stable, in the order found: the starts while no stable grasp is known."""
        self._grasp_known: set[tuple[int, ...]] = set()
        self._visited: set[tuple[int, ...]] = set()
        # Its own stream, so that the learner's choices are those of the plain method
        # until the first start elsewhere than at an approach pose.
        self._start_rng = np.random.Generator(
            np.random.PCG64(np.random.SeedSequence(seed).spawn(1)[0])
        )

    @property
    def table(self):  # the learner's QTable
        return self.learner.table

    # -- starts ------------------------------------------------------------------------
    def episode_options(
        self, random_cell: Callable[[], tuple[int, ...] | None] | None = None
    ) -> dict[str, Any] | None:
        """Options for the env's ``reset`` of the next episode: ``{"start_cell": grasp}``
        with probability ``grasp_start_p`` once a start is known, else ``{"start_cell":
        random_cell()}`` with probability ``random_start_p`` (`random_cell`: the run's draw
        of a random allowed cell, None when none is left), else None (an approach pose).
        Draws nothing while both probabilities are 0."""
        p, q = self.options.grasp_start_p, self.options.random_start_p
        starts = self.grasp_cells or self.contact_cells
        if p > 0.0 and starts and self._start_rng.random() < p:
            return {"start_cell": starts[int(self._start_rng.integers(len(starts)))]}
        if q > 0.0 and random_cell is not None and self._start_rng.random() < q:
            cell = random_cell()
            if cell is not None:
                return {"start_cell": cell}
        return None

    def _record(self, info: Mapping[str, Any]) -> None:
        evaluation = info.get("evaluation")
        if evaluation is None:
            return
        cell = tuple(int(v) for v in evaluation.cell)
        if cell in self._grasp_known:
            return
        if evaluation.stable:
            self._grasp_known.add(cell)
            self.grasp_cells.append(cell)
        elif self.options.start_at_contacts and evaluation.n_contacts >= 2:
            self._grasp_known.add(cell)
            self.contact_cells.append(cell)

    def _prior(self, cell: tuple[int, ...]) -> None:
        """Store the grasp prior of a cell that has not entered the table yet."""
        q = self.options.grasp_initial_q
        table = self.learner.table
        if q is None or cell in table:
            return
        for a in self.grasp_actions:
            table.touch(cell, a)
            table.set(cell, a, q)

    # -- the Agent protocol -------------------------------------------------------------
    def begin_episode(self, observation: np.ndarray, info: Mapping[str, Any]) -> int | None:
        cell = cell_of(info)
        self._visited = {cell}
        self._prior(cell)
        return self.learner.begin_episode(cell, info["action_mask"])

    def step(
        self,
        reward: float,
        observation: np.ndarray,
        info: Mapping[str, Any],
        terminated: bool,
        truncated: bool,
    ) -> int | None:
        if terminated:
            self._record(info)
            return self.learner.step(reward, None, None, True)
        cell = cell_of(info)
        reward += self.options.move_reward
        if self.options.backstep_reward and cell in self._visited:
            reward += self.options.backstep_reward
        self._visited.add(cell)
        self._prior(cell)
        action = self.learner.step(reward, cell, info["action_mask"], False)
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
        data = self.learner.state_dict()
        if self.options != TabularOptions():  # the plain method's checkpoint is unchanged
            data["tabular"] = {
                "options": asdict(self.options),
                "grasp_cells": np.array(self.grasp_cells, dtype=np.int64).reshape(-1, 7),
                "contact_cells": np.array(self.contact_cells, dtype=np.int64).reshape(-1, 7),
                "start_rng": self._start_rng.bit_generator.state,
            }
        return data

    def load_state_dict(self, data: dict[str, Any]) -> None:
        data = dict(data)
        extra = data.pop("tabular", None)
        self.learner.load_state_dict(data)
        self.grasp_cells, self.contact_cells = [], []
        if extra is not None:
            for name in ("grasp_cells", "contact_cells"):
                cells = np.asarray(extra[name], dtype=np.int64).reshape(-1, 7)
                setattr(self, name, [tuple(int(v) for v in c) for c in cells])
            self._start_rng = restore_rng(extra["start_rng"])
        self._grasp_known = {*self.grasp_cells, *self.contact_cells}
