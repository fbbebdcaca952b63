"""One object's search on several cores: grasps in flight in worker processes."""

from __future__ import annotations

import json
import os
import signal
from dataclasses import replace
from pathlib import Path

import pytest
from conftest import assert_one_line_error, run_cli

from grasp_rl.graspset import load_h5
from grasp_rl.training import inflight, rundir
from grasp_rl.training.cascade import CascadeRun
from grasp_rl.training.config import TrainConfig
from grasp_rl.training.run import resume_run

BASE = TrainConfig(budget=120, seed=1, checkpoint_every=40)
BASE = replace(BASE, object=replace(BASE.object, name="cylinder"))


def search(config: TrainConfig, path: Path, **kwargs) -> dict:
    path.mkdir(parents=True, exist_ok=True)
    return CascadeRun(config, path, **kwargs).run(progress=False).summary


def grasp_rows(path: Path) -> list[tuple]:
    return [(g.state, g.epsilon, g.trial, g.episode) for g in load_h5(path / rundir.GRASPS)]


def same_run(a: Path, b: Path) -> None:
    assert grasp_rows(a) == grasp_rows(b)
    assert rundir.read_curve(a) == rundir.read_curve(b)


def consistent(summary: dict, path: Path) -> None:
    """Every grasp trial begun has its outcome: none was lost in flight."""
    outcomes = summary["trial_outcomes"]
    assert sum(v for k, v in outcomes.items() if k != "held") == summary["grasp_trials"]
    curve = rundir.read_curve(path)
    trials = [int(row["grasp_trials"]) for row in curve]
    assert trials == sorted(trials) and trials[-1] == summary["grasp_trials"]
    assert len(load_h5(path / rundir.GRASPS)) == summary["distinct_grasps"]
    assert all(g.trial <= summary["grasp_trials"] for g in load_h5(path / rundir.GRASPS))


@pytest.fixture(scope="module")
def one_worker(tmp_path_factory):
    path = tmp_path_factory.mktemp("w1")
    return path, search(BASE, path)


@pytest.fixture(scope="module")
def two_workers(tmp_path_factory):
    path = tmp_path_factory.mktemp("w2")
    return path, search(replace(BASE, workers=2), path)


def test_results_in_the_order_begun_with_no_lag_are_the_one_process_run(
    one_worker, tmp_path, monkeypatch
):
    # With no grasp allowed to wait (depth 0) every episode set aside at its grasp is
    # finished before the next begins: the worker processes must then change nothing.
    monkeypatch.setattr(inflight, "PER_WORKER", 0)
    path = tmp_path / "depth0"
    summary = search(replace(BASE, workers=2), path)
    same_run(path, one_worker[0])
    for key in ("grasp_trials", "physics_evaluations", "distinct_grasps", "trial_outcomes"):
        assert summary[key] == one_worker[1][key], key
    assert summary["workers"] == 2


def test_two_workers_give_a_run_of_the_same_quality_and_the_same_files(one_worker, two_workers):
    (p1, s1), (p2, s2) = one_worker, two_workers
    assert sorted(p.name for p in p1.iterdir()) == sorted(p.name for p in p2.iterdir())
    assert s2["workers"] == 2 and s1["workers"] == 1
    assert s2["grasp_trials"] == s1["grasp_trials"] == BASE.budget  # the budget is exact
    assert s2["distinct_grasps"] >= 0.6 * s1["distinct_grasps"] > 0
    assert (
        abs(s2["physics_evaluations"] - s1["physics_evaluations"])
        <= 0.25 * s1["physics_evaluations"]
    )
    consistent(s2, p2)
    consistent(s1, p1)


def test_the_same_seed_and_worker_count_give_the_same_run(two_workers, tmp_path):
    again = tmp_path / "again"
    summary = search(replace(BASE, workers=2), again)
    same_run(again, two_workers[0])
    assert summary["physics_evaluations"] == two_workers[1]["physics_evaluations"]


def test_ctrl_c_with_grasps_in_flight_keeps_them_and_resumes(tmp_path):
    target = tmp_path / "stopped"

    def interrupt(run, record):
        if record.episode >= 25 and not getattr(run, "_sent", False):
            run._sent = True
            os.kill(os.getpid(), signal.SIGINT)

    target.mkdir()
    config = replace(BASE, workers=2)
    result = CascadeRun(config, target, on_episode=interrupt).run(progress=False)
    assert result.interrupted
    saved = json.loads((target / rundir.SUMMARY).read_text())
    assert saved["status"] == "interrupted" and saved["grasp_trials"] < BASE.budget
    consistent(saved, target)
    finished = resume_run(target).run(progress=False).summary
    assert finished["status"] == "finished" and finished["grasp_trials"] == BASE.budget
    assert finished["distinct_grasps"] >= saved["distinct_grasps"]
    consistent(finished, target)


def test_workers_with_a_method_that_has_none_is_a_one_line_error():
    result = run_cli("train", "--method", "random", "--workers", "2", "--budget", "5")
    assert_one_line_error(result, "workers must be 0 or 1")
