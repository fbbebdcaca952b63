"""The discretised search space: lattice cells of hand poses and spreads, and moves between them.

A cell is a tuple of ints ``(i, j, k, roll, pitch, yaw, spread)``:

- position = ``position_step * (i, j, k)`` in the object frame (metres);
- orientation = ``angle_step * (roll, pitch, yaw)`` with R = Rz(yaw) Ry(pitch) Rx(roll)
  (the project's pose convention, grasp_rl/pose.py); roll and yaw wrap around, pitch is
  limited to [-90°, 90°];
- spread = ``spread_levels[spread]``.

Euler angles are not unique at pitch = ±90° (gimbal lock): there
Rz(y) Ry(±90°) Rx(r) = Rz(y ∓ r) Ry(±90°), so cells are kept in a canonical form with roll 0,
and two cells are equal exactly when they are the same pose.

Translations move one step along the hand's own axes (palm frame x, y, z), snapped to the
nearest lattice direction (exact when the angle step is a multiple of 90°); rotations change
one Euler index by one step; spread moves to the next level.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np

from grasp_rl.core.errors import ConfigError
from grasp_rl.core.pose import pose_matrix

Cell = tuple[int, int, int, int, int, int, int]

#: Every move the search knows, by name. "grasp" is the terminal action.
ALL_ACTIONS: tuple[str, ...] = (
    "+x", "-x", "+y", "-y", "+z", "-z",
    "+roll", "-roll", "+pitch", "-pitch", "+yaw", "-yaw",
    "+spread", "-spread", "grasp",
)  # fmt: skip
GRASP = "grasp"


@dataclass(frozen=True)
class GridConfig:
    """How finely the search space is cut."""

    position_step: float = 0.02
    """Lattice step of the palm position, metres."""
    angle_step_deg: float = 90.0
    """Step of roll, pitch and yaw, degrees; must divide 90."""
    spread_levels_deg: tuple[float, ...] = (0.0, 90.0, 180.0)
    """The spread angles the hand may take, degrees, ascending within [0, 180]."""
    workspace_margin: float = 0.2
    """How far beyond the object's bounding box the palm may go, metres (more than the open
    hand's reach, so that every approach pose fits)."""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.position_step) and self.position_step > 0):
            raise ConfigError(f"grid.position_step must be > 0, got {self.position_step}")
        ratio = 90.0 / self.angle_step_deg if self.angle_step_deg > 0 else 0.0
        if not (self.angle_step_deg > 0 and abs(ratio - round(ratio)) < 1e-9):
            raise ConfigError(
                f"grid.angle_step_deg must divide 90 (e.g. 90, 45, 30, 22.5), "
                f"got {self.angle_step_deg}"
            )
        levels = tuple(self.spread_levels_deg)
        if (
            not levels
            or any(not (0.0 <= s <= 180.0) for s in levels)
            or list(levels) != sorted(set(levels))
        ):
            raise ConfigError(
                "grid.spread_levels_deg must be distinct ascending angles within [0, 180], "
                f"got {list(levels)}"
            )
        if not (math.isfinite(self.workspace_margin) and self.workspace_margin >= 0):
            raise ConfigError(f"grid.workspace_margin must be >= 0, got {self.workspace_margin}")

    def refined(self, factor: float = 0.5) -> GridConfig:
        """The same grid with position and angle steps multiplied by `factor`."""
        return GridConfig(
            position_step=self.position_step * factor,
            angle_step_deg=self.angle_step_deg * factor,
            spread_levels_deg=self.spread_levels_deg,
            workspace_margin=self.workspace_margin,
        )


