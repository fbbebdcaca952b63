"""A dynamically built Q-table: a state enters when it is first visited.

Each state holds values only for some actions, in two small numpy arrays (action ids,
ascending, and their values); any other action of the state has the initial value. The
TD(λ) agent stores an action when it first takes it (`touch`), so the table holds what was
tried, not every move the mask offered; `ensure` stores every action a mask offers. An
action can be *removed* from a state for good (the value cutoff does this): its value is
dropped and the state remembers the removal, so neither `touch` nor `ensure` brings it
back. States are never dropped, so neither are removals.

Actions are ints in ``range(n_actions)``; masks are bool/int arrays of shape (n_actions,),
true where the environment offers the action. States are any hashable keys; checkpoints
(`state_dict`) need flat tuples of ints/bools (see `grasp_rl.agents.serialize`).

Memory (`nbytes`) is what the table's Python objects occupy, by ``sys.getsizeof``: per
state its key (the tuple and those of its elements that are not CPython's shared objects,
i.e. bools and ints in [-5, 256] are free), the row object, the two arrays (headers and
data) and a non-zero removal bitmask; plus the dict's hash table. It is kept up to date
as rows change, so reading it is O(1). For 15 actions and an 8-element key a state costs
about 0.5 kB, of which 15 × (8 + 1) bytes are values and action ids.
"""

from __future__ import annotations

import sys
from collections.abc import Hashable, Iterator
from typing import Any

import numpy as np
import numpy.typing as npt

from grasp_rl.agents.serialize import decode_keys, encode_keys


class _Row:
    __slots__ = ("actions", "values", "removed")

    def __init__(self, actions: np.ndarray, values: np.ndarray, removed: int = 0) -> None:
        self.actions = actions  # (k,) unsigned ints, ascending
        self.values = values  # (k,) float64
        self.removed = removed  # bit a set: action a removed for good

    def nbytes(self) -> int:
        extra = sys.getsizeof(self.removed) if self.removed else 0  # 0 is shared
        return (
            sys.getsizeof(self) + sys.getsizeof(self.actions) + sys.getsizeof(self.values) + extra
        )


def _shared(item: object) -> bool:
    # CPython keeps one object for each bool and each int in [-5, 256].
    return isinstance(item, bool) or (type(item) is int and -5 <= item <= 256)


def _key_nbytes(key: Hashable) -> int:
    if isinstance(key, tuple):
        return sys.getsizeof(key) + sum(sys.getsizeof(x) for x in key if not _shared(x))
    return 0 if _shared(key) else sys.getsizeof(key)


def _bits(mask: int) -> Iterator[int]:
    while mask:
        low = mask & -mask
        yield low.bit_length() - 1
        mask ^= low


