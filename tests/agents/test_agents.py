"""TD(λ) agent: hand-computed SARSA(λ), forward = backward view, Watkins' trace cuts, the
automatic value cutoff, table growth, checkpoints, and the cutoff's effect on a grasp world."""

from __future__ import annotations

import numpy as np
import pytest

from grasp_rl.agents import (
    EpsilonSchedule,
    NoActionAvailable,
    TDLambdaAgent,
)
from grasp_rl.core.checkpoint import load_state, save_state

RIGHT, STAY = 0, 1
ALL2 = np.ones(2, dtype=bool)


def _chain_agent(**kw) -> TDLambdaAgent:
    kw = {"alpha": 0.5, "gamma": 0.9, "lam": 0.8, "epsilon": 0.0, "min_trace": 0.0, **kw}
    return TDLambdaAgent(2, frozenset(), seed=0, **kw)


def _run_scripted(agent: TDLambdaAgent, path: list[tuple[tuple, int, float]]) -> None:
    """Run one episode along `path` = [(state, action, reward after it)], terminal at the end."""
    (s0, a0, _), *rest = path
    assert agent.begin_episode(s0, ALL2, action=a0) == a0
    for (_, _, r), (s, a, _) in zip(path, rest, strict=False):
        assert agent.step(r, s, ALL2, False, action=a) == a
    assert agent.step(path[-1][2], None, None, True) is None


# -- SARSA(λ) by hand --------------------------------------------------------------------
def test_sarsa_lambda_two_episodes_by_hand():
    # Chain (0,) → (1,) → (2,) → terminal, reward 1 at the end; α=0.5, γ=0.9, λ=0.8.
    agent = _chain_agent()
    path = [((0,), RIGHT, 0.0), ((1,), RIGHT, 0.0), ((2,), RIGHT, 1.0)]
    al, gl = 0.5, 0.9 * 0.8
    _run_scripted(agent, path)
    # Only the last TD error is non-zero: δ = 1, traces (γλ)², γλ, 1.
    q0, q1, q2 = al * gl**2, al * gl, al * 1.0
    assert agent.table.get((0,), RIGHT) == pytest.approx(q0, abs=1e-15)  # 0.2592
    assert agent.table.get((1,), RIGHT) == pytest.approx(q1, abs=1e-15)  # 0.36
    assert agent.table.get((2,), RIGHT) == pytest.approx(q2, abs=1e-15)  # 0.5
    _run_scripted(agent, path)
    d0 = 0.9 * q1 - q0  # step 1: traces {(0,): 1}
    q0 += al * d0
    d1 = 0.9 * q2 - q1  # step 2: traces {(0,): γλ, (1,): 1}
    q0, q1 = q0 + al * d1 * gl, q1 + al * d1
    d2 = 1.0 - q2  # step 3: traces {(0,): (γλ)², (1,): γλ, (2,): 1}
    q0, q1, q2 = q0 + al * d2 * gl**2, q1 + al * d2 * gl, q2 + al * d2
    assert (q0, q1, q2) == pytest.approx((0.4536, 0.585, 0.75), abs=1e-12)
    assert agent.table.get((0,), RIGHT) == pytest.approx(q0, abs=1e-15)
    assert agent.table.get((1,), RIGHT) == pytest.approx(q1, abs=1e-15)
    assert agent.table.get((2,), RIGHT) == pytest.approx(q2, abs=1e-15)
    assert not agent.table.has((0,), STAY)  # never taken: not stored, valued initially
    assert agent.table.value_row((0,))[0][STAY] == 0.0
    assert len(agent.traces) == 0 and not agent.in_episode


