"""Uniform sampling of lattice cells without replacement, lazily.

The default lattice has ~10^8 cells, of which a few per cent are allowed, so the cells are
neither listed nor shuffled up front: `CellSampler` draws indices of the lattice's fixed
order (`Grid.cells`) by a sparse Fisher-Yates shuffle (each draw swaps one position, kept in
a dict only when touched), which is exactly uniform without replacement, costs O(1) per draw
and memory in proportion to the draws, and ends when every index was drawn. `cell_at` turns
an index into its cell.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from grasp_rl.core.checkpoint import restore_rng, rng_state
from grasp_rl.search.grid import Cell, Grid


class CellIndex:
    """Index <-> cell of a grid's fixed order (orientation, spread, then x, y, z)."""

    def __init__(self, grid: Grid) -> None:
        self.grid = grid
        self.orientations = grid.orientations()
        self.sizes = (grid.upper - grid.lower + 1).astype(int)  # (3,)

    def __len__(self) -> int:
        return len(self.orientations) * self.grid.n_spreads * int(np.prod(self.sizes))

    def cell(self, index: int) -> Cell:
        """The `index`-th cell of `Grid.cells`."""
        if not 0 <= index < len(self):
            raise IndexError(f"cell index {index} outside [0, {len(self)})")
        nx, ny, nz = (int(n) for n in self.sizes)
        rest, k = divmod(int(index), nz)
        rest, j = divmod(rest, ny)
        rest, i = divmod(rest, nx)
        orientation, spread = divmod(rest, self.grid.n_spreads)
        lo = self.grid.lower
        roll, pitch, yaw = self.orientations[orientation]
        return (int(lo[0]) + i, int(lo[1]) + j, int(lo[2]) + k, roll, pitch, yaw, spread)


class CellSampler:
    """Indices 0..n-1 in uniformly random order, one per `draw`, reproducible by seed and
    resumable (`state_dict`)."""

    def __init__(self, n: int, seed: int) -> None:
        self.n = int(n)
        self.drawn = 0
        self._rng = np.random.Generator(np.random.PCG64(seed))
        self._moved: dict[int, int] = {}  # position -> index now there (untouched: itself)

    @property
    def exhausted(self) -> bool:
        return self.drawn >= self.n

    def draw(self) -> int | None:
        """The next index (None once all were drawn)."""
        if self.exhausted:
            return None
        t = self.drawn
        r = int(self._rng.integers(t, self.n))
        index = self._moved.get(r, r)
        self._moved[r] = self._moved.pop(t, t)  # position t is used up: forget it
        if r == t:
            del self._moved[r]
        self.drawn += 1
        return index

    def state_dict(self) -> dict[str, Any]:
        positions = np.fromiter(self._moved.keys(), dtype=np.int64, count=len(self._moved))
        values = np.fromiter(self._moved.values(), dtype=np.int64, count=len(self._moved))
        return {
            "n": self.n,
            "drawn": self.drawn,
            "rng": rng_state(self._rng),
            "positions": positions,
            "values": values,
        }

    def load_state_dict(self, data: dict[str, Any]) -> None:
        if int(data["n"]) != self.n:
            raise ValueError(f"the saved sampler has {data['n']} indices, this one {self.n}")
        self.drawn = int(data["drawn"])
        self._rng = restore_rng(data["rng"])
        positions, values = np.asarray(data["positions"]), np.asarray(data["values"])
        self._moved = dict(zip(positions.tolist(), values.tolist(), strict=True))
