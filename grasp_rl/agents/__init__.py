"""Tabular TD(λ) learning over a dynamic Q-table with the automatic value cutoff.

Pure Python/numpy; no simulator. The pieces are reusable on their own (a cascade of
learners builds one `QTable`, `EligibilityTraces` and `ValueCutoff` per learner):

- `QTable`: values only for visited states and their available actions; removal for good.
- `EligibilityTraces`: sparse replacing/accumulating traces.
- `ValueCutoff`: the rule that removes grasps once known (or known to be bad).
- `EpsilonSchedule`: ε per episode (constant, linear, exponential).
- `TDLambdaAgent` / `TDLambdaConfig`: SARSA(λ) or Watkins' Q(λ) built from them.
- `CascadeAgent`: a translation and a rotation learner (two `TDLambdaAgent`s) in turns.
- `Agent`: what the training loop needs of any agent (`grasp_rl.agents.protocol`).
"""

from grasp_rl.agents.cascade import CascadeAgent
from grasp_rl.agents.config import TDLambdaConfig
from grasp_rl.agents.cutoff import ValueCutoff
from grasp_rl.agents.exceptions import NoActionAvailable
from grasp_rl.agents.qtable import QTable
from grasp_rl.agents.schedules import EpsilonSchedule
from grasp_rl.agents.serialize import decode_keys, encode_keys
from grasp_rl.agents.td_lambda import AgentCounters, CutoffEvent, TDLambdaAgent
from grasp_rl.agents.traces import EligibilityTraces

__all__ = [
    "AgentCounters",
    "CascadeAgent",
    "CutoffEvent",
    "EligibilityTraces",
    "EpsilonSchedule",
    "NoActionAvailable",
    "QTable",
    "TDLambdaAgent",
    "TDLambdaConfig",
    "ValueCutoff",
    "decode_keys",
    "encode_keys",
]
