"""The deep Q-learner (``--method dqn``): a chain whose optimum is known, masks, seeds,
checkpoints, weights files (``weights_only``), transfer with ``--init``, the Rerun series.
(Without torch: tests/agents/test_deep_optional.py.)"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import tomli_w

from grasp_rl.agents.deep import DQNConfig
from grasp_rl.agents.schedules import EpsilonSchedule
from grasp_rl.core.checkpoint import read_checkpoint
from grasp_rl.core.errors import GraspRLError
from grasp_rl.env import EnvConfig
from grasp_rl.search.features import FEATURE_NAMES
from grasp_rl.search.grid import GridConfig
from grasp_rl.training import rundir
from grasp_rl.training.config import ObjectConfig, TrainConfig
from grasp_rl.training.run import resume_run, start_run

torch = pytest.importorskip("torch")

from grasp_rl.agents.deep.agent import DQNAgent, DQNLearner  # noqa: E402
from grasp_rl.agents.deep.errors import WeightsError  # noqa: E402
from grasp_rl.agents.deep.weights import Weights, load_weights, save_weights  # noqa: E402
from grasp_rl.training.dqn import read_init  # noqa: E402

torch.set_num_threads(1)

SMALL = DQNConfig(hidden=(32,), batch_size=16, learn_start=16, buffer_size=4000, target_every=50)
COARSE = GridConfig()  # 2 cm, 90 degrees, three spreads: a fast lattice for runs


def small_config(**changes) -> TrainConfig:
    base = TrainConfig(
        method="dqn",
        object=ObjectConfig("cylinder"),
        grid=COARSE,
        dqn=SMALL,
        budget=8,
        episodes=400,
        seed=1,
    )
    return replace(base, **changes)


def coarse_toml(path: Path, **extra) -> Path:
    grid = {"position_step": 0.02, "angle_step_deg": 90.0, "spread_levels_deg": [0.0, 90.0, 180.0]}
    data = {"grid": grid, **extra}
    path.write_text(tomli_w.dumps(data))
    return path


# -- a chain whose optimum is known -----------------------------------------------------------
class Chain:
    """Positions 0..n-1, start at 0; actions left, right, grasp (terminal, reward per
    position); left is masked at 0 and right at the end."""

    LEFT, RIGHT, GRASP = 0, 1, 2

    def __init__(self, rewards: list[float], max_steps: int = 12) -> None:
        self.rewards, self.max_steps = rewards, max_steps
        self.n = len(rewards)

    def _info(self) -> dict:
        mask = np.array([self.pos > 0, self.pos < self.n - 1, True], dtype=np.int8)
        return {"cell": (self.pos,), "action_mask": mask}

    def reset(self):
        self.pos, self.steps = 0, 0
        return None, self._info()

    def step(self, action: int):
        assert self._info()["action_mask"][action], "a masked action"
        self.steps += 1
        if action == self.GRASP:
            return None, self.rewards[self.pos], True, False, self._info()
        self.pos += 1 if action == self.RIGHT else -1
        return None, 0.0, False, self.steps >= self.max_steps, self._info()

    def features(self, cell: tuple[int, ...], tried: bool) -> np.ndarray:
        out = np.zeros(self.n + 1, dtype=np.float32)
        out[cell[0]], out[-1] = 1.0, float(tried)
        return out


def play(chain: Chain, agent: DQNAgent) -> float:
    _, info = chain.reset()
    action, total = agent.begin_episode(None, info), 0.0
    while action is not None:
        _, reward, terminated, truncated, info = chain.step(action)
        total += reward
        action = agent.step(reward, None, info, terminated, truncated)
    return total


def test_dqn_finds_the_known_optimum_of_a_chain():
    """Grasping at the far end (reward 1) beats grasping at once (0.1): Q*(p, right) =
    γ^(4 - p) on the way there (raw rewards, no move cost), and the greedy policy walks right
    and grasps."""
    chain = Chain([0.1, 0.0, 0.0, 0.0, 1.0])
    config = replace(
        SMALL,
        gamma=0.9,
        reward_scale="raw",
        move_cost=0.0,
        epsilon=EpsilonSchedule.constant(0.5),
        learning_rate=3e-3,
    )
    learner = DQNLearner([f"at{i}" for i in range(5)] + ["tried"], ["l", "r", "g"], config, seed=0)
    agent = DQNAgent(learner, chain.features, Chain.GRASP, cutoff=False)
    for _ in range(300):
        play(chain, agent)
    for pos in range(5):
        q = learner.q_values(chain.features((pos,), False))
        assert q[Chain.GRASP] == pytest.approx(chain.rewards[pos], abs=0.06)
        if pos < 4:
            assert q[Chain.RIGHT] == pytest.approx(0.9 ** (4 - pos), abs=0.06)
    learner.config = replace(config, epsilon=EpsilonSchedule.constant(0.0))  # greedy
    assert play(chain, agent) == 1.0 and chain.pos == 4 and chain.steps == 5


def test_a_tried_grasp_is_masked_for_good():
    chain = Chain([0.5, 0.0, 0.0])
    learner = DQNLearner(["a", "b", "c", "tried"], ["l", "r", "g"], SMALL, seed=0)
    agent = DQNAgent(learner, chain.features, Chain.GRASP)
    seen = []
    for _ in range(40):
        _, info = chain.reset()
        action = agent.begin_episode(None, info)
        while action is not None:
            if action == Chain.GRASP:
                seen.append(chain.pos)
            _, reward, terminated, truncated, info = chain.step(action)
            action = agent.step(reward, None, info, terminated, truncated)
    assert sorted(seen) == sorted(set(seen)), "a grasp was tried twice"
    assert agent.tried == {(p,) for p in seen}
    assert agent.last_cutoff is None or agent.last_cutoff.action == Chain.GRASP


# -- runs in the grasp env ----------------------------------------------------------------
def test_masks_are_never_violated_in_the_env(tmp_path):
    run = start_run(small_config(budget=10), tmp_path)
    env, agent = run.env, run.agent
    step, tried = env.step, set()

    def checked(action):
        mask = env.action_masks()
        assert mask[action], f"masked action {action} at {env.cell}"
        if action == env.grasp_action:
            assert env.cell not in tried, f"grasp tried twice at {env.cell}"
            tried.add(env.cell)
        return step(action)

    env.step = checked
    summary = run.run(progress=False).summary
    assert summary["grasp_trials"] == 10 == summary["cutoffs"] == len(agent.tried)
    assert agent.tried == tried


def final_weights(run_dir: Path) -> dict[str, np.ndarray]:
    state = read_checkpoint(run_dir / rundir.CHECKPOINT, "dqn")
    return state["agent"]["learner"]["online"]


def test_same_seed_same_weights_and_grasps(tmp_path):
    runs = []
    for name in ("a", "b"):
        (tmp_path / name).mkdir()
        run = start_run(small_config(budget=6), tmp_path / name)
        run.run(progress=False)
        runs.append((run, final_weights(tmp_path / name)))
    (a, wa), (b, wb) = runs
    assert a.agent.learner.updates > 0
    assert wa.keys() == wb.keys() and all(np.array_equal(wa[k], wb[k]) for k in wa)
    assert [g.state for g in a.grasp_set] == [g.state for g in b.grasp_set]
    assert a.agent.tried == b.agent.tried
    other = DQNLearner(FEATURE_NAMES, EnvConfig().actions, SMALL, seed=2).weights().network
    first = DQNLearner(FEATURE_NAMES, EnvConfig().actions, SMALL, seed=1).weights().network
    assert not all(np.array_equal(other[k], first[k]) for k in other)


def test_an_interrupted_run_resumes_to_the_same_weights(tmp_path):
    config = small_config(budget=8)
    (tmp_path / "whole").mkdir()
    whole = start_run(config, tmp_path / "whole")
    summary = whole.run(progress=False).summary
    (tmp_path / "part").mkdir()
    part = start_run(config, tmp_path / "part")
    while part.summary()["grasp_trials"] < 4:
        part.run_episode()
    assert part.agent.learner.updates > 0  # stopped with a trained network and a full buffer
    part.save()
    resumed = resume_run(tmp_path / "part")
    again = resumed.run(progress=False).summary
    drop = {"wall_time_s", "status"}
    assert {k: v for k, v in again.items() if k not in drop} == {
        k: v for k, v in summary.items() if k not in drop
    }
    wa, wb = final_weights(tmp_path / "whole"), final_weights(tmp_path / "part")
    assert all(np.array_equal(wa[k], wb[k]) for k in wa)


# -- weights files and transfer ---------------------------------------------------------------
def test_pretrain_then_train_from_its_weights_with_the_loss_in_the_rerun_log(tmp_path):
    from typer.testing import CliRunner

    from grasp_rl.cli import app
    from grasp_rl.viz.rerun_log import read_recording

    weights = tmp_path / "w.pt"
    cfg = coarse_toml(tmp_path / "c.toml", dqn={"hidden": [32], "learn_start": 8, "batch_size": 8})
    args = ["box", "cylinder", "--budget", "3", "--config", str(cfg), "--out", str(weights), "-q"]
    result = CliRunner().invoke(app, ["pretrain", *args])
    assert result.exit_code == 0, result.output
    assert "box:" in result.output and "cylinder:" in result.output
    data = torch.load(weights, map_location="cpu", weights_only=True)  # no pickle needed
    assert data["format"] == "grasp_rl.dqn_weights" and data["hidden"] == [32]
    assert all(isinstance(v, torch.Tensor) for v in data["state_dict"].values())
    assert [row["object"] for row in data["meta"]["objects"]] == ["box", "cylinder"]
    assert all(row["grasp_trials"] == 3 for row in data["meta"]["objects"])
    again = CliRunner().invoke(app, ["pretrain", *args])
    assert "exists; pass --force" in str(again.exception)

    out = tmp_path / "run"
    result = CliRunner().invoke(
        app,
        [
            "train", "--method", "dqn", "--object", "cylinder", "--budget", "5",
            "--config", str(cfg), "--init", str(weights), "--out", str(out), "-q", "--no-verify",
        ],
    )  # fmt: skip
    assert result.exit_code == 0, result.output
    summary = json.loads((out / rundir.SUMMARY).read_text())
    assert summary["method"] == "dqn" and summary["dqn_updates"] > 0
    assert str(weights.resolve()) in (out / rundir.CONFIG).read_text()  # provenance
    entities = {k.lstrip("/"): v for k, v in read_recording(out / "train.rrd").entities.items()}
    assert "series/agent/loss" in entities and "series/distinct_grasps" in entities
    assert len(entities["series/agent/loss"].indexes["episode"]) > 0


def test_a_run_from_weights_starts_with_exactly_them(tmp_path):
    learner = DQNLearner(FEATURE_NAMES, EnvConfig().actions, SMALL, seed=7)
    save_weights(tmp_path / "w.pt", learner.weights())
    frozen = replace(SMALL, learn_start=10**6, init=str(tmp_path / "w.pt"))  # no update
    (tmp_path / "run").mkdir()
    run = start_run(small_config(budget=3, dqn=frozen), tmp_path / "run")
    run.run(progress=False)
    assert run.agent.learner.updates == 0
    saved, got = learner.weights().network, final_weights(tmp_path / "run")
    assert all(np.array_equal(saved[k], got[k]) for k in saved)
    from_run = read_init(tmp_path / "run")  # a dqn run folder is itself a source of weights
    assert all(np.array_equal(from_run.network[k], got[k]) for k in got)
    # the same settings resume from the checkpoint, not from the file
    (tmp_path / "w.pt").unlink()
    resumed = resume_run(tmp_path / "run", episodes=run.episodes_done + 1)
    resumed.run_episode()
    assert resumed.agent.learner.updates == 0


def test_init_is_checked_before_a_run_folder_is_made(tmp_path):
    from typer.testing import CliRunner

    from grasp_rl.cli import app

    learner = DQNLearner(FEATURE_NAMES, EnvConfig().actions, SMALL, seed=0)
    weights = tmp_path / "w.pt"
    save_weights(weights, learner.weights())
    cfg = coarse_toml(tmp_path / "c.toml")  # the default [dqn]: other hidden layers
    common = ["--object", "cylinder", "--budget", "3", "--config", str(cfg), "-q", "--no-verify"]
    cases = [
        (["--method", "td-lambda"], weights, "--init goes with --method dqn"),
        (["--method", "dqn"], weights, "other hidden layers"),
        (["--method", "dqn"], tmp_path / "none.pt", "weights file not found"),
        (["--method", "dqn"], tmp_path, "is a folder but not a run"),
    ]
    for method, init, message in cases:
        args = ["train", *method, *common, "--init", str(init), "--out", str(tmp_path / "x")]
        result = CliRunner().invoke(app, args)
        assert isinstance(result.exception, GraspRLError), result.output
        assert message in str(result.exception) and "\n" not in str(result.exception)
        assert not (tmp_path / "x").exists()
    result = CliRunner().invoke(app, ["train", "--resume", str(tmp_path), "--init", str(weights)])
    assert "drop --init" in str(result.exception)


def test_weights_files_refuse_pickled_objects(tmp_path):
    marker = tmp_path / "ran"

    class Payload:
        def __reduce__(self):
            return (Path.touch, (marker,))

    bad = tmp_path / "bad.pt"
    torch.save({"format": "grasp_rl.dqn_weights", "payload": Payload()}, bad)
    with pytest.raises(WeightsError, match="not a readable weights file"):
        load_weights(bad)
    assert not marker.exists()
    (tmp_path / "text.pt").write_text("not a zip")
    with pytest.raises(WeightsError):
        load_weights(tmp_path / "text.pt")
    with pytest.raises(WeightsError, match="not found"):
        load_weights(tmp_path / "missing.pt")


def test_weights_of_other_actions_are_refused():
    learner = DQNLearner(["a", "b"], ["l", "r", "g"], SMALL, seed=0)
    other = Weights(learner.weights().network, ("a", "b"), ("l", "g", "r"), (32,), "w.pt")
    with pytest.raises(WeightsError, match="other actions"):
        learner.load_weights(other)
    tmp = Weights(learner.weights().network, ("a", "b"), ("l", "r", "g"), (32,), "w.pt")
    learner.load_weights(tmp)  # the same meaning loads


def test_a_weights_file_round_trips_exactly(tmp_path):
    learner = DQNLearner(["a", "b"], ["l", "r", "g"], SMALL, seed=3)
    weights = replace(learner.weights(), meta={"objects": [{"object": "box"}]})
    save_weights(tmp_path / "w.pt", weights)
    back = load_weights(tmp_path / "w.pt")
    assert back.meta == weights.meta and back.actions == weights.actions
    assert all(np.array_equal(back.network[k], weights.network[k]) for k in weights.network)
