"""The monolithic learner's remedies (`TabularOptions`): off by default and then the plain
method exactly; the backstep punishment; episode starts at found grasps."""

from __future__ import annotations

from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest

from grasp_rl.agents import TDLambdaConfig
from grasp_rl.agents.tabular import TabularAgent, TabularOptions
from grasp_rl.core.errors import ConfigError

N = 4  # actions: 0 = left, 1 = right, 2 = stay-ish move, 3 = grasp
GRASP = 3
ALL = np.ones(N, dtype=np.int8)


MOVES = np.array([1, 1, 1, 0], dtype=np.int8)


def info(cell: int, mask=ALL, **extra):
    return {"cell": (cell, 0, 0, 0, 0, 0, 0), "action_mask": mask.copy(), **extra}


def key(cell: int):
    return (cell, 0, 0, 0, 0, 0, 0)


def stable(cell: int):
    return SimpleNamespace(cell=key(cell), stable=True)


def remedied_config(options: TabularOptions, *, episodes: int, seed: int):
    """A td-lambda run on the cylinder's coarse lattice with the remedies `options`."""
    from grasp_rl.search.grid import GridConfig
    from grasp_rl.training.config import ObjectConfig, TrainConfig

    return TrainConfig(
        method="td-lambda",
        object=ObjectConfig(name="cylinder"),
        grid=GridConfig(),
        episodes=episodes,
        seed=seed,
        checkpoint_every=10**6,
        budget=None,
        tabular=options,
    )


def recorded_run(config, folder):
    """The finished run of `config` in `folder` and the records of its episodes."""
    from grasp_rl.training.run import start_run

    folder.mkdir(exist_ok=True)
    records = []
    run = start_run(config, folder, on_episode=lambda run, rec: records.append(rec))
    run.run(progress=False)
    return run, records


def test_options_are_checked():
    with pytest.raises(ConfigError, match="backstep_reward"):
        TabularOptions(backstep_reward=0.5)
    with pytest.raises(ConfigError, match="grasp_start_p"):
        TabularOptions(grasp_start_p=1.5)


def test_a_move_back_to_a_visited_cell_is_punished():
    """α = 1, γ = 0: a move's value becomes its reward; only the move back into cell 0
    (0 → 1 → 0) gets the backstep reward, the first move into cell 1 keeps the env's."""
    config = TDLambdaConfig(alpha=1.0, gamma=0.0, lam=0.0, epsilon=0.0, cutoff=False)
    for backstep, expected in ((0.0, 0.0), (-1.0, -1.0)):
        agent = TabularAgent(
            N, {GRASP}, config, seed=0, options=TabularOptions(backstep_reward=backstep)
        )
        agent.begin_episode(None, info(0, MOVES))
        a0 = agent.learner._action
        agent.step(-0.25, None, info(1, MOVES), False, False)  # a new cell: the env's reward
        assert agent.table.get(key(0), a0) == -0.25
        a1 = agent.learner._action
        agent.step(-0.25, None, info(0, MOVES), False, False)  # back into cell 0
        assert agent.table.get(key(1), a1) == -0.25 + expected
        agent.end_episode()
        # a new episode forgets the cells of the last one
        agent.begin_episode(None, info(2, MOVES))
        a = agent.learner._action
        agent.step(0.0, None, info(0, MOVES), False, False)
        assert agent.table.get(key(2), a) == 0.0


def drive(agent, episodes: int, seed: int):
    """Random little episodes of cells 0..5 through `agent` (a TabularAgent or a bare
    TDLambdaAgent), the same ones for the same seed; the agent's actions are recorded."""
    rng = np.random.default_rng(seed)
    actions = []
    bare = not isinstance(agent, TabularAgent)
    for _ in range(episodes):
        cell = int(rng.integers(6))
        a = agent.begin_episode(key(cell), ALL) if bare else agent.begin_episode(None, info(cell))
        for _ in range(8):
            actions.append(a)
            if a is None:
                break
            if a == GRASP:
                r = float(rng.choice([-100.0, -1.0, 0.3]))
                a = (
                    agent.step(r, None, None, True)
                    if bare
                    else agent.step(
                        r, None, {"evaluation": stable(cell) if r > 0 else None}, True, False
                    )
                )
                break
            cell = (cell + (1 if a == 1 else -1 if a == 0 else 0)) % 6
            a = (
                agent.step(0.0, key(cell), ALL, False)
                if bare
                else agent.step(0.0, None, info(cell), False, False)
            )
        agent.end_episode()
    return actions


