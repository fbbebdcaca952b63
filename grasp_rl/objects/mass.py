"""Mass, centre of mass and inertia of a uniform-density solid bounded by a mesh.

A watertight mesh is the solid itself (trimesh's exact integrals over the surface). A mesh
that is not watertight bounds no volume, so its convex hull stands in for the solid: the mass
then covers the hull's volume (more than the object holds when it is concave), and the centre
of mass and inertia are the hull's. Give `mass` explicitly for such meshes when it matters.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import trimesh

from grasp_rl.core.errors import ObjectLoadError
from grasp_rl.objects.hull import convex_hull

DEFAULT_DENSITY = 500.0
"""kg/m^3 when neither mass nor density is given: between wood (~600) and the effective
density of hollow plastic goods (~300)."""
MIN_MASS = 1e-6
"""Least mass simulated, kg (1 mg; a 5 mm cube of the default density weighs 62 mg). MuJoCo
itself refuses bodies below 1e-15, and far lighter than the fingers' forces can hold still
the contacts are noise long before that."""
MIN_INERTIA = 1e-12
"""Least principal moment of inertia simulated, kg m^2 (MuJoCo refuses eigenvalues below
1e-15; the 5 mm cube has 2.6e-10)."""


@dataclass(frozen=True)
class MassProperties:
    mass: float
    """Kilograms."""
    density: float
    """kg/m^3, uniform."""
    volume: float
    """m^3 of the solid the properties were integrated over."""
    com: np.ndarray
    """(3,) centre of mass."""
    inertia: np.ndarray
    """(3, 3) inertia tensor about the centre of mass, the mesh's axes."""
    from_hull: bool
    """True when the mesh is not watertight and its convex hull was integrated instead."""


def check_positive(name: str, value: float | None) -> float | None:
    """`value` as a float, or ObjectLoadError unless it is None or a finite positive number."""
    if value is None:
        return None
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ObjectLoadError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(x) or x <= 0.0:
        raise ObjectLoadError(f"{name} must be a positive number, got {value!r}")
    return x


def mass_properties(
    mesh: trimesh.Trimesh, *, mass: float | None = None, density: float | None = None
) -> MassProperties:
    """Uniform-density mass properties of `mesh`; `mass` or `density` (at most one) sets the
    scale, `DEFAULT_DENSITY` otherwise. Raises ObjectLoadError for a bad or doubled value."""
    mass = check_positive("mass", mass)
    density = check_positive("density", density)
    if mass is not None and density is not None:
        raise ObjectLoadError("give either mass or density, not both")
    from_hull = not mesh.is_volume
    solid = convex_hull(mesh.vertices) if from_hull else mesh
    unit = trimesh.triangles.mass_properties(solid.triangles, density=1.0)
    volume = float(unit.volume)
    if not volume > 0.0:
        raise ObjectLoadError("the mesh encloses no volume; check that it is a closed solid")
    if mass is not None:
        density = mass / volume
    elif density is None:
        density = DEFAULT_DENSITY
    props = MassProperties(
        mass=mass if mass is not None else density * volume,
        density=density,
        volume=volume,
        com=np.asarray(unit.center_mass, dtype=float).copy(),
        inertia=density * np.asarray(unit.inertia, dtype=float),
        from_hull=from_hull,
    )
    check_simulable(props.mass, props.inertia)
    return props


def check_simulable(mass: float, inertia: np.ndarray) -> None:
    """ObjectLoadError when the mass or a principal moment of inertia is too small for the
    simulation (`MIN_MASS`, `MIN_INERTIA`): caught here, with the likely cause, instead of as
    MuJoCo's compile error."""
    if not mass >= MIN_MASS:
        raise ObjectLoadError(
            f"the object's mass {mass:.3g} kg is too small to simulate (at least {MIN_MASS:g} "
            "kg); check its scale (units), or give its mass"
        )
    smallest = float(np.min(np.linalg.eigvalsh(np.asarray(inertia, dtype=float))))
    if not smallest >= MIN_INERTIA:
        raise ObjectLoadError(
            f"the object's smallest moment of inertia {smallest:.3g} kg m^2 is too small to "
            f"simulate (at least {MIN_INERTIA:g}): it is too small or too thin; check its "
            "scale (units), or give a larger mass"
        )
