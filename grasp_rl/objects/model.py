"""The object a grasp is planned on: geometry, mass properties and friction, in the object frame.

Object frame (docs/design.md, Conventions): origin at the centre of the object's bottom face, z up,
so that the object rests on the table (z = 0) in a stable pose. Units: metres, kilograms.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import trimesh


@dataclass(frozen=True, eq=False)
class GraspObject:
    """A rigid object ready for the scene, the collision checker and the GWS."""

    name: str
    """Built-in name, or the stem of the user's mesh file."""
    mesh: trimesh.Trimesh
    """Visual (and GWS) mesh in the object frame; watertight for the built-ins."""
    convex_parts: tuple[trimesh.Trimesh, ...]
    """Convex pieces whose union approximates `mesh`; MuJoCo collides each as its own hull."""
    mass: float
    """Kilograms."""
    com: np.ndarray
    """(3,) centre of mass in the object frame."""
    inertia: np.ndarray
    """(3, 3) inertia tensor about the centre of mass, object-frame axes."""
    friction: float = 0.8
    """Coulomb friction coefficient used by MuJoCo and by the GWS."""
    source: str = ""
    """Where it came from: ``builtin:NAME`` or the absolute path of the mesh file."""
    scale: float = 1.0
    """Scale applied to the source mesh (1 for built-ins)."""
    description: str = field(default="", compare=False)

    @property
    def torque_scale(self) -> float:
        """rho: the largest distance from the centre of mass to a mesh vertex (GraspIt!)."""
        return float(np.max(np.linalg.norm(self.mesh.vertices - self.com, axis=1)))

    @property
    def extents(self) -> np.ndarray:
        """(3,) axis-aligned size of the mesh in metres."""
        return np.asarray(self.mesh.extents, dtype=float)
