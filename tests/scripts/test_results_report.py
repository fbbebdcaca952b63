"""The results report script: its stored runs read back exactly, and one small run end to end."""

from __future__ import annotations

import importlib
import json
import random
import subprocess
import sys
from pathlib import Path

import pytest

SCRIPT = Path(__file__).parents[2] / "scripts" / "experiments" / "results_report.py"


@pytest.fixture(scope="module")
def report():
    """`report_tasks`, the module that stores and reads the report's runs."""
    sys.path.insert(0, str(SCRIPT.parent))  # where the script finds it, as when it runs
    try:
        return importlib.import_module("report_tasks")
    finally:
        sys.path.remove(str(SCRIPT.parent))


def fake_task(trace: list, grasps: list[dict]) -> dict:
    return {"trace": trace, "grasps": grasps}


def test_thinned_trace_reads_the_same_at_every_checkpoint(report):
    rng = random.Random(3)
    trace, trials, physics = [], 0, 0
    for episode in range(1, 4000):
        trials += rng.random() < 0.7
        physics += rng.random() < 0.4
        trace.append((episode, trials, physics, episode * 0.01))
    grasps = [
        {"trial": t, "episode": t, "distinct": t % 3 == 0, "held": t % 2 == 0}
        for t in sorted(rng.sample(range(1, trials), 200))
    ]
    thin = report.thin_trace(trace)
    assert len(thin) < len(trace) / 10
    assert thin[-1] == list(trace[-1])
    marks = [*range(0, physics + 1, report.TRACE_STEP), *report.CHECKPOINTS, physics + 1]
    for mark in marks:
        assert report.at_physics(fake_task(thin, grasps), mark) == report.at_physics(
            fake_task(trace, grasps), mark
        ), mark


def test_stored_columns_read_back_as_records(report, tmp_path):
    records = [
        {"trial": 4, "episode": 9, "distinct": True, "held": False},
        {"trial": 7, "episode": 12, "distinct": False, "held": False},
    ]
    columns = {k: [int(r[k]) for r in records] for k in records[0]}
    (tmp_path / "a.json").write_text(json.dumps({"grasps": columns, "trace": []}))
    (tmp_path / "b.json").write_text(json.dumps({"grasps": records, "trace": []}))
    a, b = report.load_tasks(tmp_path)
    assert a["grasps"] == records == b["grasps"]


@pytest.mark.slow
def test_a_small_report_runs_counts_and_resumes(tmp_path):
    out, work = tmp_path / "out", tmp_path / "work"
    command = [
        sys.executable,
        str(SCRIPT),
        *("--objects", "mug", "--seeds", "0", "--lattices", "default"),
        *("--methods", "cascade-distinct", "--budget", "20"),
        *("--out", out, "--work", work, "--report", tmp_path / "report.md"),
    ]
    first = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert first.returncode == 0, first.stderr
    assert "[1/1] mug-default-cascade-distinct-s0: done" in first.stdout
    task = json.loads((out / "mug-default-cascade-distinct-s0.json").read_text())
    summary = task["summary"]
    # The report's own count (graspit_distinct over the saved set) against the run's summary;
    # with --distinct every grasp kept is distinct.
    distinct = task["grasps"]["distinct"]
    assert sum(distinct) == summary["graspit_distinct_grasps"] == len(distinct) > 0
    assert summary["grasp_trials"] == 40  # the cascade gets twice the budget
    assert task["trace"][-1][1:3] == [summary["grasp_trials"], summary["physics_evaluations"]]
    assert set(task["grasps"]["held"]) <= {0, 1}
    assert "### mug, default lattice (1 seed)" in (tmp_path / "report.md").read_text()
    again = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert again.returncode == 0, again.stderr
    assert "done" not in again.stdout and "from 1 runs" in again.stdout
