"""Dynamic Q-table, eligibility traces, ε schedules and the plain-data checkpoint format."""

from __future__ import annotations

import numpy as np
import pytest

from grasp_rl.agents import (
    EligibilityTraces,
    EpsilonSchedule,
    QTable,
    ValueCutoff,
    decode_keys,
    encode_keys,
)
from grasp_rl.core.checkpoint import load_state, save_state
from grasp_rl.core.errors import ConfigError

N = 6


def _mask(*available: int) -> np.ndarray:
    m = np.zeros(N, dtype=bool)
    m[list(available)] = True
    return m


def _random_table(seed: int, n_states: int = 60) -> tuple[QTable, dict]:
    """A table after random visits, value writes and removals, and the expected contents."""
    rng = np.random.default_rng(seed)
    table = QTable(N, initial_value=0.25)
    expected: dict[tuple, dict[int, float]] = {}
    removed: dict[tuple, set[int]] = {}
    for _ in range(4 * n_states):
        state = (int(rng.integers(n_states)), -1, bool(rng.random() < 0.5))
        mask = rng.random(N) < 0.6
        table.ensure(state, mask)
        row = expected.setdefault(state, {})
        gone = removed.setdefault(state, set())
        for a in np.flatnonzero(mask):
            if int(a) not in gone:
                row.setdefault(int(a), 0.25)
        if row and rng.random() < 0.5:
            a = int(rng.choice(sorted(row)))
            value = float(rng.normal())
            table.set(state, a, value)
            row[a] = value
        if row and rng.random() < 0.2:
            a = int(rng.choice(sorted(row)))
            table.remove(state, a)
            del row[a]
            gone.add(a)
    return table, {"values": expected, "removed": removed}


def test_state_enters_with_its_available_actions_only():
    table = QTable(N, initial_value=0.5)
    assert table.n_states == table.entries == 0
    table.ensure((0, 1, False), _mask(0, 2, 5))
    assert table.n_states == 1 and table.entries == 3
    assert table.actions((0, 1, False)).tolist() == [0, 2, 5]
    assert table.values((0, 1, False)).tolist() == [0.5, 0.5, 0.5]
    assert not table.has((0, 1, False), 1)
    with pytest.raises(KeyError):
        table.get((0, 1, False), 1)
    # Visiting again with the same mask changes nothing.
    table.ensure((0, 1, False), _mask(0, 2, 5))
    assert table.entries == 3


def test_newly_offered_actions_are_added_and_masked_ones_kept():
    table = QTable(N)
    s = (3,)
    table.ensure(s, _mask(1, 3))
    table.set(s, 3, 7.0)
    table.ensure(s, _mask(0, 1))  # 0 is new; 3 is masked now but keeps its value
    assert table.actions(s).tolist() == [0, 1, 3]
    assert table.get(s, 3) == 7.0 and table.get(s, 0) == 0.0
    actions, values = table.selectable(s, _mask(0, 1))
    assert actions.tolist() == [0, 1] and values.tolist() == [0.0, 0.0]


def test_removed_action_never_comes_back():
    table = QTable(N)
    s = (1, 2, True)
    table.ensure(s, np.ones(N, dtype=np.int8))
    table.set(s, 4, 3.0)
    table.remove(s, 2)
    assert table.entries == N - 1 and table.n_removed == 1
    assert not table.has(s, 2) and table.is_removed(s, 2) and not table.is_removed(s, 1)
    table.ensure(s, np.ones(N, dtype=bool))  # the environment still offers 2
    assert not table.has(s, 2) and table.entries == N - 1
    assert 2 not in table.selectable(s, np.ones(N))[0]
    assert table.get(s, 4) == 3.0  # the other values moved but kept their actions
    table.remove(s, 2)  # idempotent
    assert table.n_removed == 1
    # An action never stored can be removed too, and is then never added.
    table.ensure((9,), _mask(0))
    table.remove((9,), 5)
    table.ensure((9,), _mask(0, 5))
    assert table.actions((9,)).tolist() == [0] and table.removed_actions((9,)) == [5]


