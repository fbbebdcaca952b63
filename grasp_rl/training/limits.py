"""What a run may build and hold, so that no input makes it grow until the machine gives out.

Two checks, both one readable line:

- `check_run_size`, when a run is made (`grasp_rl.training.run.RunBase`, before its first
  episode): what a search builds from the object's size and the lattice must fit. A
  learner's episodes start on the lattice lines over the object's silhouette, which the env
  builds all at once (`grasp_rl.env.approach.approach_lines`, about `BYTES_PER_LINE` each),
  so their number is capped (`MAX_APPROACH_LINES`).
- `memory_exceeded`, after every episode (`grasp_rl.training.run.RunBase.check_memory`):
  the process's peak resident memory must stay below `grasp_rl.core.limits.memory_limit_mb`
  (``GRASP_RL_MAX_MEMORY_MB``, default half the machine's memory, at most 8 GB). A run over it
  is saved and stopped with a `ResourceLimitError`, so its caches and value tables never grow
  without bound.
"""

from __future__ import annotations

import math

import numpy as np

from grasp_rl.core.errors import ConfigError, GraspRLError
from grasp_rl.core.limits import MEMORY_LIMIT_ENV, memory_limit_mb, peak_rss_mb
from grasp_rl.env.approach import FINGER_OFFSET
from grasp_rl.objects.model import GraspObject
from grasp_rl.search.grid import GridConfig
from grasp_rl.training import registry
from grasp_rl.training.config import TrainConfig

MAX_APPROACH_LINES = 20_000
"""Most lattice lines over the object's silhouette from one approach direction (a 1.3 m
object on the default 1 cm lattice; about 110 MB each time they are built)."""
BYTES_PER_LINE = 5_600
"""Memory of one approach line as built (41 cells; measured with tracemalloc)."""
__all__ = [
    "BYTES_PER_LINE",
    "MAX_APPROACH_LINES",
    "MEMORY_LIMIT_ENV",
    "ResourceLimitError",
    "approach_lines",
    "check_run_size",
    "memory_exceeded",
    "memory_limit_mb",
]


class ResourceLimitError(GraspRLError):
    """A run reached its memory limit (it was saved before this was raised)."""


def approach_lines(grid: GridConfig, bounds: np.ndarray, directions: tuple[str, ...]) -> int:
    """The most lattice lines any of `directions` scans over the object's silhouette (its
    bounding box `bounds` (2, 3), widened by the fingers' offset from the palm centre)."""
    box = np.asarray(bounds, dtype=float) + np.array([[-1.0], [1.0]]) * FINGER_OFFSET
    step = grid.position_step
    counts = np.floor(box[1] / step + 1e-9) - np.ceil(box[0] / step - 1e-9) + 1
    x, y, z = (int(max(c, 0)) for c in counts)
    lateral = {"top": x * y, "+x": y * z, "-x": y * z, "+y": x * z, "-y": x * z}
    return max(lateral[d] for d in directions)


def _step_for_lines(grid: GridConfig, bounds: np.ndarray, directions: tuple[str, ...]) -> float:
    """The finest position step (in centimetre steps) whose approach lines fit the limit."""
    step = grid.position_step
    while approach_lines(GridConfig(position_step=step), bounds, directions) > MAX_APPROACH_LINES:
        step = math.ceil(step * 1.25 * 100 + 1e-9) / 100
    return step


def check_run_size(config: TrainConfig, obj: GraspObject) -> None:
    """ConfigError (one line, with the setting to change) when a run of `config` on `obj`
    would build more start lines than `MAX_APPROACH_LINES` (the learners start on them, with
    ``env.reachable_only``; the baselines draw their own poses)."""
    if not (registry.get(config.method).learns and config.env.reachable_only):
        return
    bounds = np.asarray(obj.mesh.bounds, dtype=float)
    directions = tuple(config.env.approach_directions)
    lines = approach_lines(config.grid, bounds, directions)
    size = float(np.max(obj.extents))
    if lines > MAX_APPROACH_LINES:
        raise ConfigError(
            f"the {config.grid.position_step:g} m lattice puts {lines:,} start lines over the "
            f"{size:.3g} m object (at most {MAX_APPROACH_LINES:,}, about "
            f"{lines * BYTES_PER_LINE / 2**20:,.0f} MB each time they are built); set "
            f"[grid] position_step to at least {_step_for_lines(config.grid, bounds, directions):g}"
            " in a --config file, or check the object's scale"
        )


def memory_exceeded(limit_mb: float) -> float | None:
    """The peak resident memory (MB) when it is over `limit_mb`, else None."""
    peak = peak_rss_mb()
    return peak if peak > limit_mb else None
