"""One stage of the learner cascade while it runs: its env, its learners, its counters.

A `Stage` owns a `GraspSearchEnv` on its own lattice (with its own evaluator and cache)
and its learners: a `CascadeAgent`, or one `TDLambdaAgent` over whole cells when the
stages wrap the monolithic agent. Its episodes start at `starts` (drawn with the env's
generator) or, when that is None, at the env's approach poses. The env's episode and
trial counters continue those of the stages before, so that grasps carry run-wide
numbers.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from grasp_rl.agents import QTable, TDLambdaAgent
from grasp_rl.agents.cascade import CascadeAgent, CascadeEpisode
from grasp_rl.env import GraspSearchEnv
from grasp_rl.search.evaluation import GraspCollector
from grasp_rl.search.grid import Cell


def _cells(data: Any) -> list[Cell]:
    return [tuple(int(v) for v in c) for c in np.asarray(data).reshape(-1, 7)]


def _array(cells: list[Cell]) -> np.ndarray:
    return np.array(cells, dtype=np.int64).reshape(-1, 7)  # (n, 7)


def monolithic_episode(agent: TDLambdaAgent, env: GraspSearchEnv) -> CascadeEpisode:
    """One episode of a single TD(λ) learner over whole cells (as `TrainingRun` runs it),
    from the env's current cell; ends at the grasp, a dead end or ``env.config.max_steps``."""
    ep = CascadeEpisode(path=[env.cell], long_steps=[], outcome="step-limit")
    action = agent.begin_episode(env.cell, env.action_masks())
    moves = 0
    while action is not None:
        _, reward, terminated, truncated, info = env.step(action)
        ep.episode_return += reward
        if terminated:
            agent.step(reward, None, None, True)
            ep.outcome, ep.reward, ep.info = "grasp", float(reward), info
            ep.cutoff = agent.last_cutoff
            break
        moves += 1
        if env.cell != ep.path[-1]:
            ep.path.append(env.cell)
        action = agent.step(reward, env.cell, info["action_mask"], False)
        if truncated and action is not None:
            agent.end_episode()
            break
    else:
        ep.outcome = "dead-end"
    ep.long_steps.append(("monolithic", moves, "goal" if ep.outcome == "grasp" else ep.outcome))
    return ep


@dataclass
class Stage:
    """One stage of the cascade."""

    index: int
    """0-based."""
    env: GraspSearchEnv
    agent: CascadeAgent | TDLambdaAgent
    starts: list[Cell] | None
    """Where its episodes start (None: the env's approach poses)."""
    trials_before: int
    """Run-wide grasp trials when it began."""
    episodes: int = 0
    quiet: int = 0
    """Episodes in a row without a grasp trial."""
    finished: bool = False
    new_grasps: int = 0
    """Grasps it added to the run's grasp set."""
    found: list[Cell] = field(default_factory=list)
    """Its stable grasp cells, each once, in the order found (the next stage's starts)."""

    @property
    def grasp_trials(self) -> int:
        return self.env.grasp_trials - self.trials_before

    def tables(self) -> dict[str, QTable]:
        if isinstance(self.agent, CascadeAgent):
            return {name: a.table for name, a in self.agent.learners.items()}
        return {"monolithic": self.agent.table}

    def run_episode(self) -> CascadeEpisode:
        """Reset the env at a start and run one episode of the stage's learners."""
        env = self.env
        if self.starts:
            cell = self.starts[int(env.np_random.integers(len(self.starts)))]
            env.reset(options={"start_cell": cell})
        else:
            env.reset()
        if isinstance(self.agent, CascadeAgent):
            ep = self.agent.run_episode(env)
        else:
            ep = monolithic_episode(self.agent, env)
        self.episodes += 1
        if ep.outcome == "grasp":
            self.quiet = 0
            evaluation = ep.info["evaluation"]
            self.new_grasps += bool(ep.info["new_grasp"])
            if evaluation.stable and evaluation.cell not in self.found:
                self.found.append(evaluation.cell)
        else:
            self.quiet += 1
        return ep

    # -- outputs -------------------------------------------------------------------------
    def summary(self) -> dict[str, Any]:
        grid, tables = self.env.grid, self.tables()
        learners = {
            name: {"entries": t.entries, "states": t.n_states, "bytes": t.nbytes}
            for name, t in tables.items()
        }
        out: dict[str, Any] = {
            "stage": self.index + 1,
            "position_step": grid.config.position_step,
            "angle_step_deg": grid.config.angle_step_deg,
            "state_space_cells": grid.n_cells(),
            "start_poses": "approach" if self.starts is None else len(self.starts),
            "episodes": self.episodes,
            "grasp_trials": self.grasp_trials,
            "physics_evaluations": self.env.evaluator.physics_evaluations,
            "stable_cells": len(self.found),
            "new_grasps": self.new_grasps,
            "q_table_entries": sum(t.entries for t in tables.values()),
            "learners": learners,
            "finished": self.finished,
        }
        agent = self.agent
        if isinstance(agent, CascadeAgent):
            out["cutoffs"] = agent.rotation.counters.cutoffs
            out["exhausted_translation_goals"] = agent.counters.exhausted
            out["outcomes"] = dict(sorted(agent.counters.outcomes.items()))
            out["long_step_ends"] = dict(sorted(agent.counters.long_step_ends.items()))
        else:
            out["cutoffs"] = agent.counters.cutoffs
        return out

    # -- checkpoints ---------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        env = self.env
        return {
            "index": self.index,
            "starts": _array(self.starts or []),
            "approach": self.starts is None,
            "trials_before": self.trials_before,
            "episodes": self.episodes,
            "quiet": self.quiet,
            "finished": self.finished,
            "new_grasps": self.new_grasps,
            "found": _array(self.found),
            "seen": _array(sorted(env.collector._seen)),
            "agent": self.agent.state_dict(),
            "env": {
                "episodes": env.episodes,
                "grasp_trials": env.grasp_trials,
                "rng": env.np_random.bit_generator.state,
            },
            "evaluator": env.evaluator.state_dict(),
        }

    def load_state_dict(self, data: dict[str, Any]) -> None:
        """Restore what `state_dict` saved into this stage (same index, env and learners
        built as when it began); the env's collector keeps its grasp set."""
        if int(data["index"]) != self.index:
            raise ValueError(f"checkpoint of stage {data['index']} loaded into {self.index}")
        env = self.env
        env.episodes = int(data["env"]["episodes"])
        env.grasp_trials = int(data["env"]["grasp_trials"])
        bit_generator = np.random.PCG64()
        bit_generator.state = data["env"]["rng"]
        env.np_random = np.random.Generator(bit_generator)
        env.evaluator.load_state_dict(data["evaluator"])
        env.collector = GraspCollector(
            env.grid, env.collector.grasp_set, _seen=set(_cells(data["seen"]))
        )
        self.agent.load_state_dict(data["agent"])
        self.starts = None if data["approach"] else _cells(data["starts"])
        self.trials_before = int(data["trials_before"])
        self.episodes = int(data["episodes"])
        self.quiet = int(data["quiet"])
        self.finished = bool(data["finished"])
        self.new_grasps = int(data["new_grasps"])
        self.found = _cells(data["found"])
