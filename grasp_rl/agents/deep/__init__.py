"""A deep Q-learner over cell features (torch, an optional extra: ``pip install -e ".[deep]"``).

- `DQNConfig` (`config`): the hyperparameters, the ``[dqn]`` config section;
- `ReplayBuffer` (`replay`): transitions in numpy arrays;
- `QNetwork` (`network`): the MLP from features to one value per action;
- `DQNLearner` / `DQNAgent` (`agent`): masked double DQN with a target network, and the
  `grasp_rl.agents.protocol.Agent` over one env (several agents may share one learner, as
  pretraining over several objects does);
- `weights`: weights files (torch state dicts, read with ``weights_only=True``).

This package and `config`, `replay` and `errors` import without torch; `require_torch` says
in one line how to install it. The features themselves come from the env
(`grasp_rl.search.features`), so the agent needs nothing but what the env gives.
"""

from grasp_rl.agents.deep.config import DQNConfig
from grasp_rl.agents.deep.errors import TorchMissing, WeightsError, require_torch
from grasp_rl.agents.deep.replay import ReplayBuffer

__all__ = ["DQNConfig", "ReplayBuffer", "TorchMissing", "WeightsError", "require_torch"]
