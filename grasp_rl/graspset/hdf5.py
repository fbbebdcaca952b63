"""Grasp sets as HDF5 files in ACRONYM's layout, readable by the tools that read ACRONYM.

Layout (format version 1; N grasps, M contacts in all, S state entries in all)::

    attrs: format = "grasp_rl.graspset", format_version = 1
    metadata (str): JSON text (a dataset, as attributes are limited to 64 KiB)
    object/file (str), object/scale, object/mass, object/com (3,), object/friction,
        object/torque_scale, object/name (str), object/source (str)
    gripper/type (str)
    grasps/transforms                      (N, 4, 4) palm frame in the object frame
    grasps/qualities/epsilon, volume, reward            (N,) float64
    grasps/qualities/robust_epsilon, p_force_closure    (N,) float64, NaN = not computed
    grasps/qualities/flex/object_in_gripper             (N,) float64, NaN = not verified
    grasps/barrett/spread (N,), joint_positions (N, 8) [attr joint_names], n_contacts (N,)
    grasps/found/episode, trial            (N,) int64, -1 = unknown
    grasps/state/offsets (N+1,), values (S,) int64, present (N,) bool
    grasps/contacts/offsets (N+1,), positions (M, 3), normals (M, 3), forces (M,),
        links (M,) UTF-8 strings; grasp i owns rows offsets[i]:offsets[i+1]
    grasps/verify/lift_ok (N,) int8 (-1 unknown, 0, 1)
    grasps/verify/hold (N, 6) int8 [attr directions] (-1 = not verified)

`object_in_gripper` sits where ACRONYM keeps it (ACRONYM's `load_grasps` reads
`grasps/qualities/flex/object_in_gripper`), though the simulator here is MuJoCo, not FleX.
A plain ACRONYM file (transforms, object, flex quality) loads too: what it lacks is NaN/None.
"""

from __future__ import annotations

import json
import os
import re
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from grasp_rl.core.atomic import atomic_write
from grasp_rl.graspset.errors import GraspSetError
from grasp_rl.graspset.grasp import HOLD_DIRECTIONS, JOINT_NAMES, Contacts, Grasp, rigid_mask
from grasp_rl.graspset.grasp_set import GraspSet

FORMAT = "grasp_rl.graspset"
FORMAT_VERSION = 1
OBJECT_IN_GRIPPER_KEYS = (
    "grasps/qualities/flex/object_in_gripper",
    "grasps/qualities/object_in_gripper",
)


def _offsets(lengths: list[int]) -> np.ndarray:
    return np.concatenate([[0], np.cumsum(lengths, dtype=np.int64)]).astype(np.int64)


def _columns(grasp_set: GraspSet) -> dict[str, np.ndarray]:
    """Per-grasp arrays, keyed by dataset path; checks every transform is rigid."""
    gs = grasp_set.grasps
    transforms = np.array([g.transform for g in gs], dtype=np.float64).reshape(-1, 4, 4)
    bad = np.flatnonzero(~rigid_mask(transforms))
    if bad.size:
        raise ValueError(f"grasp {bad[0]}: transform is not rigid; refusing to save")
    contacts = [g.contacts for g in gs]
    states = [g.state or () for g in gs]

    def floats(name: str) -> np.ndarray:
        return np.array([getattr(g, name) for g in gs], dtype=np.float64)

    def ints(name: str) -> np.ndarray:
        return np.array(
            [-1 if getattr(g, name) is None else getattr(g, name) for g in gs], np.int64
        )

    def stacked(arrays: list[np.ndarray], tail: tuple[int, ...]) -> np.ndarray:
        return np.concatenate([np.zeros((0, *tail)), *arrays]).astype(np.float64)

    return {
        "grasps/transforms": transforms,
        "grasps/qualities/epsilon": floats("epsilon"),
        "grasps/qualities/volume": floats("volume"),
        "grasps/qualities/reward": floats("reward"),
        "grasps/qualities/robust_epsilon": floats("robust_epsilon"),
        "grasps/qualities/p_force_closure": floats("p_force_closure"),
        OBJECT_IN_GRIPPER_KEYS[0]: floats("object_in_gripper"),
        "grasps/barrett/spread": floats("spread"),
        "grasps/barrett/joint_positions": np.array(
            [g.joint_positions for g in gs], np.float64
        ).reshape(-1, 8),
        "grasps/barrett/n_contacts": np.array([len(c) for c in contacts], np.int64),
        "grasps/found/episode": ints("episode"),
        "grasps/found/trial": ints("trial"),
        "grasps/state/offsets": _offsets([len(s) for s in states]),
        "grasps/state/values": np.array([v for s in states for v in s], np.int64),
        "grasps/state/present": np.array([g.state is not None for g in gs], bool),
        "grasps/contacts/offsets": _offsets([len(c) for c in contacts]),
        "grasps/contacts/positions": stacked([c.positions for c in contacts], (3,)),
        "grasps/contacts/normals": stacked([c.normals for c in contacts], (3,)),
        "grasps/contacts/forces": stacked([c.forces for c in contacts], ()),
        "grasps/verify/lift_ok": np.array(
            [-1 if g.lift_ok is None else int(g.lift_ok) for g in gs], np.int8
        ),
        "grasps/verify/hold": np.array(
            [np.full(6, -1) if g.hold is None else g.hold.astype(int) for g in gs], np.int8
        ).reshape(-1, 6),
    }


