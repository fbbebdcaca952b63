"""The grasp search as a Gymnasium environment."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from grasp_rl.core.checkpoint import restore_rng, rng_state
from grasp_rl.core.errors import ConfigError
from grasp_rl.env.approach import (
    APPROACH_RPY_DEG,
    approach_cell,
    approach_lines,
    rolled_about_approach,
    start_candidates,
)
from grasp_rl.graspset import GraspSet
from grasp_rl.objects.model import GraspObject
from grasp_rl.search.evaluation import (
    Evaluation,
    GraspCollector,
    GraspEvaluator,
    duplicate_rule,
)
from grasp_rl.search.features import FEATURE_NAMES, CellFeatures
from grasp_rl.search.grid import ALL_ACTIONS, GRASP, Cell, Grid, GridConfig
from grasp_rl.search.reward import RewardConfig

Observation = Literal["cell", "features"]


@dataclass(frozen=True)
class EnvConfig:
    """How an episode of the search runs."""

    actions: tuple[str, ...] = ALL_ACTIONS
    """The actions offered, a subset of grasp_rl.search.grid.ALL_ACTIONS that includes "grasp"."""
    approach_directions: tuple[str, ...] = ("top", "+x", "-x", "+y", "-y")
    """Sides the palm may start from (grasp_rl.env.approach.APPROACH_RPY_DEG)."""
    standoff: float = 0.04
    """Distance of the start pose beyond the object's bounding box, metres."""
    start_spread: int = 0
    """Index into grid.spread_levels_deg of the spread at the start."""
    max_steps: int = 30
    """Moves per episode before it is cut off (truncated)."""
    move_reward: float = 0.0
    """Reward of every move that is not a grasp."""
    prescreen: bool = True
    """Answer grasps whose closing fingers cannot reach the object without physics."""
    reachable_only: bool = True
    """Keep the hand where its closing fingers can touch the object: moves to cells from
    which they cannot are masked like collisions (the search spends no trial on poses that
    can only miss), and episodes start at the first such cell along the approach."""
    distinct: bool = False
    """Look for distinct grasps only: a grasp at a pose that is the same grasp, by GraspIt!'s
    rule (max(|dt| / maxRadius, 0.5 angle / pi) < 0.2), as one found already is answered
    without physics, like one without force closure (``reward.no_closure``), so the learners
    move on to new grasps (grasp_rl.search.evaluation). The other searches (random, brute
    force, surface, annealing) read it too."""
    observation: Observation = "cell"
    """``cell``: the lattice cell and the tried flag as ``MultiDiscrete`` from 0; ``features``:
    the cell's features (grasp_rl.search.features) as a float32 ``Box``."""
    lazy_masks: bool = False
    """True: ``info["action_mask"]`` is a `LazyMask`, each entry worked out when it is first
    read (a move's target checked for collisions only then; ``np.asarray`` of it gives the
    whole mask), which spares the learners most collision checks (training turns it on).
    False (Gymnasium's usual contract): the whole int8 mask of every cell reached, at once.
    The two give the same masks; `action_masks()` is always the whole int8 array."""

    def __post_init__(self) -> None:
        unknown = [a for a in self.actions if a not in ALL_ACTIONS]
        if unknown or GRASP not in self.actions or len(set(self.actions)) != len(self.actions):
            raise ConfigError(
                f"env.actions must be distinct names from {list(ALL_ACTIONS)} including "
                f"'grasp', got {list(self.actions)}"
            )
        bad = [d for d in self.approach_directions if d not in APPROACH_RPY_DEG]
        if bad or not self.approach_directions:
            raise ConfigError(
                f"env.approach_directions must be among {list(APPROACH_RPY_DEG)}, "
                f"got {list(self.approach_directions)}"
            )
        if self.max_steps < 1:
            raise ConfigError(f"env.max_steps must be >= 1, got {self.max_steps}")
        if self.standoff < 0:
            raise ConfigError(f"env.standoff must be >= 0, got {self.standoff}")
        if self.observation not in ("cell", "features"):
            raise ConfigError(
                f"env.observation must be 'cell' or 'features', got {self.observation!r}"
            )


