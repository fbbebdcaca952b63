"""The grasp set: the grasps a search found on one object, with that object and the gripper.

A `GraspSet` is a list of immutable `Grasp`s plus the object information ACRONYM records
(mesh file, scale, mass, centre of mass) and what the GWS needs (friction, torque scale).
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import trimesh

from grasp_rl.graspset.errors import GraspSetError
from grasp_rl.graspset.grasp import Grasp, as_array, as_float

if TYPE_CHECKING:
    from grasp_rl.objects.model import GraspObject

GRIPPER_TYPE = "barrett_bh8_like"
"""The gripper this project's grasps are for (ACRONYM's `gripper/type`)."""


def _plain(metadata: Any) -> dict[str, Any]:
    # Normalise to what JSON holds (tuples become lists, numpy scalars Python numbers), so that
    # the metadata a set carries is exactly what a saved file gives back.
    def default(value: Any) -> Any:
        if isinstance(value, np.ndarray | np.generic):
            return value.tolist()
        raise TypeError(f"{type(value).__name__} is not a plain value")

    if not isinstance(metadata, dict):
        raise ValueError(f"metadata must be a dict, got {type(metadata).__name__}")
    try:
        return json.loads(json.dumps(metadata, allow_nan=False, default=default))
    except (TypeError, ValueError) as error:
        raise ValueError(f"metadata must hold plain, finite JSON values: {error}") from error


@dataclass(kw_only=True, eq=False)
class GraspSet:
    """The grasps found on one object, with the object and gripper they are for.

    `file` and `scale` follow ACRONYM: the mesh at `file` (relative to the grasp file, once
    exported) scaled by `scale` is the object in the object frame the transforms refer to.
    """

    name: str
    """Object name."""
    file: str = ""
    """Mesh file of the object; relative paths are relative to the grasp file's folder."""
    scale: float = 1.0
    """Factor that turns the mesh at `file` into the object-frame mesh."""
    mass: float = math.nan
    """Kilograms."""
    com: np.ndarray = field(default_factory=lambda: np.full(3, math.nan))
    """(3,) centre of mass in the object frame."""
    friction: float = math.nan
    """Coulomb friction coefficient used for the GWS."""
    torque_scale: float = math.nan
    """rho of the GWS torques, metres."""
    source: str = ""
    """Where the object came from (``builtin:NAME`` or the user's original mesh path)."""
    gripper_type: str = GRIPPER_TYPE
    metadata: dict[str, Any] = field(default_factory=dict)
    """Plain JSON values: method, seed, configuration..."""
    grasps: list[Grasp] = field(default_factory=list)
    path: Path | None = field(default=None, repr=False)
    """The file this set was loaded from (None if built in memory); not saved."""

    def __post_init__(self) -> None:
        self.name, self.file, self.source = str(self.name), str(self.file), str(self.source)
        self.gripper_type = str(self.gripper_type)
        for name in ("scale", "mass", "friction", "torque_scale"):
            setattr(self, name, as_float(name, getattr(self, name)))
        self.com = as_array("com", self.com, (3,), False)
        self.metadata = _plain(self.metadata)
        grasps, self.grasps = self.grasps, []
        for grasp in grasps:
            self.add(grasp)

    @classmethod
    def from_object(cls, obj: GraspObject, **kwargs: Any) -> GraspSet:
        """An empty set for a `GraspObject`.

        `scale` stays 1 and `file` empty: `export_grasp_set(..., obj.mesh)` writes the
        object-frame mesh beside the grasp file and records its name.
        """
        return cls(
            name=obj.name,
            mass=obj.mass,
            com=obj.com,
            friction=obj.friction,
            torque_scale=obj.torque_scale,
            source=obj.source,
            **kwargs,
        )

    def __len__(self) -> int:
        return len(self.grasps)

    def __iter__(self) -> Iterator[Grasp]:
        return iter(self.grasps)

    def __getitem__(self, index: int) -> Grasp:
        return self.grasps[index]

    def add(self, grasp: Grasp) -> None:
        """Append a grasp."""
        if not isinstance(grasp, Grasp):
            raise TypeError(f"expected a Grasp, got {type(grasp).__name__}")
        self.grasps.append(grasp)

    def with_grasps(self, grasps: Iterable[Grasp]) -> GraspSet:
        """A copy of this set (same object, gripper and metadata) holding `grasps`."""
        return dataclasses.replace(self, com=self.com.copy(), grasps=list(grasps))

    def sorted_by_epsilon(self) -> GraspSet:
        """A copy with the grasps by ε, best first; NaN last, ties in their original order."""
        eps = np.array([g.epsilon for g in self.grasps], dtype=float)
        order = np.argsort(np.where(np.isnan(eps), np.inf, -eps), kind="stable")
        return self.with_grasps(self.grasps[i] for i in order)

    def filter(
        self,
        *,
        min_epsilon: float | None = None,
        verified_only: bool = False,
        top: int | None = None,
        min_robust_epsilon: float | None = None,
        min_p_force_closure: float | None = None,
    ) -> GraspSet:
        """A copy holding the grasps that pass, best ε first.

        min_epsilon: keep grasps with ε >= this (NaN ε never passes).
        verified_only: keep grasps that were verified and held the object (`Grasp.held`).
        top: then keep at most this many.
        min_robust_epsilon, min_p_force_closure: keep grasps whose robust quality is at least
            this (a grasp without one, NaN, never passes).
        """
        if top is not None and top < 0:
            raise ValueError(f"top must be >= 0, got {top}")
        kept = [
            g
            for g in self.sorted_by_epsilon()
            if (min_epsilon is None or g.epsilon >= min_epsilon)
            and (not verified_only or g.held)
            and (min_robust_epsilon is None or g.robust_epsilon >= min_robust_epsilon)
            and (min_p_force_closure is None or g.p_force_closure >= min_p_force_closure)
        ]
        return self.with_grasps(kept if top is None else kept[:top])

    def best(self) -> Grasp:
        """The grasp with the largest ε (the earliest in the set among equals)."""
        if not self.grasps:
            raise GraspSetError(f"grasp set {self.name!r} is empty")
        return self.sorted_by_epsilon().grasps[0]

    def mesh_path(self) -> Path:
        """Where the object mesh is: `file`, resolved against the folder of `path`."""
        if not self.file:
            raise GraspSetError(f"grasp set {self.name!r} records no mesh file")
        mesh = Path(self.file)
        if not mesh.is_absolute() and self.path is not None:
            mesh = self.path.parent / mesh
        return mesh

    def load_mesh(self) -> trimesh.Trimesh:
        """The object-frame mesh: the mesh at `mesh_path()` scaled by `scale`."""
        mesh_path = self.mesh_path()
        if not mesh_path.is_file():
            raise GraspSetError(f"mesh file {mesh_path} of grasp set {self.name!r} is missing")
        try:
            mesh = trimesh.load(mesh_path, force="mesh", process=False)
        except Exception as error:  # trimesh raises many kinds on a bad file
            raise GraspSetError(f"cannot load mesh {mesh_path}: {error}") from error
        if self.scale != 1.0:
            mesh.apply_scale(self.scale)
        return mesh