def _write(f: h5py.File, grasp_set: GraspSet, columns: dict[str, np.ndarray]) -> None:
    f.attrs["format"] = FORMAT
    f.attrs["format_version"] = FORMAT_VERSION
    text = h5py.string_dtype()
    for key, value in (
        ("metadata", json.dumps(grasp_set.metadata, allow_nan=False)),
        ("object/file", grasp_set.file),
        ("object/name", grasp_set.name),
        ("object/source", grasp_set.source),
        ("gripper/type", grasp_set.gripper_type),
    ):
        f.create_dataset(key, data=value, dtype=text)
    for key in ("scale", "mass", "friction", "torque_scale"):
        f.create_dataset(f"object/{key}", data=np.float64(getattr(grasp_set, key)))
    f.create_dataset("object/com", data=grasp_set.com)
    for key, value in columns.items():
        f.create_dataset(key, data=value)
    links = [link for g in grasp_set.grasps for link in g.contacts.links]
    f.create_dataset("grasps/contacts/links", data=np.array(links, dtype=object), dtype=text)
    f["grasps/barrett/joint_positions"].attrs["joint_names"] = list(JOINT_NAMES)
    f["grasps/verify/hold"].attrs["directions"] = list(HOLD_DIRECTIONS)


def save_h5(grasp_set: GraspSet, path: str | os.PathLike[str]) -> Path:
    """Write `grasp_set` to `path` atomically; ValueError if a transform is not rigid."""
    path = Path(path)
    columns = _columns(grasp_set)
    with atomic_write(path, error=GraspSetError) as tmp, h5py.File(tmp, "w") as f:
        _write(f, grasp_set, columns)
    return path


def _dataset(f: h5py.File, key: str) -> h5py.Dataset | None:
    obj = f.get(key)
    if obj is not None and not isinstance(obj, h5py.Dataset):
        raise GraspSetError(f"'{key}' is a group, expected a dataset")
    return obj


def _numbers(f: h5py.File, key: str, shape: tuple[int, ...], dtype: Any, fill: Any) -> np.ndarray:
    ds = _dataset(f, key)
    if ds is None:
        return np.full(shape, fill, dtype=dtype)
    if ds.shape != shape:
        raise GraspSetError(f"'{key}' has shape {ds.shape}, expected {shape}")
    if not (np.issubdtype(ds.dtype, np.number) or np.issubdtype(ds.dtype, np.bool_)):
        raise GraspSetError(f"'{key}' holds {ds.dtype}, expected numbers")
    return np.asarray(ds[()]).astype(dtype, copy=False)


def _text(f: h5py.File, key: str, default: str) -> str:
    ds = _dataset(f, key)
    if ds is None:
        return default
    try:
        value = ds.asstr()[()]
    except (TypeError, ValueError) as error:
        raise GraspSetError(f"'{key}' is not a string") from error
    if not isinstance(value, str):
        raise GraspSetError(f"'{key}' holds an array, expected one string")
    return value


