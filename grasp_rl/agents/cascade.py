"""Cascaded translation and rotation learners: two small TD(λ) learners that take turns.

The monolithic agent learns one table over whole lattice cells (position, orientation,
spread) and all 15 actions. The cascade splits the search between two `TDLambdaAgent`s,
each with its own dynamic Q-table, traces and cutoff, its own actions and its own state
(`grasp_rl.agents.cascade_states`):

=============  ===================================  =====================================
learner        actions                              state key
=============  ===================================  =====================================
translation    +x -x +y -y +z -z +spread -spread,   ``(i, j, k, spread, approach)``:
               done                                 position and spread (what it moves)
                                                    and the side the palm faces
rotation       +roll -roll +pitch -pitch +yaw       ``(i, j, k, roll, pitch, yaw,
               -yaw, done                           spread)``: the whole cell
=============  ===================================  =====================================

``approach`` (0..5) is the object-frame axis nearest the palm's closing direction: the
coarse orientation class that gives the translations along the palm's axes a meaning. The
translation learner does not see the turn of the hand about that axis, so one of its
states stands for every turn of the hand at that position (4 cells on a 90° lattice):
what it learns is *where* grasps are.

**Long steps and the common goal.** An episode starts with the translation learner. A
learner acts until it chooses its goal action ``done`` (its long step ends); then the
other learner takes over. The episode reaches the *common goal* when a learner chooses
``done`` and the other learner's state is still the one in which it last chose ``done``
(it has not been disturbed): then the grasp is executed, and its reward is the terminal
reward of both learners' last transitions (their ``done``). A rotation that changes the
approach class, or any translation, disturbs the other learner, which is activated again
(its pending ``done`` becomes an ordinary transition with reward 0 to the state it
finds). A learner that does not reach its goal within its step limit, a dead end
(nothing selectable) or too many long steps end the episode without a grasp (truncated,
as the monolithic episode after its last move).

**Why the rotation learner sees the position.** The value cutoff removes a goal action
for good. A rotation state without the position would remove an orientation for *every*
position after one failed grasp. The rotation learner acts only at the positions where the
translation learner declared its goal, and rotations do not move the palm, so keying it by
the whole cell costs little (a few orientations per goal position, 7 actions each) and
makes its ``done`` stand for exactly one grasp: the cutoff on it is the method's cutoff,
unchanged (removed at once after a reward ≤ 0, after Q ≥ β·r otherwise).

**The translation learner's cutoff.** Its ``done`` stands for all the grasps the rotation
learner can reach from that state without disturbing it (the allowed turns about the
approach axis). Cutting it after one trial would discard the other turns; never cutting it
would bring the search back for good to positions whose grasps are all known. So it is
removed when it is *exhausted*: when the rotation learner's ``done`` has been cut in every
cell that the state stands for and that the rotation learner can reach (checked after each
episode). Its value still learns from every reward, so positions that gave misses are
avoided before they are exhausted.

Only ``done`` transitions that end in the grasp are terminal: the cutoff is suspended for
the others (a ``done`` the other learner answered by moving is not a grasp trial).

**Backstep punishment** (`backstep_reward`, the lecture's remedy for dead-end wandering):
a move into a state the learner was already in during this episode gets that (negative)
reward. Without it a learner can circle for good among states whose goals are used up:
with zero move rewards, circling is worth 0 and beats every negative value around.

The cascade drives any `SearchWorld` (what `grasp_rl.env.GraspSearchEnv` offers): no
simulator is imported here.
"""

from __future__ import annotations

import contextlib
from collections.abc import Generator, Hashable, Iterator, Mapping
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from grasp_rl.agents.cascade_states import (
    DONE,
    LEARNERS,
    ROTATIONS,
    TRANSLATIONS,
    LongStepEnd,
    Outcome,
    SearchWorld,
    approach_class,
    rotation_state,
    translation_state,
)
from grasp_rl.agents.config import TDLambdaConfig
from grasp_rl.agents.protocol import CutoffEvent, TableStats
from grasp_rl.agents.td_lambda import EpisodeContext, TDLambdaAgent
from grasp_rl.search.grid import Cell

