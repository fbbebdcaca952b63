"""The ``dqn`` method: the deep Q-learner (`grasp_rl.agents.deep`) as an `AgentRun` agent, and
where its starting weights come from (``[dqn] init``, ``grasp-rl train --init``).

torch is imported only when a dqn agent is built: without it, the method says in one line
how to install the extra, and every other method runs as before.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from grasp_rl.agents.deep.errors import WeightsError, require_torch
from grasp_rl.core.checkpoint import read_checkpoint
from grasp_rl.core.configio import load_toml
from grasp_rl.core.errors import ConfigError
from grasp_rl.training import rundir
from grasp_rl.training.config import TrainConfig

if TYPE_CHECKING:
    from grasp_rl.agents.deep.agent import DQNAgent
    from grasp_rl.agents.deep.weights import Weights
    from grasp_rl.env import GraspSearchEnv

METHOD = "dqn"


def read_init(path: Path) -> Weights:
    """The weights at `path`: a weights file (`grasp-rl pretrain`), or a dqn run folder (its
    checkpoint's network). A `WeightsError` (one line) for anything else."""
    require_torch("--init")
    from grasp_rl.agents.deep.weights import Weights, load_weights

    if not path.is_dir():
        return load_weights(path)
    if not all((path / name).is_file() for name in (rundir.CONFIG, rundir.CHECKPOINT)):
        raise WeightsError(
            f"--init {path} is a folder but not a run (no {rundir.CONFIG} or "
            f"{rundir.CHECKPOINT}); give a {METHOD} run folder or a weights file"
        )
    try:
        method = load_toml(TrainConfig, path / rundir.CONFIG).method
    except ConfigError as exc:
        raise WeightsError(f"--init {path}: {exc}") from None
    if method != METHOD:
        raise WeightsError(
            f"--init {path} is a {method} run; give a {METHOD} run folder or a weights file"
        )
    state = read_checkpoint(path / rundir.CHECKPOINT, METHOD)
    return Weights.from_state(state["agent"]["learner"], str(path))


def check_init(config: TrainConfig, path: Path) -> Weights:
    """The weights at `path`, checked to fit the network `config` builds."""
    from grasp_rl.search.features import FEATURE_NAMES

    weights = read_init(path)
    weights.check_fits(FEATURE_NAMES, config.env.actions, config.dqn.hidden)
    return weights


def dqn_agent(env: GraspSearchEnv, config: TrainConfig, seed: int) -> DQNAgent:
    """The ``dqn`` method's agent: masked double DQN over the env's cell features, the
    grasp of a tried cell masked (``agent.cutoff``), starting from ``dqn.init`` if set."""
    require_torch()
    from grasp_rl.agents.deep.agent import DQNAgent, DQNLearner

    learner = DQNLearner(env.feature_names, env.actions, config.dqn, seed=seed)
    init = config.dqn.init
    return DQNAgent(
        learner,
        env.features,
        env.grasp_action,
        cutoff=config.agent.cutoff,
        init=None if init is None else (lambda: read_init(Path(init))),
    )
