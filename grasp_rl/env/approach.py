"""Approach poses: where a search episode starts.

The palm faces the object from one side, its centre on the line through the middle of the
object's bounding box, so far out that the tips of the open (straight) fingers stay
`standoff` metres short of the box; snapped to the search lattice.
"""

from __future__ import annotations

import math

import numpy as np

from grasp_rl.core.errors import ConfigError
from grasp_rl.core.pose import pose_matrix
from grasp_rl.hand import constants as hand
from grasp_rl.search.grid import Cell, Grid

#: How far the open hand reaches out of the palm along its +z axis (knuckle height, proximal
#: link, bent distal link, plus the finger's thickness), metres.
OPEN_HAND_REACH = (
    hand.PROXIMAL_AXIS_HEIGHT
    + hand.PROXIMAL_LENGTH
    + hand.DISTAL_LENGTH * math.cos(hand.DISTAL_BEND)
    + 0.01
)

#: Side of the object the palm comes from -> palm roll, pitch, yaw in degrees. The palm's +z
#: axis (the closing direction) then points at the object: "top" looks down, "+x" looks along
#: -x. From the sides the palm's y axis (toward F3) stays horizontal, so that no finger starts
#: below the table top.
APPROACH_RPY_DEG: dict[str, tuple[float, float, float]] = {
    "top": (180.0, 0.0, 0.0),
    "+x": (0.0, -90.0, 0.0),
    "-x": (0.0, 90.0, 0.0),
    "+y": (0.0, 90.0, -90.0),
    "-y": (0.0, 90.0, 90.0),
}


def approach_cell(
    grid: Grid, bounds: np.ndarray, direction: str, standoff: float, spread: int
) -> Cell:
    """The lattice cell of the approach pose from `direction` (a key of APPROACH_RPY_DEG)."""
    if direction not in APPROACH_RPY_DEG:
        raise ConfigError(
            f"unknown approach direction {direction!r}; known: {', '.join(APPROACH_RPY_DEG)}"
        )
    bounds = np.asarray(bounds, dtype=float)
    centre = bounds.mean(axis=0)
    position = centre.copy()
    out = standoff + OPEN_HAND_REACH
    if direction == "top":
        position[2] = bounds[1, 2] + out
    else:
        axis = "xyz".index(direction[1])
        position[axis] = bounds[1, axis] + out if direction[0] == "+" else bounds[0, axis] - out
    step = grid.config.position_step
    ijk = np.rint(position / step).astype(int)
    ijk = np.clip(ijk, grid.lower, grid.upper)
    angles = [round(a / grid.config.angle_step_deg) for a in APPROACH_RPY_DEG[direction]]
    return grid.canonical((*map(int, ijk), *angles, spread))


#: How far the fingers stand from the palm centre (F3's knuckle, and F1/F2's at spread 0).
FINGER_OFFSET = hand.F3_PROXIMAL_AXIS[1]


def approach_axis(grid: Grid, cell: Cell) -> np.ndarray:
    """(3,) the palm's closing direction in the object frame."""
    return grid.rotation(cell)[:, 2]


def start_candidates(grid: Grid, cell: Cell, reach: int = 6) -> list[Cell]:
    """`cell` and the cells around it to try when it collides: backed off along the approach
    and raised above the table, nearest first."""
    axis = -approach_axis(grid, cell)
    back = np.rint(axis).astype(int)
    out = []
    for total in range(2 * reach + 1):
        for up in range(min(total, reach) + 1):
            behind = total - up
            if behind > reach:
                continue
            i, j, k = np.array(cell[:3]) + behind * back + (0, 0, up)
            candidate = (int(i), int(j), int(k), *cell[3:])
            if grid.contains(candidate):
                out.append(candidate)
    return out


def approach_path(grid: Grid, cell: Cell, steps: int = 40) -> list[Cell]:
    """`cell` and the cells ahead of it along the palm's closing direction, nearest first."""
    ahead = np.rint(approach_axis(grid, cell)).astype(int)
    out = []
    for n in range(steps + 1):
        i, j, k = np.array(cell[:3]) + n * ahead
        candidate = (int(i), int(j), int(k), *cell[3:])
        if not grid.contains(candidate):
            break
        out.append(candidate)
    return out


def approach_lines(grid: Grid, bounds: np.ndarray, cell: Cell) -> list[list[Cell]]:
    """Every lattice line (far to near) parallel to the approach of `cell` whose lateral offset
    lies within the object's bounding box widened by the fingers' offset from the palm
    centre: the palm faces the object from the same side, with the palm or a finger over its
    silhouette, at any depth from `cell` inward. Lines nearest the box's centre come first."""
    bounds = np.asarray(bounds, dtype=float) + np.array([[-1.0], [1.0]]) * FINGER_OFFSET
    ahead = np.rint(approach_axis(grid, cell)).astype(int)
    lateral = [a for a in range(3) if ahead[a] == 0]
    step = grid.config.position_step
    lo = np.ceil(bounds[0] / step - 1e-9).astype(int)
    hi = np.floor(bounds[1] / step + 1e-9).astype(int)
    ranges = [range(lo[a], hi[a] + 1) for a in lateral]
    centre = bounds.mean(axis=0) / step
    offsets = sorted(
        ((u, v) for u in ranges[0] for v in ranges[1]),
        key=lambda uv: (uv[0] - centre[lateral[0]]) ** 2 + (uv[1] - centre[lateral[1]]) ** 2,
    )
    out = []
    for u, v in offsets:
        origin = list(cell)
        origin[lateral[0]], origin[lateral[1]] = u, v
        out.append(approach_path(grid, tuple(origin)))
    return out


def rolled_about_approach(grid: Grid, cell: Cell) -> list[Cell]:
    """`cell` turned about the palm's own z axis by every multiple of the angle step: the
    same approach with F3 on every side."""
    step = math.radians(grid.config.angle_step_deg)
    out = []
    for k in range(grid.n_angles):
        transform = grid.pose(cell)
        turn = pose_matrix(np.zeros(3), [0.0, 0.0, k * step])
        turned = grid.nearest(transform @ turn, grid.spread(cell))
        turned = (*cell[:3], *turned[3:6], cell[6])
        if turned not in out:
            out.append(turned)
    return out