__all__ = [
    "DONE",
    "LEARNERS",
    "ROTATIONS",
    "TRANSLATIONS",
    "CascadeAgent",
    "CascadeCounters",
    "CascadeEpisode",
    "SearchWorld",
    "approach_class",
    "rotation_state",
    "translation_state",
]


@dataclass
class CascadeCounters:
    """What the cascade has done, beyond each learner's own `AgentCounters`."""

    episodes: int = 0
    long_steps: int = 0
    grasps: int = 0
    """Episodes that reached the common goal (a grasp trial)."""
    exhausted: int = 0
    """Translation goals removed because every grasp they stand for was cut off."""
    outcomes: dict[str, int] = field(default_factory=dict)
    """Episodes by how they ended."""
    long_step_ends: dict[str, int] = field(default_factory=dict)
    """Long steps by how they ended."""


@dataclass
class CascadeEpisode:
    """What one episode of the cascade did."""

    path: list[Cell]
    """The cells visited, from the start cell on (consecutive duplicates dropped)."""
    long_steps: list[tuple[str, int, LongStepEnd]]
    """Per long step: the learner, its moves, how it ended."""
    outcome: Outcome
    reward: float | None = None
    """The grasp reward (None without a grasp)."""
    info: dict[str, Any] | None = None
    """The world's info of the grasp step."""
    cutoff: CutoffEvent | None = None
    """The rotation goal the value cutoff removed at the grasp, if any."""
    episode_return: float = 0.0


@dataclass(frozen=True)
class SuspendedEpisode:
    """A cascade episode set aside at its grasp (`CascadeAgent.suspend_episode`)."""

    steps: Generator[int, Any, None]
    episode: CascadeEpisode
    translation: EpisodeContext
    rotation: EpisodeContext


class _Learner:
    """One TD(λ) learner: its actions, its state encoding and its long-step limit."""

    def __init__(self, name: str, moves: tuple[str, ...], agent: TDLambdaAgent, limit: int):
        self.name = name
        self.moves = moves
        self.done = len(moves)
        self.agent = agent
        self.limit = limit
        self._index: tuple[tuple[str, ...], list[int | None]] | None = None

    def env_indices(self, world: SearchWorld) -> list[int | None]:
        if self._index is None or self._index[0] != world.actions:
            names = world.actions
            self._index = (names, [names.index(m) if m in names else None for m in self.moves])
        return self._index[1]

    def encode(self, world: SearchWorld, cell: Cell) -> Hashable:
        if self.name == "translation":
            return translation_state(world.grid, cell)
        return rotation_state(world.grid, cell)

    def mask(self, world: SearchWorld, cell: Cell) -> _LearnerMask:
        """(len(moves) + 1,): the world's mask of this learner's moves, done always; each
        entry read from the world when the learner's choice needs it."""
        return _LearnerMask(world, cell, self.env_indices(world))


class _LearnerMask:
    """A learner's view of the world's mask at one cell, read entry by entry."""

    __slots__ = ("_cell", "_indices", "_world")

    def __init__(self, world: SearchWorld, cell: Cell, indices: list[int | None]) -> None:
        self._world, self._cell, self._indices = world, cell, indices

    def __len__(self) -> int:
        return len(self._indices) + 1

    def __getitem__(self, a: int) -> int:
        if a == len(self._indices):
            return 1  # done
        index = self._indices[a]
        return 0 if index is None else int(world_allows(self._world, self._cell, index))

    def __array__(self, dtype: Any = None, copy: bool | None = None) -> np.ndarray:
        out = np.array([self[a] for a in range(len(self))], dtype=np.int8)
        return out if dtype is None else out.astype(dtype)


def world_allows(world: SearchWorld, cell: Cell, index: int) -> bool:
    """Entry `index` of the world's mask at `cell` (worked out alone where the world can)."""
    allowed = getattr(world, "allowed_action", None)
    if allowed is not None:
        return bool(allowed(cell, index))
    return bool(world.mask(cell)[index])


