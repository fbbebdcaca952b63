"""Grasp sets for many objects and seeds: one training run per (object, seed), on Ray.

`expand_objects` (objects) turns built-in names, mesh files and folders into objects,
`plan_tasks` (tasks) makes the tasks, `Dataset` (dataset) is the folder they fill and its
index, `dataset_lock` (lock) keeps a second batch off a dataset in use, `run_task` (worker) is
one task without Ray, and `ray_session`/`run_batch` (runner) run them on a local Ray or a
cluster. Ray is optional (``pip install -e ".[cluster]"`` in a checkout); only the runner
imports it, when called.
"""

from grasp_rl.batch.dataset import CONFIG, ENTRY_FIELDS, INDEX, SUMMARY, Dataset
from grasp_rl.batch.errors import INSTALL_HINT, BatchError, RayMissingError
from grasp_rl.batch.lock import LOCK, dataset_lock
from grasp_rl.batch.objects import ObjectSource, expand_objects
from grasp_rl.batch.runner import (
    DEFAULT_TASK_MEMORY_MB,
    BatchReport,
    check_reachable,
    import_ray,
    ray_session,
    run_batch,
)
from grasp_rl.batch.tasks import GRASPS, RUNS, BatchTask, plan_tasks
from grasp_rl.batch.worker import FAILED, INTERRUPTED, OK, TaskResult, TaskSpec, run_task

__all__ = [
    "CONFIG",
    "DEFAULT_TASK_MEMORY_MB",
    "ENTRY_FIELDS",
    "FAILED",
    "GRASPS",
    "INDEX",
    "INSTALL_HINT",
    "INTERRUPTED",
    "LOCK",
    "OK",
    "RUNS",
    "SUMMARY",
    "BatchError",
    "BatchReport",
    "BatchTask",
    "Dataset",
    "ObjectSource",
    "RayMissingError",
    "TaskResult",
    "TaskSpec",
    "check_reachable",
    "dataset_lock",
    "expand_objects",
    "import_ray",
    "plan_tasks",
    "ray_session",
    "run_batch",
    "run_task",
]
