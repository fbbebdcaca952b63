"""Tabular TD(λ) control over a dynamic Q-table, with the automatic value cutoff.

One step, for the transition (s, a) → r, s' with the next action a' chosen ε-greedily
among the selectable actions of s' (offered by the mask, not removed)::

    target = r                              if s' is terminal or has no selectable action
           = r + γ·Q(s', a')                SARSA(λ)
           = r + γ·max_b Q(s', b)           Watkins' Q(λ)
    δ      = target − Q(s, a)               (values before this step's update)
    e(s, a) ← 1  (replacing)  or  e(s, a) + 1  (accumulating)
    Q(x, b) ← Q(x, b) + α·δ·e(x, b)         for every traced pair (x, b)
    e ← γλ·e                                SARSA; Watkins: also, but e ← 0 if a' is not
                                            greedy (Q(s', a') < max_b Q(s', b))

Automatic value cutoff (`grasp_rl.agents.cutoff`), for a grasp action a: before the update,
if not 0 ≤ Q(s, a) < β·r the pair (s, a) is removed from the table for good and gets no
trace; δ = target − Q(s, a) is still computed from its last value and propagated along
the traces to the earlier pairs (the moves that led to the grasp learn from the reward
that was observed). Otherwise (s, a) is updated like any pair. So with Q = 0 at entry a
grasp with r > 0 is updated while Q < β·r and removed at the trial after; one with r ≤ 0
is removed at its first trial. The removal happens before a' is chosen, so a' is never the
removed action.

Offline mode (`TDLambdaConfig.offline`): the increments α·δ·e are summed per pair and
applied when the episode ends; values (and so δ and the policy) stay those of the
episode's start. Removals are immediate.

Episodes: `begin_episode(s, mask)` returns the first action; `step(r, s', mask', terminal)`
learns from the transition and returns the next action, or None when the episode is over
for the agent: `terminal` was true, or s' has no selectable action (a dead end:
`dead_end` is then true and s' was valued 0, as a terminal state). After a truncated
episode call `end_episode()` (or just `begin_episode` again). A mask is an array or a lazy
mask (indexable, with a length: the env's `LazyMask`), read in order of preference only as
far as the choice needs (`grasp_rl.agents.policy`); an action enters the table when it is
first taken (`QTable.touch`). `greedy_action` is a query
for evaluation: it changes nothing, breaks ties toward the lowest action and raises
`NoActionAvailable` when nothing is selectable.
"""

from __future__ import annotations

from collections.abc import Hashable, Iterable
from dataclasses import asdict, dataclass, replace
from typing import Any

import numpy as np
import numpy.typing as npt

from grasp_rl.agents.config import TDLambdaConfig
from grasp_rl.agents.cutoff import ValueCutoff
from grasp_rl.agents.exceptions import NoActionAvailable
from grasp_rl.agents.policy import draw, explore_order, first_allowed, greedy_index, greedy_order
from grasp_rl.agents.protocol import CutoffEvent
from grasp_rl.agents.qtable import QTable
from grasp_rl.agents.serialize import decode_keys, decode_pairs, encode_keys, encode_pairs
from grasp_rl.agents.traces import EligibilityTraces
from grasp_rl.core.checkpoint import restore_rng


@dataclass(frozen=True)
class EpisodeContext:
    """An episode set aside (`TDLambdaAgent.detach_episode`)."""

    traces: EligibilityTraces
    state: Hashable | None
    action: int | None
    pending: dict[tuple[Hashable, int], float]
    epsilon: float
    dead_end: bool


@dataclass
class AgentCounters:
    """What the agent has done so far."""

    episodes: int = 0
    """Episodes begun."""
    steps: int = 0
    """Transitions learned from (`step` calls)."""
    updates: int = 0
    """Value increments applied to (state, action) pairs."""
    nongreedy: int = 0
    """Actions taken from the ε-branch or forced (Watkins: those that were not greedy)."""
    cutoffs: int = 0
    """Grasp pairs removed by the value cutoff."""
    cutoffs_positive: int = 0
    """Of those, removed with a reward > 0 (the grasp's value had reached β·r)."""
    dead_ends: int = 0
    """States reached where no action was selectable."""