@pytest.mark.parametrize("kind", ["replacing", "accumulating"])
def test_revisits_by_hand_replacing_vs_accumulating(kind):
    # (0,) stay, stay, right; (1,) right → reward 1. The pair ((0,), stay) is visited twice.
    agent = _chain_agent(traces=kind)
    _run_scripted(
        agent, [((0,), STAY, 0.0), ((0,), STAY, 0.0), ((0,), RIGHT, 0.0), ((1,), RIGHT, 1.0)]
    )
    gl = 0.72
    e_stay = gl**2 + (gl**3 if kind == "accumulating" else 0.0)
    assert agent.table.get((0,), STAY) == pytest.approx(0.5 * e_stay, abs=1e-15)
    assert agent.table.get((0,), RIGHT) == pytest.approx(0.5 * gl, abs=1e-15)
    assert agent.table.get((1,), RIGHT) == pytest.approx(0.5, abs=1e-15)


# -- forward view = backward view (offline) ---------------------------------------------
def _lambda_return_increments(path, q, alpha, gamma, lam):
    """Offline λ-return (forward view) from the n-step returns' definition, Q held fixed."""
    T = len(path)
    rewards = [r for _, _, r in path]
    inc: dict = {}
    for t, (s, a, _) in enumerate(path):
        full = sum(gamma**k * rewards[t + k] for k in range(T - t))  # Monte-Carlo return
        g_lam = lam ** (T - t - 1) * full
        for n in range(1, T - t):
            s_n, a_n, _ = path[t + n]
            g_n = sum(gamma**k * rewards[t + k] for k in range(n)) + gamma**n * q[(s_n, a_n)]
            g_lam += (1 - lam) * lam ** (n - 1) * g_n
        inc[(s, a)] = inc.get((s, a), 0.0) + alpha * (g_lam - q[(s, a)])
    return inc


@pytest.mark.parametrize("gamma,lam", [(0.9, 0.8), (1.0, 0.5), (0.7, 1.0), (0.95, 0.0)])
def test_offline_backward_view_equals_lambda_return(gamma, lam):
    rng = np.random.default_rng(7)
    n_states = 4
    agent = TDLambdaAgent(
        2, (), alpha=0.3, gamma=gamma, lam=lam, traces="accumulating", offline=True,
        min_trace=0.0, epsilon=0.0, seed=1,
    )  # fmt: skip
    q0 = {}
    for s in range(n_states):
        agent.table.ensure((s,), ALL2)
        for a in (0, 1):
            q0[((s,), a)] = float(rng.normal())
            agent.table.set((s,), a, q0[((s,), a)])
    # A long episode with many revisits of the same pairs, random rewards.
    path = [((int(rng.integers(n_states)),), int(rng.integers(2)), float(rng.normal()))
            for _ in range(25)]  # fmt: skip
    _run_scripted(agent, path)
    expected = _lambda_return_increments(path, q0, 0.3, gamma, lam)
    for pair, q in q0.items():
        assert agent.table.get(*pair) == pytest.approx(q + expected.get(pair, 0.0), abs=1e-12)


# -- Watkins' Q(λ) -----------------------------------------------------------------------
def test_watkins_cuts_traces_after_an_exploratory_action():
    agent = _chain_agent(algorithm="watkins", alpha=0.5)
    agent.table.ensure((1,), ALL2)
    agent.table.set((1,), STAY, 2.0)  # greedy in (1,) is STAY
    agent.begin_episode((0,), ALL2, action=RIGHT)
    agent.step(0.0, (1,), ALL2, False, action=STAY)  # greedy: traces decay
    assert agent.traces.as_dict() == {((0,), RIGHT): pytest.approx(0.72)}
    # Q(λ) bootstraps from the max: δ = 0 + 0.9·2 − 0 = 1.8 although RIGHT is taken next.
    assert agent.table.get((0,), RIGHT) == pytest.approx(0.5 * 1.8)
    agent.step(0.0, (1,), ALL2, False, action=RIGHT)  # exploratory: traces cut
    assert len(agent.traces) == 0
    assert agent.counters.nongreedy == 1
    # SARSA keeps them after the same choice.
    sarsa = _chain_agent()
    sarsa.table.ensure((1,), ALL2)
    sarsa.table.set((1,), STAY, 2.0)
    sarsa.begin_episode((0,), ALL2, action=RIGHT)
    sarsa.step(0.0, (1,), ALL2, False, action=STAY)
    sarsa.step(0.0, (1,), ALL2, False, action=RIGHT)
    assert set(sarsa.traces.as_dict()) == {((0,), RIGHT), ((1,), STAY)}


