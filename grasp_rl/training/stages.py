"""The stages of the coarse-to-fine cascade: their lattices, their budgets, their start poses.

Stage 1 of n searches the coarsest lattice; each later stage multiplies the position step
by `CascadeConfig.position_factor` and the angle step by `CascadeConfig.angle_factor`, so
that the last stage searches `TrainConfig.grid` itself (the resolution of a monolithic run
with the same config). A later stage starts its episodes at the grasps the stage before
found, snapped to its finer lattice, so the fine resolution is spent only where grasps are.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Iterable, Sequence

import numpy as np

from grasp_rl.core.errors import ConfigError
from grasp_rl.env import GraspSearchEnv
from grasp_rl.search.grid import Cell, GridConfig
from grasp_rl.training.config import CascadeConfig


def stage_grids(grid: GridConfig, cascade: CascadeConfig) -> list[GridConfig]:
    """The lattice of every stage, coarsest first; the last is `grid`."""
    n = cascade.stages
    out = []
    for k in range(n):
        power = n - 1 - k
        try:
            out.append(
                dataclasses.replace(
                    grid,
                    position_step=grid.position_step / cascade.position_factor**power,
                    angle_step_deg=grid.angle_step_deg / cascade.angle_factor**power,
                )
            )
        except ConfigError as exc:
            raise ConfigError(
                f"cascade stage {k + 1} of {n} (steps divided by cascade.position_factor and "
                f"cascade.angle_factor from grid): {exc}"
            ) from None
    return out


def allotments(total: int, stages: int, shares: Sequence[float] = ()) -> list[int]:
    """Cumulative allotment at the end of each stage: stage k runs until the run-wide count
    reaches entry k, so what a stage leaves unused passes on to the next; the last is
    `total`."""
    shares = list(shares) or [1.0 / stages] * stages
    cumulative = list(itertools.accumulate(shares))
    out = [min(total, math.floor(total * c + 1e-9)) for c in cumulative[:-1]]
    return [*out, total]


def allowed(env: GraspSearchEnv, cell: Cell) -> bool:
    """True when the search may put the open hand at `cell` (the env's own rule)."""
    if not env.grid.contains(cell):
        return False
    if env.config.reachable_only:
        return env.evaluator.reaches(cell)
    return not env.evaluator.collides(cell)


def snapped_starts(
    env: GraspSearchEnv, poses: Iterable[tuple[np.ndarray, float]], coarse_step: float
) -> list[Cell]:
    """Allowed cells of `env`'s lattice nearest the grasp `poses` ((4, 4) transform, spread).

    Each pose goes to its nearest cell (`Grid.nearest`); when the hand may not be there, to
    the nearest allowed cell with the same orientation and spread within half a coarse step
    (the coarse cell the pose stood for); a pose with none is dropped. Each cell once, in
    the order of the poses.
    """
    grid = env.grid
    reach = max(0, math.floor(0.5 * coarse_step / grid.config.position_step + 1e-9))
    offsets = sorted(
        itertools.product(range(-reach, reach + 1), repeat=3),
        key=lambda d: (d[0] ** 2 + d[1] ** 2 + d[2] ** 2, d),
    )
    out: list[Cell] = []
    for transform, spread in poses:
        cell = grid.nearest(np.asarray(transform, dtype=float), float(spread))
        for d in offsets:
            candidate = (cell[0] + d[0], cell[1] + d[1], cell[2] + d[2], *cell[3:])
            if allowed(env, candidate):
                if candidate not in out:
                    out.append(candidate)
                break
    return out
