"""What each learner of the cascade sees and does: its actions and its state key.

- translation learner: ``TRANSLATIONS`` + done; state ``(i, j, k, spread, approach)``;
- rotation learner: ``ROTATIONS`` + done; state: the whole cell ``(i, j, k, roll, pitch,
  yaw, spread)``.

``approach`` (0..5) is the object-frame axis (+x -x +y -y +z -z) nearest the palm's
closing direction. Why these keys: see `grasp_rl.agents.cascade`. `SearchWorld` is what
the cascade needs of the search environment (`grasp_rl.env.GraspSearchEnv` is one).
"""

from __future__ import annotations

from typing import Any, Literal, Protocol

import numpy as np

from grasp_rl.search.grid import Cell, Grid

TRANSLATIONS: tuple[str, ...] = ("+x", "-x", "+y", "-y", "+z", "-z", "+spread", "-spread")
ROTATIONS: tuple[str, ...] = ("+roll", "-roll", "+pitch", "-pitch", "+yaw", "-yaw")
DONE = "done"
LEARNERS: tuple[str, str] = ("translation", "rotation")
_AXES = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]])

Outcome = Literal["grasp", "step-limit", "long-step-limit", "dead-end", "truncated"]
LongStepEnd = Literal["goal", "step-limit", "dead-end"]


class SearchWorld(Protocol):
    """What the cascade needs of the search environment."""

    grid: Grid
    actions: tuple[str, ...]
    """Action names, in the order of `step`'s indices."""
    grasp_action: int
    cell: Cell | None
    """The current cell."""

    def mask(self, cell: Cell) -> np.ndarray:
        """(len(actions),) 1 where the action is allowed in `cell`. A world may also offer
        ``allowed_action(cell, index) -> bool``, one entry worked out alone: the cascade
        then reads the masks only as far as its choices need."""
        ...

    def step(self, action: int) -> tuple[Any, float, bool, bool, dict[str, Any]]: ...


def approach_class(grid: Grid, cell: Cell) -> int:
    """Index into (+x, -x, +y, -y, +z, -z) of the object axis nearest the palm's +z."""
    return int(np.argmax(_AXES @ grid.rotation(cell)[:, 2]))


def translation_state(grid: Grid, cell: Cell) -> tuple[int, int, int, int, int]:
    """``(i, j, k, spread, approach)``: the translation learner's state of `cell`."""
    i, j, k, _, _, _, spread = cell
    return (i, j, k, spread, approach_class(grid, cell))


def rotation_state(grid: Grid, cell: Cell) -> Cell:
    """The rotation learner's state of `cell`: the cell itself."""
    return tuple(cell)