def test_selectable_of_unknown_state_does_not_enter_it():
    table = QTable(N, initial_value=-2.0)
    actions, values = table.selectable((5,), _mask(1, 4))
    assert actions.tolist() == [1, 4] and values.tolist() == [-2.0, -2.0]
    assert (5,) not in table and table.n_states == 0


def test_bad_masks_and_actions_are_rejected():
    table = QTable(N)
    with pytest.raises(ValueError, match="shape"):
        table.ensure((0,), np.ones(N + 1))
    table.ensure((0,), np.ones(N))
    with pytest.raises(ValueError, match="range"):
        table.remove((0,), N)
    with pytest.raises(KeyError):
        table.remove((1,), 0)
    with pytest.raises(ValueError):
        QTable(0)


def test_entries_and_contents_match_a_reference_dict():
    table, ref = _random_table(seed=1)
    values = ref["values"]
    assert table.n_states == len(values)
    assert table.entries == sum(len(v) for v in values.values())
    assert table.n_removed == sum(len(r) for r in ref["removed"].values())
    for state, row in values.items():
        assert table.actions(state).tolist() == sorted(row)
        assert table.values(state).tolist() == [row[a] for a in sorted(row)]
        assert set(table.removed_actions(state)) == ref["removed"][state]


def test_nbytes_bookkeeping_matches_a_fresh_count():
    # nbytes is kept incrementally through merges and removals; a table rebuilt from the
    # same contents counts everything afresh: both must agree to the byte.
    table, _ = _random_table(seed=2)
    rebuilt = QTable.from_state_dict(table.state_dict())
    assert rebuilt.nbytes == table.nbytes
    # It is at least the payload (8 bytes per value, 1 per action id) and grows per state.
    assert table.nbytes > table.entries * 9
    before = table.nbytes
    table.ensure((10_000, 0, False), np.ones(N))
    assert table.nbytes >= before + N * 9


def test_state_dict_round_trip_through_npz(tmp_path):
    table, ref = _random_table(seed=3)
    path = tmp_path / "q.npz"
    save_state(path, {"qtable": table.state_dict()})
    loaded = QTable.from_state_dict(load_state(path)["qtable"])
    assert list(loaded.states()) == list(table.states())
    # Bools in keys come back as bools, not ints.
    assert all(type(s[2]) is bool for s in loaded.states())
    assert (loaded.entries, loaded.n_removed, loaded.initial_value) == (
        table.entries,
        table.n_removed,
        0.25,
    )
    for s in table.states():
        assert loaded.actions(s).tolist() == table.actions(s).tolist()
        assert loaded.values(s).tolist() == table.values(s).tolist()
        assert loaded.removed_actions(s) == table.removed_actions(s)
    # Removals survive the trip: offering every action brings none of them back.
    state = next(s for s, gone in ref["removed"].items() if gone)
    loaded.ensure(state, np.ones(N))
    assert not set(loaded.actions(state).tolist()) & ref["removed"][state]


def test_empty_table_round_trip(tmp_path):
    path = tmp_path / "empty.npz"
    save_state(path, {"q": QTable(3).state_dict()})
    loaded = QTable.from_state_dict(load_state(path)["q"])
    assert loaded.n_states == 0 and loaded.n_actions == 3


def test_key_codec():
    keys = [(1, -2, True), (0, 5, False)]
    codes, is_bool = encode_keys(keys)
    assert codes.tolist() == [[1, -2, 1], [0, 5, 0]] and is_bool.tolist() == [False, False, True]
    back = decode_keys(codes, is_bool)
    assert back == keys and type(back[0][2]) is bool and type(back[0][0]) is int
    with pytest.raises(ValueError, match="one length"):
        encode_keys([(1, 2), (1,)])
    with pytest.raises(ValueError, match="tuples"):
        encode_keys([3])
    with pytest.raises(ValueError, match="not an int"):
        encode_keys([(1.5,)])


