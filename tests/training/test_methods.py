"""Every registered method through every path: train, bench, --resume, the Rerun log, the
summary keys; method from a config file; a new agent through the registry alone."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import tomli_w
from conftest import assert_one_line_error, run_cli
from typer.testing import CliRunner

from grasp_rl.agents.protocol import Agent, TableStats
from grasp_rl.cli import app
from grasp_rl.search.grid import GridConfig
from grasp_rl.training import registry, rundir
from grasp_rl.training.config import ObjectConfig, TrainConfig
from grasp_rl.training.run import RunBase, resume_run, start_run

METHODS = registry.names()
"""Every registered method."""


def needs_its_extras(method: str) -> None:
    if "dqn" in registry.get(method).sections:
        pytest.importorskip("torch", reason="the dqn method needs torch (the [deep] extra)")


TINY = ("--object", "cylinder", "--budget", "6", "--seed", "1", "-q")
QUICK_GRID = {"grid": {"position_step": 0.02, "angle_step_deg": 90.0}}
"""A coarse lattice: the paths are under test here, not the search."""
# What every method's summary holds, whatever else it adds.
SUMMARY_KEYS = {
    "object", "method", "cutoff", "seed", "status", "episodes", "grasp_trials",
    "physics_evaluations", "prescreen_answers", "collision_answers", "distinct_grasps",
    "physically_distinct_grasps", "best_epsilon", "state_space_cells", "q_table_entries",
    "q_table_states", "q_table_bytes", "learners", "wall_time_s",
}  # fmt: skip


def rrd_verify(path: Path) -> None:
    rerun = Path(sys.executable).with_name("rerun")
    result = subprocess.run(
        [str(rerun), "rrd", "verify", str(path)], capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 0, result.stderr


def test_the_registry_names_the_default_first_and_refuses_unknown_names():
    assert registry.names()[0] == registry.DEFAULT_METHOD == "cascade"
    assert set(METHODS) <= set(registry.names())
    with pytest.raises(Exception, match="unknown method 'nope'; known: cascade"):
        registry.get("nope")


@pytest.fixture
def quick(tmp_path) -> Path:
    path = tmp_path / "quick.toml"
    path.write_text(tomli_w.dumps(QUICK_GRID))
    return path


@pytest.mark.parametrize("method", METHODS)
def test_train_resume_and_bench_with_every_method(method, tmp_path, quick):
    needs_its_extras(method)
    out = tmp_path / "train"
    result = run_cli(
        "train", "--method", method, *TINY, "--config", quick, "--no-verify", "--out", out
    )
    assert result.returncode == 0, result.stderr
    summary = json.loads((out / rundir.SUMMARY).read_text())
    assert SUMMARY_KEYS <= set(summary), SUMMARY_KEYS - set(summary)
    assert summary["method"] == method and summary["grasp_trials"] == 6
    assert f"({method})" in result.stdout
    rrd_verify(out / "train.rrd")
    # its budget is spent: a resume says so and changes nothing
    more = run_cli("train", "--resume", out, "--episodes", "100000", "-q", "--no-verify")
    assert more.returncode == 0 and "is finished" in more.stderr, more.stderr
    # a larger budget goes on in the same folder, with a log of its own
    more = run_cli("train", "--resume", out, "--budget", "9", "-q", "--no-verify")
    assert more.returncode == 0, more.stderr
    assert json.loads((out / rundir.SUMMARY).read_text())["grasp_trials"] == 9
    rrd_verify(out / "train-resumed-1.rrd")
    bench = run_cli(
        "bench", "--method", method, *TINY[:2], "--budget", "4", "--out", tmp_path / "b"
    )
    assert bench.returncode == 0, bench.stderr
    bench_summary = json.loads((tmp_path / "b" / rundir.SUMMARY).read_text())
    assert set(bench_summary) == set(summary)
    assert bench_summary["grasp_trials"] == 4
    rrd_verify(tmp_path / "b" / "train.rrd")


@pytest.mark.parametrize("method", METHODS)
def test_an_interrupted_run_resumes_to_the_same_result(method, tmp_path):
    """Stopped after a few episodes, saved, resumed: the same grasps and counters as the run
    that never stopped (every method checkpoints through the one loop)."""
    needs_its_extras(method)
    config = TrainConfig(
        method=method,
        object=ObjectConfig("cylinder"),
        grid=GridConfig(**QUICK_GRID["grid"]),
        budget=8,
        episodes=400,
        seed=1,
    )
    (tmp_path / "whole").mkdir()
    whole = start_run(config, tmp_path / "whole")
    summary = whole.run(progress=False).summary

    (tmp_path / "part").mkdir()
    part = start_run(config, tmp_path / "part")
    while not part.done() and part.summary()["grasp_trials"] < 3:
        part.run_episode()
    part.save()
    resumed = resume_run(tmp_path / "part")
    again = resumed.run(progress=False).summary
    drop = {"wall_time_s", "status", "annealing_cpu_s"}  # timings differ run to run
    assert {k: v for k, v in again.items() if k not in drop} == {
        k: v for k, v in summary.items() if k not in drop
    }


def test_a_method_in_the_config_file_holds_unless_the_flag_is_given(tmp_path):
    config = tmp_path / "c.toml"
    config.write_text(tomli_w.dumps({"method": "brute-force", "object": {"name": "cylinder"}}))
    a = run_cli("bench", "--config", config, "--budget", "3", "--out", tmp_path / "a", "-q")
    assert a.returncode == 0, a.stderr
    assert json.loads((tmp_path / "a" / rundir.SUMMARY).read_text())["method"] == "brute-force"
    b = run_cli(
        "bench", "--config", config, "--method", "td-lambda", "--budget", "3",
        "--out", tmp_path / "b", "-q", "--no-rerun",
    )  # fmt: skip
    assert b.returncode == 0, b.stderr
    assert json.loads((tmp_path / "b" / rundir.SUMMARY).read_text())["method"] == "td-lambda"
    assert not (tmp_path / "b" / "train.rrd").exists()
    # --agent is the old name of --method
    c = run_cli("bench", "--agent", "nope", "--budget", "3", "--out", tmp_path / "c", "-q")
    assert_one_line_error(c, "unknown method 'nope'")
    d = run_cli("bench", "--method", "brute-force", "--no-cutoff", "--out", tmp_path / "d")
    assert_one_line_error(d, "--no-cutoff goes with a method that has the cutoff")
    assert not (tmp_path / "c").exists() and not (tmp_path / "d").exists()


def test_importing_the_package_registers_the_env_without_loading_mujoco_or_rerun():
    code = (
        "import sys, gymnasium as gym, grasp_rl\n"
        "assert 'grasp_rl/GraspSearch-v0' in gym.registry\n"
        "assert 'mujoco' not in sys.modules and 'rerun' not in sys.modules\n"
        "env = gym.make('grasp_rl/GraspSearch-v0', obj='cylinder')\n"
        "obs, info = env.reset(seed=0)\n"
        "assert env.observation_space.contains(obs) and info['action_mask'].any()\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr


class GreedyFirstAgent:
    """An agent written against the Agent protocol only: the first allowed action, with a
    grasp once it has moved `patience` times; it counts its episodes (its whole state)."""

    def __init__(self, n_actions: int, grasp: int, patience: int = 2) -> None:
        self.n_actions, self.grasp, self.patience = n_actions, grasp, patience
        self.episodes = 0
        self._moves = 0

    def begin_episode(self, observation, info):
        self.episodes += 1
        self._moves = 0
        return self._choose(info)

    def step(self, reward, observation, info, terminated, truncated):
        if terminated or truncated:
            return None
        self._moves += 1
        return self._choose(info)

    def _choose(self, info):
        if self._moves >= self.patience:
            return self.grasp
        allowed = np.flatnonzero(np.asarray(info["action_mask"])[: self.grasp])
        return int(allowed[(self.episodes + self._moves) % len(allowed)]) if allowed.size else None

    def end_episode(self):
        self._moves = 0

    exploration = 0.0
    last_cutoff = None

    def tables(self):
        return {"none": TableStats(0, 0, 0)}

    def counters(self):
        return {"greedy_episodes": self.episodes}

    def state_dict(self):
        return {"episodes": self.episodes}

    def load_state_dict(self, data):
        self.episodes = int(data["episodes"])


def test_an_agent_written_against_the_protocol_trains_through_the_registry(tmp_path):
    def make(env, config, seed):
        return GreedyFirstAgent(env.action_space.n, env.grasp_action)

    registry.register(
        registry.Method(
            "greedy-test", "test agent", "grasp_rl.training.agent_run:AgentRun", agent=make
        )
    )
    try:
        assert isinstance(GreedyFirstAgent(2, 1), Agent)
        out = tmp_path / "run"
        result = CliRunner().invoke(
            app,
            ["train", "--method", "greedy-test", *TINY, "--out", str(out), "--no-rerun"]
            + ["--no-verify"],
        )
        assert result.exit_code == 0, result.output
        summary = json.loads((out / rundir.SUMMARY).read_text())
        assert summary["method"] == "greedy-test" and summary["grasp_trials"] == 6
        assert summary["greedy_episodes"] == summary["episodes"] >= 6
        resumed = resume_run(out, episodes=summary["episodes"] + 5)
        assert isinstance(resumed, RunBase) and resumed.agent.episodes == summary["episodes"]
    finally:
        registry.unregister("greedy-test")