@contextlib.contextmanager
def _cutoff_suspended(agent: TDLambdaAgent) -> Iterator[None]:
    saved = agent.grasp_actions
    agent.grasp_actions = frozenset()
    try:
        yield
    finally:
        agent.grasp_actions = saved


class CascadeAgent:
    """A translation and a rotation learner (`TDLambdaAgent`s) that take turns.

    `config` holds both learners' hyperparameters (each learner keeps its own ε schedule
    over its own episodes). `translation_steps` and `rotation_steps` limit the moves of
    one long step, `long_steps` the long steps of an episode; `backstep_reward` (≤ 0) is
    the reward of a move back into a state of the same episode. Seeds: the translation
    learner gets `seed`, the rotation learner ``seed + 1``. See the module docstring for
    states, goals and the cutoff.
    """

    def __init__(
        self,
        config: TDLambdaConfig | None = None,
        *,
        translation_steps: int = 20,
        rotation_steps: int = 8,
        long_steps: int = 6,
        backstep_reward: float = -1.0,
        seed: int | None = None,
        world: SearchWorld | None = None,
    ) -> None:
        for name, value in (
            ("translation_steps", translation_steps),
            ("rotation_steps", rotation_steps),
            ("long_steps", long_steps),
        ):
            if value < 1:
                raise ValueError(f"{name} must be >= 1, got {value}")
        if not (np.isfinite(backstep_reward) and backstep_reward <= 0):
            raise ValueError(f"backstep_reward must be <= 0, got {backstep_reward}")
        config = config or TDLambdaConfig()
        self.config = config
        self.long_step_limit = int(long_steps)
        self.backstep_reward = float(backstep_reward)
        seeds = (None, None) if seed is None else (seed, seed + 1)
        n_t, n_r = len(TRANSLATIONS), len(ROTATIONS)
        # The translation goal is never cut by the value rule (it aliases several grasps).
        self.translation = TDLambdaAgent(n_t + 1, (), config, seed=seeds[0])
        self.rotation = TDLambdaAgent(n_r + 1, {n_r}, config, seed=seeds[1])
        self._learners = (
            _Learner("translation", TRANSLATIONS, self.translation, int(translation_steps)),
            _Learner("rotation", ROTATIONS, self.rotation, int(rotation_steps)),
        )
        self.tally = CascadeCounters()
        self.world = world
        """Where `begin_episode` / `step` episodes run (the env the loop steps): the cascade
        reads its lattice, its current cell and the masks of neighbouring cells from it."""
        self.last_episode: CascadeEpisode | None = None
        self._steps: Generator[int, Any, None] | None = None

    # -- sizes ---------------------------------------------------------------------------
    @property
    def learners(self) -> dict[str, TDLambdaAgent]:
        return {"translation": self.translation, "rotation": self.rotation}

    @property
    def epsilon(self) -> float:
        return self.translation.epsilon

    # -- an episode ----------------------------------------------------------------------
    def run_episode(self, world: SearchWorld) -> CascadeEpisode:
        """Run one episode from the world's current cell (reset it first), stepping the
        world itself."""
        if world.cell is None:
            raise RuntimeError("the world has no current cell: reset it first")
        ep = CascadeEpisode(path=[world.cell], long_steps=[], outcome="long-step-limit")
        steps = self._episode(world, ep)
        try:
            action = next(steps)
            while True:
                action = steps.send(world.step(action))
        except StopIteration:
            pass
        return ep

    # -- the Agent protocol (grasp_rl.agents.protocol) ----------------------------------
    def begin_episode(self, observation: np.ndarray, info: Mapping[str, Any]) -> int | None:
        """Start an episode in the bound world's current cell; the first env action."""
        world = self._bound()
        self.end_episode()
        self.last_episode = CascadeEpisode(
            path=[world.cell], long_steps=[], outcome="long-step-limit"
        )
        self._steps = self._episode(world, self.last_episode)
        return self._advance(None)

    def step(
        self,
        reward: float,
        observation: np.ndarray,
        info: Mapping[str, Any],
        terminated: bool,
        truncated: bool,
    ) -> int | None:
        """The outcome of the last env action; the next env action or None (episode over).
        The cascade ends its episodes by its own limits (long steps, moves per long step);
        a truncation by the env ends it too."""
        if self._steps is None:
            raise RuntimeError("step() called outside an episode: call begin_episode() first")
        if truncated and not terminated:
            self.end_episode()
            return None
        return self._advance((observation, reward, terminated, truncated, info))

    def end_episode(self) -> None:
        """Abandon the running episode, if any (its learners close their episodes)."""
        if self._steps is not None:
            self._steps.close()  # runs the episode's bookkeeping (GeneratorExit)
            self._steps = None

    def suspend_episode(self) -> SuspendedEpisode:
        """Set the running episode aside at its grasp (the action just returned), so that
        others can run while its outcome is computed elsewhere; `resume_episode` continues
        it, and the next `step` gives it the grasp's result."""
        if self._steps is None or self.last_episode is None:
            raise RuntimeError("suspend_episode() outside an episode")
        token = SuspendedEpisode(
            self._steps,
            self.last_episode,
            self.translation.detach_episode(),
            self.rotation.detach_episode(),
        )
        self._steps = None
        return token

    def resume_episode(self, token: SuspendedEpisode) -> None:
        """Continue an episode set aside by `suspend_episode` (none may be running)."""
        if self._steps is not None:
            raise RuntimeError("resume_episode() during an episode: end it first")
        self.translation.attach_episode(token.translation)
        self.rotation.attach_episode(token.rotation)
        self._steps, self.last_episode = token.steps, token.episode

    def _advance(self, result: Any) -> int | None:
        assert self._steps is not None
        try:
            return next(self._steps) if result is None else self._steps.send(result)
        except StopIteration:
            self._steps = None
            return None

    def _bound(self) -> SearchWorld:
        if self.world is None:
            raise RuntimeError("the cascade needs its world for episodes: CascadeAgent(world=env)")
        if self.world.cell is None:
            raise RuntimeError("the world has no current cell: reset it first")
        return self.world

    @property
    def exploration(self) -> float:
        return self.epsilon

    @property
    def last_cutoff(self) -> CutoffEvent | None:
        ep = self.last_episode
        return None if ep is None else ep.cutoff

    def tables(self) -> dict[str, TableStats]:
        return {
            name: TableStats(a.table.entries, a.table.n_states, a.table.nbytes)
            for name, a in self.learners.items()
        }

    def counters(self) -> dict[str, Any]:
        c = self.tally
        return {
            "cutoffs": self.rotation.counters.cutoffs,
            "exhausted_translation_goals": c.exhausted,
            "outcomes": dict(sorted(c.outcomes.items())),
            "long_step_ends": dict(sorted(c.long_step_ends.items())),
        }

    # -- an episode, as a generator of env actions ---------------------------------------
    def _episode(self, world: SearchWorld, ep: CascadeEpisode) -> Generator[int, Any, None]:
        """Yield the env actions of one episode; each yield receives the env's step result
        ``(obs, reward, terminated, truncated, info)``."""
        goal: list[Hashable | None] = [None, None]  # state at its last done, while it holds
        declared: list[tuple[Hashable, Cell]] = []  # translation goals of this episode
        visited: tuple[set, set] = (set(), set())  # each learner's states this episode
        active = 0
        try:
            for _ in range(self.long_step_limit):
                learner, other = self._learners[active], self._learners[1 - active]
                moves, end = yield from self._long_step(world, learner, ep, visited[active])
                ep.long_steps.append((learner.name, moves, end))
                self.tally.long_steps += 1
                ends = self.tally.long_step_ends
                ends[end] = ends.get(end, 0) + 1
                if end != "goal":
                    ep.outcome = end
                    break
                here = learner.encode(world, world.cell)
                goal[active] = here
                if learner is self._learners[0]:
                    declared.append((here, world.cell))
                other_goal = goal[1 - active]
                if other_goal is not None and other.encode(world, world.cell) == other_goal:
                    yield from self._grasp(world, ep)
                    return
                goal[1 - active] = None  # disturbed (or not active yet): it acts next
                active = 1 - active
        except GeneratorExit:  # the loop abandoned the episode
            ep.outcome = "truncated"
            raise
        finally:
            if ep.outcome != "grasp":
                for x in self._learners:
                    if x.agent.in_episode:
                        x.agent.end_episode()
            self.tally.episodes += 1
            outcomes = self.tally.outcomes
            outcomes[ep.outcome] = outcomes.get(ep.outcome, 0) + 1
            for state, cell in declared:
                self._cut_exhausted(world, state, cell)

    def _long_step(
        self, world: SearchWorld, learner: _Learner, ep: CascadeEpisode, visited: set
    ) -> Generator[int, Any, tuple[int, LongStepEnd]]:
        """Let `learner` act until it chooses done or fails; (moves made, how it ended)."""
        agent, cell = learner.agent, world.cell
        state, mask = learner.encode(world, cell), learner.mask(world, cell)
        visited.add(state)
        if agent.in_episode:  # its done is pending, and it was not a grasp
            with _cutoff_suspended(agent):
                action = agent.step(0.0, state, mask, False)
        else:
            action = agent.begin_episode(state, mask)
        moves = 0
        indices = learner.env_indices(world)
        while action is not None and action != learner.done:
            if moves == learner.limit:
                agent.end_episode()  # truncated, as an episode after its last move
                return moves, "step-limit"
            _, reward, _, _, _ = yield indices[action]
            moves += 1
            if world.cell != ep.path[-1]:
                ep.path.append(world.cell)
            state = learner.encode(world, world.cell)
            if state in visited:  # a backstep
                reward += self.backstep_reward
            visited.add(state)
            ep.episode_return += reward
            action = agent.step(reward, state, learner.mask(world, world.cell), False)
        return moves, "dead-end" if action is None else "goal"

    def _grasp(self, world: SearchWorld, ep: CascadeEpisode) -> Generator[int, Any, None]:
        _, reward, terminated, _, info = yield world.grasp_action
        if not terminated:
            raise RuntimeError("the world's grasp action did not end the episode")
        self.translation.step(reward, None, None, True)
        self.rotation.step(reward, None, None, True)
        ep.outcome, ep.reward, ep.info = "grasp", float(reward), info
        ep.cutoff = self.rotation.last_cutoff
        ep.episode_return += reward
        self.tally.grasps += 1

    def _cut_exhausted(self, world: SearchWorld, state: Hashable, cell: Cell) -> None:
        """Remove the translation goal `state` when every grasp it stands for is cut off."""
        table = self.translation.table
        if table.is_removed(state, self._learners[0].done):
            return
        rotation = self._learners[1]
        indices = rotation.env_indices(world)
        seen, todo = {cell}, [cell]
        while todo:
            c = todo.pop()
            if not self.rotation.table.is_removed(rotation.encode(world, c), rotation.done):
                return
            for name, index in zip(rotation.moves, indices, strict=True):
                if index is None or not world_allows(world, c, index):
                    continue
                n = world.grid.move(c, name)
                if n is not None and n not in seen and translation_state(world.grid, n) == state:
                    seen.add(n)
                    todo.append(n)
        self.translation.remove_action(state, self._learners[0].done)
        self.tally.exhausted += 1

    # -- checkpoints ---------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        counters = asdict(self.tally)
        return {
            "translation": self.translation.state_dict(),
            "rotation": self.rotation.state_dict(),
            "counters": counters,
        }

    def load_state_dict(self, data: dict[str, Any]) -> None:
        self.translation.load_state_dict(data["translation"])
        self.rotation.load_state_dict(data["rotation"])
        c = data["counters"]
        self.tally = CascadeCounters(
            episodes=int(c["episodes"]),
            long_steps=int(c["long_steps"]),
            grasps=int(c["grasps"]),
            exhausted=int(c["exhausted"]),
            outcomes={str(k): int(v) for k, v in c["outcomes"].items()},
            long_step_ends={str(k): int(v) for k, v in c["long_step_ends"].items()},
        )
