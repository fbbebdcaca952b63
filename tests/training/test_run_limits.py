"""What every run shares since the limits: outcome counts of its trials (each method, resumed
too), the start-line and memory limits, and a new run that stops before its first
checkpoint (an error, a Ctrl-C in model building or in the first episode) leaving nothing."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from grasp_rl.cli import main
from grasp_rl.core.errors import ConfigError
from grasp_rl.env.approach import approach_cell, approach_lines
from grasp_rl.objects import load_object
from grasp_rl.search.evaluation import Evaluation
from grasp_rl.search.grid import Grid, GridConfig
from grasp_rl.training import limits, rundir
from grasp_rl.training.config import ObjectConfig, TrainConfig
from grasp_rl.training.outcomes import OUTCOMES, describe, outcome_of
from grasp_rl.training.run import resume_run, start_run

CLI = (sys.executable, "-m", "grasp_rl.cli")
TERMS0 = {"collision": 0.0, "miss": 0.0, "no_closure": 0.0, "quality": 0.0}


def _evaluation(source: str, n_contacts: int = 0, epsilon: float = 0.0, **terms: float):
    return Evaluation((0,) * 7, source, 0.0, {**TERMS0, **terms}, epsilon, 0.0, n_contacts)


def test_each_trial_has_one_outcome():
    cases = [
        (_evaluation("collision", collision=-100.0), "collision"),
        (_evaluation("physics", collision=-100.0), "collision"),  # the executor's rejection
        (_evaluation("prescreen", miss=-100.0), "miss"),
        (_evaluation("physics", 1, miss=-100.0), "miss"),
        (_evaluation("physics", 3, no_closure=-1.0), "no_force_closure"),
        (_evaluation("physics", 3, 0.2, quality=0.2), "stable"),
        # reward constants set to 0: the contacts still tell a miss from no closure
        (_evaluation("physics", 1), "miss"),
        (_evaluation("physics", 4), "no_force_closure"),
    ]
    for evaluation, expected in cases:
        assert outcome_of(evaluation) == expected
    counts = dict(zip(OUTCOMES, (2, 0, 1, 0, 3), strict=True))
    assert describe(counts) == "missed 2, collided 0, no force closure 1, stable 3"
    assert describe({**counts, "held": 1}).endswith(", held 1")
    assert describe({**counts, "duplicate": 4}) == (
        "missed 2, collided 0, no force closure 1, duplicate 4, stable 3"
    )


@pytest.mark.parametrize("method", ["td-lambda", "brute-force", "random"])
def test_the_outcomes_sum_to_the_trials_and_survive_a_resume(method, tmp_path):
    config = TrainConfig(
        method=method,
        object=ObjectConfig("cylinder"),
        grid=GridConfig(position_step=0.04),  # coarse: quick start poses
        budget=6,
        episodes=400,
        seed=2,
    )
    (tmp_path / "run").mkdir()
    run = start_run(config, tmp_path / "run")
    while not run.done() and run.summary()["grasp_trials"] < 3:
        run.run_episode()  # not the loop: the counts come with every run_episode
    run.save()
    first = run.summary()["trial_outcomes"]
    assert sum(first[k] for k in OUTCOMES) == 3 and first["held"] is None
    resumed = resume_run(tmp_path / "run")
    assert resumed.trial_outcomes == {k: first[k] for k in OUTCOMES}
    summary = resumed.run(progress=False).summary
    outcomes = summary["trial_outcomes"]
    assert sum(outcomes[k] for k in OUTCOMES) == summary["grasp_trials"] == 6
    assert outcomes["stable"] >= summary["distinct_grasps"]  # a grasp found again counts twice
    saved = json.loads((tmp_path / "run" / rundir.SUMMARY).read_text())
    assert saved["trial_outcomes"] == outcomes


def test_the_start_line_count_is_what_the_env_builds():
    mug = load_object("mug")
    bounds = np.asarray(mug.mesh.bounds)
    for step in (0.02, 0.01):
        grid = GridConfig(position_step=step, angle_step_deg=30.0)
        lattice = Grid.around(grid, bounds)
        for direction in ("top", "+x", "-y"):
            cell = approach_cell(lattice, bounds, direction, 0.04, 0)
            built = len(approach_lines(lattice, bounds, cell))
            assert limits.approach_lines(grid, bounds, (direction,)) == built


def test_a_run_whose_start_lines_would_not_fit_is_refused_with_the_step_that_fits():
    big = load_object("box", scale=20.0, any_size=True)  # 1 x 1.6 x 2.4 m
    config = TrainConfig(object=ObjectConfig("box", scale=20.0, any_size=True))
    with pytest.raises(ConfigError, match="set \\[grid\\] position_step to at least 0.02"):
        limits.check_run_size(config, big)
    coarse = TrainConfig(
        object=config.object, grid=GridConfig(position_step=0.02, angle_step_deg=30.0)
    )
    limits.check_run_size(coarse, big)
    brute = TrainConfig(object=config.object, method="brute-force")  # no start lines
    limits.check_run_size(brute, big)


def test_the_memory_limit_stops_a_run_saved_with_one_line(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv(limits.MEMORY_LIMIT_ENV, "1")
    out = tmp_path / "run"
    with pytest.raises(SystemExit) as exit_:
        main(["train", "--object", "cylinder", "--method", "brute-force", "--budget", "50",
              "--out", str(out), "-q", "--no-rerun"])  # fmt: skip
    lines = capsys.readouterr().err.strip().splitlines()
    assert exit_.value.code == 2 and len(lines) == 1
    assert "the run stopped after 1 episodes" in lines[0] and "limit of 1 MB" in lines[0]
    summary = json.loads((out / rundir.SUMMARY).read_text())
    assert summary["status"] == "memory-limit" and summary["episodes"] == 1
    assert (out / rundir.CHECKPOINT).is_file()  # saved: a larger limit can resume it
    monkeypatch.setenv(limits.MEMORY_LIMIT_ENV, "a lot")
    with pytest.raises(ConfigError, match="GRASP_RL_MAX_MEMORY_MB must be a positive number"):
        limits.memory_limit_mb()


def test_ctrl_c_while_the_model_is_built_leaves_no_folder(tmp_path, monkeypatch, capsys):
    import grasp_rl.training.run as run_module

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(run_module, "start_run", interrupted)
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as exit_:
        main(["train", "--object", "cylinder", "-q"])  # the default folder, under ./runs
    err = capsys.readouterr().err.strip().splitlines()
    assert exit_.value.code == 130 and len(err) == 1
    assert err[0].startswith("grasp-rl: interrupted: before the first episode ended; nothing")
    assert not (tmp_path / "runs").exists()


def test_an_existing_out_folder_keeps_its_own_files(tmp_path, monkeypatch, capsys):
    import grasp_rl.training.run as run_module

    def failing(*args, **kwargs):
        raise ConfigError("no start pose")

    monkeypatch.setattr(run_module, "start_run", failing)
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("keep")
    with pytest.raises(SystemExit):
        main(["train", "--object", "cylinder", "--out", str(out), "-q"])
    assert "no start pose" in capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]


def test_one_ctrl_c_in_the_first_episode_stops_at_once_and_keeps_nothing(tmp_path):
    """td-lambda on the 1 cm lattice spends its first episode finding start poses (seconds)."""
    out = tmp_path / "run"
    child = subprocess.Popen(
        [
            *CLI,
            "train",
            "--object",
            "cylinder",
            "--method",
            "td-lambda",
            "--out",
            str(out),
            "--no-rerun",
        ],
        env={**os.environ, "GRASP_RL_CACHE": str(tmp_path / "cache")},
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    assert child.stderr is not None
    seen = b""
    while b"%|" not in seen:  # the progress bar: the loop has begun the first episode
        chunk = os.read(child.stderr.fileno(), 4096)
        assert chunk, seen
        seen += chunk
    time.sleep(0.3)
    assert not (out / rundir.CHECKPOINT).exists()  # still in the first episode
    sent = time.monotonic()
    child.send_signal(signal.SIGINT)
    stdout, rest = child.communicate(timeout=30)
    took = time.monotonic() - sent
    assert child.returncode == 130 and took < 3.0, (child.returncode, took, rest)
    last = rest.decode().strip().splitlines()[-1]
    said = f"before the first episode ended; nothing was kept ({out} removed)"
    assert last == f"grasp-rl: interrupted: {said}"
    assert "Traceback" not in rest.decode() and not stdout
    assert not out.exists()