class GraspSearchEnv(gym.Env):
    """Search for grasps by moving the open hand around an object on a lattice.

    ## Observation
    ``config.observation = "cell"`` (default): ``MultiDiscrete`` of 8 ints, each from 0 (as
    libraries that one-hot encode observations expect): the lattice cell
    ``(i, j, k, roll, pitch, yaw, spread)`` (grasp_rl.search.grid: position ``i, j, k`` times
    the position step, angles times the angle step, spread level) minus the lowest cell of
    the workspace (`cell_offset`), and ``tried`` (1 once the grasp was executed);
    `cell_of` turns it back into the cell, which ``info["cell"]`` also gives.
    ``"features"``: ``Box`` of float32, the cell's features (`features`, names in
    `feature_names`): palm pose relative to the object and its size, spread, tried, and
    rays from the palm and the fingers to the object (grasp_rl.search.features).

    ## Actions
    ``Discrete(len(config.actions))``, by default:

    | index | name | effect |
    |---|---|---|
    | 0-5 | +x -x +y -y +z -z | move one step along the palm's own axis (+z: toward the object) |
    | 6-11 | +roll -roll +pitch -pitch +yaw -yaw | change one Euler angle by one step |
    | 12-13 | +spread -spread | next/previous spread level |
    | 14 | grasp | close the hand here (terminal) |

    A move that would leave the workspace or put the open hand into the object or the table
    (with ``config.reachable_only``, also one to a pose from which the closing fingers cannot
    touch the object) is masked: ``info["action_mask"]`` and ``action_masks()`` give the int8
    mask. A masked action leaves the state unchanged (``info["invalid_action"] = True``).

    ## Reward
    Moves: ``config.move_reward`` (0). Grasp: the method's reward (grasp_rl.search.reward): -100 for
    fewer than 2 contacts, -1 without force closure, the Ferrari-Canny epsilon otherwise.

    ## Episode
    Starts at an approach pose (grasp_rl.env.approach) from a side drawn from
    ``config.approach_directions`` (with ``config.reachable_only``: the first cell along the
    approach from which the closing fingers can touch the object), or at
    ``options["start_cell"]``; ends after the grasp (terminated) or after
    ``config.max_steps`` moves (truncated).

    ## Counters
    ``grasp_trials`` (grasps the agent chose), ``evaluator.physics_evaluations`` (those that
    ran MuJoCo: the outcome per cell is cached), ``distinct_grasps`` (stable grasps found).
    """

    metadata = {"render_modes": []}

    def __init__(
        self,
        obj: GraspObject,
        *,
        config: EnvConfig | None = None,
        grid_config: GridConfig | None = None,
        reward_config: RewardConfig | None = None,
        evaluator: GraspEvaluator | None = None,
        grasp_set: GraspSet | None = None,
        known_cells: set[Cell] | None = None,
        rng_seed: int | None = None,
        counters_from: tuple[int, int] = (0, 0),
    ) -> None:
        self.obj = obj
        self.config = config or EnvConfig()
        bounds = np.asarray(obj.mesh.bounds, dtype=float)
        self.bounds = bounds
        if evaluator is None:
            grid = Grid.around(grid_config or GridConfig(), bounds)
            evaluator = GraspEvaluator(
                obj,
                grid,
                reward_config=reward_config or RewardConfig(),
                prescreen=self.config.prescreen,
            )
        self.evaluator = evaluator
        self.grid = evaluator.grid
        if not 0 <= self.config.start_spread < self.grid.n_spreads:
            raise ConfigError(
                f"env.start_spread must index grid.spread_levels_deg "
                f"(0..{self.grid.n_spreads - 1}), got {self.config.start_spread}"
            )
        self.collector = GraspCollector(
            self.grid,
            grasp_set if grasp_set is not None else GraspSet.from_object(obj),
            set(known_cells or ()),
        )
        if self.config.distinct and evaluator.duplicates is None:
            evaluator.duplicates = duplicate_rule(obj, self)
        self.actions = self.config.actions
        self.grasp_action = self.actions.index(GRASP)
        self.action_space = spaces.Discrete(len(self.actions))
        lo = np.array([*self.grid.lower, 0, -self.grid.pitch_limit, 0, 0], dtype=np.int64)
        hi = np.array(
            [
                *self.grid.upper,
                self.grid.n_angles - 1,
                self.grid.pitch_limit,
                self.grid.n_angles - 1,
                self.grid.n_spreads - 1,
            ]
        )
        self.cell_offset = lo
        """(7,) the lowest cell of the workspace: the cell observation is ``cell - offset``."""
        self._features: CellFeatures | None = None
        if self.config.observation == "features":
            f = self.cell_features
            self.observation_space = spaces.Box(f.low, f.high, dtype=np.float32)
        else:
            self.observation_space = spaces.MultiDiscrete(np.append(hi - lo + 1, 2), dtype=np.int64)
        self._masks: dict[Cell, np.ndarray] = {}
        self._starts: dict[str, list[Cell]] = {}
        self.cell: Cell | None = None
        self.tried = False
        self.steps = 0
        self.episodes, self.grasp_trials = (int(n) for n in counters_from)
        self.last_evaluation: Evaluation | None = None
        if rng_seed is not None:  # a plain PCG64 stream, as a stage of a run seeds it
            self._np_random = np.random.Generator(np.random.PCG64(rng_seed))

    # -- counters ------------------------------------------------------------------------
    @property
    def distinct_grasps(self) -> int:
        return len(self.collector)

    @property
    def grasp_set(self) -> GraspSet:
        return self.collector.grasp_set

    # -- observations ----------------------------------------------------------------------
    feature_names = FEATURE_NAMES
    """What each entry of `features` (and of the ``features`` observation) is."""

    @property
    def cell_features(self) -> CellFeatures:
        """The feature extractor of this env's lattice and object (built on first use)."""
        if self._features is None:
            self._features = CellFeatures(self.obj, self.grid)
        return self._features

    def features(self, cell: Cell | None = None, tried: bool | None = None) -> np.ndarray:
        """(len(feature_names),) float32 features of `cell` (default: the current one) with
        the ``tried`` flag (default: the current episode's)."""
        cell = self.cell if cell is None else cell
        if cell is None:
            raise RuntimeError("no current cell: reset() first, or pass a cell")
        return self.cell_features.vector(cell, self.tried if tried is None else tried)

    def cell_of(self, observation: np.ndarray) -> Cell:
        """The lattice cell of a ``cell`` observation."""
        if self.config.observation != "cell":
            raise ValueError("cell_of reads the 'cell' observation; use info['cell']")
        c = np.asarray(observation[:7], dtype=np.int64) + self.cell_offset
        return tuple(int(v) for v in c)  # type: ignore[return-value]

    # -- checkpoints -------------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        """Counters, the start-pose generator, the evaluation cache and the known grasp cells
        (the grasp set itself is saved by the run, as its grasp file)."""
        return {
            "episodes": self.episodes,
            "grasp_trials": self.grasp_trials,
            "rng": rng_state(self.np_random),
            "evaluator": self.evaluator.state_dict(),
            "known_cells": np.array(sorted(self.collector.known), dtype=np.int64).reshape(-1, 7),
        }

    def load_state_dict(self, data: dict[str, Any], grasp_set: GraspSet | None = None) -> None:
        """Continue where `state_dict` stood, with `grasp_set` (the run's saved grasps) as the
        grasps found so far (None: keep the env's)."""
        if grasp_set is not None:
            self.collector.grasp_set = grasp_set
        self.episodes = int(data["episodes"])
        self.grasp_trials = int(data["grasp_trials"])
        self._np_random = restore_rng(data["rng"])
        self.evaluator.load_state_dict(data["evaluator"])
        cells = np.asarray(data["known_cells"], dtype=np.int64).reshape(-1, 7)
        self.collector.known = {tuple(int(v) for v in c) for c in cells}

    # -- masks -----------------------------------------------------------------------------
    def mask(self, cell: Cell) -> np.ndarray:
        """(n_actions,) int8: 1 where the action is allowed in `cell` (before the grasp)."""
        mask = self._masks.get(cell)
        if mask is None or (mask < 0).any():
            mask = self._partial_mask(cell)
            for index in np.flatnonzero(mask < 0):
                mask[index] = self._move_allowed(cell, int(index))
        return mask

    def allowed_action(self, cell: Cell, index: int) -> bool:
        """Whether action `index` is allowed in `cell` (entry `index` of ``mask(cell)``),
        working out that entry only (all of them with ``config.lazy_masks`` off)."""
        if not self.config.lazy_masks:
            return bool(self.mask(cell)[index])
        mask = self._partial_mask(cell)
        if mask[index] < 0:
            mask[index] = self._move_allowed(cell, index)
        return bool(mask[index])

    def _partial_mask(self, cell: Cell) -> np.ndarray:
        """The cached mask of `cell`, -1 where not worked out yet."""
        mask = self._masks.get(cell)
        if mask is None:
            mask = np.full(len(self.actions), -1, dtype=np.int8)
            mask[self.grasp_action] = 1
            self._masks[cell] = mask
        return mask

    def _move_allowed(self, cell: Cell, index: int) -> bool:
        target = self.grid.move(cell, self.actions[index])
        return target is not None and self._allowed(target)

    def _current_mask(self) -> np.ndarray | LazyMask:
        if self.cell is None or self.tried:
            return np.zeros(len(self.actions), dtype=np.int8)
        if self.config.lazy_masks:
            return LazyMask(self, self.cell)
        return self.mask(self.cell).copy()

    def _allowed(self, cell: Cell) -> bool:
        return self.evaluator.allowed(cell, reachable_only=self.config.reachable_only)

    def action_masks(self) -> np.ndarray:
        """The mask of the current state (all zeros once the grasp was tried)."""
        if self.cell is None or self.tried:
            return np.zeros(len(self.actions), dtype=np.int8)
        return self.mask(self.cell).copy()

    # -- episode ---------------------------------------------------------------------------
    def start_cells(self, direction: str) -> list[Cell]:
        """Where episodes from `direction` may start (cached; empty when nowhere).

        With ``reachable_only``: for every spread level and every turn of the hand about its
        approach axis, the first allowed cell coming from afar on the lattice line along the
        approach nearest the object's centre that has one (lines over the object's
        silhouette, widened by the fingers' offset): where an approaching hand could first
        close its fingers on the object. A few fixed starts let the agent learn from
        repeated episodes, as in the method. Otherwise: the
        approach cell through the middle of the object at ``start_spread``, backed off or
        raised until the open hand is free.
        """
        cells = self._starts.get(direction)
        if cells is None:
            cell = approach_cell(
                self.grid, self.bounds, direction, self.config.standoff, self.config.start_spread
            )
            if self.config.reachable_only:
                cells = []
                for rolled in rolled_about_approach(self.grid, cell):
                    lines = approach_lines(self.grid, self.bounds, rolled)  # for every spread
                    for spread in range(self.grid.n_spreads):
                        first = next(
                            (
                                (*c[:6], spread)
                                for line in lines
                                for c in line
                                if self._allowed((*c[:6], spread))
                            ),
                            None,
                        )
                        if first is not None:
                            cells.append(first)
            else:
                free = [c for c in start_candidates(self.grid, cell) if self._allowed(c)]
                cells = free[:1]
            self._starts[direction] = cells
        return cells

    def _obs(self) -> np.ndarray:
        assert self.cell is not None
        return self._obs_of(self.cell, self.tried)

    def _obs_of(self, cell: Cell, tried: bool) -> np.ndarray:
        if self.config.observation == "features":
            return self.features(cell, tried)
        return np.append(np.asarray(cell, dtype=np.int64) - self.cell_offset, int(tried))

    def _info(self, **extra: Any) -> dict[str, Any]:
        return {"action_mask": self._current_mask(), "cell": self.cell, **extra}

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        options = options or {}
        if "start_cell" in options:
            cell = self.grid.canonical(tuple(int(v) for v in options["start_cell"]))
            if not self.grid.contains(cell):
                raise ValueError(f"start cell {cell} is outside the workspace")
            direction = "given"
        else:
            directions = [d for d in self.config.approach_directions if self.start_cells(d)]
            if not directions:
                raise ConfigError(
                    "no start pose from any approach direction: every pose on the approach "
                    "lines collides (or cannot reach the object); check env.standoff, "
                    "grid.workspace_margin and env.approach_directions"
                )
            direction = directions[int(self.np_random.integers(len(directions)))]
            starts = self.start_cells(direction)
            cell = starts[int(self.np_random.integers(len(starts)))]
        self.cell = cell
        self.tried = False
        self.steps = 0
        self.episodes += 1
        self.last_evaluation = None
        return self._obs(), self._info(approach=direction)

    def step(self, action: int) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self.cell is None or self.tried:
            raise RuntimeError("step() called on a finished episode: call reset() first")
        action = int(action)
        if not 0 <= action < len(self.actions):
            raise ValueError(f"action {action} is not in 0..{len(self.actions) - 1}")
        if action == self.grasp_action:
            pending = self.begin_grasp()
            return self.finish_grasp(pending, self.evaluator.evaluate(pending.cell))
        self.steps += 1
        invalid = not self.allowed_action(self.cell, action)
        if not invalid:
            target = self.grid.move(self.cell, self.actions[action])
            assert target is not None
            self.cell = target
        truncated = self.steps >= self.config.max_steps
        info = self._info(invalid_action=invalid)
        return self._obs(), float(self.config.move_reward), False, truncated, info

    # -- a grasp whose physics runs elsewhere ------------------------------------------------
    def grasp_needs_physics(self) -> bool:
        """True when the grasp action here would run MuJoCo (its outcome is not known and no
        cheaper answer applies): a loop with worker processes may then split the grasp step
        into `begin_grasp` and `finish_grasp`, and go on with other episodes meanwhile."""
        return self.cell is not None and not self.tried and self.evaluator.needs_physics(self.cell)

    def begin_grasp(self) -> PendingGrasp:
        """The first half of the grasp step: the trial is counted and this episode is over
        (`reset` may start the next one); `finish_grasp` gives the step's result once the
        evaluation of `PendingGrasp.cell` is known. ``step(grasp)`` is the two at once."""
        if self.cell is None or self.tried:
            raise RuntimeError("begin_grasp() on a finished episode: call reset() first")
        self.steps += 1
        self.grasp_trials += 1
        self.tried = True
        return PendingGrasp(self.cell, self.episodes, self.grasp_trials)

    def finish_grasp(
        self, pending: PendingGrasp, evaluation: Evaluation
    ) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """The result of the grasp step `pending` (see `begin_grasp`), as `step` returns it;
        a physics evaluation made elsewhere is kept in the evaluator's cache."""
        if evaluation.cell != pending.cell:
            raise ValueError(f"evaluation of {evaluation.cell} given for {pending.cell}")
        if evaluation.source == "physics":
            evaluation = self.evaluator.store(evaluation)
        new = self.collector.record(evaluation, episode=pending.episode, trial=pending.trial)
        if pending.episode == self.episodes:
            self.last_evaluation = evaluation
        info = {
            "action_mask": np.zeros(len(self.actions), dtype=np.int8),
            "cell": pending.cell,
            "evaluation": evaluation,
            "new_grasp": new,
            "reward_terms": evaluation.terms,
        }
        return self._obs_of(pending.cell, True), float(evaluation.reward), True, False, info


class LazyMask:
    """The action mask of one cell, each entry worked out when first read (the env caches
    it): ``mask[a]`` gives one entry, ``np.asarray(mask)`` all of them (int8), ``len`` the
    number of actions. What ``info["action_mask"]`` is with ``EnvConfig.lazy_masks``."""

    __slots__ = ("_cell", "_env")

    def __init__(self, env: GraspSearchEnv, cell: Cell) -> None:
        self._env, self._cell = env, cell

    def __getitem__(self, index: int) -> int:
        return int(self._env.allowed_action(self._cell, int(index)))

    def __len__(self) -> int:
        return len(self._env.actions)

    @property
    def shape(self) -> tuple[int]:
        return (len(self._env.actions),)

    def __array__(self, dtype: Any = None, copy: bool | None = None) -> np.ndarray:
        mask = self._env.mask(self._cell).copy()
        return mask if dtype is None else mask.astype(dtype)


@dataclass(frozen=True)
class PendingGrasp:
    """A grasp trial begun (`GraspSearchEnv.begin_grasp`) whose outcome is still to come."""

    cell: Cell
    episode: int
    """The env's episode count when it was begun (the grasp's ``episode``)."""
    trial: int
    """Its trial number (the grasp's ``trial``)."""


def make_env(obj: GraspObject | str = "mug", **kwargs: Any) -> GraspSearchEnv:
    """Entry point of the registered env: an object or a built-in name / mesh path."""
    if isinstance(obj, str):
        from grasp_rl.objects import load_object

        obj = load_object(obj)
    return GraspSearchEnv(obj, **kwargs)