# -- automatic value cutoff --------------------------------------------------------------
MOVE, GRASP = 0, 1


def _grasp_trial(agent: TDLambdaAgent, state: tuple, reward: float) -> None:
    assert agent.begin_episode(state, ALL2, action=GRASP) == GRASP
    assert agent.step(reward, None, None, True) is None


def test_negative_grasp_is_removed_after_one_trial():
    agent = TDLambdaAgent(2, {GRASP}, alpha=0.5, epsilon=0.0, seed=0)
    _grasp_trial(agent, (0,), -1.0)
    assert not agent.table.has((0,), GRASP) and agent.table.is_removed((0,), GRASP)
    assert agent.counters.cutoffs == 1 and agent.counters.cutoffs_positive == 0
    assert agent.last_cutoff == ((0,), GRASP, -1.0, 0.0)
    assert agent.table.entries == 0  # the move was never taken, the grasp is gone


def test_positive_grasp_stays_until_its_value_reaches_beta_r():
    agent = TDLambdaAgent(2, {GRASP}, alpha=0.5, beta=0.95, epsilon=0.0, seed=0)
    seen = []
    for _ in range(5):
        _grasp_trial(agent, (0,), 1.0)
        seen.append(agent.table.get((0,), GRASP))
        assert agent.last_cutoff is None
    assert seen == [0.5, 0.75, 0.875, 0.9375, 0.96875]  # Q ← Q + α(r − Q), exact in binary
    _grasp_trial(agent, (0,), 1.0)  # 0.96875 ≥ 0.95: the sixth trial removes it
    assert not agent.table.has((0,), GRASP)
    assert agent.counters.cutoffs == agent.counters.cutoffs_positive == 1
    assert agent.last_cutoff.q == 0.96875


def test_cutoff_still_propagates_the_reward_to_the_moves():
    # (0,) —move→ (1,) —grasp, r = −1. The grasp is removed; the move learns αδ·γλ, δ = −1.
    agent = TDLambdaAgent(2, {GRASP}, alpha=0.5, gamma=0.9, lam=0.8, epsilon=0.0, seed=0)
    agent.begin_episode((0,), ALL2, action=MOVE)
    agent.step(0.0, (1,), ALL2, False, action=GRASP)
    assert agent.step(-1.0, None, None, True) is None
    assert not agent.table.has((1,), GRASP)
    assert agent.table.get((0,), MOVE) == pytest.approx(0.5 * -1.0 * 0.72)
    assert ((1,), GRASP) not in agent.traces


def test_removed_actions_are_never_chosen_again():
    agent = TDLambdaAgent(3, {2}, epsilon=1.0, seed=3)
    s, mask = (4, True), np.ones(3, dtype=bool)
    agent.begin_episode(s, mask, action=2)
    agent.step(-100.0, None, None, True)
    chosen = set()
    for _ in range(500):
        a = agent.begin_episode(s, mask)
        chosen.add(a)
        agent.step(0.0, s, mask, False)
    assert chosen == {0, 1}
    assert agent.table.actions(s).tolist() == [0, 1]


def test_without_cutoff_nothing_is_removed():
    agent = TDLambdaAgent(2, {GRASP}, cutoff=False, alpha=0.5, epsilon=0.0, seed=0)
    for r in [-1.0] * 10 + [1.0] * 20:
        _grasp_trial(agent, (0,), r)
    assert agent.table.has((0,), GRASP) and agent.table.n_removed == 0
    assert agent.counters.cutoffs == 0
    assert agent.table.get((0,), GRASP) == pytest.approx(
        1.0 - 2.0**-20 * (2.0 - 2.0**-10), abs=1e-15
    )