def test_default_options_are_the_plain_learner_exactly():
    from grasp_rl.agents.td_lambda import TDLambdaAgent

    config = TDLambdaConfig(alpha=0.5, gamma=0.9, lam=0.8, epsilon=0.3)
    plain = TDLambdaAgent(N, {GRASP}, config, seed=7)
    agent = TabularAgent(N, {GRASP}, config, seed=7)
    assert drive(plain, 60, seed=1) == drive(agent, 60, seed=1)
    ours, theirs = agent.learner.table.state_dict(), plain.table.state_dict()
    for name in ("keys", "offsets", "actions", "values", "removed"):
        np.testing.assert_array_equal(ours[name], theirs[name])
    assert "tabular" not in agent.state_dict()  # the plain method's checkpoint
    assert agent.episode_options() is None  # no start at a grasp: nothing drawn


def test_episodes_start_at_found_grasps_with_the_given_probability():
    config = TDLambdaConfig(epsilon=0.0)
    agent = TabularAgent(N, {GRASP}, config, seed=3, options=TabularOptions(grasp_start_p=0.5))
    assert agent.episode_options() is None  # none found yet
    for cell in (2, 4, 2):  # a grasp found twice counts once
        agent.begin_episode(None, info(cell))
        agent.step(0.5, None, {"evaluation": stable(cell)}, True, False)
    agent.begin_episode(None, info(1))  # a trial that is not stable is no start
    agent.step(-1.0, None, {"evaluation": SimpleNamespace(cell=key(1), stable=False)}, True, False)
    assert agent.grasp_cells == [key(2), key(4)]
    starts = [agent.episode_options() for _ in range(400)]
    at_grasps = [s["start_cell"] for s in starts if s is not None]
    assert 150 < len(at_grasps) < 250
    assert set(at_grasps) == {key(2), key(4)}

    # a checkpoint continues the same starts
    data = agent.state_dict()
    twin = TabularAgent(N, {GRASP}, config, seed=99, options=agent.options)
    twin.load_state_dict(data)
    assert twin.grasp_cells == agent.grasp_cells
    assert [twin.episode_options() for _ in range(50)] == [
        agent.episode_options() for _ in range(50)
    ]
    always = replace(agent.options, grasp_start_p=1.0)
    agent.options = always
    assert all(agent.episode_options() is not None for _ in range(20))


@pytest.mark.slow
def test_a_run_starts_its_episodes_at_its_grasps(tmp_path):
    """With ``grasp_start_p = 1`` every episode after the first stable grasp starts at one."""
    config = remedied_config(TabularOptions(grasp_start_p=1.0), episodes=80, seed=3)
    _, records = recorded_run(config, tmp_path / "run")
    found: set = set()
    later = 0
    for rec in records:
        if found:
            assert rec.path[0] in found
            later += 1
        if rec.evaluation is not None and rec.evaluation.stable:
            found.add(tuple(rec.evaluation.cell))
    assert found and later > 0


def test_a_grasp_prior_below_the_moves_makes_new_cells_moves():
    """initial_q = 0.05 for the moves, grasp_initial_q = 0: greedy, a cell seen for the first
    time is left by a move, and its grasp is stored at the prior (one entry per cell)."""
    config = TDLambdaConfig(epsilon=0.0, initial_q=0.05)
    options = TabularOptions(grasp_initial_q=0.0)
    agent = TabularAgent(N, {GRASP}, config, seed=0, options=options)
    plain = TabularAgent(N, {GRASP}, config, seed=0)
    a = agent.begin_episode(None, info(0))
    for cell in range(1, 30):
        assert a != GRASP
        assert agent.table.get(key(cell - 1), GRASP) == 0.0
        a = agent.step(0.0, None, info(cell), False, False)
    # without the prior the grasp ties with the moves and is taken in a new cell soon
    a, steps = plain.begin_episode(None, info(0)), 0
    while a != GRASP and steps < 29:
        steps += 1
        a = plain.step(0.0, None, info(steps), False, False)
    assert a == GRASP
    # a cell already in the table keeps its values
    agent.end_episode()
    agent.table.set(key(0), GRASP, 0.5)
    assert agent.begin_episode(None, info(0)) == GRASP


