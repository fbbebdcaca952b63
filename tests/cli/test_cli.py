"""The `grasp-rl` command as a user runs it: real subprocesses, exit codes, one-line errors."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import trimesh

GRASP_RL = [sys.executable, "-c", "from grasp_rl.cli import main; main()"]


def cli(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([*GRASP_RL, *args], capture_output=True, text=True, timeout=600, cwd=cwd)


def assert_user_error(result: subprocess.CompletedProcess, message: str) -> None:
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("grasp-rl: error: "), result.stderr
    assert message in lines[0]


def test_train_runs_the_real_entry_point(tmp_path):
    out = tmp_path / "run"
    result = cli(
        "train", "--object", "cylinder", "--episodes", "30", "--seed", "2", "--out", str(out), "-q"
    )
    assert result.returncode == 0, result.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["episodes"] == 30 and summary["object"] == "cylinder"
    assert f"run folder: {out}" in result.stdout
    # a finished run resumed to a larger total goes on from where it stopped
    more = cli("train", "--resume", str(out), "--episodes", "40", "-q")
    assert more.returncode == 0, more.stderr
    assert json.loads((out / "summary.json").read_text())["episodes"] == 40


def test_bench_writes_a_summary_and_curve(tmp_path):
    out = tmp_path / "bench"
    result = cli(
        "bench",
        "--object",
        "cylinder",
        "--method",
        "brute-force",
        "--budget",
        "12",
        "--seed",
        "0",
        "--out",
        str(out),
        "-q",
    )
    assert result.returncode == 0, result.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["method"] == "brute-force" and summary["grasp_trials"] == 12
    assert (
        (out / "curve.csv")
        .read_text()
        .splitlines()[0]
        .startswith("grasp_trials,physics_evaluations,distinct_grasps")
    )


def test_grasp_json_reports_contacts_quality_and_lift():
    result = cli(
        "grasp",
        "--object",
        "cylinder",
        "--pose",
        "-0.09",
        "0",
        "0.06",
        "0",
        "90",
        "0",
        "--spread",
        "0",
        "--lift",
        "--json",
    )
    assert result.returncode == 0, result.stderr
    out = json.loads(result.stdout)
    assert out["collision"] is False and out["n_contacts"] >= 3 and out["lift_ok"] is True
    assert len({c["link"].split("_")[0] for c in out["contacts"]}) >= 2
    for key in ("epsilon", "volume", "force_closure", "reward", "joint_positions"):
        assert key in out
    assert out["reward"] == (out["epsilon"] if out["force_closure"] else -1.0)
    # angles in degrees: the proximal joints close by a few degrees around the cylinder
    assert 0.0 < out["joint_positions"]["f1_proximal"] < 140.0


def test_grasp_far_away_and_inside():
    far = json.loads(
        cli(
            "grasp", "--object", "cylinder", "--pose", "-0.5", "0", "0.06", "0", "90", "0", "--json"
        ).stdout
    )
    assert far["n_contacts"] == 0 and far["reward"] == -100.0 and far["lift_ok"] is None
    inside = json.loads(
        cli(
            "grasp", "--object", "cylinder", "--pose", "0", "0", "0.06", "0", "90", "0", "--json"
        ).stdout
    )
    assert inside["collision"] is True and inside["steps"] == 0


@pytest.fixture
def run_dir(tmp_path):
    out = tmp_path / "existing"
    result = cli("train", "--object", "cylinder", "--episodes", "5", "--out", str(out), "-q")
    assert result.returncode == 0, result.stderr
    return out


def test_bad_train_input_is_one_line_and_changes_nothing(tmp_path, run_dir):
    before = {p.name: p.read_bytes() for p in run_dir.iterdir()}
    bad_toml = tmp_path / "bad.toml"
    bad_toml.write_text("[agent]\nalpah = 0.5\n")
    wrong_type = tmp_path / "wrong.toml"
    wrong_type.write_text("episodes = 'many'\n")
    a_file = tmp_path / "file"
    a_file.write_text("x")
    cases = [
        (["train", "--episodes", "0", "--out", str(tmp_path / "a")], "episodes must be >= 1"),
        (["train", "--agent", "nope", "--out", str(tmp_path / "b")], "unknown method 'nope'"),
        (["train", "--object", "teapot", "--out", str(tmp_path / "c")], "unknown object"),
        (["train", "--object", "cylinder", "--out", str(a_file / "sub")], "cannot write"),
        (["train", "--config", str(bad_toml), "--out", str(tmp_path / "d")], "alpah"),
        (
            ["train", "--config", str(wrong_type), "--out", str(tmp_path / "e")],
            "episodes: expected an integer",
        ),
        (["train", "--resume", str(tmp_path)], "not a resumable run"),
        (["train", "--object", "cylinder", "--out", str(run_dir)], "already holds a run"),
        (["bench", "--method", "dqn-x", "--out", str(tmp_path / "f")], "'dqn-x'"),
    ]
    for args, message in cases:
        assert_user_error(cli(*args), message)
    assert {p.name: p.read_bytes() for p in run_dir.iterdir()} == before
    for name in "abcdef":
        assert not (tmp_path / name).exists()


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda d: d / "missing.stl", "not found"),
        (lambda d: (d / "empty.stl").write_bytes(b"") or d / "empty.stl", "empty"),
        (lambda d: (d / "text.obj").write_text("hello\n") or d / "text.obj", ""),
    ],
)
def test_bad_mesh_files_are_one_line_errors(tmp_path, make, message):
    path = make(tmp_path)
    assert_user_error(cli("grasp", "--object", str(path)), message)


def test_bad_numbers_are_one_line_errors(tmp_path):
    mesh = trimesh.creation.box(extents=(0.05, 0.05, 0.05))
    path = tmp_path / "box.stl"
    mesh.export(path)
    assert_user_error(cli("grasp", "--object", str(path), "--scale", "-1"), "scale")
    assert_user_error(cli("grasp", "--object", str(path), "--mass", "-2"), "mass")
    assert_user_error(cli("grasp", "--object", "cylinder", "--spread", "200"), "--spread")


def test_train_and_bench_take_the_cascade(tmp_path):
    out = tmp_path / "cascade"
    result = cli(
        "train",
        "--agent",
        "cascade",
        "--stages",
        "2",
        "--object",
        "cylinder",
        "--episodes",
        "40",
        "--out",
        str(out),
        "-q",
    )
    assert result.returncode == 0, result.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["method"] == "cascade" and len(summary["stages"]) == 2
    assert set(summary["learners"]) == {"translation", "rotation"}
    more = cli("train", "--resume", str(out), "--episodes", "60", "-q")
    assert more.returncode == 0, more.stderr
    resumed = json.loads((out / "summary.json").read_text())
    assert resumed["episodes"] == 60 and resumed["grasp_trials"] >= summary["grasp_trials"]
    bench = cli(
        "bench",
        "--method",
        "cascade",
        "--object",
        "cylinder",
        "--budget",
        "10",
        "--out",
        str(tmp_path / "b"),
        "-q",
    )
    assert bench.returncode == 0, bench.stderr
    assert json.loads((tmp_path / "b" / "summary.json").read_text())["grasp_trials"] == 10
    assert_user_error(
        cli("train", "--method", "td-lambda", "--stages", "3", "--out", str(tmp_path / "c")),
        "--stages goes with --method cascade",
    )
