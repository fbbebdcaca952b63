"""Run folders: what a training or benchmark run writes, and how it is found again.

    DIR/config.toml      the full resolved configuration
    DIR/summary.json     counters and figures (rewritten at every checkpoint)
    DIR/curve.csv        grasp_trials, physics_evaluations, distinct_grasps after each trial
    DIR/grasps.h5        the grasp set (ACRONYM layout) with the object mesh beside it
    DIR/checkpoint.npz   agent, env and cache state for --resume (numpy arrays + JSON, no pickle)

Every file is written atomically, so an interrupted write never leaves a broken file.
"""

from __future__ import annotations

import csv
import io
import json
import re
import time
from pathlib import Path
from typing import Any

from grasp_rl.core.atomic import write_bytes_atomic
from grasp_rl.core.errors import RunDirError

CONFIG = "config.toml"
SUMMARY = "summary.json"
CURVE = "curve.csv"
GRASPS = "grasps.h5"
CHECKPOINT = "checkpoint.npz"
RUN_FILES = (CONFIG, SUMMARY, CURVE, GRASPS, CHECKPOINT)
CURVE_COLUMNS = ("grasp_trials", "physics_evaluations", "distinct_grasps", "episode")


def default_run_dir(object_name: str, method: str, root: Path = Path("runs")) -> Path:
    """A new folder name under `root`: ``OBJECT-METHOD-YYYYmmdd-HHMMSS`` (made unique)."""
    stem = re.sub(r"[^A-Za-z0-9_.-]+", "_", Path(object_name).stem) or "object"
    base = root / f"{stem}-{method}-{time.strftime('%Y%m%d-%H%M%S')}"
    candidate, n = base, 1
    while candidate.exists():
        n += 1
        candidate = base.with_name(f"{base.name}-{n}")
    return candidate


def prepare_new(path: Path) -> Path:
    """Create `path` for a new run; refuse a folder that already holds a run."""
    if path.exists() and not path.is_dir():
        raise RunDirError(f"--out {path} exists and is not a folder")
    if path.is_dir() and any((path / name).exists() for name in RUN_FILES):
        raise RunDirError(
            f"{path} already holds a run; continue it with --resume {path} or choose another --out"
        )
    try:
        path.mkdir(parents=True, exist_ok=True)
        probe = path / ".write-test"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise RunDirError(f"cannot write to {path}: {exc.strerror or exc}") from None
    return path


def require_run(path: Path) -> Path:
    """Check that `path` is a run folder that can be resumed."""
    if not path.is_dir():
        raise RunDirError(f"{path} is not a folder; --resume needs a run folder")
    missing = [name for name in (CONFIG, CHECKPOINT) if not (path / name).is_file()]
    if missing:
        raise RunDirError(
            f"{path} is not a resumable run (no {' or '.join(missing)}); "
            "--resume needs a folder written by 'grasp-rl train'"
        )
    return path


def write_summary(path: Path, summary: dict[str, Any]) -> None:
    write_bytes_atomic(path / SUMMARY, (json.dumps(summary, indent=2) + "\n").encode())


def write_curve(path: Path, rows: list[tuple[int, ...]]) -> None:
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(CURVE_COLUMNS)
    writer.writerows(rows)
    write_bytes_atomic(path / CURVE, buffer.getvalue().encode())


def read_curve(path: Path) -> list[dict[str, int]]:
    """The rows of ``DIR/curve.csv`` as dicts of ints."""
    with open(path / CURVE, newline="") as fh:
        return [{k: int(v) for k, v in row.items()} for row in csv.DictReader(fh)]


def read_summary(path: Path) -> dict[str, Any]:
    with open(path / SUMMARY) as fh:
        return json.load(fh)
