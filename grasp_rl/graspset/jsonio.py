"""Grasp sets as JSON: one record per grasp, plus ACRONYM's JSON keys for ACRONYM's tools.

Layout (format version 1)::

    {"format": "grasp_rl.graspset", "format_version": 1,
     "object": FILE, "object_scale": SCALE,                  # ACRONYM's keys
     "transforms": [N x 4 x 4], "quality_flex_object_in_gripper": [N],   # ACRONYM's keys
     "object_info": {"name", "file", "scale", "mass", "com", "friction", "torque_scale",
                     "source"},
     "gripper": {"type", "joint_names", "hold_directions"},
     "metadata": {...},
     "grasps": [{"transform", "spread", "joint_positions", "contacts": {"positions",
                 "normals", "forces", "links"}, "epsilon", "volume", "reward", "episode",
                 "trial", "state", "lift_ok", "object_in_gripper", "hold", "robust_epsilon",
                 "p_force_closure"}, ...]}

The records are what `load_json` reads; the ACRONYM keys are copies and must agree with them.
Floats are written with `repr` precision, so a round trip is exact. JSON has no NaN: a NaN
float is written as null, and null in a float field reads back as NaN; in the fields that
may be None (episode, trial, state, lift_ok, hold) null means None.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from grasp_rl.core.atomic import atomic_write
from grasp_rl.graspset.errors import GraspSetError
from grasp_rl.graspset.grasp import HOLD_DIRECTIONS, JOINT_NAMES, Contacts, Grasp, rigid_mask
from grasp_rl.graspset.grasp_set import GraspSet
from grasp_rl.graspset.hdf5 import FORMAT, FORMAT_VERSION


def _out(value: Any) -> Any:
    """Plain JSON value of a float or an array: NaN becomes None."""
    if isinstance(value, np.ndarray):
        nan = np.isnan(value)
        if nan.any():
            value = np.where(nan, None, value.astype(object))
        return value.tolist()
    if isinstance(value, float) and math.isnan(value):
        return None
    return value


def _in(value: Any, key: str) -> float:
    """Inverse of `_out` for a float field: None becomes NaN."""
    if value is None:
        return math.nan
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise GraspSetError(f"'{key}' holds {value!r}, expected a number")
    return float(value)


def _in_array(value: Any, key: str) -> np.ndarray:
    """Inverse of `_out` for an array field: nested lists of numbers, None becomes NaN."""
    try:
        out = np.array(value, dtype=np.float64)  # numpy reads None as NaN
    except (TypeError, ValueError) as error:
        raise GraspSetError(f"'{key}' is not an array of numbers") from error
    if not isinstance(value, list):
        raise GraspSetError(f"'{key}' is not a list")
    return out


def _record(g: Grasp) -> dict[str, Any]:
    c = g.contacts
    return {
        "transform": _out(g.transform),
        "spread": _out(g.spread),
        "joint_positions": _out(g.joint_positions),
        "contacts": {
            "positions": _out(c.positions),
            "normals": _out(c.normals),
            "forces": _out(c.forces),
            "links": list(c.links),
        },
        "epsilon": _out(g.epsilon),
        "volume": _out(g.volume),
        "reward": _out(g.reward),
        "episode": g.episode,
        "trial": g.trial,
        "state": None if g.state is None else list(g.state),
        "lift_ok": g.lift_ok,
        "object_in_gripper": _out(g.object_in_gripper),
        "hold": None if g.hold is None else g.hold.tolist(),
        "robust_epsilon": _out(g.robust_epsilon),
        "p_force_closure": _out(g.p_force_closure),
    }


def _acronym_keys(gs: GraspSet) -> dict[str, Any]:
    """The keys ACRONYM's `load_grasps` and `load_mesh` read from a JSON grasp file."""
    transforms = np.array([g.transform for g in gs], dtype=float).reshape(-1, 4, 4)
    bad = np.flatnonzero(~rigid_mask(transforms))
    if bad.size:
        raise ValueError(f"grasp {bad[0]}: transform is not rigid; refusing to save")
    return {
        "object": gs.file,
        "object_scale": _out(gs.scale),
        "transforms": _out(transforms),
        "quality_flex_object_in_gripper": _out(np.array([g.object_in_gripper for g in gs])),
    }


def _document(gs: GraspSet) -> dict[str, Any]:
    return {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        **_acronym_keys(gs),
        "object_info": {
            "name": gs.name,
            "file": gs.file,
            "scale": _out(gs.scale),
            "mass": _out(gs.mass),
            "com": _out(gs.com),
            "friction": _out(gs.friction),
            "torque_scale": _out(gs.torque_scale),
            "source": gs.source,
        },
        "gripper": {
            "type": gs.gripper_type,
            "joint_names": list(JOINT_NAMES),
            "hold_directions": list(HOLD_DIRECTIONS),
        },
        "metadata": gs.metadata,
        "grasps": [_record(g) for g in gs],
    }


