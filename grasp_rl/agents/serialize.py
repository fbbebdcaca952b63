"""Q-table states in checkpoints: state keys and (state, action) pairs as integer arrays.

The tree of a whole checkpoint is written by `grasp_rl.core.checkpoint`.

States are hashable keys. For a checkpoint they must be flat tuples of ints and bools of
one length per table (what a discretised environment state is); `encode_keys` stores them
as an (n, length) int64 array plus a per-column flag that restores bools as bools.
"""

from __future__ import annotations

from collections.abc import Hashable, Sequence
from typing import Any

import numpy as np


def encode_keys(keys: Sequence[Hashable]) -> tuple[np.ndarray, np.ndarray]:
    """Keys → (codes (n, length) int64, is_bool (length,) bool)."""
    if not keys:
        return np.zeros((0, 0), dtype=np.int64), np.zeros(0, dtype=bool)
    length = None
    for key in keys:
        if not isinstance(key, tuple):
            raise ValueError(f"checkpoints need states that are tuples of ints/bools, got {key!r}")
        if length is None:
            length = len(key)
        elif len(key) != length:
            raise ValueError(f"states of one table must have one length: {key!r} is not {length}")
        for item in key:
            if not isinstance(item, int | bool | np.integer | np.bool_):
                raise ValueError(f"state {key!r} holds {item!r}, not an int or bool")
    codes = np.array(keys, dtype=np.int64).reshape(len(keys), length)  # (n, length)
    is_bool = np.array(
        [all(isinstance(key[j], bool | np.bool_) for key in keys) for j in range(length)],
        dtype=bool,
    )
    return codes, is_bool


def decode_keys(codes: np.ndarray, is_bool: np.ndarray) -> list[tuple]:
    """Inverse of `encode_keys`."""
    codes = np.asarray(codes, dtype=np.int64)
    flags = [bool(f) for f in np.asarray(is_bool, dtype=bool)]
    rows = codes.tolist()
    if not any(flags):
        return [tuple(row) for row in rows]
    return [tuple(bool(v) if f else v for v, f in zip(row, flags, strict=True)) for row in rows]


def encode_pairs(pairs: dict[tuple[Hashable, int], float]) -> dict[str, np.ndarray]:
    """{(state, action): value} → arrays (states, their bool flags, actions, values)."""
    states, is_bool = encode_keys([s for s, _ in pairs])
    return {
        "states": states,
        "state_is_bool": is_bool,
        "actions": np.array([a for _, a in pairs], dtype=np.int64),
        "values": np.array(list(pairs.values()), dtype=np.float64),
    }


def decode_pairs(data: dict[str, Any]) -> dict[tuple[Hashable, int], float]:
    """Inverse of `encode_pairs`."""
    states = decode_keys(data["states"], data["state_is_bool"])
    actions = np.asarray(data["actions"], dtype=np.int64).tolist()
    values = np.asarray(data["values"], dtype=np.float64).tolist()
    if not len(states) == len(actions) == len(values):
        raise ValueError("inconsistent (state, action) arrays")
    return {(s, a): v for s, a, v in zip(states, actions, values, strict=True)}