def _ragged(f: h5py.File, group: str, n: int) -> np.ndarray:
    offsets = _numbers(f, f"{group}/offsets", (n + 1,), np.int64, 0)
    if offsets[0] != 0 or np.any(np.diff(offsets) < 0):
        raise GraspSetError(f"'{group}/offsets' must start at 0 and never decrease")
    return offsets


def _names(ds: h5py.Dataset, attr: str, expected: tuple[str, ...]) -> None:
    names = ds.attrs.get(attr)
    if names is not None and tuple(str(v) for v in np.atleast_1d(names)) != expected:
        raise GraspSetError(f"'{ds.name}' is in the order {list(names)}, expected {expected}")


def _read(f: h5py.File, path: Path) -> GraspSet:
    fmt = f.attrs.get("format")
    if fmt is not None and fmt != FORMAT:
        raise GraspSetError(f"format {fmt!r} is not a grasp set ({FORMAT!r})")
    version = int(f.attrs.get("format_version", 0))
    if version > FORMAT_VERSION:
        raise GraspSetError(f"format version {version} is newer than this program reads")
    ds = _dataset(f, "grasps/transforms")
    if ds is None:
        raise GraspSetError(
            f"not a grasp file: no dataset 'grasps/transforms' (top level holds {sorted(f)})"
        )
    if ds.ndim != 3 or ds.shape[1:] != (4, 4):
        raise GraspSetError(f"'grasps/transforms' has shape {ds.shape}, expected (N, 4, 4)")
    n = ds.shape[0]
    transforms = _numbers(f, "grasps/transforms", (n, 4, 4), np.float64, np.nan)

    def floats(key: str, tail: tuple[int, ...] = ()) -> np.ndarray:
        return _numbers(f, key, (n, *tail), np.float64, np.nan)

    def ints(key: str, tail: tuple[int, ...] = ()) -> np.ndarray:
        return _numbers(f, key, (n, *tail), np.int64, -1)

    oig_key = next((k for k in OBJECT_IN_GRIPPER_KEYS if k in f), OBJECT_IN_GRIPPER_KEYS[0])
    object_in_gripper = floats(oig_key)
    epsilon, volume = floats("grasps/qualities/epsilon"), floats("grasps/qualities/volume")
    reward, spread = floats("grasps/qualities/reward"), floats("grasps/barrett/spread")
    robust_epsilon = floats("grasps/qualities/robust_epsilon")
    p_force_closure = floats("grasps/qualities/p_force_closure")
    joints = floats("grasps/barrett/joint_positions", (8,))
    if "grasps/barrett/joint_positions" in f:
        _names(f["grasps/barrett/joint_positions"], "joint_names", JOINT_NAMES)
    episode, trial = ints("grasps/found/episode"), ints("grasps/found/trial")
    lift_ok, hold = ints("grasps/verify/lift_ok"), ints("grasps/verify/hold", (6,))
    if "grasps/verify/hold" in f:
        _names(f["grasps/verify/hold"], "directions", HOLD_DIRECTIONS)
    if np.any((lift_ok < -1) | (lift_ok > 1)) or np.any((hold < -1) | (hold > 1)):
        raise GraspSetError("'grasps/verify' values must be -1 (unknown), 0 or 1")
    s_off = _ragged(f, "grasps/state", n)
    s_values = _numbers(f, "grasps/state/values", (int(s_off[-1]),), np.int64, 0)
    s_present = _numbers(f, "grasps/state/present", (n,), bool, False)
    c_off = _ragged(f, "grasps/contacts", n)
    m = int(c_off[-1])
    n_contacts = ints("grasps/barrett/n_contacts")
    if "grasps/barrett/n_contacts" in f and not np.array_equal(n_contacts, np.diff(c_off)):
        raise GraspSetError("'grasps/barrett/n_contacts' disagrees with 'grasps/contacts/offsets'")
    positions = _numbers(f, "grasps/contacts/positions", (m, 3), np.float64, 0.0)
    normals = _numbers(f, "grasps/contacts/normals", (m, 3), np.float64, 0.0)
    forces = _numbers(f, "grasps/contacts/forces", (m,), np.float64, 0.0)
    links_ds = _dataset(f, "grasps/contacts/links")
    links = [] if links_ds is None or m == 0 else list(links_ds.asstr()[()])
    if len(links) != m:
        raise GraspSetError(f"'grasps/contacts/links' has {len(links)} entries, expected {m}")

    grasps = []
    for i in range(n):
        c, s = slice(c_off[i], c_off[i + 1]), slice(s_off[i], s_off[i + 1])
        if not s_present[i] and s.stop > s.start:
            raise GraspSetError(f"grasp {i}: state values recorded for a grasp without a state")
        if 0 < np.sum(hold[i] < 0) < 6:
            raise GraspSetError(f"grasp {i}: hold results are partly missing")
        try:
            grasps.append(
                Grasp(
                    transform=transforms[i],
                    spread=spread[i],
                    joint_positions=joints[i],
                    contacts=Contacts(positions[c], normals[c], forces[c], tuple(links[c])),
                    epsilon=epsilon[i],
                    volume=volume[i],
                    reward=reward[i],
                    episode=None if episode[i] < 0 else episode[i],
                    trial=None if trial[i] < 0 else trial[i],
                    state=tuple(s_values[s].tolist()) if s_present[i] else None,
                    lift_ok=None if lift_ok[i] < 0 else bool(lift_ok[i]),
                    object_in_gripper=object_in_gripper[i],
                    hold=None if hold[i, 0] < 0 else hold[i].astype(bool),
                    robust_epsilon=robust_epsilon[i],
                    p_force_closure=p_force_closure[i],
                )
            )
        except ValueError as error:
            raise GraspSetError(f"grasp {i}: {error}") from error

    try:
        metadata = json.loads(_text(f, "metadata", "{}"))
    except ValueError as error:
        raise GraspSetError(f"'metadata' is not JSON: {error}") from error
    if not isinstance(metadata, dict):
        raise GraspSetError("'metadata' is not a JSON object")
    file = _text(f, "object/file", "")
    try:
        return GraspSet(
            name=_text(f, "object/name", Path(file).stem or path.stem),
            file=file,
            scale=_numbers(f, "object/scale", (), np.float64, 1.0)[()],
            mass=_numbers(f, "object/mass", (), np.float64, np.nan)[()],
            com=_numbers(f, "object/com", (3,), np.float64, np.nan),
            friction=_numbers(f, "object/friction", (), np.float64, np.nan)[()],
            torque_scale=_numbers(f, "object/torque_scale", (), np.float64, np.nan)[()],
            source=_text(f, "object/source", ""),
            gripper_type=_text(f, "gripper/type", ""),
            metadata=metadata,
            grasps=grasps,
            path=path,
        )
    except ValueError as error:
        raise GraspSetError(f"object: {error}") from error


def load_h5(path: str | os.PathLike[str]) -> GraspSet:
    """Read a grasp file (this project's or ACRONYM's); GraspSetError says what is wrong."""
    path = Path(path)
    if not path.exists():
        raise GraspSetError(f"{path}: no such grasp file")
    if not path.is_file():
        raise GraspSetError(f"{path}: not a file")
    if not h5py.is_hdf5(path):
        raise GraspSetError(f"{path}: not an HDF5 file (corrupt, or another format)")
    try:
        with h5py.File(path, "r") as f:
            return _read(f, path)
    except GraspSetError as error:
        raise GraspSetError(f"{path}: {error}") from error
    except OSError as error:
        raise GraspSetError(f"{path}: {_damage(str(error))}") from None


def _damage(message: str) -> str:
    """What an HDF5 library error says about the file, in plain words."""
    sizes = re.search(r"eof = (\d+).*stored_eof = (\d+)", message)
    if sizes:
        return (
            f"the file is truncated ({sizes[1]} of its {sizes[2]} bytes are there); restore it "
            "from a copy or write it again"
        )
    return f"the HDF5 file is damaged ({message.splitlines()[0]}); restore it from a copy"