def save_json(
    grasp_set: GraspSet, path: str | os.PathLike[str], *, indent: int | None = None
) -> Path:
    """Write `grasp_set` to `path` atomically; ValueError if a transform is not rigid."""
    path = Path(path)
    document = _document(grasp_set)
    with atomic_write(path, error=GraspSetError) as tmp, open(tmp, "w", encoding="utf-8") as handle:
        # dumps, not dump: only the one-shot encoder runs in C (about 10x faster).
        handle.write(json.dumps(document, allow_nan=False, indent=indent) + "\n")
    return path


def _grasp(r: Any) -> Grasp:
    if not isinstance(r, dict):
        raise GraspSetError("is not a JSON object")
    c = r.get("contacts") or {}
    try:
        return Grasp(
            transform=_in_array(r["transform"], "transform"),
            spread=_in(r["spread"], "spread"),
            joint_positions=_in_array(r["joint_positions"], "joint_positions"),
            contacts=Contacts(
                positions=_in_array(c.get("positions", []), "positions"),
                normals=_in_array(c.get("normals", []), "normals"),
                forces=_in_array(c.get("forces", []), "forces"),
                links=tuple(c.get("links", [])),
            ),
            epsilon=_in(r.get("epsilon"), "epsilon"),
            volume=_in(r.get("volume"), "volume"),
            reward=_in(r.get("reward"), "reward"),
            episode=r.get("episode"),
            trial=r.get("trial"),
            state=r.get("state"),
            lift_ok=r.get("lift_ok"),
            object_in_gripper=_in(r.get("object_in_gripper"), "object_in_gripper"),
            hold=r.get("hold"),
            robust_epsilon=_in(r.get("robust_epsilon"), "robust_epsilon"),
            p_force_closure=_in(r.get("p_force_closure"), "p_force_closure"),
        )
    except KeyError as error:
        raise GraspSetError(f"has no {error.args[0]!r}") from error
    except (TypeError, ValueError) as error:
        raise GraspSetError(str(error)) from error


def _read(doc: Any, path: Path) -> GraspSet:
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise GraspSetError(f'not a grasp set: no "format": {FORMAT!r}')
    if not isinstance(doc.get("format_version"), int) or doc["format_version"] > FORMAT_VERSION:
        raise GraspSetError(f"format version {doc.get('format_version')!r} is not readable here")
    records = doc.get("grasps")
    if not isinstance(records, list):
        raise GraspSetError("'grasps' is not a list")
    grasps = []
    for i, record in enumerate(records):
        try:
            grasps.append(_grasp(record))
        except GraspSetError as error:
            raise GraspSetError(f"grasp {i}: {error}") from error
    gripper, info = doc.get("gripper", {}), doc.get("object_info", {})
    if not isinstance(gripper, dict) or not isinstance(info, dict):
        raise GraspSetError("'gripper' and 'object_info' must be JSON objects")
    for key, expected in (("joint_names", JOINT_NAMES), ("hold_directions", HOLD_DIRECTIONS)):
        if tuple(gripper.get(key, expected)) != expected:
            raise GraspSetError(f"gripper {key} {gripper[key]} differ from {list(expected)}")
    try:
        gs = GraspSet(
            name=info.get("name", path.stem),
            file=info.get("file", doc.get("object", "")),
            scale=_in(info.get("scale", doc.get("object_scale", 1.0)), "scale"),
            mass=_in(info.get("mass"), "mass"),
            com=_in_array(info.get("com", [None] * 3), "com"),
            friction=_in(info.get("friction"), "friction"),
            torque_scale=_in(info.get("torque_scale"), "torque_scale"),
            source=info.get("source", ""),
            gripper_type=gripper.get("type", ""),
            metadata=doc.get("metadata", {}),
            grasps=grasps,
            path=path,
        )
    except (TypeError, ValueError) as error:
        raise GraspSetError(f"object: {error}") from error
    for key, value in _acronym_keys(gs).items():
        if key in doc and doc[key] != value:
            raise GraspSetError(f"'{key}' disagrees with the grasp records")
    return gs


def load_json(path: str | os.PathLike[str]) -> GraspSet:
    """Read a grasp set written by `save_json`; GraspSetError says what is wrong."""
    path = Path(path)
    if not path.is_file():
        raise GraspSetError(
            f"{path}: no such grasp file" if not path.exists() else f"{path}: not a file"
        )
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError:
        raise GraspSetError(f"{path}: not a JSON file (not UTF-8 text)") from None
    except json.JSONDecodeError as error:
        raise GraspSetError(
            f"{path}: not valid JSON, the file is truncated or damaged ({error.msg} at line "
            f"{error.lineno}, column {error.colno}); restore it from a copy or write it again"
        ) from None
    except RecursionError:
        raise GraspSetError(f"{path}: not a grasp file (JSON nested too deeply)") from None
    try:
        return _read(doc, path)
    except GraspSetError as error:
        raise GraspSetError(f"{path}: {error}") from error
