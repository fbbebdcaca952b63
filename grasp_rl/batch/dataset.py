"""The dataset folder a batch fills, and its index.

    DIR/config.toml          the settings every task shares (object and seed vary per task)
    DIR/index.json           per task: object, seed, status, grasps, trials, time, error...
    DIR/summary.json         totals over the index
    DIR/grasps/<key>.h5      the grasp set of each finished task, its mesh <key>.obj beside it
    DIR/runs/<key>/          the task's run folder, as `grasp-rl train` writes it

The index is rewritten atomically after every finished task, and a task's files are written
before its entry, so an interrupted batch leaves a dataset whose index matches its files.
"""

from __future__ import annotations

import json
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any

from grasp_rl.batch.errors import BatchError
from grasp_rl.batch.tasks import GRASPS, BatchTask
from grasp_rl.batch.worker import FAILED, OK, TaskResult
from grasp_rl.core.atomic import write_bytes_atomic
from grasp_rl.core.configio import load_toml, save_toml, to_dict
from grasp_rl.core.errors import GraspRLError
from grasp_rl.training.config import TrainConfig

CONFIG = "config.toml"
INDEX = "index.json"
SUMMARY = "summary.json"
INDEX_FORMAT = "grasp_rl.batch_index"
INDEX_VERSION = 1
ENTRY_FIELDS = (
    "object",
    "seed",
    "source",
    "status",
    "grasps",
    "physically_distinct",
    "trials",
    "episodes",
    "best_epsilon",
    "time_s",
    "cpu_s",
    "peak_rss_mb",
    "error",
    "grasp_file",
    "run_dir",
)


def _shared(config: TrainConfig) -> dict[str, Any]:
    """The settings every task of a dataset must share: all but the object and the seed."""
    data = to_dict(replace(config, object=replace(config.object, name=""), seed=0))
    data.pop("seed")
    data["object"].pop("name")
    return data


def _differences(a: dict[str, Any], b: dict[str, Any], where: str = "") -> list[str]:
    out = []
    for key in sorted(set(a) | set(b)):
        name = f"{where}.{key}" if where else key
        x, y = a.get(key), b.get(key)
        if isinstance(x, dict) and isinstance(y, dict):
            out.extend(_differences(x, y, name))
        elif x != y:
            out.append(f"{name} {x!r} vs {y!r}")
    return out


class Dataset:
    """A dataset folder: its index in memory, written back after every change."""

    def __init__(self, root: Path, entries: dict[str, dict[str, Any]]) -> None:
        self.root = root
        self.entries = entries
        """Index entries by task key."""

    @classmethod
    def open(cls, root: str | Path, config: TrainConfig) -> Dataset:
        """Create the dataset folder, or open one made with the same shared settings.

        Raises BatchError when the folder cannot be written, its index cannot be read, or it
        was made with other settings (a dataset holds runs of one configuration).
        """
        root = Path(root)
        try:
            (root / GRASPS).mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise BatchError(f"cannot create the dataset folder {root}: {exc.strerror}") from None
        config_file = root / CONFIG
        if config_file.is_file():
            try:
                before = _shared(load_toml(TrainConfig, config_file))
            except GraspRLError as exc:
                raise BatchError(f"{config_file} cannot be read: {exc}") from None
            diff = _differences(before, _shared(config))
            if diff:
                raise BatchError(
                    f"{root} was made with other settings ({'; '.join(diff[:3])}); "
                    "use the same settings to continue it, or another --out"
                )
        else:
            save_toml(replace(config, object=replace(config.object, name="")), config_file)
        return cls(root, _read_index(root / INDEX))

    def is_done(self, task: BatchTask) -> bool:
        """The task finished before: its entry says ok and its grasp file exists."""
        entry = self.entries.get(task.key)
        return (
            entry is not None
            and entry.get("status") == OK
            and (self.root / task.grasp_file).is_file()
        )

    def record(self, task: BatchTask, result: TaskResult) -> dict[str, Any]:
        """Write a finished task's files, then its index entry (ok or failed)."""
        if result.status == OK:
            for rel, data in result.files.items():
                path = self.root / rel
                if not path.resolve().is_relative_to(self.root.resolve()):
                    raise ValueError(f"task {task.key} returned a file outside the dataset: {rel}")
                path.parent.mkdir(parents=True, exist_ok=True)
                write_bytes_atomic(path, data)
        else:
            # No stale grasp file may stand beside a failed entry.
            for old in (self.root / GRASPS).glob(f"{task.key}.*"):
                old.unlink()
        entry = {k: v for k, v in asdict(result).items() if k in ENTRY_FIELDS}
        entry.update(grasp_file=task.grasp_file if result.status == OK else "")
        entry.update(run_dir=task.run_dir if result.status == OK else "")
        self.entries[task.key] = entry
        self.write_index()
        return entry

    def record_failure(self, task: BatchTask, error: str) -> dict[str, Any]:
        """Record a task that died without a result (a crashed worker, a lost node)."""
        result = TaskResult(task.key, task.obj.key, task.obj.source, task.seed, FAILED)
        result.error = error
        return self.record(task, result)

    def write_index(self) -> None:
        index = {
            "format": INDEX_FORMAT,
            "version": INDEX_VERSION,
            "tasks": {k: self.entries[k] for k in sorted(self.entries)},
        }
        write_bytes_atomic(self.root / INDEX, (json.dumps(index, indent=2) + "\n").encode())

    def totals(self) -> dict[str, Any]:
        """Totals over every entry of the index."""
        entries = list(self.entries.values())
        ok = [e for e in entries if e["status"] == OK]
        return {
            "tasks": len(entries),
            "ok": len(ok),
            "failed": len(entries) - len(ok),
            "objects": len({e["object"] for e in entries}),
            "grasps": sum(e["grasps"] for e in ok),
            "trials": sum(e["trials"] for e in ok),
            "task_time_s": round(sum(e["time_s"] for e in entries), 3),
            "task_cpu_s": round(sum(e["cpu_s"] for e in entries), 3),
            "failures": {
                k: e["error"] for k, e in sorted(self.entries.items()) if e["status"] != OK
            },
        }

    def write_summary(self, last_batch: dict[str, Any]) -> dict[str, Any]:
        """Write summary.json: the totals and what the last command did."""
        summary = {**self.totals(), "last_batch": last_batch}
        write_bytes_atomic(self.root / SUMMARY, (json.dumps(summary, indent=2) + "\n").encode())
        return summary


def _read_index(path: Path) -> dict[str, dict[str, Any]]:
    if not path.is_file():
        return {}
    try:
        data = json.loads(path.read_text())
        if data.get("format") != INDEX_FORMAT:
            raise ValueError("not a grasp_rl batch index")
        tasks = data["tasks"]
        if not all(isinstance(e, dict) and set(ENTRY_FIELDS) <= set(e) for e in tasks.values()):
            raise ValueError("entries lack fields")
    except (OSError, ValueError, KeyError, AttributeError) as exc:
        raise BatchError(
            f"{path} cannot be read ({exc}); remove it to rebuild the index from scratch"
        ) from None
    return dict(tasks)