@dataclass(frozen=True)
class Grid:
    """A `GridConfig` applied to one object's bounding box."""

    config: GridConfig
    lower: np.ndarray
    """(3,) lowest lattice index along x, y, z."""
    upper: np.ndarray
    """(3,) highest lattice index along x, y, z."""
    _rotations: dict = field(default_factory=dict, repr=False, compare=False)

    @classmethod
    def around(cls, config: GridConfig, bounds: np.ndarray) -> Grid:
        """The grid whose workspace is `bounds` ((2, 3) min/max corner) plus the margin.

        The palm may not go below the table (z >= 0).
        """
        bounds = np.asarray(bounds, dtype=float)
        lo = bounds[0] - config.workspace_margin
        hi = bounds[1] + config.workspace_margin
        lo[2] = max(lo[2], 0.0)
        step = config.position_step
        return cls(
            config=config,
            lower=np.ceil(lo / step - 1e-9).astype(int),
            upper=np.floor(hi / step + 1e-9).astype(int),
        )

    # -- sizes ---------------------------------------------------------------------------
    @property
    def n_angles(self) -> int:
        """Number of roll (and yaw) values in a full turn."""
        return round(360.0 / self.config.angle_step_deg)

    @property
    def pitch_limit(self) -> int:
        """Pitch index of 90 degrees."""
        return round(90.0 / self.config.angle_step_deg)

    @property
    def n_spreads(self) -> int:
        return len(self.config.spread_levels_deg)

    def n_positions(self) -> int:
        return int(np.prod(self.upper - self.lower + 1))

    def orientations(self) -> list[tuple[int, int, int]]:
        """Every canonical (roll, pitch, yaw) index triple, each pose once."""
        seen = set()
        for pitch in range(-self.pitch_limit, self.pitch_limit + 1):
            for roll in range(self.n_angles):
                for yaw in range(self.n_angles):
                    seen.add(self._canonical_angles(roll, pitch, yaw))
        return sorted(seen)

    def n_cells(self) -> int:
        """Cells in the discretisation (positions x distinct orientations x spreads)."""
        return self.n_positions() * len(self.orientations()) * self.n_spreads

    def cells(self) -> Iterator[Cell]:
        """All cells in a fixed order (orientation, spread, then x, y, z)."""
        for roll, pitch, yaw in self.orientations():
            for spread in range(self.n_spreads):
                for i in range(self.lower[0], self.upper[0] + 1):
                    for j in range(self.lower[1], self.upper[1] + 1):
                        for k in range(self.lower[2], self.upper[2] + 1):
                            yield (i, j, k, roll, pitch, yaw, spread)

    # -- cells and poses -----------------------------------------------------------------
    def _canonical_angles(self, roll: int, pitch: int, yaw: int) -> tuple[int, int, int]:
        n = self.n_angles
        if pitch == self.pitch_limit:
            roll, yaw = 0, yaw - roll
        elif pitch == -self.pitch_limit:
            roll, yaw = 0, yaw + roll
        return roll % n, pitch, yaw % n

    def canonical(self, cell: Cell) -> Cell:
        i, j, k, roll, pitch, yaw, spread = cell
        roll, pitch, yaw = self._canonical_angles(roll, pitch, yaw)
        return (i, j, k, roll, pitch, yaw, spread)

    def contains(self, cell: Cell) -> bool:
        """True when the cell lies in the workspace (position box, pitch range, spread levels)."""
        i, j, k, _, pitch, _, spread = cell
        return (
            bool(np.all(self.lower <= (i, j, k)) and np.all((i, j, k) <= self.upper))
            and abs(pitch) <= self.pitch_limit
            and 0 <= spread < self.n_spreads
        )

    def rotation(self, cell: Cell) -> np.ndarray:
        """(3, 3) rotation of the palm in the object frame."""
        key = cell[3:6]
        rot = self._rotations.get(key)
        if rot is None:
            step = math.radians(self.config.angle_step_deg)
            rot = pose_matrix(np.zeros(3), np.array(key, dtype=float) * step)[:3, :3]
            self._rotations[key] = rot
        return rot

    def pose(self, cell: Cell) -> np.ndarray:
        """(4, 4) palm frame in the object frame."""
        transform = np.eye(4)
        transform[:3, :3] = self.rotation(cell)
        transform[:3, 3] = np.array(cell[:3], dtype=float) * self.config.position_step
        return transform

    def spread(self, cell: Cell) -> float:
        """Spread angle of the cell, radians."""
        return math.radians(self.config.spread_levels_deg[cell[6]])

    def nearest(self, transform: np.ndarray, spread_rad: float) -> Cell:
        """The canonical cell nearest a pose (position rounded, Euler angles rounded)."""
        from grasp_rl.core.pose import position_rpy

        position, rpy = position_rpy(transform)
        ijk = np.rint(position / self.config.position_step).astype(int)
        angles = np.rint(np.degrees(rpy) / self.config.angle_step_deg).astype(int)
        levels = np.asarray(self.config.spread_levels_deg)
        spread = int(np.argmin(np.abs(levels - math.degrees(spread_rad))))
        return self.canonical((*map(int, ijk), *map(int, angles), spread))

    # -- moves -----------------------------------------------------------------------------
    def move(self, cell: Cell, action: str) -> Cell | None:
        """The cell one `action` away (canonical), or None when the move leaves the workspace
        or does not change the cell."""
        i, j, k, roll, pitch, yaw, spread = cell
        sign = 1 if action[0] == "+" else -1
        name = action[1:]
        if name in ("x", "y", "z"):
            axis = self.rotation(cell)[:, "xyz".index(name)] * sign
            delta = np.rint(axis).astype(int)
            if not delta.any():
                return None
            new = (
                i + int(delta[0]),
                j + int(delta[1]),
                k + int(delta[2]),
                roll,
                pitch,
                yaw,
                spread,
            )
        elif name == "roll":
            new = (i, j, k, roll + sign, pitch, yaw, spread)
        elif name == "pitch":
            new = (i, j, k, roll, pitch + sign, yaw, spread)
        elif name == "yaw":
            new = (i, j, k, roll, pitch, yaw + sign, spread)
        elif name == "spread":
            new = (i, j, k, roll, pitch, yaw, spread + sign)
        else:
            raise ValueError(f"not a move: {action!r}")
        if not self.contains(new):
            return None
        new = self.canonical(new)
        return None if new == cell else new