def test_dead_end_ends_the_episode():
    agent = TDLambdaAgent(2, {GRASP}, alpha=0.5, epsilon=0.0, seed=0)
    only_grasp = np.array([False, True])
    _grasp_trial(agent, (1,), -1.0)
    agent.begin_episode((0,), ALL2, action=MOVE)
    # (1,) offers only the grasp, which is gone: nothing is selectable there.
    assert agent.step(0.5, (1,), only_grasp, False) is None
    assert agent.dead_end and not agent.in_episode and agent.counters.dead_ends == 1
    assert agent.table.get((0,), MOVE) == 0.25  # valued as terminal: target r = 0.5
    with pytest.raises(NoActionAvailable):
        agent.greedy_action((1,), only_grasp)
    assert agent.begin_episode((1,), only_grasp) is None and agent.dead_end


def test_misuse_is_rejected():
    agent = TDLambdaAgent(2, {GRASP}, seed=0)
    with pytest.raises(RuntimeError):
        agent.step(0.0, (0,), ALL2, False)
    with pytest.raises(ValueError, match="not selectable"):
        agent.begin_episode((0,), np.array([True, False]), action=GRASP)
    with pytest.raises(ValueError):
        TDLambdaAgent(2, {2})


# -- grasp world --------------------------------------------------------------------------
class GraspWorld:
    """W×W grid, start in the middle; actions 0–3 move (masked at the border), 4 grasps.

    Most cells miss (−100), half of the rest have no force closure (−1), `n_good` cells
    hold a stable grasp of quality 0.3…1.
    """

    N_ACTIONS, GRASP = 5, 4

    def __init__(self, width: int, n_good: int, seed: int) -> None:
        rng = np.random.default_rng(seed)
        self.width = width
        self.reward = np.full((width, width), -100.0)
        self.reward[rng.random((width, width)) < 0.5] = -1.0
        for k, cell in enumerate(rng.choice(width * width, n_good, replace=False)):
            self.reward[divmod(int(cell), width)] = 0.3 + 0.7 * k / n_good

    def mask(self, s: tuple) -> np.ndarray:
        x, y, w = s[0], s[1], self.width - 1
        return np.array([x > 0, x < w, y > 0, y < w, True])

    def move(self, s: tuple, a: int) -> tuple:
        x, y = s
        return [(x - 1, y), (x + 1, y), (x, y - 1), (x, y + 1)][a]


