"""The full configuration of a training or benchmark run (written to ``DIR/config.toml``)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from grasp_rl.agents import EpsilonSchedule, TDLambdaConfig
from grasp_rl.agents.deep.config import DQNConfig
from grasp_rl.agents.tabular import TabularOptions
from grasp_rl.core.cores import available_cores
from grasp_rl.core.errors import ConfigError
from grasp_rl.env import EnvConfig
from grasp_rl.search.baselines.annealing import AnnealingConfig
from grasp_rl.search.baselines.surface import SurfaceConfig
from grasp_rl.search.grid import GridConfig
from grasp_rl.search.reward import RewardConfig
from grasp_rl.training import registry


@dataclass(frozen=True)
class ObjectConfig:
    """Which object, and how to load it (grasp_rl.objects.load_object)."""

    name: str = "mug"
    """A built-in name (``grasp-rl objects``) or the path of a mesh file."""
    scale: float = 1.0
    """Scale of a mesh file (e.g. 0.001 for millimetres)."""
    mass: float | None = None
    """Mass in kg; default: the built-in's mass, or from the density."""
    density: float | None = None
    """Density in kg/m^3 (instead of mass)."""
    keep_orientation: bool = False
    """Keep a mesh file's orientation instead of turning it onto its most stable rest pose."""
    any_size: bool = False
    """Load an object larger than 1 m or smaller than 5 mm (refused otherwise, as a likely
    unit mistake: grasp_rl.objects.load.check_size)."""


@dataclass(frozen=True)
class CascadeConfig:
    """The learner cascade (``method = "cascade"``, grasp_rl.training.cascade)."""

    stages: int = 3
    """Stages from coarse to fine; the last one searches on `TrainConfig.grid` (3: 4 cm, 2 cm,
    then the default 1 cm lattice)."""
    position_factor: float = 0.5
    """Position step of a stage over that of the stage before, in (0, 1]."""
    angle_factor: float = 1.0
    """Angle step of a stage over that of the stage before, in (0, 1] (every stage's angle
    step must divide 90 degrees)."""
    shares: tuple[float, ...] = ()
    """Fraction of the episodes and of the trial budget per stage (empty: equal shares)."""
    split: bool = True
    """True: a translation and a rotation learner per stage; False: one TD(lambda) learner
    over whole cells per stage (the stages around the monolithic agent)."""
    translation_steps: int = 20
    """Moves of the translation learner per long step before the episode is cut off."""
    rotation_steps: int = 8
    """Moves of the rotation learner per long step before the episode is cut off."""
    long_steps: int = 6
    """Long steps (both learners together) per episode before it is cut off."""
    backstep_reward: float = -1.0
    """Reward of a cascaded learner's move back to a state it was in this episode (the
    backstep punishment: without it a learner may circle for good among states whose
    goal is used up, as circling at reward 0 beats every negative value)."""
    patience: int = 1000
    """A stage ends after this many episodes in a row without a grasp trial."""

    def __post_init__(self) -> None:
        if self.stages < 1:
            raise ConfigError(f"cascade.stages must be >= 1, got {self.stages}")
        for name in ("position_factor", "angle_factor"):
            value = getattr(self, name)
            if not (math.isfinite(value) and 0.0 < value <= 1.0):
                raise ConfigError(f"cascade.{name} must lie in (0, 1], got {value}")
        shares = self.shares
        if shares and (
            len(shares) != self.stages
            or any(not (math.isfinite(x) and x > 0) for x in shares)
            or not math.isclose(sum(shares), 1.0, abs_tol=1e-9)
        ):
            raise ConfigError(
                f"cascade.shares must be {self.stages} positive fractions summing to 1 "
                f"(or empty for equal shares), got {list(shares)}"
            )
        if not (math.isfinite(self.backstep_reward) and self.backstep_reward <= 0):
            raise ConfigError(f"cascade.backstep_reward must be <= 0, got {self.backstep_reward}")
        for name in ("translation_steps", "rotation_steps", "long_steps", "patience"):
            if getattr(self, name) < 1:
                raise ConfigError(f"cascade.{name} must be >= 1, got {getattr(self, name)}")


DEFAULT_BUDGET = 3500
"""Grasp trials of `grasp-rl train`: the search takes about two minutes of one core on the mug."""


def default_grid() -> GridConfig:
    """The lattice of `grasp-rl train`: 1 cm, 30°, five spreads (chosen by measurement on the
    mug and the phone: the most grasps that hold in all six directions per CPU-minute of the
    candidates; the measurement is in the README)."""
    return GridConfig(
        position_step=0.01, angle_step_deg=30.0, spread_levels_deg=(0.0, 45.0, 90.0, 135.0, 180.0)
    )


REMEDIED_TABULAR = TabularOptions(
    move_reward=-0.1, grasp_start_p=0.9, start_at_contacts=True, random_start_p=0.5
)
"""The ``td-lambda`` remedies that found the most grasps on the default lattice (mug: 1 -> 335
stable grasps in 2000 trials; docs/results_monolithic.md)."""