def test_trials_that_touched_are_starts_until_a_stable_grasp_is_found():
    touched = SimpleNamespace(cell=key(5), stable=False, n_contacts=3)
    missed = SimpleNamespace(cell=key(1), stable=False, n_contacts=1)
    for at_contacts, expected in ((False, []), (True, [key(5)])):
        options = TabularOptions(grasp_start_p=1.0, start_at_contacts=at_contacts)
        agent = TabularAgent(N, {GRASP}, TDLambdaConfig(epsilon=0.0), seed=0, options=options)
        for evaluation in (touched, missed):
            agent.begin_episode(None, info(0))
            agent.step(-1.0, None, {"evaluation": evaluation}, True, False)
        assert agent.contact_cells == expected and agent.grasp_cells == []
        start = agent.episode_options()
        assert start == ({"start_cell": key(5)} if expected else None)
        # once a stable grasp is known, only stable grasps are starts
        agent.begin_episode(None, info(0))
        agent.step(0.5, None, {"evaluation": stable(3)}, True, False)
        assert {agent.episode_options()["start_cell"] for _ in range(20)} == {key(3)}
        twin = TabularAgent(N, {GRASP}, TDLambdaConfig(), seed=1, options=options)
        twin.load_state_dict(agent.state_dict())
        assert (twin.grasp_cells, twin.contact_cells) == (agent.grasp_cells, agent.contact_cells)


def test_exploring_starts_take_the_runs_random_cell():
    drawn = []

    def random_cell():
        drawn.append(key(len(drawn)))
        return drawn[-1]

    plain = TabularAgent(N, {GRASP}, TDLambdaConfig(), seed=0)
    assert plain.episode_options(random_cell) is None and not drawn  # off: nothing drawn
    options = TabularOptions(random_start_p=1.0)
    agent = TabularAgent(N, {GRASP}, TDLambdaConfig(), seed=0, options=options)
    assert [agent.episode_options(random_cell) for _ in range(3)] == [
        {"start_cell": key(i)} for i in range(3)
    ]
    assert agent.episode_options(lambda: None) is None  # every cell drawn: an approach pose
    half = TabularAgent(
        N, {GRASP}, TDLambdaConfig(), seed=0, options=TabularOptions(random_start_p=0.5)
    )
    assert 30 < sum(half.episode_options(random_cell) is not None for _ in range(100)) < 70


@pytest.mark.slow
def test_a_run_with_exploring_starts_starts_at_distinct_allowed_cells(tmp_path):
    config = remedied_config(TabularOptions(random_start_p=1.0), episodes=20, seed=1)
    run, records = recorded_run(config, tmp_path / "run")
    starts = [rec.path[0] for rec in records]
    assert len(starts) == 20 and len(set(starts)) == 20  # without replacement
    assert all(run.env.evaluator.allowed(c, reachable_only=True) for c in starts)
    approach = {c for d in run.env.config.approach_directions for c in run.env.start_cells(d)}
    assert len(set(starts) - approach) >= 15


def test_the_step_cost_option_learns_as_the_envs_move_reward():
    """``move_reward`` added by the agent gives the table that the env's move reward gives."""
    config = TDLambdaConfig(alpha=0.5, gamma=0.9, lam=0.8, epsilon=0.3)
    ours = TabularAgent(N, {GRASP}, config, seed=2, options=TabularOptions(move_reward=-0.1))
    env_cost = TabularAgent(N, {GRASP}, config, seed=2)
    rng_a, rng_b = np.random.default_rng(5), np.random.default_rng(5)
    for agent, rng, cost in ((ours, rng_a, 0.0), (env_cost, rng_b, -0.1)):
        for _ in range(30):
            cell = int(rng.integers(6))
            a = agent.begin_episode(None, info(cell))
            for _ in range(6):
                if a is None or a == GRASP:
                    break
                cell = (cell + 1) % 6
                a = agent.step(cost, None, info(cell), False, False)
            if a == GRASP:
                agent.step(-1.0, None, {"evaluation": None}, True, False)
            agent.end_episode()
    a, b = ours.table.state_dict(), env_cost.table.state_dict()
    np.testing.assert_array_equal(a["keys"], b["keys"])
    np.testing.assert_allclose(a["values"], b["values"])
    assert (a["values"] < 0).any()


@pytest.mark.slow
def test_a_remedied_run_resumes_exactly(tmp_path):
    """Every remedy on (its starts, contact cells and random-cell draws are checkpointed):
    30 episodes, then resumed to 60, is the run of 60 at once."""
    from grasp_rl.training.run import resume_run, start_run

    options = TabularOptions(
        move_reward=-0.1, grasp_start_p=0.7, start_at_contacts=True, random_start_p=0.5
    )
    config = remedied_config(options, episodes=60, seed=4)
    run, _ = recorded_run(config, tmp_path / "whole")
    whole = run.summary()
    (tmp_path / "half").mkdir()
    start_run(replace(config, episodes=30), tmp_path / "half").run(progress=False)
    resumed = resume_run(tmp_path / "half", episodes=60).run(progress=False).summary
    for key in ("wall_time_s",):
        whole.pop(key), resumed.pop(key)
    assert resumed == whole
    # the remedies were at work: starts at found cells, and random cells drawn
    assert run.agent.grasp_cells or run.agent.contact_cells
    assert run._sampler is not None
