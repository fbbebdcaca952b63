"""Masked double DQN over cell features: the lecture's DQN with the env's action masks.

`DQNLearner` holds what learns: the online Q-network, its target copy, Adam, the replay
buffer, the ε schedule and a numpy generator for every random choice (exploration, ties,
minibatches). `DQNAgent` is the `grasp_rl.agents.protocol.Agent` in one env: it turns the
env's ``info`` (``cell``, ``action_mask``) into features and masks, and keeps the cells whose
grasp it has tried. Several agents may share one learner: pretraining over several objects
is one agent per object around one network.

**The update** (per `train_every` env steps, once `learn_start` transitions are stored), on
a minibatch of transitions (s, a, r, s', m') with m' the learner's mask at s':

```
a*     = argmax_{b: m'(b)} Q_online(s', b)                      (double DQN)
target = r                              if s' is terminal or nothing is allowed there
       = r + γ · Q_target(s', a*)       otherwise
loss   = Huber(Q_online(s, a) − target)
```

The target network is a copy of the online one, refreshed every `target_every` updates.
The rewards it learns are squashed (``reward_scale``, symlog by default) and every move
costs ``move_cost``, so that grasping somewhere promising beats wandering (`DQNConfig`).

**The cutoff** (``agent.cutoff``, on by default, as the tabular value cutoff): once a cell's
grasp has been tried, the agent masks it there for good and tells the network so through the
``tried`` feature. The outcome of a cell is deterministic and cached, so a second trial
could only cost a trial; the transition stays in the replay buffer, where it keeps teaching
the network what such grasps are worth, which is what lets it generalise to cells it has not
tried, on this object or another.

Reproducible on CPU: the network is initialised from `seed` (torch's generator forked, so
the caller's torch state is untouched), all sampling draws from the learner's numpy
generator, torch runs `threads` threads with deterministic algorithms, and `state_dict`
carries weights, optimizer moments, buffer and generator as plain arrays, so a resumed
agent continues bit for bit.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F

from grasp_rl.agents.deep.config import DQNConfig
from grasp_rl.agents.deep.network import (
    QNetwork,
    load_numpy_weights,
    load_optimizer_state,
    optimizer_state,
    weights_to_numpy,
)
from grasp_rl.agents.deep.replay import ReplayBuffer
from grasp_rl.agents.deep.weights import Weights
from grasp_rl.agents.protocol import CutoffEvent, TableStats
from grasp_rl.core.checkpoint import restore_rng, rng_state

Featurize = Callable[[tuple[int, ...], bool], np.ndarray]
"""``(cell, tried) -> features`` (float32, one entry per feature name)."""


class DQNLearner:
    """The network, its target, the optimizer, the replay buffer and the exploration rate.

    feature_names, actions: what the input entries and the outputs mean (checked when
    weights are loaded); config: `DQNConfig`; seed: the network's initialisation and the
    generator of every random choice.
    """

    def __init__(
        self,
        feature_names: Sequence[str],
        actions: Sequence[str],
        config: DQNConfig | None = None,
        *,
        seed: int = 0,
    ) -> None:
        self.config = config = config or DQNConfig()
        self.feature_names = tuple(feature_names)
        self.actions = tuple(actions)
        n_features, n_actions = len(self.feature_names), len(self.actions)
        torch.set_num_threads(config.threads)
        torch.use_deterministic_algorithms(True)
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(seed)
            self.online = QNetwork(n_features, n_actions, config.hidden)
        self.target = QNetwork(n_features, n_actions, config.hidden)
        self.target.load_state_dict(self.online.state_dict())
        self.target.requires_grad_(False)
        self.optimizer = torch.optim.Adam(self.online.parameters(), lr=config.learning_rate)
        self.buffer = ReplayBuffer(config.buffer_size, n_features, n_actions)
        self.rng = np.random.Generator(np.random.PCG64(seed))
        self.episodes = 0
        self.env_steps = 0
        self.updates = 0
        self.epsilon = config.epsilon(0)
        """ε of the current (or last) episode."""
        self._losses: list[float] = []  # of the current episode's updates
        self._q: list[float] = []

    # -- acting ------------------------------------------------------------------------
    def begin_episode(self) -> None:
        self.epsilon = self.config.epsilon(self.episodes)
        self.episodes += 1
        self._losses, self._q = [], []

    def q_values(self, features: np.ndarray) -> np.ndarray:
        """(n_actions,) the online network's values of one state."""
        with torch.no_grad():
            return self.online(torch.from_numpy(features[None]))[0].numpy()

    def choose(self, features: np.ndarray, mask: np.ndarray) -> int | None:
        """ε-greedy among the allowed actions (ties at random); None when none is allowed."""
        allowed = np.flatnonzero(mask)
        if not allowed.size:
            return None
        if self.rng.random() < self.epsilon:
            return int(allowed[self.rng.integers(allowed.size)])
        q = self.q_values(features)[allowed]
        best = allowed[q == q.max()]
        return int(best[self.rng.integers(best.size)]) if best.size > 1 else int(best[0])

    # -- learning ----------------------------------------------------------------------
    def observe(
        self,
        features: np.ndarray,
        action: int,
        reward: float,
        next_features: np.ndarray,
        next_mask: np.ndarray,
        terminal: bool,
    ) -> None:
        """Store a transition (its reward as learned: `learned_reward`) and take a gradient
        step when one is due."""
        learned = self.learned_reward(reward, moved=not terminal)
        self.buffer.push(features, action, learned, next_features, next_mask, terminal)
        self.env_steps += 1
        c = self.config
        ready = len(self.buffer) >= max(c.learn_start, c.batch_size)
        if ready and self.env_steps % c.train_every == 0:
            self.update()

    def learned_reward(self, reward: float, *, moved: bool) -> float:
        """The reward as the network learns it: squashed (``reward_scale``), less the
        ``move_cost`` for a move."""
        scale = self.config.reward_scale
        if scale == "symlog":
            value = math.copysign(math.log1p(abs(reward)), reward)
        elif scale == "clip":
            value = min(max(reward, -1.0), 1.0)
        else:
            value = float(reward)
        return value - self.config.move_cost if moved else value

    def update(self) -> float:
        """One gradient step on a minibatch; its loss."""
        c = self.config
        batch = {
            k: torch.from_numpy(v) for k, v in self.buffer.sample(self.rng, c.batch_size).items()
        }
        q = self.online(batch["features"]).gather(1, batch["actions"][:, None])[:, 0]
        with torch.no_grad():
            mask = batch["next_masks"]
            chooser = self.online if c.double else self.target
            picked = chooser(batch["next_features"]).masked_fill(~mask, -torch.inf).argmax(1)
            value = self.target(batch["next_features"]).gather(1, picked[:, None])[:, 0]
            ends = batch["terminal"] | ~mask.any(1)
            target = batch["rewards"] + c.gamma * torch.where(ends, 0.0, value)
        loss = F.huber_loss(q, target, delta=c.huber)
        self.optimizer.zero_grad()
        loss.backward()
        if c.grad_clip > 0:
            torch.nn.utils.clip_grad_norm_(self.online.parameters(), c.grad_clip)
        self.optimizer.step()
        self.updates += 1
        if self.updates % c.target_every == 0:
            self.target.load_state_dict(self.online.state_dict())
        value = float(loss.item())
        self._losses.append(value)
        self._q.append(float(q.detach().mean().item()))
        return value

    def episode_series(self) -> dict[str, float]:
        """Mean loss and mean Q of the minibatches of the current episode (none: empty)."""
        if not self._losses:
            return {}
        return {"loss": float(np.mean(self._losses)), "q_mean": float(np.mean(self._q))}

    # -- weights -----------------------------------------------------------------------
    def weights(self) -> Weights:
        """The online network's weights with what they mean."""
        return Weights(
            weights_to_numpy(self.online),
            self.feature_names,
            self.actions,
            tuple(int(w) for w in self.config.hidden),
        )

    def load_weights(self, weights: Weights) -> None:
        """Start from `weights` (online and target; the optimizer and buffer start afresh);
        a `WeightsError` when they were learned on other features, actions or layers."""
        weights.check_fits(self.feature_names, self.actions, self.config.hidden)
        load_numpy_weights(self.online, weights.network)
        self.target.load_state_dict(self.online.state_dict())

    @property
    def nbytes(self) -> int:
        one = sum(p.numel() * p.element_size() for p in self.online.parameters())
        return 4 * one + self.buffer.nbytes  # online, target, Adam's two moments

    # -- checkpoints -------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        return {
            "feature_names": list(self.feature_names),
            "actions": list(self.actions),
            "hidden": [int(w) for w in self.config.hidden],
            "online": weights_to_numpy(self.online),
            "target": weights_to_numpy(self.target),
            "optimizer": optimizer_state(self.optimizer),
            "buffer": self.buffer.state_dict(),
            "rng": rng_state(self.rng),
            "episodes": self.episodes,
            "env_steps": self.env_steps,
            "updates": self.updates,
            "epsilon": self.epsilon,
        }

    def load_state_dict(self, data: dict[str, Any]) -> None:
        self.load_weights(Weights.from_state(data, "the checkpoint"))
        load_numpy_weights(self.target, data["target"])
        load_optimizer_state(self.optimizer, data["optimizer"])
        self.buffer.load_state_dict(data["buffer"])
        self.rng = restore_rng(data["rng"])
        self.episodes = int(data["episodes"])
        self.env_steps = int(data["env_steps"])
        self.updates = int(data["updates"])
        self.epsilon = float(data["epsilon"])