def default_agent() -> TDLambdaConfig:
    """Hyperparameters that find grasps on the built-ins within the default budget."""
    return TDLambdaConfig(
        alpha=0.5,
        gamma=0.9,
        lam=0.8,
        epsilon=EpsilonSchedule.linear(0.3, 0.05, 1000),
    )


@dataclass(frozen=True)
class TrainConfig:
    """Everything a run depends on; the same config and seed give the same run."""

    object: ObjectConfig = field(default_factory=ObjectConfig)
    grid: GridConfig = field(default_factory=default_grid)
    env: EnvConfig = field(default_factory=lambda: EnvConfig(lazy_masks=True))
    agent: TDLambdaConfig = field(default_factory=default_agent)
    reward: RewardConfig = field(default_factory=RewardConfig)
    method: str = registry.DEFAULT_METHOD
    """Search method, a name of `grasp_rl.training.registry` (``grasp-rl train --help``
    lists them): ``cascade`` (translation and rotation learners, coarse to fine; see
    `cascade`), ``td-lambda`` (one learner), ``brute-force`` (every cell in order), and the
    baselines ``random``, ``surface`` and ``annealing`` (grasp_rl.training.baselines)."""
    episodes: int = 200_000
    """Most episodes to run (the budget of grasp trials usually ends a run first)."""
    budget: int | None = DEFAULT_BUDGET
    """Stop after this many grasp trials (None: no limit; brute force: every cell)."""
    seed: int = 0
    """Seeds the agent's choices and the env's start poses."""
    checkpoint_every: int = 250
    """Episodes between checkpoints (and on finish or Ctrl-C)."""
    workers: int = 1
    """Processes that simulate grasps while the search goes on (grasp_rl.training.inflight;
    methods with ``parallel`` in the registry, the cascade): 1 = none (all in this process),
    0 = one per CPU core (``grasp-rl train`` without ``--workers`` or ``--config`` writes the
    count of cores). A run is reproducible for the same seed and worker count."""
    cascade: CascadeConfig = field(default_factory=CascadeConfig)
    """Settings of the ``cascade`` method (ignored by the others)."""
    surface: SurfaceConfig = field(default_factory=SurfaceConfig)
    """Settings of the ``surface`` baseline: stand-off range, spread resolution."""
    annealing: AnnealingConfig = field(default_factory=AnnealingConfig)
    """Settings of the ``annealing`` baseline: GraspIt!'s schedule, steps per run, best list."""
    tabular: TabularOptions = field(default_factory=lambda: REMEDIED_TABULAR)
    """Remedies of the ``td-lambda`` method on large lattices (grasp_rl.agents.tabular,
    docs/results_monolithic.md): by default a step cost and episodes that start at the grasps
    (until the first one: at the contacts) found so far or at random allowed cells; every
    option off (``[tabular]`` move_reward = 0, grasp_start_p = 0, start_at_contacts = false,
    random_start_p = 0) gives the paper's plain learner."""
    dqn: DQNConfig = field(default_factory=DQNConfig)
    """Settings of the ``dqn`` method (deep Q-learner, torch): network, replay, ε, ``init``."""

    def __post_init__(self) -> None:
        registry.get(self.method)  # a ConfigError naming the known methods
        if self.episodes < 1:
            raise ConfigError(f"episodes must be >= 1, got {self.episodes}")
        if self.budget is not None and self.budget < 1:
            raise ConfigError(f"budget must be >= 1 grasp trial, got {self.budget}")
        if self.checkpoint_every < 1:
            raise ConfigError(f"checkpoint_every must be >= 1, got {self.checkpoint_every}")
        if self.workers < 0:
            raise ConfigError(f"workers must be >= 0 (0: one per core), got {self.workers}")
        if self.workers > 1 and not registry.get(self.method).parallel:
            parallel = [m for m in registry.names() if registry.get(m).parallel]
            raise ConfigError(
                f"method {self.method!r} evaluates its grasps in one process: workers must be "
                f"0 or 1 (worker processes serve {', '.join(parallel)})"
            )
        if self.seed < 0:
            raise ConfigError(f"seed must be >= 0, got {self.seed}")
        obj = self.object
        for name in ("scale", "mass", "density"):
            value = getattr(obj, name)
            if value is not None and not (math.isfinite(value) and value > 0):
                raise ConfigError(f"object.{name} must be > 0, got {value}")
        if obj.mass is not None and obj.density is not None:
            raise ConfigError(
                "give either a mass or a density (--mass, --density; [object] mass, density), "
                "not both"
            )

    def worker_count(self) -> int:
        """The grasp-simulating worker processes this run uses (1: none)."""
        if not registry.get(self.method).parallel:
            return 1
        return self.workers or available_cores()
