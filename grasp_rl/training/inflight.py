"""Grasps in flight: one object's search on several cores.

With ``workers`` > 1 (`TrainConfig.workers`, ``grasp-rl train --workers N``), a run hands
every grasp that needs physics to an `grasp_rl.search.parallel.EvaluationPool` and sets its
episode aside (`grasp_rl.training.loop.agent_episode` with ``evaluations``); the search goes
on with the next episodes while the workers simulate. At most `InFlightGrasps.depth` grasps
are in flight (two per worker: one running and one waiting, so that no worker idles while
the search walks); when one more is begun, the oldest is finished first: its result is
waited for, kept by the env, and given to its episode, whose learners learn from it.

**Reproducible.** Results are taken in the order the grasps were begun, and only when the
queue is full (or drained: at the end of a stage, before a checkpoint, at the end), so the
order in which the learners see them, and so the whole run, depends on the seed and the
worker count only, not on timing.

**What differs from one worker.** An episode begun while grasps are in flight does not know
their outcomes yet: the learners see each reward up to `depth` grasp trials late, so their
early choices differ from a one-worker run of the same seed (the grasps found are of the
same kind, not the same list). A cell chosen again before its outcome arrived is one more
grasp trial of the same evaluation (no second simulation); the episode that learns second
finds the pair already removed by the value cutoff and learns nothing more from it.
"""

from __future__ import annotations

from collections import deque
from concurrent.futures import Future
from dataclasses import dataclass
from typing import Any

from grasp_rl.search.evaluation import Evaluation
from grasp_rl.search.grid import Cell, Grid
from grasp_rl.search.parallel import EvaluationPool
from grasp_rl.training.loop import DeferredGrasp

PER_WORKER = 2
"""Grasps in flight per worker process."""


@dataclass(frozen=True)
class InFlight:
    """A grasp in flight and what its episode needs to be finished; or a trial answered at
    once (`done` holds its record) that waits for the older ones, so that trials are
    counted, and the curve written, in the order they were begun."""

    owner: Any
    """Whose episode it is (a cascade stage)."""
    deferred: DeferredGrasp | None
    episode: int
    """The run-wide episode number."""
    done: Any = None
    """The record of a trial answered at once."""


class InFlightGrasps:
    """The queue of grasps in flight over an `EvaluationPool` (oldest first)."""

    def __init__(self, pool: EvaluationPool, depth: int | None = None) -> None:
        self.pool = pool
        self.depth = PER_WORKER * pool.workers if depth is None else int(depth)
        self._queue: deque[InFlight] = deque()
        self._futures: dict[Cell, Future[Evaluation]] = {}
        self._deferred = 0

    def __len__(self) -> int:
        return len(self._queue)

    @property
    def full(self) -> bool:
        """More grasps in flight than `depth`: finish the oldest."""
        return self._deferred > self.depth

    def submit(self, grid: Grid, cell: Cell) -> Future[Evaluation]:
        """The evaluation of `cell` (the one in flight when there is one)."""
        future = self._futures.get(cell)
        if future is None:
            future = self._futures[cell] = self.pool.submit(grid, cell)
        return future

    def add(self, owner: Any, deferred: DeferredGrasp, episode: int) -> None:
        self._queue.append(InFlight(owner, deferred, episode))
        self._deferred += 1

    def add_done(self, owner: Any, episode: int, record: Any) -> None:
        """A trial answered at once, to be taken after the older ones."""
        self._queue.append(InFlight(owner, None, episode, record))

    def pop_oldest(self) -> tuple[InFlight, Evaluation | None]:
        """The oldest item and its evaluation (waiting for it if need be; None for a trial
        answered at once)."""
        item = self._queue.popleft()
        if item.deferred is None:
            return item, None
        self._deferred -= 1
        evaluation = item.deferred.future.result()
        self._futures.pop(item.deferred.pending.cell, None)  # its env caches it from now on
        return item, evaluation

    def close(self) -> None:
        self._queue.clear()
        self._futures.clear()
        self.pool.close()
