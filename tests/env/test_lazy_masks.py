"""Masks read lazily: the same choices as whole masks, for far fewer collision checks."""

from __future__ import annotations

from collections import Counter
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from grasp_rl.agents.policy import draw, explore_order, first_allowed, greedy_order
from grasp_rl.env import EnvConfig, GraspSearchEnv
from grasp_rl.graspset import load_h5
from grasp_rl.objects import load_object
from grasp_rl.search.grid import GridConfig
from grasp_rl.training import rundir
from grasp_rl.training.config import TrainConfig
from grasp_rl.training.run import start_run

SMALL_GRID = GridConfig(position_step=0.02, angle_step_deg=45.0, spread_levels_deg=(0.0, 90.0))


def searched(config: TrainConfig, path: Path):
    path.mkdir()
    run = start_run(config, path)
    summary = run.run(progress=False).summary
    grasps = [(g.state, g.trial, g.episode, g.epsilon) for g in load_h5(path / rundir.GRASPS)]
    envs = [s.env for s in run.stages] if hasattr(run, "stages") else [run.env]
    checked = sum(int((m >= 0).sum()) for env in envs for m in env._masks.values())
    return summary, grasps, rundir.read_curve(path), checked


@pytest.mark.parametrize(
    "method, budget",
    [("cascade", 150), ("td-lambda", 60)],
)
def test_lazy_masks_take_the_same_path_as_whole_masks(method, budget, tmp_path):
    base = TrainConfig(method=method, grid=SMALL_GRID, budget=budget, seed=2)
    base = replace(base, object=replace(base.object, name="cylinder"))
    if method == "cascade":
        base = replace(base, cascade=replace(base.cascade, stages=2))
    lazy = searched(replace(base, env=replace(base.env, lazy_masks=True)), tmp_path / "lazy")
    whole = searched(replace(base, env=replace(base.env, lazy_masks=False)), tmp_path / "whole")
    (s_lazy, g_lazy, c_lazy, n_lazy), (s_whole, g_whole, c_whole, n_whole) = lazy, whole
    assert g_lazy == g_whole and c_lazy == c_whole
    for key in ("episodes", "grasp_trials", "physics_evaluations", "q_table_entries", "learners"):
        assert s_lazy[key] == s_whole[key], key
    assert s_lazy["grasp_trials"] == budget
    assert n_lazy < 0.6 * n_whole  # the point: most moves are never checked


def test_a_lazy_mask_reads_as_the_whole_mask():
    obj = load_object("cylinder")
    lazy_env = GraspSearchEnv(obj, config=EnvConfig(lazy_masks=True), grid_config=SMALL_GRID)
    whole_env = GraspSearchEnv(obj, config=EnvConfig(), grid_config=SMALL_GRID)
    _, info = lazy_env.reset(seed=4)
    _, whole_info = whole_env.reset(seed=4)
    lazy, whole = info["action_mask"], whole_info["action_mask"]
    assert isinstance(whole, np.ndarray) and whole.dtype == np.int8
    assert len(lazy) == len(whole) and lazy.shape == whole.shape
    assert [lazy[a] for a in range(len(lazy))] == whole.tolist()
    np.testing.assert_array_equal(np.asarray(lazy), whole)
    np.testing.assert_array_equal(lazy_env.action_masks(), whole)
    # Moving by a masked action changes nothing, as with whole masks.
    blocked = [a for a in range(len(whole)) if not whole[a]]
    if blocked:
        cell = lazy_env.cell
        _, _, _, _, step_info = lazy_env.step(blocked[0])
        assert step_info["invalid_action"] and lazy_env.cell == cell


def test_the_choice_rule_is_uniform_when_exploring_and_greedy_otherwise():
    rng = np.random.Generator(np.random.PCG64(0))
    mask = np.array([1, 0, 1, 1, 0], dtype=bool)
    values = np.array([0.0, 9.0, 2.0, 2.0, 5.0])
    explored, exploited = Counter(), Counter()
    for _ in range(6000):
        explore, keys = draw(5, 0.5, rng)
        order = explore_order(keys) if explore else greedy_order(values, keys)
        a = first_allowed(order, mask.__getitem__)
        (explored if explore else exploited)[a] += 1
    n = sum(explored.values())
    assert set(explored) == {0, 2, 3}  # never a masked action
    assert all(abs(explored[a] / n - 1 / 3) < 0.04 for a in (0, 2, 3))
    # Greedy: the best allowed value (masked 9 and 5 ignored), ties split evenly.
    assert set(exploited) == {2, 3}
    assert abs(exploited[2] / sum(exploited.values()) - 0.5) < 0.04
    assert 0.45 < n / 6000 < 0.55


def test_a_lazy_mask_is_read_only_as_far_as_the_choice_needs():
    reads: list[int] = []

    class Counting:
        def __len__(self) -> int:
            return 4

        def __getitem__(self, a: int) -> int:
            reads.append(a)
            return 1

    rng = np.random.Generator(np.random.PCG64(1))
    _, keys = draw(4, 0.0, rng)
    values = np.array([0.0, 3.0, 0.0, 0.0])
    assert first_allowed(greedy_order(values, keys), Counting().__getitem__) == 1
    assert reads == [1]
