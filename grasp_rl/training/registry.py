"""The search methods by name: what `train`, `bench`, `batch`, config loading, `--resume`,
summaries and the Rerun log look up, so that none of them branches on a class.

A method is a `Method`: its run class (the `grasp_rl.training.run.Run` protocol), and for
methods that drive an agent through the env (`grasp_rl.training.agent_run.AgentRun`) the
factory that builds the agent. Run classes and factories may be given as ``"module:name"``
strings, imported on first use, so that reading a config imports no simulator.

Adding a method: write its run class or its agent (`grasp_rl.agents.protocol.Agent`) in its
own module and add one `register(Method(...))` line below (or call `register` from your own
code before the run starts).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from grasp_rl.core.errors import ConfigError

if TYPE_CHECKING:
    from grasp_rl.agents.protocol import Agent
    from grasp_rl.env import GraspSearchEnv
    from grasp_rl.training.config import TrainConfig

AgentFactory = Callable[["GraspSearchEnv", "TrainConfig", int], "Agent"]
"""``(env, config, seed) -> Agent``."""


@dataclass(frozen=True)
class Method:
    """One search method."""

    name: str
    """What `--method` and ``method = ...`` in a config file say."""
    summary: str
    """One line for `--help` and the README."""
    run: str | type
    """The run class (``"module:Class"`` or the class)."""
    agent: str | AgentFactory | None = None
    """For `AgentRun` methods: the agent factory (``"module:function"`` or the callable)."""
    sections: tuple[str, ...] = ()
    """The config sections (fields of `TrainConfig`) the method reads besides the common
    ones (object, grid, env, reward)."""
    uses_cutoff: bool = False
    """The method has the value cutoff (``--no-cutoff`` applies to it)."""
    learns: bool = True
    """False for baselines that do not learn (no agent table, no episodes)."""
    parallel: bool = False
    """Its grasp evaluations can run in worker processes (``workers``,
    grasp_rl.training.inflight)."""

    def run_class(self) -> type:
        return _resolve(self.run)

    def agent_factory(self) -> AgentFactory:
        if self.agent is None:
            raise ConfigError(f"method {self.name!r} has no agent")
        return _resolve(self.agent)


def _resolve(target: Any) -> Any:
    if not isinstance(target, str):
        return target
    module, _, name = target.partition(":")
    return getattr(importlib.import_module(module), name)


_METHODS: dict[str, Method] = {}


def register(method: Method, *, replace: bool = False) -> Method:
    """Add `method` to the registry (a name already taken needs `replace`)."""
    if method.name in _METHODS and not replace:
        raise ValueError(f"a method named {method.name!r} is already registered")
    _METHODS[method.name] = method
    return method


def unregister(name: str) -> None:
    _METHODS.pop(name, None)


def names() -> tuple[str, ...]:
    """Registered method names, in registration order (the default first)."""
    return tuple(_METHODS)


def get(name: str) -> Method:
    """The method called `name`; a ConfigError listing the known ones otherwise."""
    try:
        return _METHODS[name]
    except KeyError:
        raise ConfigError(f"unknown method {name!r}; known: {', '.join(_METHODS)}") from None


DEFAULT_METHOD = "cascade"

# -- the registry ------------------------------------------------------------------------
register(
    Method(
        "cascade",
        "translation and rotation learners (TD(lambda), value cutoff), coarse to fine",
        "grasp_rl.training.cascade:CascadeRun",
        sections=("agent", "cascade"),
        uses_cutoff=True,
        parallel=True,
    )
)
register(
    Method(
        "td-lambda",
        "one TD(lambda) learner over whole lattice cells, value cutoff (the paper's baseline)",
        "grasp_rl.training.agent_run:AgentRun",
        agent="grasp_rl.training.agent_run:tabular_agent",
        sections=("agent", "tabular"),
        uses_cutoff=True,
    )
)
register(
    Method(
        "brute-force",
        "every reachable cell in the lattice's fixed order (baseline, no learning)",
        "grasp_rl.training.brute_force:BruteForceRun",
        learns=False,
    )
)
register(
    Method(
        "dqn",
        "masked double DQN over features of the hand-object geometry (torch, [deep] extra)",
        "grasp_rl.training.agent_run:AgentRun",
        agent="grasp_rl.training.dqn:dqn_agent",
        sections=("dqn",),
        uses_cutoff=True,
    )
)
register(
    Method(
        "random",
        "uniformly random reachable cells of the lattice, without replacement (baseline)",
        "grasp_rl.training.baselines:RandomRun",
        learns=False,
    )
)
register(
    Method(
        "surface",
        "palm on the normal of a random surface point, continuous poses (baseline)",
        "grasp_rl.training.baselines:SurfaceRun",
        sections=("surface",),
        learns=False,
    )
)
register(
    Method(
        "annealing",
        "GraspIt!'s simulated annealing on the contact energy, continuous poses (baseline)",
        "grasp_rl.training.baselines:AnnealingRun",
        sections=("annealing",),
        learns=False,
    )
)
