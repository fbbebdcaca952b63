"""The tasks of a batch: one training run per (object, seed), and the layout of a dataset."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

from grasp_rl.batch.objects import ObjectSource
from grasp_rl.batch.worker import TaskSpec
from grasp_rl.core.configio import to_dict
from grasp_rl.training.config import TrainConfig

RUNS = "runs"
"""Folder of the run folders: ``runs/<key>/`` as `grasp-rl train` writes one."""
GRASPS = "grasps"
"""Folder of the grasp files: ``grasps/<key>.h5`` with the mesh ``grasps/<key>.obj``."""


@dataclass(frozen=True)
class BatchTask:
    """One training run of a batch."""

    obj: ObjectSource
    seed: int
    config: TrainConfig
    """The run's full configuration (object.name is the object's source, seed is `seed`)."""

    @property
    def key(self) -> str:
        """``<object>-s<seed>``: the name of the task's files."""
        return f"{self.obj.key}-s{self.seed}"

    @property
    def grasp_file(self) -> str:
        """Path of the grasp file, relative to the dataset folder."""
        return f"{GRASPS}/{self.key}.h5"

    @property
    def run_dir(self) -> str:
        """Path of the run folder, relative to the dataset folder."""
        return f"{RUNS}/{self.key}"

    def spec(self) -> TaskSpec:
        """What the worker needs to run the task (plain data)."""
        return TaskSpec(
            key=self.key,
            object=self.obj.key,
            source=self.obj.source,
            seed=self.seed,
            config=to_dict(self.config),
            grasp_file=self.grasp_file,
            run_dir=self.run_dir,
        )


def plan_tasks(objects: Sequence[ObjectSource], base: TrainConfig, n_seeds: int) -> list[BatchTask]:
    """Every object with seeds ``base.seed .. base.seed + n_seeds - 1``, object by object.

    Each task's config is `base` with the object's source as ``object.name`` (its scale,
    mass and density apply to every object) and the task's seed; every task runs
    ``base.method``.
    """
    if n_seeds < 1:
        raise ValueError(f"n_seeds must be >= 1, got {n_seeds}")
    return [
        BatchTask(obj, seed, replace(base, object=replace(base.object, name=obj.source), seed=seed))
        for obj in objects
        for seed in range(base.seed, base.seed + n_seeds)
    ]
