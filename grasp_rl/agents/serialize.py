"""Plain-data checkpoints: state keys as integer arrays, trees of dicts as `.npz` + JSON.

Nothing here can run code on load: arrays are read with ``allow_pickle=False`` and
everything else is JSON.

States are hashable keys. For a checkpoint they must be flat tuples of ints and bools of
one length per table (what a discretised environment state is); `encode_keys` stores them
as an (n, length) int64 array plus a per-column flag that restores bools as bools.
"""

from __future__ import annotations

import json
from collections.abc import Hashable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

_ARRAY_TAG = "__array__"
_META = "__meta__"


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


def _child(prefix: str, name: str) -> str:
    return f"{prefix}/{name}" if prefix else name


def _split(tree: Any, prefix: str, arrays: dict[str, np.ndarray]) -> Any:
    if isinstance(tree, np.ndarray):
        if tree.dtype.hasobject:
            raise ValueError(f"{prefix}: object arrays cannot be stored without pickle")
        arrays[prefix] = tree
        return {_ARRAY_TAG: prefix}
    if isinstance(tree, dict):
        for key in tree:
            if not isinstance(key, str) or "/" in key or key in (_ARRAY_TAG, _META):
                raise ValueError(f"{prefix}: {key!r} is not a usable key (a str, no '/')")
        return {k: _split(v, _child(prefix, k), arrays) for k, v in tree.items()}
    if isinstance(tree, list | tuple):
        return [_split(v, _child(prefix, str(i)), arrays) for i, v in enumerate(tree)]
    if isinstance(tree, np.generic):
        return tree.item()
    if tree is None or isinstance(tree, bool | int | float | str):
        return tree
    raise ValueError(f"{prefix}: cannot store {type(tree).__name__} in a checkpoint")


def _join(tree: Any, arrays: Any) -> Any:
    if isinstance(tree, dict):
        if set(tree) == {_ARRAY_TAG}:
            return arrays[tree[_ARRAY_TAG]]
        return {k: _join(v, arrays) for k, v in tree.items()}
    if isinstance(tree, list):
        return [_join(v, arrays) for v in tree]
    return tree


def save_state(path: str | Path, tree: dict[str, Any]) -> None:
    """Write a tree of dicts/lists/scalars/arrays (e.g. a `state_dict()`) to one `.npz`.

    Arrays become npz members named by their path in the tree; the rest is JSON (Python's
    json writes floats and arbitrary-size ints exactly), stored as the string member
    ``__meta__``. Tuples come back as lists.
    """
    if not isinstance(tree, dict):
        raise ValueError(f"a checkpoint is a dict at the top, got {type(tree).__name__}")
    arrays: dict[str, np.ndarray] = {}
    skeleton = _split(tree, "", arrays)
    meta = np.array(json.dumps(skeleton, allow_nan=True))
    with open(path, "wb") as f:  # a file object: np.savez would append ".npz" to a name
        np.savez(f, **{_META: meta}, **arrays)


def load_state(path: str | Path) -> dict[str, Any]:
    """Read a tree written by `save_state`."""
    with np.load(path, allow_pickle=False) as data:
        arrays = {name: data[name] for name in data.files if name != _META}
        skeleton = json.loads(str(data[_META]))
    return _join(skeleton, arrays)
