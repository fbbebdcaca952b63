"""The lattice's cells in its fixed order, as the brute-force baseline visits them."""

from __future__ import annotations

import itertools
from collections.abc import Iterator

from grasp_rl.search.evaluation import GraspEvaluator
from grasp_rl.search.grid import Cell


def allowed_cells(
    evaluator: GraspEvaluator, *, reachable_only: bool, start: int = 0
) -> Iterator[tuple[int, Cell]]:
    """``(index, cell)`` of every cell of `evaluator.grid` where a search may try a grasp
    (`GraspEvaluator.allowed`), in the grid's fixed order from its `start`-th cell on;
    `index` counts every cell of that order, allowed or not, so that a visit can resume
    where it stopped."""
    cells = itertools.islice(evaluator.grid.cells(), start, None)
    for index, cell in enumerate(cells, start):
        if evaluator.allowed(cell, reachable_only=reachable_only):
            yield index, cell
