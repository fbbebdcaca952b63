"""Grasp files by suffix: ``.h5``/``.hdf5`` (ACRONYM's HDF5 layout) or ``.json``."""

from __future__ import annotations

import os
from pathlib import Path

from grasp_rl.graspset.errors import GraspSetError
from grasp_rl.graspset.export import H5_SUFFIXES, JSON_SUFFIXES
from grasp_rl.graspset.grasp_set import GraspSet
from grasp_rl.graspset.hdf5 import load_h5, save_h5
from grasp_rl.graspset.jsonio import load_json, save_json


def _kind(path: Path) -> str:
    suffix = path.suffix.lower()
    if suffix in H5_SUFFIXES:
        return "h5"
    if suffix in JSON_SUFFIXES:
        return "json"
    raise GraspSetError(f"{path}: unknown grasp file type {suffix!r} (use .h5, .hdf5 or .json)")


def load_grasp_file(path: str | os.PathLike[str]) -> GraspSet:
    """Read a grasp file, HDF5 or JSON by its suffix; GraspSetError says what is wrong."""
    path = Path(path)
    return load_h5(path) if _kind(path) == "h5" else load_json(path)


def save_grasp_file(grasp_set: GraspSet, path: str | os.PathLike[str]) -> Path:
    """Write a grasp file atomically, HDF5 or JSON by its suffix (the mesh is not touched)."""
    path = Path(path)
    return save_h5(grasp_set, path) if _kind(path) == "h5" else save_json(grasp_set, path)
