"""The learner cascade: learners' states and actions, long steps, stages, runs, resume."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from grasp_rl.agents import TDLambdaConfig
from grasp_rl.agents.cascade import (
    DONE,
    ROTATIONS,
    TRANSLATIONS,
    CascadeAgent,
    approach_class,
    rotation_state,
    translation_state,
)
from grasp_rl.core.errors import ConfigError, RunDirError
from grasp_rl.graspset import load_h5
from grasp_rl.search.grid import ALL_ACTIONS, Grid, GridConfig
from grasp_rl.training import rundir
from grasp_rl.training.agent_run import AgentRun
from grasp_rl.training.cascade import CascadeRun
from grasp_rl.training.config import CascadeConfig, ObjectConfig, TrainConfig
from grasp_rl.training.stages import allotments, snapped_starts, stage_grids

BOUNDS = np.array([[-0.05, -0.05, 0.0], [0.05, 0.05, 0.1]])
TOP = (0, 0, 8, 2, 0, 0, 0)  # palm 16 cm up, looking down (roll 180 degrees)
SIDE = (-6, 0, 3, 0, 1, 0, 0)  # palm on the -x side, looking along +x (pitch 90 degrees)


class FakeWorld:
    """A pure-Python search world over a real lattice: moves allowed unless `blocked`
    names them or they leave the workspace; the grasp reward is `reward(cell)`."""

    def __init__(self, reward=lambda cell: -1.0, blocked=(), step=0.02):
        self.grid = Grid.around(GridConfig(position_step=step), BOUNDS)
        self.actions = ALL_ACTIONS
        self.grasp_action = ALL_ACTIONS.index("grasp")
        self.reward, self.blocked = reward, set(blocked)
        self.cell = None
        self.log: list[str] = []
        self.trials: list[tuple] = []

    def reset(self, cell):
        self.cell = self.grid.canonical(cell)

    def mask(self, cell):
        out = np.zeros(len(self.actions), dtype=np.int8)
        for i, name in enumerate(self.actions):
            move = None if name == "grasp" else self.grid.move(cell, name)
            out[i] = name == "grasp" or (name not in self.blocked and move is not None)
        return out

    def step(self, action):
        name = self.actions[action]
        self.log.append(name)
        if name == "grasp":
            self.trials.append(self.cell)
            return None, self.reward(self.cell), True, False, {"evaluation": None}
        assert self.mask(self.cell)[action], f"{name} is not allowed in {self.cell}"
        self.cell = self.grid.move(self.cell, name)
        return None, 0.0, False, False, {}


def greedy_cascade(**kwargs) -> CascadeAgent:
    return CascadeAgent(TDLambdaConfig(epsilon=0.0, alpha=0.5), seed=0, **kwargs)


def prefer(learner, world, cell, action: str, value: float = 1.0) -> None:
    """Make `action` the greedy choice of `learner` in `cell` (its own state and actions)."""
    names = (*TRANSLATIONS, DONE) if learner.n_actions == 9 else (*ROTATIONS, DONE)
    state = translation_state(world.grid, cell) if learner.n_actions == 9 else cell
    full = world.mask(cell)
    mask = [full[ALL_ACTIONS.index(n)] if n != DONE else 1 for n in names]
    learner.table.ensure(state, mask)
    learner.table.set(state, names.index(action), value)


# -- states and actions ------------------------------------------------------------------
def test_each_learner_has_its_own_actions_and_state_components():
    world = FakeWorld()
    grid = world.grid
    agent = greedy_cascade()
    assert agent.translation.n_actions == len(TRANSLATIONS) + 1 == 9
    assert agent.rotation.n_actions == len(ROTATIONS) + 1 == 7
    assert not set(TRANSLATIONS) & set(ROTATIONS)
    # Looking down, the palm's +z is the object's -z; from the -x side it is +x.
    assert approach_class(grid, TOP) == 5 and approach_class(grid, SIDE) == 0
    # The translation state holds position, spread and approach only: turning the hand
    # about its approach axis (yaw, looking down) leaves it unchanged, the cell not.
    turned = grid.move(TOP, "+yaw")
    assert turned != TOP and turned[:3] == TOP[:3]
    assert translation_state(grid, turned) == translation_state(grid, TOP) == (0, 0, 8, 0, 5)
    assert translation_state(grid, grid.move(TOP, "+spread"))[3] == 1
    tilted = grid.move(SIDE, "+yaw")  # now looking along +y: another approach
    assert translation_state(grid, tilted) != translation_state(grid, SIDE)
    assert rotation_state(grid, turned) == turned


def test_learners_act_with_their_own_actions_and_fill_their_own_tables():
    world = FakeWorld(reward=lambda c: 0.5 if c[2] == 7 else -1.0)
    agent = CascadeAgent(TDLambdaConfig(epsilon=0.3), seed=4)
    for _ in range(150):
        world.reset(TOP)
        world.log.clear()
        ep = agent.run_episode(world)
        moves = iter(world.log)
        for learner, n, _ in ep.long_steps:
            own = TRANSLATIONS if learner == "translation" else ROTATIONS
            assert all(next(moves) in own for _ in range(n)), (learner, world.log)
        assert list(moves) == (["grasp"] if ep.outcome == "grasp" else [])
    t_states = list(agent.translation.table.states())
    r_states = list(agent.rotation.table.states())
    assert agent.tally.grasps == len(world.trials) > 10
    assert all(len(s) == 5 for s in t_states) and all(len(s) == 7 for s in r_states)
    # The rotation learner only ever acts where the translation learner declared its goal
    # (rotations keep the palm in place), so its positions are a few of those visited.
    assert {s[:3] for s in r_states} <= {s[:3] for s in t_states}
    assert len({s[:3] for s in r_states}) < len({s[:3] for s in t_states})
    # A grasp tried with r <= 0 is cut off in the rotation table: never tried again.
    failed = [c for c in world.trials if world.reward(c) < 0]
    assert len(failed) == len(set(failed))
    assert all(agent.rotation.table.is_removed(c, len(ROTATIONS)) for c in failed)


# -- long steps and the common goal -------------------------------------------------------
def test_both_goals_at_once_give_the_grasp():
    world = FakeWorld(reward=lambda c: 0.25)
    agent = greedy_cascade()
    world.reset(TOP)
    prefer(agent.translation, world, TOP, DONE, 0.1)
    prefer(agent.rotation, world, TOP, DONE, 0.1)
    ep = agent.run_episode(world)
    assert ep.outcome == "grasp" and ep.reward == 0.25 and world.trials == [TOP]
    assert ep.long_steps == [("translation", 0, "goal"), ("rotation", 0, "goal")]
    # The reward is the terminal reward of both goals: Q <- Q + alpha (r - Q) for each.
    s_t = translation_state(world.grid, TOP)
    assert agent.translation.table.get(s_t, 8) == pytest.approx(0.1 + 0.5 * 0.15)
    assert agent.rotation.table.get(TOP, 6) == pytest.approx(0.1 + 0.5 * 0.15)


def test_a_rotation_that_keeps_the_translation_state_ends_the_episode():
    world = FakeWorld(reward=lambda c: 0.25)
    agent = greedy_cascade()
    turned = world.grid.move(TOP, "+yaw")
    prefer(agent.translation, world, TOP, DONE)
    prefer(agent.rotation, world, TOP, "+yaw")
    prefer(agent.rotation, world, turned, DONE)
    world.reset(TOP)
    ep = agent.run_episode(world)
    assert ep.long_steps == [("translation", 0, "goal"), ("rotation", 1, "goal")]
    assert world.log == ["+yaw", "grasp"] and world.trials == [turned]


def test_a_disturbing_rotation_activates_the_translation_learner_again():
    world = FakeWorld(reward=lambda c: 0.25)
    agent = greedy_cascade()
    tilted = world.grid.move(SIDE, "+yaw")
    prefer(agent.translation, world, SIDE, DONE)
    prefer(agent.rotation, world, SIDE, "+yaw")
    prefer(agent.rotation, world, tilted, DONE)
    prefer(agent.translation, world, tilted, "+z")  # disturbed: it moves on ...
    moved = world.grid.move(tilted, "+z")
    prefer(agent.translation, world, moved, DONE)  # ... to its goal
    prefer(agent.rotation, world, moved, DONE)
    world.reset(SIDE)
    ep = agent.run_episode(world)
    assert ep.long_steps == [
        ("translation", 0, "goal"),
        ("rotation", 1, "goal"),
        ("translation", 1, "goal"),
        ("rotation", 0, "goal"),
    ]
    assert world.log == ["+yaw", "+z", "grasp"] and world.trials == [moved]
    # The goals answered by the other learner's moves were not grasps: not cut off.
    s_t = translation_state(world.grid, SIDE)
    assert agent.translation.table.has(s_t, 8) and agent.rotation.table.has(tilted, 6)


def test_step_limit_dead_end_and_long_step_limit_end_the_episode_without_a_grasp():
    world = FakeWorld()
    agent = greedy_cascade(translation_steps=2)
    cell = TOP
    for _ in range(3):
        prefer(agent.translation, world, cell, "+z")
        cell = world.grid.move(cell, "+z")
    world.reset(TOP)
    ep = agent.run_episode(world)
    assert ep.long_steps == [("translation", 2, "step-limit")]
    assert ep.outcome == "step-limit" and world.log == ["+z", "+z"] and not world.trials
    assert not agent.translation.in_episode and not agent.rotation.in_episode

    agent = greedy_cascade(long_steps=1)
    prefer(agent.translation, world, TOP, DONE)
    world.reset(TOP)
    world.log.clear()
    ep = agent.run_episode(world)
    assert ep.outcome == "long-step-limit" and ep.long_steps == [("translation", 0, "goal")]
    assert not world.log and not world.trials and not agent.translation.in_episode

    # Nothing selectable: every move blocked and the goal used up.
    world = FakeWorld(blocked=set(ALL_ACTIONS) - {"grasp"})
    agent = greedy_cascade()
    prefer(agent.translation, world, TOP, DONE)
    agent.translation.remove_action(translation_state(world.grid, TOP), 8)
    world.reset(TOP)
    ep = agent.run_episode(world)
    assert ep.outcome == "dead-end" and ep.long_steps == [("translation", 0, "dead-end")]
    assert not world.log


@pytest.mark.parametrize("backstep", [-1.0, 0.0])
def test_a_move_back_into_a_state_of_the_episode_gets_the_backstep_reward(backstep):
    world = FakeWorld()
    agent = greedy_cascade(translation_steps=2, backstep_reward=backstep)
    below = world.grid.move(TOP, "+z")
    prefer(agent.translation, world, TOP, "+z")
    prefer(agent.translation, world, below, "-z")
    world.reset(TOP)
    ep = agent.run_episode(world)
    assert world.log == ["+z", "-z"] and ep.episode_return == backstep


def test_bad_settings_are_refused():
    with pytest.raises(ValueError, match="translation_steps"):
        CascadeAgent(translation_steps=0)
    with pytest.raises(ValueError, match="backstep_reward"):
        CascadeAgent(backstep_reward=0.5)
    with pytest.raises(ConfigError, match="cascade.stages"):
        CascadeConfig(stages=0)
    with pytest.raises(ConfigError, match="position_factor"):
        CascadeConfig(position_factor=1.5)
    with pytest.raises(RuntimeError, match="reset"):
        CascadeAgent().run_episode(FakeWorld())


def test_translation_goal_is_removed_once_every_grasp_it_stands_for_is_cut():
    # Only turns about the approach axis (yaw, looking down) and no translations: the
    # translation state of TOP stands for its 4 turns, every grasp fails.
    blocked = {*TRANSLATIONS, "+roll", "-roll", "+pitch", "-pitch"}
    world = FakeWorld(blocked=blocked)
    agent = CascadeAgent(TDLambdaConfig(epsilon=0.2), seed=1)
    s_t = translation_state(world.grid, TOP)
    outcomes = []
    for _ in range(60):
        world.reset(TOP)
        outcomes.append(agent.run_episode(world).outcome)
        assert not agent.translation.table.is_removed(s_t, 8) or len(set(world.trials)) == 4
    assert outcomes.count("grasp") == 4 and outcomes[-1] != "grasp"
    turns = {world.grid.canonical((*TOP[:5], yaw, 0)) for yaw in range(4)}
    assert len(world.trials) == 4 and set(world.trials) == turns
    assert agent.translation.table.is_removed(s_t, 8) and agent.tally.exhausted == 1


# -- stages ---------------------------------------------------------------------------------
def test_each_stage_step_is_the_configured_fraction_of_the_one_before():
    fine = GridConfig(position_step=0.01, angle_step_deg=22.5)
    grids = stage_grids(fine, CascadeConfig(stages=3, position_factor=0.5, angle_factor=0.5))
    assert [g.position_step for g in grids] == pytest.approx([0.04, 0.02, 0.01])
    assert [g.angle_step_deg for g in grids] == pytest.approx([90.0, 45.0, 22.5])
    assert grids[-1] == fine
    grids = stage_grids(GridConfig(), CascadeConfig(stages=2, position_factor=0.25))
    assert [g.position_step for g in grids] == pytest.approx([0.08, 0.02])
    assert {g.angle_step_deg for g in grids} == {90.0}
    with pytest.raises(ConfigError, match="stage 1 of 2"):
        stage_grids(GridConfig(), CascadeConfig(stages=2, angle_factor=0.5))  # 180 degrees
    with pytest.raises(ConfigError, match="shares"):
        CascadeConfig(stages=2, shares=(0.5, 0.4))


def test_allotments_split_the_budget_cumulatively():
    assert allotments(100, 2) == [50, 100]
    assert allotments(10, 3, (0.2, 0.3, 0.5)) == [2, 5, 10]
    assert allotments(7, 1) == [7]


SMALL = TrainConfig(  # two stages on the coarse 2 cm / 90° lattice: quick
    object=ObjectConfig(name="cylinder"),
    method="cascade",
    grid=GridConfig(),
    cascade=CascadeConfig(stages=2),
    budget=60,
    episodes=6000,
    seed=2,
    checkpoint_every=10**6,
)


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    path = tmp_path_factory.mktemp("cascade")
    records = []
    run = CascadeRun(SMALL, path, on_episode=lambda r, rec: records.append((r.stage.index, rec)))
    result = run.run(progress=False)
    return run, result.summary, records, path


def test_later_stage_starts_at_the_grasps_of_the_stage_before(small_run):
    run, summary, records, _ = small_run
    first, second = run.stages
    assert first.starts is None and first.found and second.starts
    # 4 cm cells lie on the 2 cm lattice: every start is exactly a stage-1 grasp pose.
    g1, g2 = first.env.grid, second.env.grid
    poses = {(tuple(np.round(g1.pose(c), 9).ravel()), c[6]) for c in first.found}
    starts = {(tuple(np.round(g2.pose(c), 9).ravel()), c[6]) for c in second.starts}
    assert starts == poses
    expected = snapped_starts(second.env, [(g1.pose(c), g1.spread(c)) for c in first.found], 0.04)
    assert second.starts == expected
    assert all(second.env.evaluator.reaches(c) for c in second.starts)
    begun = [rec.path[0] for stage, rec in records if stage == 1]
    assert begun and set(begun) <= set(second.starts)
    assert summary["stages"][1]["start_poses"] == len(second.starts)


def test_a_stage_after_one_that_found_nothing_starts_at_the_approach_poses(tmp_path):
    run = CascadeRun(SMALL, tmp_path)
    assert not run.stage.found
    assert run._begin_stage().starts is None and run.stages[1].index == 1


def test_summary_has_per_stage_figures_that_add_up(small_run):
    run, summary, _, path = small_run
    stages = summary["stages"]
    assert [s["position_step"] for s in stages] == pytest.approx([0.04, 0.02])
    assert sum(s["grasp_trials"] for s in stages) == summary["grasp_trials"] == 60
    assert stages[0]["grasp_trials"] <= 30
    assert sum(s["episodes"] for s in stages) == summary["episodes"]
    assert sum(s["physics_evaluations"] for s in stages) == summary["physics_evaluations"]
    assert sum(s["new_grasps"] for s in stages) == summary["distinct_grasps"] > 0
    assert summary["q_table_entries"] == sum(s["q_table_entries"] for s in stages)
    assert summary["q_table_entries"] == sum(v["entries"] for v in summary["learners"].values())
    for s in stages:
        assert s["q_table_entries"] == sum(v["entries"] for v in s["learners"].values())
    grasps = load_h5(path / rundir.GRASPS)
    assert len(grasps) == summary["distinct_grasps"]
    poses = {((np.round(g.transform, 6) + 0.0).tobytes(), g.spread) for g in grasps}
    assert len(poses) == len(grasps)  # a pose found by both stages counts once
    curve = rundir.read_curve(path)
    assert [r["grasp_trials"] for r in curve] == list(range(1, 61))
    assert curve[-1]["distinct_grasps"] == summary["distinct_grasps"]
    assert json.loads((path / rundir.SUMMARY).read_text()) == summary


def without_time(summary: dict) -> dict:
    return {k: v for k, v in summary.items() if k != "wall_time_s"}


def test_same_seed_same_run_and_resume_continues_it(small_run, tmp_path):
    _, summary, _, path = small_run
    again = CascadeRun(SMALL, tmp_path).run(progress=False).summary
    assert without_time(again) == without_time(summary)
    # Stop after 40 episodes, save, resume: the same run as without the stop.
    part = tmp_path / "part"
    part.mkdir()
    run = CascadeRun(SMALL, part)
    while not run.done() and run.episodes_done < 40:
        run.run_episode()
    run.save()
    resumed = CascadeRun.resume(part).run(progress=False).summary
    assert without_time(resumed) == without_time(summary)
    assert rundir.read_curve(part) == rundir.read_curve(path)


def test_stages_around_the_monolithic_learner(tmp_path):
    config = replace(SMALL, budget=30, cascade=CascadeConfig(stages=2, split=False))
    run = CascadeRun(config, tmp_path)
    summary = run.run(progress=False).summary
    assert set(summary["learners"]) == {"monolithic"}
    assert summary["grasp_trials"] == 30 and len(summary["stages"]) == 2
    for stage in run.stages:
        assert all(len(s) == 7 for s in stage.agent.learner.table.states())


def test_resume_refuses_a_run_of_another_method(tmp_path):
    with pytest.raises(ConfigError, match="cascade"):
        CascadeRun(replace(SMALL, method="td-lambda"), tmp_path)
    other = replace(SMALL, method="td-lambda", episodes=3)
    AgentRun(other, tmp_path).run(progress=False)
    with pytest.raises(RunDirError, match="not a cascade run"):
        CascadeRun.resume(tmp_path)
