"""Checkpoints as plain data: a tree of dicts, lists, scalars and arrays in one `.npz`.

Nothing here can run code on load: arrays are read with ``allow_pickle=False`` and everything
else is JSON. `write_checkpoint` / `read_checkpoint` add the run checkpoint's envelope (format
tag, method, version) and atomic writing; `rng_state` / `restore_rng` carry a numpy generator
through a checkpoint.
"""

from __future__ import annotations

import json
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from grasp_rl.core.atomic import atomic_write
from grasp_rl.core.errors import RunDirError

CHECKPOINT_FORMAT = "grasp_rl.checkpoint"
"""The ``format`` tag of every run checkpoint."""

_ARRAY_TAG = "__array__"
_META = "__meta__"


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
    """Read a tree written by `save_state`; ValueError when the file is not one (another
    kind of .npy/.npz file included)."""
    with open(path, "rb") as f:  # closed whatever np.load makes of the bytes
        data = np.load(f, allow_pickle=False)
        if not isinstance(data, np.lib.npyio.NpzFile):
            raise ValueError(f"{path} holds one array, not a checkpoint")
        with data:
            arrays = {name: data[name] for name in data.files if name != _META}
            skeleton = json.loads(str(data[_META]))
    return _join(skeleton, arrays)


def write_checkpoint(path: Path, method: str, version: int, state: dict[str, Any]) -> None:
    """Write a run checkpoint of `method` (its own `version` of `state`) atomically."""
    tree = {"format": CHECKPOINT_FORMAT, "method": method, "version": version, **state}
    with atomic_write(path) as tmp:
        save_state(tmp, tree)


def read_checkpoint(path: Path, method: str) -> dict[str, Any]:
    """The state `write_checkpoint` wrote for `method`; a RunDirError (one readable line) when
    the file is unreadable, corrupt, foreign or of another method."""
    try:
        state = load_state(path)
    except (OSError, ValueError, KeyError, TypeError, EOFError, RecursionError, zipfile.BadZipFile):
        raise RunDirError(
            f"{path} is not a readable grasp_rl checkpoint (damaged or not one); "
            "start a new run, or restore the file from a copy"
        ) from None
    if not isinstance(state, dict) or state.get("format") != CHECKPOINT_FORMAT:
        raise RunDirError(f"{path} is not a grasp_rl checkpoint")
    if state.get("method", "td-lambda") != method:
        raise RunDirError(f"{path} is a checkpoint of {state.get('method')!r}, not of {method!r}")
    return state


def rng_state(rng: np.random.Generator) -> dict[str, Any]:
    """The state of a PCG64 generator as plain data (for a checkpoint)."""
    return rng.bit_generator.state


def restore_rng(state: dict[str, Any]) -> np.random.Generator:
    """A generator continuing exactly where the one `rng_state` saved stood."""
    bit_generator = np.random.PCG64()
    bit_generator.state = state
    return np.random.Generator(bit_generator)