class DQNAgent:
    """The `Agent` of a `DQNLearner` in one env.

    featurize: ``(cell, tried) -> features`` of this env's cells (``info["cell"]``);
    grasp_action: the env's terminal grasp; cutoff: mask the grasp of a tried cell for good;
    init: called once before the first episode of a new agent, the weights to start from
    (not called when a checkpoint is loaded: the checkpoint's weights hold).
    """

    def __init__(
        self,
        learner: DQNLearner,
        featurize: Featurize,
        grasp_action: int,
        *,
        cutoff: bool = True,
        init: Callable[[], Weights] | None = None,
    ) -> None:
        self.learner = learner
        self.featurize = featurize
        self.grasp_action = int(grasp_action)
        self.cutoff = cutoff
        self._init = init
        self.tried: set[tuple[int, ...]] = set()
        self._pending: tuple[tuple[int, ...], np.ndarray, int] | None = None
        self._last_cutoff: CutoffEvent | None = None

    def _view(self, info: Mapping[str, Any]) -> tuple[tuple[int, ...], np.ndarray, np.ndarray]:
        cell = tuple(int(v) for v in info["cell"])
        tried = cell in self.tried
        mask = np.asarray(info["action_mask"], dtype=bool).copy()
        if self.cutoff and tried:
            mask[self.grasp_action] = False
        return cell, self.featurize(cell, tried), mask

    def _act(self, cell: tuple[int, ...], features: np.ndarray, mask: np.ndarray) -> int | None:
        action = self.learner.choose(features, mask)
        self._pending = None if action is None else (cell, features, action)
        return action

    # -- the Agent protocol ------------------------------------------------------------
    def begin_episode(self, observation: np.ndarray, info: Mapping[str, Any]) -> int | None:
        if self._init is not None:
            self.learner.load_weights(self._init())
            self._init = None
        self.learner.begin_episode()
        self._last_cutoff = None
        return self._act(*self._view(info))

    def step(
        self,
        reward: float,
        observation: np.ndarray,
        info: Mapping[str, Any],
        terminated: bool,
        truncated: bool,
    ) -> int | None:
        if self._pending is None:
            raise RuntimeError("step() called outside an episode: call begin_episode() first")
        cell, features, action = self._pending
        learner = self.learner
        if terminated:
            if action == self.grasp_action and self.cutoff:
                q = float(learner.q_values(features)[action])
                self.tried.add(cell)
                self._last_cutoff = CutoffEvent(cell, action, float(reward), q)
            blank = np.zeros_like(features)
            learner.observe(
                features, action, reward, blank, np.zeros(len(learner.actions), bool), True
            )
            self._pending = None
            return None
        next_cell, next_features, mask = self._view(info)
        learner.observe(features, action, reward, next_features, mask, False)
        if truncated:
            self._pending = None
            return None
        return self._act(next_cell, next_features, mask)

    def end_episode(self) -> None:
        self._pending = None

    @property
    def exploration(self) -> float:
        return self.learner.epsilon

    @property
    def last_cutoff(self) -> CutoffEvent | None:
        return self._last_cutoff

    def tables(self) -> dict[str, TableStats]:
        """The network's size: its weights (entries), the stored transitions (states), and
        the memory of networks, optimizer and buffer."""
        learner = self.learner
        return {
            "network": TableStats(learner.online.n_parameters, len(learner.buffer), learner.nbytes)
        }

    def counters(self) -> dict[str, Any]:
        series = self.learner.episode_series()
        return {
            "cutoffs": len(self.tried),
            "dqn_updates": self.learner.updates,
            "dqn_env_steps": self.learner.env_steps,
            "replay_transitions": len(self.learner.buffer),
            "last_loss": series.get("loss"),
        }

    def episode_series(self) -> dict[str, float]:
        """The last episode's training figures, for the run's log (`DQNLearner`)."""
        return self.learner.episode_series()

    def state_dict(self) -> dict[str, Any]:
        cells = np.array(sorted(self.tried), dtype=np.int64)
        return {
            "learner": self.learner.state_dict(),
            "tried": cells.reshape(len(self.tried), -1)
            if self.tried
            else np.zeros((0, 0), np.int64),
            "init_pending": self._init is not None,
        }

    def load_state_dict(self, data: dict[str, Any]) -> None:
        self.learner.load_state_dict(data["learner"])
        self.tried = {tuple(int(v) for v in row) for row in np.asarray(data["tried"])}
        if not data["init_pending"]:
            self._init = None
