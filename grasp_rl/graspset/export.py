"""Export a grasp set with its object mesh beside it, so that the grasp file stands alone."""

from __future__ import annotations

import dataclasses
import os
import shutil
from pathlib import Path

import trimesh

from grasp_rl.core.atomic import atomic_write
from grasp_rl.graspset.errors import GraspSetError
from grasp_rl.graspset.grasp_set import GraspSet
from grasp_rl.graspset.hdf5 import save_h5
from grasp_rl.graspset.jsonio import save_json

H5_SUFFIXES = (".h5", ".hdf5")
JSON_SUFFIXES = (".json",)
OBJ_DIGITS = 17
"""Decimals of OBJ vertex coordinates: enough to give back the float64 object-frame mesh
(grasp closing is sensitive to 1e-13 m, so re-simulation needs the very same vertices)."""


def _write_mesh(mesh: trimesh.Trimesh | str | os.PathLike[str], stem: Path) -> Path:
    if isinstance(mesh, trimesh.Trimesh):
        dest = stem.parent / f"{stem.name}.obj"
        text = trimesh.exchange.obj.export_obj(
            mesh,
            include_normals=False,
            include_color=False,
            include_texture=False,
            digits=OBJ_DIGITS,
        )
        with atomic_write(dest, error=GraspSetError) as tmp:
            tmp.write_text(text, encoding="utf-8")
        return dest
    source = Path(mesh)
    if not source.is_file():
        raise GraspSetError(f"mesh file {source} does not exist")
    dest = stem.parent / f"{stem.name}{source.suffix.lower()}"
    if dest.exists() and os.path.samefile(source, dest):
        return dest
    with atomic_write(dest, error=GraspSetError) as tmp:
        shutil.copyfile(source, tmp)
    return dest


def export_grasp_set(
    grasp_set: GraspSet,
    out_path: str | os.PathLike[str],
    mesh: trimesh.Trimesh | str | os.PathLike[str],
) -> GraspSet:
    """Write `grasp_set` to `out_path` (.h5/.hdf5 or .json) and its object mesh beside it.

    mesh: the object mesh (written as ``<stem>.obj``) or a mesh file (copied as
        ``<stem><suffix>``); scaled by `grasp_set.scale` it must be the object-frame mesh the
        grasp transforms refer to (for a `GraspObject`, its `mesh` with scale 1).
    Returns the set as written: `file` is the mesh's name relative to the grasp file, and
    `path` is `out_path`.
    """
    out_path = Path(out_path)
    suffix = out_path.suffix.lower()
    if suffix not in H5_SUFFIXES + JSON_SUFFIXES:
        raise GraspSetError(
            f"{out_path}: unknown grasp file type {suffix!r} (use .h5, .hdf5 or .json)"
        )
    if not out_path.parent.is_dir():
        raise GraspSetError(f"{out_path}: folder {out_path.parent} does not exist")
    mesh_file = _write_mesh(mesh, out_path.parent / out_path.stem)
    written = dataclasses.replace(grasp_set, file=mesh_file.name, path=out_path)
    if suffix in H5_SUFFIXES:
        save_h5(written, out_path)
    else:
        save_json(written, out_path)
    return written
