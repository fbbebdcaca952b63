"""Grasp evaluations in worker processes, so that one object's search uses every core.

`EvaluationPool` runs `grasp_rl.search.evaluation.physics_evaluation` (close the hand in
MuJoCo, score the contacts) in a pool of processes, each with its own `GraspExecutor` built
once for the object. The simulation is deterministic, so an evaluation does not depend on
the process that made it: a search that hands its physics to the pool differs from one that
evaluates in place only in *when* its learners see the results (see
`grasp_rl.training.inflight`).

Workers ignore Ctrl-C: the process that owns the pool decides what to keep.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing

from grasp_rl.core.interrupt import ignore_sigint, sigint_blocked
from grasp_rl.objects.model import GraspObject
from grasp_rl.search.evaluation import Evaluation, physics_evaluation
from grasp_rl.search.grid import Cell, Grid
from grasp_rl.search.reward import RewardConfig
from grasp_rl.sim.executor import ExecutorSettings, GraspExecutor

_WORKER: tuple[GraspExecutor, GraspObject, RewardConfig] | None = None


def _init_worker(
    obj: GraspObject, reward_config: RewardConfig, settings: ExecutorSettings | None
) -> None:
    global _WORKER
    ignore_sigint()
    _WORKER = (GraspExecutor(obj, settings=settings), obj, reward_config)


def _evaluate_in_worker(cell: Cell, pose, spread: float) -> Evaluation:
    assert _WORKER is not None, "worker not initialised"
    executor, obj, reward_config = _WORKER
    return physics_evaluation(executor, obj, reward_config, cell, pose, spread)


class EvaluationPool:
    """`workers` processes that evaluate grasps of `obj` (started on first use)."""

    def __init__(
        self,
        obj: GraspObject,
        workers: int,
        *,
        reward_config: RewardConfig | None = None,
        executor_settings: ExecutorSettings | None = None,
    ) -> None:
        if workers < 1:
            raise ValueError(f"workers must be >= 1, got {workers}")
        self.workers = int(workers)
        self._initargs = (obj, reward_config or RewardConfig(), executor_settings)
        self._pool: cf.ProcessPoolExecutor | None = None

    def submit(self, grid: Grid, cell: Cell) -> cf.Future[Evaluation]:
        """The evaluation of `cell` of `grid`, to run in a worker."""
        if self._pool is None:
            # "spawn": a forked child would inherit this process's threads' locks (tqdm, BLAS).
            context = multiprocessing.get_context("spawn")
            self._pool = cf.ProcessPoolExecutor(
                self.workers, mp_context=context, initializer=_init_worker, initargs=self._initargs
            )
        with sigint_blocked():  # workers may start now
            return self._pool.submit(_evaluate_in_worker, cell, grid.pose(cell), grid.spread(cell))

    def close(self) -> None:
        """Stop the workers (what was handed in and not started is dropped)."""
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def __enter__(self) -> EvaluationPool:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
