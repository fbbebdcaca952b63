"""The results report's tasks: what one is (object, lattice, method, seed), and how its result
is stored (OUT/TASK.json) and read back."""

from __future__ import annotations

import json
from pathlib import Path

LATTICES = {
    "default": None,  # TrainConfig's grid
    "coarse": {
        "position_step": 0.02,
        "angle_step_deg": 90.0,
        "spread_levels_deg": [0.0, 90.0, 180.0],
    },
}
METHODS = (
    "cascade",
    "cascade-distinct",
    "td-lambda",
    "td-lambda-plain",
    "td-lambda-plain-nocut",
    "brute-force",
    "random",
    "random-distinct",
    "surface",
    "annealing",
    "annealing-distinct",
    "dqn",
)
CONTINUOUS = ("surface", "annealing")
"""Methods in continuous poses: the lattice does not change them, so they run on the default
one only."""
CHECKPOINTS = (500, 1000, 2000, 5000, 10_000)
"""Physics evaluations at which the tables read the runs."""


def base_method(method: str) -> str:
    """The registered method a report method runs (``-distinct``: with ``[env] distinct``)."""
    return method.removesuffix("-distinct")


def task_name(obj: str, lattice: str, method: str, seed: int) -> str:
    return f"{obj}-{lattice}-{method}-s{seed}"


TRACE_STEP = 25
"""The stored trace keeps the first row at or past every multiple of this many physics
evaluations (and the last row): exact at every checkpoint, fine enough for the plots."""


def thin_trace(trace: list) -> list:
    kept, next_mark = [], 0
    for row in trace:
        if row[2] >= next_mark:
            kept.append(list(row))
            next_mark = (row[2] // TRACE_STEP + 1) * TRACE_STEP
    if trace and (not kept or kept[-1] != list(trace[-1])):
        kept.append(list(trace[-1]))
    return kept


def at_physics(task: dict, physics: int) -> dict[str, float] | None:
    """Counts of `task` once it had spent `physics` evaluations (None: it never got there)."""
    trace = task["trace"]
    if not trace or trace[-1][2] < physics:
        return None
    row = next(r for r in trace if r[2] >= physics)
    trials, cpu = row[1], row[3]
    found = [g for g in task["grasps"] if g["trial"] <= trials]
    return {
        "stable": len(found),
        "distinct": sum(g["distinct"] for g in found),
        "held": sum(g["held"] for g in found),
        "held_distinct": sum(g["held"] and g["distinct"] for g in found),
        "cpu_s": cpu,
        "trials": trials,
    }


def load_task(path: Path) -> dict:
    """One finished task; its grasps as a list of records (stored one column per field)."""
    task = json.loads(path.read_text())
    columns = task["grasps"]
    if isinstance(columns, dict):
        keys = list(columns)
        task["grasps"] = [
            {k: bool(v) if k in ("distinct", "held") else v for k, v in zip(keys, row, strict=True)}
            for row in zip(*(columns[k] for k in keys), strict=True)
        ]
    return task


def load_tasks(out: Path) -> list[dict]:
    return [load_task(p) for p in sorted(out.glob("*.json"))]