class QTable:
    """Q(s, a) for the visited states and their available, non-removed actions."""

    def __init__(self, n_actions: int, initial_value: float = 0.0) -> None:
        if n_actions < 1:
            raise ValueError(f"n_actions must be >= 1, got {n_actions}")
        self.n_actions = int(n_actions)
        self.initial_value = float(initial_value)
        self._dtype = np.min_scalar_type(self.n_actions - 1)  # uint8 up to 256 actions
        self._rows: dict[Hashable, _Row] = {}
        self._entries = 0
        self._n_removed = 0
        self._row_bytes = 0

    # -- size ---------------------------------------------------------------------------
    @property
    def n_states(self) -> int:
        return len(self._rows)

    @property
    def entries(self) -> int:
        """Number of (state, action) values stored."""
        return self._entries

    @property
    def n_removed(self) -> int:
        """Number of (state, action) pairs removed for good."""
        return self._n_removed

    @property
    def nbytes(self) -> int:
        """Memory of the table in bytes (see the module docstring for what is counted)."""
        return self._row_bytes + sys.getsizeof(self._rows)

    def __len__(self) -> int:
        return len(self._rows)

    def __contains__(self, state: Hashable) -> bool:
        return state in self._rows

    def states(self) -> Iterator[Hashable]:
        """The states in the order they entered the table."""
        return iter(self._rows)

    # -- building -----------------------------------------------------------------------
    def mask(self, mask: npt.ArrayLike) -> np.ndarray:
        """A mask checked and converted to a (n_actions,) bool array."""
        out = np.asarray(mask)
        if out.shape != (self.n_actions,):
            raise ValueError(f"action mask must have shape ({self.n_actions},), got {out.shape}")
        return out.astype(bool, copy=False)

    def ensure(self, state: Hashable, mask: npt.ArrayLike) -> None:
        """Enter `state` with the actions that `mask` offers, or add newly offered ones.

        Removed actions are never added back; stored actions that `mask` does not offer
        now keep their values (they are just not selectable while masked).
        """
        avail = self.mask(mask)
        row = self._rows.get(state)
        if row is None:
            actions = np.flatnonzero(avail).astype(self._dtype)
            row = _Row(actions, np.full(actions.shape, self.initial_value))
            self._rows[state] = row
            self._entries += actions.size
            self._row_bytes += _key_nbytes(state) + row.nbytes()
            return
        new = avail.copy()
        new[row.actions] = False
        for a in _bits(row.removed):
            new[a] = False
        if new.any():
            self._row_bytes -= row.nbytes()
            added = np.flatnonzero(new).astype(self._dtype)
            actions = np.concatenate([row.actions, added])
            values = np.concatenate([row.values, np.full(added.shape, self.initial_value)])
            order = np.argsort(actions, kind="stable")
            row.actions, row.values = actions[order], values[order]
            self._entries += added.size
            self._row_bytes += row.nbytes()

    def enter(self, state: Hashable) -> None:
        """Enter `state` with no values yet (`touch` adds them as actions are taken)."""
        if state not in self._rows:
            row = _Row(np.zeros(0, dtype=self._dtype), np.zeros(0))
            self._rows[state] = row
            self._row_bytes += _key_nbytes(state) + row.nbytes()

    def touch(self, state: Hashable, action: int) -> None:
        """Store (state, action) at the initial value if it is not stored (nor removed);
        the state is entered if need be."""
        self.enter(state)
        row = self._rows[state]
        action = self._check_action(action)
        if row.removed >> action & 1 or self._find(row, action) is not None:
            return
        self._row_bytes -= row.nbytes()
        i = int(np.searchsorted(row.actions, action))
        row.actions = np.insert(row.actions, i, action).astype(self._dtype)
        row.values = np.insert(row.values, i, self.initial_value)
        self._entries += 1
        self._row_bytes += row.nbytes()

    def value_row(self, state: Hashable) -> tuple[np.ndarray, np.ndarray]:
        """((n_actions,) values, (n_actions,) removed flags) of `state`: the stored value, or
        the initial one for an action not stored (and for a state not entered)."""
        values = np.full(self.n_actions, self.initial_value)
        removed = np.zeros(self.n_actions, dtype=bool)
        row = self._rows.get(state)
        if row is not None:
            values[row.actions] = row.values
            for a in _bits(row.removed):
                removed[a] = True
        return values, removed

    def remove(self, state: Hashable, action: int) -> None:
        """Remove `action` from `state` for good (KeyError if the state is unknown)."""
        row = self._rows[state]
        action = self._check_action(action)
        if row.removed >> action & 1:
            return
        self._row_bytes -= row.nbytes()
        i = self._find(row, action)
        if i is not None:
            row.actions = np.delete(row.actions, i)
            row.values = np.delete(row.values, i)
            self._entries -= 1
        row.removed |= 1 << action
        self._n_removed += 1
        self._row_bytes += row.nbytes()

    # -- values -------------------------------------------------------------------------
    def has(self, state: Hashable, action: int) -> bool:
        """True when a value for (state, action) is stored."""
        row = self._rows.get(state)
        return row is not None and self._find(row, action) is not None

    def is_removed(self, state: Hashable, action: int) -> bool:
        row = self._rows.get(state)
        return row is not None and bool(row.removed >> self._check_action(action) & 1)

    def get(self, state: Hashable, action: int) -> float:
        """Q(state, action); KeyError if it is not stored."""
        row = self._rows[state]
        return float(row.values[self._index(row, state, action)])

    def set(self, state: Hashable, action: int, value: float) -> None:
        row = self._rows[state]
        row.values[self._index(row, state, action)] = value

    def add(self, state: Hashable, action: int, delta: float) -> None:
        """Q(state, action) += delta."""
        row = self._rows[state]
        row.values[self._index(row, state, action)] += delta

    def actions(self, state: Hashable) -> np.ndarray:
        """(k,) the actions stored for `state` (a copy)."""
        return self._rows[state].actions.astype(np.int64)

    def values(self, state: Hashable) -> np.ndarray:
        """(k,) their values (a copy), in the order of `actions`."""
        return self._rows[state].values.copy()

    def removed_actions(self, state: Hashable) -> list[int]:
        return list(_bits(self._rows[state].removed))

    def selectable(self, state: Hashable, mask: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """(actions (k,), values (k,)) that can be chosen now: offered by `mask`, not removed.

        Offered actions not stored (or of a state not in the table) have the initial value;
        the table is not changed.
        """
        avail = self.mask(mask)
        values, removed = self.value_row(state)
        actions = np.flatnonzero(avail & ~removed)
        return actions, values[actions]

    def _check_action(self, action: int) -> int:
        a = int(action)
        if not 0 <= a < self.n_actions:
            raise ValueError(f"action {action} is outside range({self.n_actions})")
        return a

    @staticmethod
    def _find(row: _Row, action: int) -> int | None:
        i = int(np.searchsorted(row.actions, action))
        if i < row.actions.size and row.actions[i] == action:
            return i
        return None

    def _index(self, row: _Row, state: Hashable, action: int) -> int:
        i = self._find(row, action)
        if i is None:
            raise KeyError((state, action))
        return i

    # -- checkpoints --------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        """Plain data: scalars and numpy arrays, rows in the order states entered."""
        keys = list(self._rows)
        rows = list(self._rows.values())
        codes, is_bool = encode_keys(keys)
        sizes = np.array([r.actions.size for r in rows], dtype=np.int64)
        removed = [(i, a) for i, r in enumerate(rows) for a in _bits(r.removed)]
        removed_arr = np.array(removed, dtype=np.int64).reshape(-1, 2)  # (m, 2) row, action
        return {
            "n_actions": self.n_actions,
            "initial_value": self.initial_value,
            "keys": codes,
            "key_is_bool": is_bool,
            "offsets": np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64),
            "actions": np.concatenate([r.actions for r in rows] or [np.zeros(0)]).astype(np.int64),
            "values": np.concatenate([r.values for r in rows] or [np.zeros(0)]).astype(np.float64),
            "removed": removed_arr,
        }

    @classmethod
    def from_state_dict(cls, data: dict[str, Any]) -> QTable:
        table = cls(int(data["n_actions"]), float(data["initial_value"]))
        keys = decode_keys(data["keys"], data["key_is_bool"])
        offsets = np.asarray(data["offsets"], dtype=np.int64)
        actions = np.asarray(data["actions"], dtype=np.int64)
        values = np.asarray(data["values"], dtype=np.float64)
        sizes_ok = offsets[-1] == actions.size == values.size if offsets.size else False
        if offsets.shape != (len(keys) + 1,) or not sizes_ok:
            raise ValueError("inconsistent Q-table arrays")
        if actions.size and (actions.min() < 0 or actions.max() >= table.n_actions):
            raise ValueError("Q-table actions outside range(n_actions)")
        removed = np.asarray(data["removed"], dtype=np.int64).reshape(-1, 2)
        masks = [0] * len(keys)
        for i, a in removed.tolist():
            masks[i] |= 1 << a
        for i, key in enumerate(keys):
            lo, hi = offsets[i], offsets[i + 1]
            row = _Row(actions[lo:hi].astype(table._dtype), values[lo:hi].copy(), masks[i])
            table._rows[key] = row
            table._row_bytes += _key_nbytes(key) + row.nbytes()
        table._entries = int(actions.size)
        table._n_removed = int(removed.shape[0])
        if len(table._rows) != len(keys):
            raise ValueError("Q-table checkpoint holds a state twice")
        return table
