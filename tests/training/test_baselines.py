"""The baselines as methods (random, surface, annealing): the budget, the counters the learners
have, reproducibility by seed, resume, grasps that re-simulate, the GraspIt!-rule count in the
summary, and `grasp-rl bench` / `--resume` on the command line."""

from __future__ import annotations

import dataclasses
import json
import os
import signal

import numpy as np
import pytest
import tomli_w
from typer.testing import CliRunner

from grasp_rl.cli import app
from grasp_rl.graspset import load_h5, max_radius, n_graspit_distinct
from grasp_rl.objects import load_object
from grasp_rl.search.baselines.annealing import AnnealingConfig
from grasp_rl.search.evaluation import score_outcome
from grasp_rl.search.grid import GridConfig
from grasp_rl.search.reward import RewardConfig
from grasp_rl.sim.executor import GraspExecutor
from grasp_rl.training import rundir
from grasp_rl.training.config import ObjectConfig, TrainConfig
from grasp_rl.training.run import resume_run, start_run

BASELINES = ("random", "surface", "annealing")
BUDGET = {"random": 40, "surface": 8, "annealing": 8}
"""Uniform cells rarely hold a grasp (~2 %): random gets more trials, on a coarse lattice."""
COARSE = GridConfig(position_step=0.02, angle_step_deg=90.0, spread_levels_deg=(0.0, 90.0, 180.0))
QUICK_ANNEALING = AnnealingConfig(steps=150)
"""A short schedule: a test needs the planner's path, not its best grasps."""
SUMMARY_KEYS = {
    "object", "method", "cutoff", "seed", "status", "episodes", "grasp_trials",
    "physics_evaluations", "prescreen_answers", "collision_answers", "distinct_grasps",
    "physically_distinct_grasps", "graspit_distinct_grasps", "held_all_six", "best_epsilon",
    "state_space_cells", "q_table_entries", "learners", "wall_time_s", "samples_rejected",
}  # fmt: skip
VARIES = {"wall_time_s", "status", "annealing_cpu_s"}


def config(method: str, **changes) -> TrainConfig:
    base = TrainConfig(
        method=method,
        object=ObjectConfig("cylinder"),
        budget=BUDGET.get(method, 8),
        episodes=400,
        seed=1,
        annealing=QUICK_ANNEALING,
    )
    if method == "random":
        base = dataclasses.replace(base, grid=COARSE)
    return dataclasses.replace(base, **changes)


def same(summary: dict) -> dict:
    return {k: v for k, v in summary.items() if k not in VARIES}


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """One finished run of each baseline: (run folder, summary)."""
    out = {}
    for method in BASELINES:
        folder = tmp_path_factory.mktemp(method)
        out[method] = (folder, start_run(config(method), folder).run(progress=False).summary)
    return out


@pytest.mark.parametrize("method", BASELINES)
def test_a_baseline_spends_its_budget_and_counts_as_the_learners(method, finished):
    folder, summary = finished[method]
    assert SUMMARY_KEYS <= set(summary), SUMMARY_KEYS - set(summary)
    assert summary["method"] == method and summary["status"] == "finished"
    # reachable_only: every trial is at a pose the closing fingers reach, so each one ran physics
    budget = BUDGET[method]
    assert summary["grasp_trials"] == summary["episodes"] == budget
    assert summary["physics_evaluations"] == budget
    assert summary["prescreen_answers"] == summary["collision_answers"] == 0
    grasps = load_h5(folder / rundir.GRASPS)
    assert summary["distinct_grasps"] == len(grasps)
    assert summary["cutoff"] is None and summary["q_table_entries"] == 0
    assert (summary["state_space_cells"] is None) == (method != "random")
    curve = rundir.read_curve(folder)
    assert [r["grasp_trials"] for r in curve] == [r["physics_evaluations"] for r in curve]
    assert [r["grasp_trials"] for r in curve] == list(range(1, budget + 1))
    assert curve[-1]["distinct_grasps"] == len(grasps)
    assert [g.trial for g in grasps] == sorted(g.trial for g in grasps)
    radius = max_radius(load_object("cylinder").mesh, load_object("cylinder").com)
    assert summary["graspit_distinct_grasps"] == n_graspit_distinct(grasps, radius)
    assert summary["held_all_six"] is None  # nothing verified yet


def test_the_annealer_counts_its_energy_evaluations_apart(finished):
    _, summary = finished["annealing"]
    assert summary["annealing_runs"] >= 1
    assert summary["energy_evaluations"] == summary["annealing_steps"]
    assert summary["annealing_steps"] == 150 * summary["annealing_runs"]
    assert summary["annealing_collision_checks"] >= summary["annealing_steps"]