def _run_world(agent, world, episodes, max_steps=20, start=None, log=None, stop_at=None):
    """Episodes in `world`; returns the good cells grasped. `stop_at=(episode, step)` returns
    early (mid-episode) with the loop's state, so that a run can be resumed by `start`."""
    found = set()
    for ep in range(episodes):
        if start is None:
            s = (world.width // 2, world.width // 2)
            a, t0 = agent.begin_episode(s, world.mask(s)), 0
        else:
            s, a, t0 = start
            start = None
        for t in range(t0, max_steps):
            if stop_at == (ep, t):
                return found, (s, a, t)
            if a is None:
                break
            if log is not None:
                log.append(a)
            if a == world.GRASP:
                if world.reward[s] > 0:
                    found.add(s)
                agent.step(world.reward[s], None, None, True)
                break
            s = world.move(s, a)
            a = agent.step(0.0, s, world.mask(s), False)
        else:
            agent.end_episode()  # truncated
    return found, None


def test_table_grows_only_with_visited_states():
    world = GraspWorld(8, 6, seed=0)
    agent = TDLambdaAgent(5, {4}, alpha=0.5, epsilon=0.3, seed=0)
    visited = set()
    original_step = agent.step

    def recording_step(reward, next_state, next_mask, terminal, **kw):
        if not terminal:
            visited.add(next_state)
        return original_step(reward, next_state, next_mask, terminal, **kw)

    taken = set()
    original_choose = agent._choose

    def recording_choose(state, mask, forced):
        chosen = original_choose(state, mask, forced)
        taken.add((state, chosen[0]))
        return chosen

    agent.step = recording_step
    agent._choose = recording_choose
    _run_world(agent, world, 60)
    visited.add((4, 4))
    assert set(agent.table.states()) == visited
    # Values are stored for the actions taken only (the others read as the initial value).
    offered = sum(int(world.mask(s).sum()) for s in visited)
    assert agent.table.entries == len(taken) - agent.table.n_removed < offered
    assert all(agent.table.has(s, a) or agent.table.is_removed(s, a) for s, a in taken)
    assert agent.table.n_removed == agent.counters.cutoffs > 0


def test_checkpoint_mid_episode_resumes_identically(tmp_path):
    world = GraspWorld(8, 6, seed=1)
    sched = EpsilonSchedule.exponential(0.5, 0.05, 0.97)
    make = lambda: TDLambdaAgent(5, {4}, alpha=0.4, epsilon=sched, traces="accumulating", seed=5)  # noqa: E731
    # Uninterrupted run: 30 episodes, then 5 steps of the 31st, then 40 more episodes.
    ref, ref_log = make(), []
    _, loop = _run_world(ref, world, 31, stop_at=(30, 5))
    assert len(ref.traces) > 0  # a real mid-episode state
    path = tmp_path / "agent.npz"
    save_state(path, ref.state_dict())
    _run_world(ref, world, 40, start=loop, log=ref_log)
    # Resumed run from the file.
    resumed, log = TDLambdaAgent.from_state_dict(load_state(path)), []
    _run_world(resumed, world, 40, start=loop, log=log)
    assert log == ref_log and len(log) > 200
    a, b = ref.state_dict(), resumed.state_dict()
    for key in ("keys", "offsets", "actions", "values", "removed"):
        np.testing.assert_array_equal(a["qtable"][key], b["qtable"][key])
    assert a["counters"] == b["counters"] and a["rng"] == b["rng"]


def test_same_seed_same_run_and_ties_are_broken_at_random():
    world = GraspWorld(8, 6, seed=2)
    logs = []
    for seed in (11, 11, 12):
        log = []
        _run_world(TDLambdaAgent(5, {4}, epsilon=0.1, seed=seed), world, 20, log=log)
        logs.append(log)
    assert logs[0] == logs[1] and logs[0] != logs[2]
    # All values equal: a greedy agent picks among ties at random, not the first.
    agent = TDLambdaAgent(5, {4}, epsilon=0.0, seed=0)
    picks = {agent.begin_episode((3, 3), np.ones(5)) for _ in range(200)}
    assert picks == set(range(5))
    assert agent.greedy_action((3, 3), np.ones(5)) == 0  # the query breaks ties downward


def test_epsilon_follows_its_schedule_per_episode():
    sched = EpsilonSchedule.linear(1.0, 0.0, 4)
    agent = TDLambdaAgent(2, (), epsilon=sched, seed=0)
    seen = []
    for _ in range(6):
        agent.begin_episode((0,), ALL2)
        seen.append(agent.epsilon)
    assert seen == [1.0, 0.75, 0.5, 0.25, 0.0, 0.0]


def test_cutoff_finds_more_distinct_grasps():
    # Without the cutoff the agent keeps repeating the first good grasp it finds; with it
    # known grasps are removed and the search moves on (the method's claim, in small).
    totals = {True: 0, False: 0}
    for seed in range(4):
        world = GraspWorld(10, 10, seed=seed)
        for cutoff in (True, False):
            agent = TDLambdaAgent(5, {4}, alpha=0.5, cutoff=cutoff, seed=seed)
            found, _ = _run_world(agent, world, 150)
            totals[cutoff] += len(found)
            if cutoff:
                with_cutoff = len(found)
        assert with_cutoff > len(found), seed
    assert totals[True] >= 2 * totals[False]
