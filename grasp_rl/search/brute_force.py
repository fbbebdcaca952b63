"""Brute-force baseline: try the grasp at every collision-free cell, in a fixed order."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from grasp_rl.search.evaluation import Evaluation, GraspCollector, GraspEvaluator


@dataclass
class BruteForceResult:
    grasp_trials: int
    """Cells whose grasp was tried (each allowed cell once)."""
    completed: bool
    """True when every cell of the lattice was visited within the budget."""


def brute_force(
    evaluator: GraspEvaluator,
    collector: GraspCollector,
    *,
    budget: int | None = None,
    reachable_only: bool = False,
    on_trial: Callable[[int, Evaluation, bool], None] | None = None,
    should_stop: Callable[[], bool] | None = None,
) -> BruteForceResult:
    """Evaluate the grasp at every collision-free cell of `evaluator.grid` in the grid's fixed
    order until `budget` grasp trials are spent (None: no limit).

    `on_trial(trial, evaluation, new)` is called after each trial; `should_stop()` lets a
    caller interrupt between trials. Colliding cells cost no trial: the collision check
    rejects them before a grasp is tried, as the search env masks them; with
    `reachable_only` (the env's setting of that name) neither do cells from which the closing
    fingers cannot touch the object.
    """
    allowed = evaluator.reaches if reachable_only else (lambda c: not evaluator.collides(c))
    trials = 0
    for cell in evaluator.grid.cells():
        if budget is not None and trials >= budget:
            return BruteForceResult(trials, completed=False)
        if should_stop is not None and should_stop():
            return BruteForceResult(trials, completed=False)
        if not allowed(cell):
            continue
        trials += 1
        evaluation = evaluator.evaluate(cell)
        new = collector.record(evaluation, episode=0, trial=trials)
        if on_trial is not None:
            on_trial(trials, evaluation, new)
    return BruteForceResult(trials, completed=True)