def test_checkpoint_format_holds_no_code(tmp_path):
    with pytest.raises(ValueError, match="object arrays"):
        save_state(tmp_path / "x.npz", {"a": np.array([{"x": 1}], dtype=object)})
    with pytest.raises(ValueError, match="cannot store"):
        save_state(tmp_path / "x.npz", {"a": object()})
    tree = {"n": 3, "big": 2**100, "f": 0.1, "l": [1, np.arange(3)], "d": {"x": None}}
    save_state(tmp_path / "t.npz", tree)
    back = load_state(tmp_path / "t.npz")
    assert back["big"] == 2**100 and back["f"] == 0.1 and back["d"] == {"x": None}
    assert back["l"][0] == 1 and back["l"][1].tolist() == [0, 1, 2]
    # The file is an ordinary npz that numpy opens without pickle.
    with np.load(tmp_path / "t.npz", allow_pickle=False) as data:
        assert "__meta__" in data.files


def test_traces_replacing_and_accumulating():
    rep, acc = EligibilityTraces("replacing"), EligibilityTraces("accumulating")
    for tr in (rep, acc):
        tr.mark((0,), 1)
        tr.decay(0.5)
        tr.mark((0,), 1)
        tr.mark((1,), 0)
    assert rep.get((0,), 1) == 1.0 and acc.get((0,), 1) == 1.5
    assert rep.get((1,), 0) == acc.get((1,), 0) == 1.0
    acc.drop((0,), 1)
    assert (((0,), 1) not in acc) and len(acc) == 1
    acc.clear()
    assert len(acc) == 0


def test_traces_below_min_trace_are_dropped_and_round_trip():
    tr = EligibilityTraces("accumulating", min_trace=0.1)
    tr.mark((0, True), 0)
    tr.decay(0.5)
    tr.mark((1, False), 2)
    tr.decay(0.25)  # (0,True): 0.125 stays, (1,False): 0.25 stays
    assert tr.as_dict() == {((0, True), 0): 0.125, ((1, False), 2): 0.25}
    tr.decay(0.5)  # 0.0625 < 0.1 goes
    assert tr.as_dict() == {((1, False), 2): 0.125}
    back = EligibilityTraces.from_state_dict(tr.state_dict())
    assert back.as_dict() == tr.as_dict() and back.kind == "accumulating"
    with pytest.raises(ConfigError):
        EligibilityTraces("dutch")


def test_epsilon_schedules():
    assert EpsilonSchedule.constant(0.2)(0) == EpsilonSchedule.constant(0.2)(10**6) == 0.2
    lin = EpsilonSchedule.linear(1.0, 0.1, 10)
    assert lin(0) == 1.0 and lin(5) == pytest.approx(0.55) and lin(10) == lin(50) == 0.1
    exp = EpsilonSchedule.exponential(0.8, 0.05, 0.5)
    assert exp(0) == 0.8 and exp(2) == 0.2 and exp(4) == 0.05 and exp(10) == 0.05
    assert EpsilonSchedule.from_dict(lin.to_dict()) == lin
    for bad in (
        lambda: EpsilonSchedule.constant(1.5),
        lambda: EpsilonSchedule.linear(1.0, 0.1, 0),
        lambda: EpsilonSchedule.exponential(1.0, 0.1, 0.0),
        lambda: EpsilonSchedule("cosine", 0.1, 0.1),
    ):
        with pytest.raises(ConfigError):
            bad()


def test_cutoff_rule():
    cut = ValueCutoff(0.95)
    assert cut.keeps(0.0, 1.0) and cut.keeps(0.9, 1.0)
    assert not cut.keeps(0.95, 1.0)  # value has reached β·r
    assert not cut.keeps(0.0, -1.0) and not cut.keeps(0.0, 0.0)  # r ≤ 0: removed at once
    assert not cut.keeps(-0.1, 1.0)  # negative values are never updated
    with pytest.raises(ConfigError):
        ValueCutoff(1.5)