def test_without_reachable_only_a_random_trial_may_be_answered_by_the_prescreen(tmp_path):
    env = dataclasses.replace(TrainConfig().env, reachable_only=False)
    summary = start_run(config("random", env=env, budget=30), tmp_path).run(progress=False).summary
    assert summary["grasp_trials"] == 30 and summary["collision_answers"] == 0
    assert summary["physics_evaluations"] + summary["prescreen_answers"] == 30
    assert summary["prescreen_answers"] > 0


@pytest.mark.parametrize("method", BASELINES)
def test_a_baseline_is_reproducible_by_seed_and_resumes_exactly(method, finished, tmp_path):
    folder, summary = finished[method]
    (tmp_path / "again").mkdir()
    again = start_run(config(method), tmp_path / "again").run(progress=False).summary
    assert same(again) == same(summary)
    a, b = load_h5(folder / rundir.GRASPS), load_h5(tmp_path / "again" / rundir.GRASPS)
    assert [g.transform.tobytes() for g in a] == [g.transform.tobytes() for g in b]

    (tmp_path / "part").mkdir()
    part = start_run(config(method), tmp_path / "part", on_episode=_ctrl_c_after(3))
    assert part.run(progress=False).interrupted
    resumed = resume_run(tmp_path / "part").run(progress=False).summary
    assert same(resumed) == same(summary)

    (tmp_path / "other").mkdir()
    (tmp_path / "first").mkdir()
    poses = [
        _first_pose(start_run(config(method, seed=seed), tmp_path / name))
        for seed, name in ((1, "first"), (2, "other"))
    ]
    assert not np.array_equal(*poses)


def _ctrl_c_after(trials: int):
    """An episode hook that presses Ctrl-C once `trials` trials are done."""

    def hook(run, record) -> None:
        if record.trial == trials:
            os.kill(os.getpid(), signal.SIGINT)

    return hook


def _first_pose(run) -> np.ndarray:
    record = run.run_episode()
    return record.grid.pose(record.path[0])


@pytest.mark.parametrize("method", BASELINES)
def test_the_grasps_of_a_baseline_re_simulate(method, finished):
    folder, _ = finished[method]
    grasps = load_h5(folder / rundir.GRASPS)
    assert len(grasps), f"{method} found no grasp in {BUDGET[method]} trials on the cylinder"
    obj = load_object("cylinder")
    executor = GraspExecutor(obj)
    for g in grasps:
        _, info = score_outcome(executor.execute(g.transform, g.spread), obj)
        assert info["epsilon"] == g.epsilon


@pytest.mark.parametrize("method", BASELINES)
def test_bench_and_resume_on_the_command_line(method, tmp_path):
    settings = tmp_path / "settings.toml"
    settings.write_text(tomli_w.dumps({"annealing": {"steps": 150}}))
    out = tmp_path / "b"
    result = CliRunner().invoke(
        app,
        [
            "bench", "--method", method, "--object", "cylinder", "--budget", "4",
            "--config", str(settings), "--out", str(out), "-q",
        ],
    )  # fmt: skip
    assert result.exit_code == 0, result.output
    assert f"({method})" in result.output and "distinct by GraspIt!'s rule" in result.output
    summary = json.loads((out / rundir.SUMMARY).read_text())
    assert summary["grasp_trials"] == 4 and (out / "train.rrd").stat().st_size > 0
    # its budget is spent: a resume searches no further
    more = CliRunner().invoke(app, ["train", "--resume", str(out), "-q", "--no-rerun"])
    assert more.exit_code == 0, more.output
    assert json.loads((out / rundir.SUMMARY).read_text())["grasp_trials"] == 4


def test_random_drawn_to_the_end_tries_exactly_the_cells_brute_force_sweeps(tmp_path):
    """Without a budget both visit every allowed cell of a small lattice once, in different
    orders: the same trials, the same grasps."""
    small = GridConfig(
        position_step=0.05, angle_step_deg=90.0, spread_levels_deg=(0.0,), workspace_margin=0.05
    )
    found = {}
    for method in ("random", "brute-force"):
        (tmp_path / method).mkdir()
        # Every grasp on this coarse lattice is weak (epsilon < 0.0075): the paper's rule
        # (no minimum epsilon) keeps them, so that there are grasps to compare.
        paper_rule = RewardConfig(min_epsilon=0.0)
        run = start_run(
            config(method, grid=small, budget=None, reward=paper_rule), tmp_path / method
        )
        summary = run.run(progress=False).summary
        assert summary["completed"] and summary["status"] == "finished"
        found[method] = (summary["grasp_trials"], {g.state for g in run.grasp_set})
    assert found["random"] == found["brute-force"] and found["random"][0] > 0
    assert len(found["random"][1]) > 0
