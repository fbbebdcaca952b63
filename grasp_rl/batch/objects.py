"""What OBJECTS name: built-in objects, mesh files and folders of mesh files.

Each object gets a `key`, the name its files carry in the dataset (``<key>-s<seed>.h5``), so
the same command always maps an object to the same files: that is what lets a rerun skip
finished work.
"""

from __future__ import annotations

import os
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from grasp_rl.batch.errors import BatchError
from grasp_rl.objects import builtin_names
from grasp_rl.objects.mesh_io import MESH_SUFFIXES

_UNSAFE = re.compile(r"[^A-Za-z0-9_.-]+")


@dataclass(frozen=True)
class ObjectSource:
    """One object of a batch."""

    key: str
    """File-name-safe name: the built-in name, or the mesh file's stem."""
    source: str
    """The built-in name, or the absolute path of the mesh file."""

    @property
    def is_builtin(self) -> bool:
        return self.source in builtin_names()

    @property
    def mesh_path(self) -> Path | None:
        """The mesh file (None for a built-in)."""
        return None if self.is_builtin else Path(self.source)


def _safe_key(stem: str) -> str:
    return _UNSAFE.sub("_", stem).strip("._") or "object"


def _meshes_in(folder: Path) -> list[Path]:
    found = sorted(p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in MESH_SUFFIXES)
    if not found:
        raise BatchError(
            f"folder {folder} holds no mesh files ({', '.join(MESH_SUFFIXES)}); "
            "give built-in names, mesh files or folders of meshes"
        )
    return found


def expand_objects(items: Sequence[str | os.PathLike[str]]) -> list[ObjectSource]:
    """The objects that `items` name, in order: a built-in name stays itself, a mesh file is
    one object, a folder contributes each mesh file directly inside it (sorted by name).

    Only names and paths are checked here; a file that exists but is not a usable mesh is
    loaded, and fails, in its own task. Raises BatchError for an unknown name, a missing path,
    a file that is not a mesh type, a folder without meshes, and two objects with one key
    (rename one of the files).
    """
    if not items:
        raise BatchError("no objects given; name built-in objects, mesh files or folders")
    builtins = builtin_names()
    objects: list[ObjectSource] = []
    for item in items:
        text = os.fspath(item)
        if isinstance(item, str) and text in builtins:
            objects.append(ObjectSource(text, text))
            continue
        path = Path(text).expanduser()
        if path.is_dir():
            files = _meshes_in(path)
        elif path.is_file():
            if path.suffix.lower() not in MESH_SUFFIXES:
                raise BatchError(
                    f"{path} is not a mesh file ({', '.join(MESH_SUFFIXES)}) or a folder"
                )
            files = [path]
        elif not path.suffix and os.sep not in text and "/" not in text:
            raise BatchError(f"unknown object {text!r}; built-ins: {', '.join(builtins)}")
        else:
            raise BatchError(f"{path} does not exist")
        objects.extend(ObjectSource(_safe_key(f.stem), str(f.resolve())) for f in files)
    seen: dict[str, ObjectSource] = {}
    for obj in objects:
        other = seen.setdefault(obj.key, obj)
        if other is not obj:
            if other.source == obj.source:
                raise BatchError(f"object {obj.source} is given twice")
            raise BatchError(
                f"two objects would share the name {obj.key!r} in the dataset "
                f"({other.source} and {obj.source}); rename one of them"
            )
    return objects