class TDLambdaAgent:
    """SARSA(λ) / Watkins' Q(λ) with a dynamic Q-table and the automatic value cutoff.

    `config` holds the hyperparameters; keyword overrides replace its fields, e.g.
    ``TDLambdaAgent(15, {14}, alpha=0.5, epsilon=0.0, seed=0)``. `grasp_actions` are the
    terminal actions that the cutoff applies to.
    """

    def __init__(
        self,
        n_actions: int,
        grasp_actions: Iterable[int] = frozenset(),
        config: TDLambdaConfig | None = None,
        *,
        seed: int | None = None,
        **overrides: Any,
    ) -> None:
        config = replace(config or TDLambdaConfig(), **overrides)
        self.grasp_actions = frozenset(int(a) for a in grasp_actions)
        if any(not 0 <= a < n_actions for a in self.grasp_actions):
            bad = sorted(self.grasp_actions)
            raise ValueError(f"grasp actions {bad} are not all in range({n_actions})")
        self.config = config
        self.n_actions = int(n_actions)
        self.table = QTable(n_actions, config.initial_q)
        self.traces = EligibilityTraces(config.traces, config.min_trace)
        self.counters = AgentCounters()
        self.last_cutoff: CutoffEvent | None = None
        """The pair the last `step` removed by the cutoff, if any."""
        self.dead_end = False
        """True when the last episode ended because no action was selectable."""
        self._cutoff = ValueCutoff(config.beta) if config.cutoff else None
        self._rng = np.random.Generator(np.random.PCG64(seed))
        self._state: Hashable | None = None
        self._action: int | None = None
        self._epsilon = 0.0
        self._pending: dict[tuple[Hashable, int], float] = {}

    @property
    def in_episode(self) -> bool:
        return self._action is not None

    @property
    def epsilon(self) -> float:
        """ε of the current (or last) episode."""
        return self._epsilon

    # -- acting -------------------------------------------------------------------------
    def begin_episode(
        self, state: Hashable, mask: npt.ArrayLike, *, action: int | None = None
    ) -> int | None:
        """Start an episode in `state`; return its first action (None: nothing selectable).

        `action` forces the first action (it must be selectable) instead of ε-greedy.
        """
        if self.in_episode:
            self.end_episode()
        mask = self._checked(mask)
        self.table.enter(state)
        self._epsilon = self.config.epsilon(self.counters.episodes)
        self.counters.episodes += 1
        self.dead_end = False
        try:
            a, _, _ = self._choose(state, mask, action)
        except NoActionAvailable:
            self.counters.dead_ends += 1
            self.dead_end = True
            return None
        self._state, self._action = state, a
        return a

    def step(
        self,
        reward: float,
        next_state: Hashable | None,
        next_mask: npt.ArrayLike | None,
        terminal: bool,
        *,
        action: int | None = None,
    ) -> int | None:
        """Learn from the last action's outcome; return the next action or None (episode over).

        `next_state` and `next_mask` may be None when `terminal`. `action` forces the next
        action (it must be selectable).
        """
        if not self.in_episode:
            raise RuntimeError("step() called outside an episode: call begin_episode() first")
        if not terminal:
            if next_state is None or next_mask is None:
                raise ValueError("a non-terminal step needs next_state and next_mask")
            next_mask = self._checked(next_mask)  # before anything changes
        s, a, r = self._state, self._action, float(reward)
        self.counters.steps += 1
        self.last_cutoff = None
        if not self.table.has(s, a):
            # Removed while this episode was set aside (`detach_episode`): another episode
            # tried the same grasp and its outcome came first. The cutoff has spoken; the
            # moves before learn nothing more from the same reward.
            self.end_episode()
            return None
        q_sa = self.table.get(s, a)
        removed = self._cutoff is not None and a in self.grasp_actions
        removed = removed and not self._cutoff.keeps(q_sa, r)
        if removed:
            self.remove_action(s, a)
            self.counters.cutoffs += 1
            self.counters.cutoffs_positive += r > 0
            self.last_cutoff = CutoffEvent(s, a, r, q_sa)

        a_next, greedy_next, target = None, True, r
        if not terminal:
            self.table.enter(next_state)
            try:
                a_next, greedy_next, (q_next, q_max) = self._choose(next_state, next_mask, action)
            except NoActionAvailable:
                self.counters.dead_ends += 1
                self.dead_end = True
            else:
                bootstrap = q_next if self.config.algorithm == "sarsa" else q_max
                target = r + self.config.gamma * bootstrap

        if not removed:
            self.traces.mark(s, a)
        self._propagate(self.config.alpha * (target - q_sa))

        if a_next is None:
            self.end_episode()
            return None
        if greedy_next or self.config.algorithm == "sarsa":
            self.traces.decay(self.config.gamma * self.config.lam)
        else:
            self.traces.clear()  # Watkins: the return no longer follows the greedy policy
        self._state, self._action = next_state, a_next
        return a_next

    def end_episode(self) -> None:
        """Close the episode (truncation): apply offline increments, clear the traces."""
        for (s, a), inc in self._pending.items():
            if self.table.has(s, a):  # skip pairs removed during the episode
                self.table.add(s, a, inc)
                self.counters.updates += 1
        self._pending.clear()
        self.traces.clear()
        self._state = self._action = None

    def detach_episode(self) -> EpisodeContext:
        """Set the running episode aside (its traces, current pair and pending increments)
        and leave the agent between episodes, free to begin another; `attach_episode`
        brings it back, e.g. when the outcome of its grasp arrives from a worker process."""
        context = EpisodeContext(
            self.traces, self._state, self._action, self._pending, self._epsilon, self.dead_end
        )
        self.traces = EligibilityTraces(self.config.traces, self.config.min_trace)
        self._state = self._action = None
        self._pending = {}
        return context

    def attach_episode(self, context: EpisodeContext) -> None:
        """Continue an episode set aside by `detach_episode` (the agent must be between
        episodes). Pairs the value cutoff removed meanwhile lose their traces."""
        if self.in_episode:
            raise RuntimeError("attach_episode() during an episode: end or detach it first")
        traces = context.traces
        for s, a in [pair for pair, _ in traces.items() if not self.table.has(*pair)]:
            traces.drop(s, a)
        self.traces = traces
        self._state, self._action = context.state, context.action
        self._pending = context.pending
        self._epsilon, self.dead_end = context.epsilon, context.dead_end

    def greedy_action(self, state: Hashable, mask: npt.ArrayLike) -> int:
        """The greedy action in `state` (lowest on ties); NoActionAvailable if none."""
        actions, values = self.table.selectable(state, mask)
        if actions.size == 0:
            raise NoActionAvailable(state)
        return int(actions[greedy_index(values)])

    def remove_action(self, state: Hashable, action: int) -> None:
        """Remove (state, action) for good, with its trace (use this, not the table, in an
        episode)."""
        self.table.remove(state, action)
        self.traces.drop(state, action)
        self._pending.pop((state, int(action)), None)

    def _checked(self, mask: Any) -> Any:
        """A mask array checked and converted, or a lazy mask (indexable, with a length)."""
        if isinstance(mask, np.ndarray | list | tuple):
            return self.table.mask(mask)
        if len(mask) != self.n_actions:
            raise ValueError(f"action mask must have {self.n_actions} entries, got {len(mask)}")
        return mask

    def _choose(
        self, state: Hashable, mask: Any, forced: int | None
    ) -> tuple[int, bool, tuple[float, float]]:
        """(action, whether greedy, (its value, the largest selectable value)); the action
        is stored in the table (`QTable.touch`). See `grasp_rl.agents.policy` for the rule;
        `mask` is read in order of preference, only as far as needed."""
        values, removed = self.table.value_row(state)

        def allowed(a: int) -> bool:
            return not removed[a] and bool(mask[a])

        if forced is None:
            explore, keys = draw(self.n_actions, self._epsilon, self._rng)
            greedy = greedy_order(values, keys)
            a = first_allowed(explore_order(keys) if explore else greedy, allowed)
            if a is None:
                raise NoActionAvailable(state)
        else:
            if not 0 <= forced < self.n_actions or not allowed(int(forced)):
                raise ValueError(f"forced action {forced} is not selectable in {state!r}")
            a, explore = int(forced), True
            greedy = greedy_order(values, np.zeros(self.n_actions))
        q = q_max = float(values[a])
        if explore and self.config.algorithm == "watkins":  # its target needs the greedy value
            best = first_allowed(greedy, allowed)
            q_max = float(values[best]) if best is not None else q
            self.counters.nongreedy += q != q_max
        else:  # SARSA bootstraps on the action taken: no need to read more of the mask
            self.counters.nongreedy += explore
        self.table.touch(state, a)
        return a, q == q_max, (q, q_max)

    def _propagate(self, step: float) -> None:
        # step = α·δ; a zero TD error changes nothing, so skip the loop.
        if step == 0.0:
            return
        if self.config.offline:
            for pair, e in self.traces.items():
                self._pending[pair] = self._pending.get(pair, 0.0) + step * e
            return
        for (x, b), e in self.traces.items():
            self.table.add(x, b, step * e)
        self.counters.updates += len(self.traces)

    # -- checkpoints --------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        """Everything needed to continue identically: plain scalars and numpy arrays."""
        current = [] if self._state is None else [self._state]
        cur_codes, cur_bool = encode_keys(current)
        return {
            "n_actions": self.n_actions,
            "grasp_actions": sorted(self.grasp_actions),
            "config": self.config.to_dict(),
            "qtable": self.table.state_dict(),
            "traces": self.traces.state_dict(),
            "rng": self._rng.bit_generator.state,
            "counters": asdict(self.counters),
            "epsilon": self._epsilon,
            "dead_end": self.dead_end,
            "current": {
                "state": cur_codes,
                "state_is_bool": cur_bool,
                "action": -1 if self._action is None else self._action,
            },
            "pending": encode_pairs(self._pending),
        }

    def load_state_dict(self, data: dict[str, Any]) -> None:
        """Restore what `state_dict` saved. The agent's own config stays in force (so a
        resumed run may change hyperparameters, the initial value and the trace kind
        included); actions and grasp actions must match."""
        if int(data["n_actions"]) != self.n_actions:
            raise ValueError(f"checkpoint has {data['n_actions']} actions, agent {self.n_actions}")
        if frozenset(int(a) for a in data["grasp_actions"]) != self.grasp_actions:
            raise ValueError("checkpoint has other grasp actions than this agent")
        self.table = QTable.from_state_dict(data["qtable"])
        self.table.initial_value = self.config.initial_q
        self.traces = EligibilityTraces.from_state_dict(data["traces"])
        self.traces.kind, self.traces.min_trace = self.config.traces, self.config.min_trace
        self._rng = restore_rng(data["rng"])
        self.counters = AgentCounters(**{k: int(v) for k, v in data["counters"].items()})
        self._epsilon = float(data["epsilon"])
        self.dead_end = bool(data["dead_end"])
        self.last_cutoff = None
        cur = data["current"]
        states = decode_keys(cur["state"], cur["state_is_bool"])
        self._state = states[0] if states else None
        self._action = None if int(cur["action"]) < 0 else int(cur["action"])
        self._pending = decode_pairs(data["pending"])

    @classmethod
    def from_state_dict(cls, data: dict[str, Any]) -> TDLambdaAgent:
        """A new agent with the checkpoint's config and state."""
        config = TDLambdaConfig.from_dict(data["config"])
        agent = cls(int(data["n_actions"]), data["grasp_actions"], config)
        agent.load_state_dict(data)
        return agent
