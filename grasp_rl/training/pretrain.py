"""Pretraining: one deep Q-network over several objects, for `grasp-rl train --init`.

One `DQNLearner` (network, target, optimizer, replay buffer, ε schedule) and one `DQNAgent`
per object, each in its own `GraspSearchEnv` with its own cut grasps; episodes go round the
objects in turn, each object until it has spent ``config.budget`` grasp trials (or
``config.episodes`` episodes), so the network sees every object alike. The features are
relative to each object's frame and size (`grasp_rl.search.features`), which is what lets
what is learned on one object mean something on another.

The result is a weights file (`grasp_rl.agents.deep.weights`) with what it was trained on
in its ``meta``. Ctrl-C stops after the episode in progress and still writes the weights
(before the first episode has ended it stops at once: there is nothing to write yet).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tqdm import tqdm

from grasp_rl.agents.deep.errors import require_torch
from grasp_rl.core.errors import ConfigError
from grasp_rl.core.interrupt import deferred_interrupt
from grasp_rl.env import GraspSearchEnv
from grasp_rl.training.config import TrainConfig
from grasp_rl.training.dqn import METHOD, read_init
from grasp_rl.training.loop import agent_episode
from grasp_rl.training.run import load_run_object


@dataclass
class PretrainResult:
    weights: Path
    objects: list[dict[str, Any]]
    """Per object: name, episodes, grasp_trials, physics_evaluations, distinct_grasps."""
    interrupted: bool
    wall_time_s: float


def pretrain(
    config: TrainConfig, objects: Sequence[str], out: Path, *, progress: bool = True
) -> PretrainResult:
    """Train one network on `objects` (built-in names or mesh files; the other settings of
    ``config.object`` apply to each) and write its weights to `out`."""
    require_torch("grasp-rl pretrain")
    from grasp_rl.agents.deep.agent import DQNAgent, DQNLearner
    from grasp_rl.agents.deep.weights import save_weights

    if not objects:
        raise ConfigError("pretrain needs at least one object")
    config = dataclasses.replace(config, method=METHOD)
    envs = [
        GraspSearchEnv(
            load_run_object(
                dataclasses.replace(config, object=dataclasses.replace(config.object, name=name))
            ),
            config=config.env,
            grid_config=config.grid,
            reward_config=config.reward,
        )
        for name in objects
    ]
    learner = DQNLearner(envs[0].feature_names, envs[0].actions, config.dqn, seed=config.seed)
    if config.dqn.init is not None:
        learner.load_weights(read_init(Path(config.dqn.init)))
    agents = [
        DQNAgent(learner, env.features, env.grasp_action, cutoff=config.agent.cutoff)
        for env in envs
    ]
    episodes = [0] * len(envs)
    budget = config.budget

    def done(i: int) -> bool:
        spent = budget is not None and envs[i].grasp_trials >= budget
        return spent or episodes[i] >= config.episodes

    total = budget * len(envs) if budget is not None else config.episodes * len(envs)
    bar = tqdm(total=total, unit="trial" if budget else "ep", disable=not progress)
    started = time.perf_counter()
    interrupted = False
    with bar, deferred_interrupt(immediate=lambda: sum(episodes) == 0) as stop:
        while not interrupted and not all(done(i) for i in range(len(envs))):
            for i, (env, agent) in enumerate(zip(envs, agents, strict=True)):
                if done(i):
                    continue
                before = env.grasp_trials
                agent_episode(env, agent, seed=config.seed if episodes[i] == 0 else None)
                episodes[i] += 1
                bar.update(env.grasp_trials - before if budget else 1)
                if stop.requested:
                    interrupted = True
                    break
    wall = time.perf_counter() - started
    table = [
        {
            "object": env.obj.name,
            "episodes": episodes[i],
            "grasp_trials": env.grasp_trials,
            "physics_evaluations": env.evaluator.physics_evaluations,
            "distinct_grasps": env.distinct_grasps,
        }
        for i, env in enumerate(envs)
    ]
    weights = dataclasses.replace(
        learner.weights(),
        meta={
            "objects": table,
            "seed": config.seed,
            "budget": budget,
            "interrupted": interrupted,
            "wall_time_s": round(wall, 3),
            "dqn_updates": learner.updates,
        },
    )
    save_weights(out, weights)
    return PretrainResult(out, table, interrupted, wall)
