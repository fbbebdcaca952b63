"""Training and benchmark runs end to end: run folders, determinism, resume, Ctrl-C, bench."""

from __future__ import annotations

import json
import os
import signal
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from grasp_rl.core.configio import load_toml
from grasp_rl.graspset import load_h5
from grasp_rl.search.grid import GridConfig
from grasp_rl.training import rundir
from grasp_rl.training.agent_run import AgentRun
from grasp_rl.training.brute_force import BruteForceRun
from grasp_rl.training.config import TrainConfig

SMALL = TrainConfig(method="td-lambda", grid=GridConfig(), episodes=60, seed=3, checkpoint_every=25)
SMALL = replace(SMALL, object=replace(SMALL.object, name="cylinder"))


def run(config: TrainConfig, path: Path, **kwargs) -> dict:
    path.mkdir(parents=True, exist_ok=True)
    return AgentRun(config, path, **kwargs).run(progress=False).summary


def without_time(summary: dict) -> dict:
    return {k: v for k, v in summary.items() if k != "wall_time_s"}


def grasp_rows(path: Path) -> list[tuple]:
    return [(g.state, g.epsilon, g.trial, g.episode) for g in load_h5(path / rundir.GRASPS)]


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    path = tmp_path_factory.mktemp("run")
    return path, run(SMALL, path)


def test_a_run_writes_every_file_and_they_agree(small_run):
    path, summary = small_run
    for name in rundir.RUN_FILES:
        assert (path / name).is_file(), name
    assert (path / "grasps.obj").is_file()  # the mesh travels with the grasp set
    assert load_toml(TrainConfig, path / rundir.CONFIG) == SMALL
    assert json.loads((path / rundir.SUMMARY).read_text()) == summary
    for key in (
        "object",
        "method",
        "cutoff",
        "seed",
        "episodes",
        "grasp_trials",
        "physics_evaluations",
        "distinct_grasps",
        "state_space_cells",
        "q_table_entries",
        "q_table_bytes",
        "wall_time_s",
    ):
        assert key in summary
    assert summary["episodes"] == 60 and summary["status"] == "finished"
    curve = rundir.read_curve(path)
    assert len(curve) == summary["grasp_trials"]
    assert [row["grasp_trials"] for row in curve] == list(range(1, len(curve) + 1))
    assert curve[-1]["distinct_grasps"] == summary["distinct_grasps"]
    assert np.all(np.diff([row["physics_evaluations"] for row in curve]) >= 0)
    grasps = load_h5(path / rundir.GRASPS)
    assert len(grasps) == summary["distinct_grasps"] > 0
    assert len({g.state for g in grasps}) == len(grasps)
    assert all(g.epsilon > 0 for g in grasps)
    assert summary["physics_evaluations"] <= summary["grasp_trials"]
    assert 0 < summary["q_table_entries"] < summary["state_space_cells"]


def test_same_seed_same_run(small_run, tmp_path):
    path, summary = small_run
    again = run(SMALL, tmp_path / "again")
    assert without_time(again) == without_time(summary)
    assert rundir.read_curve(tmp_path / "again") == rundir.read_curve(path)
    assert grasp_rows(tmp_path / "again") == grasp_rows(path)


def test_resume_continues_exactly(small_run, tmp_path):
    path, summary = small_run
    first = tmp_path / "first"
    run(replace(SMALL, episodes=35), first)
    resumed = AgentRun.resume(first, episodes=60).run(progress=False).summary
    assert without_time(resumed) == without_time(summary)
    assert rundir.read_curve(first) == rundir.read_curve(path)
    assert grasp_rows(first) == grasp_rows(path)


def test_ctrl_c_saves_and_resumes(small_run, tmp_path):
    path, summary = small_run
    target = tmp_path / "interrupted"

    def interrupt(training_run, record):
        if record.episode == 20:
            os.kill(os.getpid(), signal.SIGINT)

    target.mkdir()
    result = AgentRun(SMALL, target, on_episode=interrupt).run(progress=False)
    assert result.interrupted and result.summary["episodes"] == 20
    saved = json.loads((target / rundir.SUMMARY).read_text())
    assert saved["status"] == "interrupted" and saved["episodes"] == 20
    assert len(load_h5(target / rundir.GRASPS)) == saved["distinct_grasps"]
    finished = AgentRun.resume(target).run(progress=False).summary
    assert without_time(finished) == without_time(summary)


def test_no_cutoff_keeps_every_grasp_action(tmp_path):
    config = replace(SMALL, agent=replace(SMALL.agent, cutoff=False))
    summary = run(config, tmp_path / "nocut")
    assert summary["cutoff"] is False and summary["cutoffs"] == 0


def test_budget_stops_at_the_trial_count(tmp_path):
    summary = run(replace(SMALL, episodes=10_000, budget=15), tmp_path / "budget")
    assert summary["grasp_trials"] == 15


def test_brute_force_visits_cells_in_order(tmp_path):
    config = replace(SMALL, method="brute-force", budget=40)
    (tmp_path / "bf").mkdir()
    summary = BruteForceRun(config, tmp_path / "bf").run(progress=False).summary
    assert summary["grasp_trials"] == 40 and summary["q_table_entries"] == 0
    assert summary["completed"] is False
    again = tmp_path / "bf2"
    again.mkdir()
    repeat = BruteForceRun(config, again).run(progress=False).summary
    assert without_time(repeat) == without_time(summary)
    curve = rundir.read_curve(tmp_path / "bf")
    # brute force spends one physics run per trial (every cell is new), none twice
    assert [r["physics_evaluations"] for r in curve] == [r["grasp_trials"] for r in curve]
    assert np.all(np.diff([r["distinct_grasps"] for r in curve]) >= 0)
