"""A GraspIt!-style simulated-annealing grasp planner, in continuous palm pose and spread.

This follows GraspIt!'s SimAnnPlanner with its default schedule for the Barrett hand
(``ANNEAL_DEFAULT`` in simAnn.cpp), on this project's hand and geometry:

- **State**: palm position (x, y, z) in the workspace of the lattice methods (the object's
  bounding box plus ``grid.workspace_margin``, never below the table), the palm rotation as
  GraspIt!'s axis-angle variables (axis polar angle theta in [0, pi], azimuth phi in
  [-pi, pi] wrapping around, angle alpha in [0, pi]) and the spread in [0, pi]: 7 variables.
  GraspIt!'s Barrett state adds the finger flex (8: its schedule's dimension, kept as
  `AnnealingConfig.dimensions`); here the flex is the closing the executor performs, so the
  energy is that of the open hand.
- **Energy**: the contact energy (grasp_rl.search.baselines.energy) of a legal state, a
  state whose open hand is free of the object and the table.
- **Schedule**: temperature T(k) = T0 exp(-c k^(1/d)) (Ingber), k running from
  ``start_step`` = 30,000 over ``steps`` steps (GraspIt!'s planner: 40,000, to 70,000; the
  default here is 4,000, see `AnnealingConfig.steps`), T0 = 1e6, c = 7, d = 8. A neighbour
  moves every variable by y times its largest jump (150 mm; pi/5, pi/2, pi/2 for theta, phi,
  alpha; pi/4 for the spread), y from Ingber's distribution at T(k) (|y| <= 1, ever smaller
  steps as T falls), redrawn until it is in range; up to ``attempts`` = 11 neighbours are
  drawn until one is legal (else the step fails and k does not advance). The neighbour is
  taken with probability min(1, exp((E_old - E_new) 1e-6 / T(k))).
- **Best list**: after every accepted move to an energy below the worst kept (below 1e5
  while the list has room), the state joins the list of at most ``best_list`` = 20 unless a
  kept state within GraspIt!'s distance 0.2 (max(|dt| / maxRadius, 0.5 angle / pi)) is
  better; a worse such neighbour is dropped instead.

A run starts from a uniformly drawn legal state with energy 1e8 (GraspIt!: every first legal
neighbour is taken) and ends after ``steps`` steps (or as many failed ones); what it returns
is its best list, best first, for the executor to try.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, fields

import numpy as np

from grasp_rl.core.errors import ConfigError
from grasp_rl.graspset.cluster import GRASPIT_THRESHOLD
from grasp_rl.search.pose_evaluation import snap_spread

START_ENERGY = 1.0e8
"""The energy a run's first state is given (GraspIt!'s resetParameters)."""
ROOM_ENERGY = 1.0e5
"""The "worst energy" of a best list that still has room (GraspIt!'s mainLoop)."""
VARIABLES = ("x", "y", "z", "theta", "phi", "alpha", "spread")


@dataclass(frozen=True)
class AnnealingConfig:
    """The ``annealing`` method (grasp_rl.search.baselines.annealing); defaults are GraspIt!'s
    ``ANNEAL_DEFAULT`` for the Barrett hand."""

    steps: int = 4_000
    """Annealing steps per run. GraspIt!'s planner takes 40,000 (from step 30,000 to 70,000),
    which costs 15-30 CPU seconds a run here (1,500-3,000 steps a CPU second on the mug,
    scripts/bench/bench_annealing.py) and found fewer GraspIt!-distinct grasps in 60 trials on
    the mug (seed 0) than 4,000 steps: 30 against 48. Set 40000 for GraspIt!'s own."""
    start_step: int = 30_000
    """The schedule's step k at the start of a run (GraspIt!'s DEF_K0)."""
    t0: float = 1.0e6
    """Initial temperature of the schedule T0 exp(-c k^(1/d)) (DEF_T0)."""
    neighbour_cooling: float = 7.0
    """c of the neighbour-step temperature (YC)."""
    acceptance_cooling: float = 7.0
    """c of the acceptance temperature (HC)."""
    dimensions: int = 8
    """d of both temperatures (YDIMS, HDIMS: GraspIt!'s 6-D pose and two eigengrasps; the
    search here has 7 variables, the finger flex being the executor's closing)."""
    neighbour_scale: float = 1.0
    """Factor on the neighbour temperature (NBR_ADJ)."""
    energy_scale: float = 1.0e-6
    """Factor on the energies in the acceptance test (ERR_ADJ)."""
    attempts: int = 11
    """Neighbours drawn per step until one is legal (GraspIt!: 1 + 10 retries)."""
    translation_jump: float = 0.15
    """Largest step of x, y and z, metres (150 mm)."""
    axis_theta_jump_deg: float = 36.0
    """Largest step of the rotation axis' polar angle (pi / 5)."""
    axis_phi_jump_deg: float = 90.0
    """Largest step of the rotation axis' azimuth (pi / 2)."""
    angle_jump_deg: float = 90.0
    """Largest step of the rotation angle (pi / 2)."""
    spread_jump_deg: float = 45.0
    """Largest step of the spread (a quarter of its range, as GraspIt!'s eigengrasps)."""
    spread_step_deg: float = 2.0
    """The hand is checked and grasps are tried at the spread rounded to this many degrees
    (grasp_rl.search.pose_evaluation.snap_spread)."""
    misalignment_weight: float = 50.0
    """Weight of 1 - cos of a contact normal's misalignment in the energy (GraspIt!: 50)."""
    best_list: int = 20
    """States kept per run, each then tried in MuJoCo (BEST_LIST_SIZE)."""
    duplicate_distance: float = GRASPIT_THRESHOLD
    """Two states nearer than this by GraspIt!'s distance are the same (0.2)."""

    def __post_init__(self) -> None:
        for name in ("steps", "dimensions", "attempts", "best_list"):
            if getattr(self, name) < 1:
                raise ConfigError(f"annealing.{name} must be >= 1, got {getattr(self, name)}")
        if self.start_step < 0:
            raise ConfigError(f"annealing.start_step must be >= 0, got {self.start_step}")
        positive = (
            "t0", "neighbour_scale", "energy_scale", "translation_jump", "axis_theta_jump_deg",
            "axis_phi_jump_deg", "angle_jump_deg", "spread_jump_deg", "spread_step_deg",
        )  # fmt: skip
        for name in positive:
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ConfigError(f"annealing.{name} must be > 0, got {value}")
        for name in ("neighbour_cooling", "acceptance_cooling", "misalignment_weight"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ConfigError(f"annealing.{name} must be >= 0, got {value}")
        if not (math.isfinite(self.duplicate_distance) and self.duplicate_distance >= 0):
            raise ConfigError(
                f"annealing.duplicate_distance must be >= 0, got {self.duplicate_distance}"
            )


def temperature(t0: float, cooling: float, k: int, dimensions: int) -> float:
    """Ingber's schedule T0 exp(-c k^(1/d))."""
    return t0 * math.exp(-cooling * k ** (1.0 / dimensions))


def ingber_steps(t: float, u: np.ndarray) -> np.ndarray:
    """Steps in [-1, 1] from uniform draws `u` in [0, 1): sign from u < 1/2, size
    T((1 + 1/T)^|2u - 1| - 1), which is log-uniform between ~T and 1 for a small T."""
    v = np.abs(2.0 * u - 1.0)
    y = t * np.expm1(v * math.log1p(1.0 / t))
    return np.where(u < 0.5, -y, y)


def acceptance(e_old: float, e_new: float, t: float) -> float:
    """Probability of moving from energy `e_old` to `e_new` at temperature `t`."""
    return 1.0 if e_new < e_old else math.exp((e_old - e_new) / t)


def graspit_distance(a: np.ndarray, b: np.ndarray, radius: float) -> float:
    """GraspIt!'s distance between two (4, 4) palm poses: max(|dt| / radius, 0.5 angle / pi)."""
    dt = float(np.linalg.norm(a[:3, 3] - b[:3, 3]))
    cos = (float(np.sum(a[:3, :3] * b[:3, :3])) - 1.0) / 2.0
    angle = math.acos(min(max(cos, -1.0), 1.0))
    return max(dt / radius, 0.5 * angle / math.pi)


@dataclass(frozen=True)
class SearchSpace:
    """The annealer's 7 variables (`VARIABLES`): ranges, largest jumps, and the pose."""

    lower: np.ndarray
    upper: np.ndarray
    jumps: np.ndarray
    circular: np.ndarray
    spread_step_deg: float

    @classmethod
    def around(cls, bounds: np.ndarray, margin: float, config: AnnealingConfig) -> SearchSpace:
        """The space over the workspace `bounds` (2, 3) plus `margin`, z >= 0."""
        lo = np.asarray(bounds, dtype=float)[0] - margin
        hi = np.asarray(bounds, dtype=float)[1] + margin
        lo[2] = max(lo[2], 0.0)
        pi = math.pi
        c = config
        return cls(
            lower=np.array([*lo, 0.0, -pi, 0.0, 0.0]),
            upper=np.array([*hi, pi, pi, pi, pi]),
            jumps=np.array(
                [
                    *[c.translation_jump] * 3,
                    math.radians(c.axis_theta_jump_deg),
                    math.radians(c.axis_phi_jump_deg),
                    math.radians(c.angle_jump_deg),
                    math.radians(c.spread_jump_deg),
                ]
            ),
            circular=np.array([False, False, False, False, True, False, False]),
            spread_step_deg=c.spread_step_deg,
        )

    def pose(self, state: np.ndarray) -> tuple[np.ndarray, float]:
        """((4, 4) palm pose, spread in radians at `spread_step_deg`) of a state."""
        x, y, z, theta, phi, alpha, spread = state
        axis = np.array(
            [math.sin(theta) * math.cos(phi), math.sin(theta) * math.sin(phi), math.cos(theta)]
        )
        k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
        pose = np.eye(4)
        pose[:3, :3] = np.eye(3) + math.sin(alpha) * k + (1.0 - math.cos(alpha)) * (k @ k)
        pose[:3, 3] = (x, y, z)
        return pose, snap_spread(float(spread), self.spread_step_deg)

    def random_state(self, rng: np.random.Generator) -> np.ndarray:
        return self.lower + (self.upper - self.lower) * rng.random(len(self.lower))

    def neighbour(self, state: np.ndarray, t: float, rng: np.random.Generator) -> np.ndarray:
        """Every variable moved by an Ingber step at temperature `t` times its jump, redrawn
        until it lies in range (a circular one wraps around)."""
        out = state.copy()
        todo = np.arange(len(state))
        for _ in range(100):  # GraspIt! gives up after 100 draws too
            v = state[todo] + ingber_steps(t, rng.random(len(todo))) * self.jumps[todo]
            span = self.upper[todo] - self.lower[todo]
            wrap = self.circular[todo]
            v = np.where(wrap & (v > self.upper[todo]), v - span, v)
            v = np.where(wrap & (v < self.lower[todo]), v + span, v)
            ok = (v >= self.lower[todo]) & (v <= self.upper[todo])
            out[todo[ok]] = v[ok]
            todo = todo[~ok]
            if not len(todo):
                break
        return out


@dataclass(frozen=True)
class PlannedGrasp:
    """A state of a run's best list."""

    pose: np.ndarray
    spread: float
    energy: float
    step: int
    """The schedule step k at which it was found."""


@dataclass
class BestList:
    """GraspIt!'s list of unique solutions: at most `size` states, best (lowest energy) first."""

    size: int
    radius: float
    threshold: float = GRASPIT_THRESHOLD
    states: list[PlannedGrasp] = field(default_factory=list)

    @property
    def worst(self) -> float:
        """The energy a state must beat to be offered (`ROOM_ENERGY` while there is room)."""
        return ROOM_ENERGY if len(self.states) < self.size else self.states[-1].energy

    def offer(self, state: PlannedGrasp) -> bool:
        """Add `state` unless a kept state nearer than `threshold` is as good; the worse
        near ones go. Returns True when it was added."""
        kept: list[PlannedGrasp] = []
        for other in self.states:
            if graspit_distance(state.pose, other.pose, self.radius) < self.threshold:
                if state.energy < other.energy:
                    continue  # the new state is better: the old one goes
                return False
            kept.append(other)
        kept.append(state)
        kept.sort(key=lambda s: s.energy)  # stable: an equal energy keeps its place
        self.states = kept[: self.size]
        return True


@dataclass
class AnnealingCounts:
    """What annealing cost."""

    steps: int = 0
    """Steps taken (legal neighbours)."""
    failed_steps: int = 0
    """Steps with no legal neighbour in `attempts` draws."""
    energy_evaluations: int = 0
    collision_checks: int = 0
    """Legality checks of neighbours and start states (one collision query each)."""
    accepted: int = 0
    """Moves taken."""

    def add(self, other: AnnealingCounts) -> None:
        for f in fields(self):
            setattr(self, f.name, getattr(self, f.name) + getattr(other, f.name))


@dataclass
class AnnealingResult:
    """One run: its best list (best first) and what it cost."""

    best: list[PlannedGrasp]
    counts: AnnealingCounts = field(default_factory=AnnealingCounts)


def anneal(
    space: SearchSpace,
    energy: Callable[[np.ndarray, float], float],
    collides: Callable[[np.ndarray, float], bool],
    config: AnnealingConfig,
    rng: np.random.Generator,
    radius: float,
    *,
    start_tries: int = 10_000,
) -> AnnealingResult:
    """One annealing run (module docstring): `energy(pose, spread)` of a legal state,
    `collides(pose, spread)` says whether the open hand hits object or table; `radius` is the
    object's maxRadius for the duplicate rule."""
    c = config
    best = BestList(c.best_list, radius, c.duplicate_distance)
    counts = AnnealingCounts()
    current = None
    for _ in range(start_tries):
        candidate = space.random_state(rng)
        counts.collision_checks += 1
        if not collides(*space.pose(candidate)):
            current = candidate
            break
    if current is None:
        raise RuntimeError(f"no collision-free start state in {start_tries} draws")
    current_energy = START_ENERGY
    k = c.start_step
    while counts.steps < c.steps and counts.failed_steps < c.steps:
        t_move = temperature(c.t0, c.neighbour_cooling, k, c.dimensions) * c.neighbour_scale
        found = None
        for _ in range(c.attempts):
            candidate = space.neighbour(current, t_move, rng)
            pose, spread = space.pose(candidate)
            counts.collision_checks += 1
            if not collides(pose, spread):
                found = candidate
                break
        if found is None:
            counts.failed_steps += 1
            continue
        e = energy(pose, spread)
        counts.energy_evaluations += 1
        t_accept = temperature(c.t0, c.acceptance_cooling, k, c.dimensions)
        jump = acceptance(c.energy_scale * current_energy, c.energy_scale * e, t_accept)
        if jump > rng.random():
            current, current_energy = found, e
            counts.accepted += 1
            if e < best.worst:
                best.offer(PlannedGrasp(pose, spread, e, k))
        k += 1
        counts.steps += 1
    return AnnealingResult(list(best.states), counts)
