"""Grasp quality from the grasp wrench space: Ferrari-Canny epsilon and GWS volume.

Two norms on the contact forces (Ferrari and Canny 1992):

- ``"L1"``: the sum of the contacts' normal forces is at most 1. The GWS is the convex hull
  of the union of all contacts' primitive wrenches.
- ``"Linf"``: each contact's normal force is at most 1. The GWS is the convex hull of the
  Minkowski sum of the contacts' sets, each set being the contact's primitive wrenches
  **and the zero wrench** (a contact may push with any normal force in [0, 1], including
  none). The zero wrench is what makes the L1 GWS a subset of the L-infinity GWS, hence
  ``epsilon(Linf) >= epsilon(L1)``. The sum has up to ``(k + 1) ** N`` points, so it is
  built incrementally, keeping only hull vertices after each contact, and a sum whose
  unreduced size would exceed ``max_minkowski_points`` (10 000: up to 4 hard contacts with
  8 edges) raises `ValueError` before any hull is computed.

Epsilon is the radius of the largest origin-centred ball inside the GWS (0 when the origin
is not strictly inside: no force closure); volume is the GWS hull's 6-D volume, reported
whether or not the origin is inside.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt

from grasp_rl.gws.cones import contact_wrenches
from grasp_rl.gws.hull import MAX_MINKOWSKI_POINTS, hull_measure, minkowski_points

Norm = Literal["L1", "Linf"]
NORMS: tuple[str, ...] = ("L1", "Linf")


@dataclass(frozen=True, eq=False)
class GraspQuality:
    """GWS measures of one grasp."""

    epsilon: float
    """Ferrari-Canny epsilon, >= 0 (0 without force closure)."""
    volume: float
    """6-D volume of the GWS hull, >= 0."""
    force_closure: bool
    """Whether the origin is strictly inside the GWS (epsilon > 0)."""
    n_contacts: int
    """Number of contacts given."""
    num_wrenches: int
    """Points the final hull was computed from (primitive wrenches, or Minkowski candidates)."""
    norm: str
    """``"L1"`` or ``"Linf"``."""
    nearest_facet_normal: np.ndarray | None = None
    """(6,) outward unit normal of the GWS facet nearest the origin (the weakest wrench
    direction) when in force closure, else None."""

    @classmethod
    def zero(cls, n_contacts: int, norm: str, num_wrenches: int = 0) -> GraspQuality:
        """The quality of a grasp without force closure and without a hull."""
        return cls(0.0, 0.0, False, n_contacts, num_wrenches, norm)


def grasp_quality(
    points: npt.ArrayLike,
    normals: npt.ArrayLike,
    *,
    mu: float,
    center: npt.ArrayLike,
    torque_scale: float,
    num_edges: int = 8,
    norm: Norm = "L1",
    soft_finger_radius: float = 0.0,
    max_minkowski_points: int = MAX_MINKOWSKI_POINTS,
) -> GraspQuality:
    """Epsilon and volume of the grasp wrench space of contacts on an object.

    Args:
        points: (N, 3) contact points.
        normals: (N, 3) contact normals pointing into the object (normalised here).
        mu: Coulomb friction coefficient, >= 0.
        center: (3,) the object's centre of mass (same frame as the points).
        torque_scale: rho > 0, the length torques are divided by.
        num_edges: edges of each linearised friction cone (>= 3).
        norm: ``"L1"`` or ``"Linf"`` (see the module docstring).
        soft_finger_radius: r >= 0; > 0 adds torsional friction ``mu * r`` about each normal.
        max_minkowski_points: size guard of the L-infinity Minkowski sum.

    Fewer than 2 contacts, ``mu = 0``, and flat wrench sets (collinear or otherwise degenerate
    contacts) give epsilon 0 without error.

    Raises:
        ValueError: on malformed input (shapes, NaN/inf, zero normals, ``mu < 0``,
            ``torque_scale <= 0``, unknown norm) or an L-infinity sum over the size guard.
    """
    if norm not in NORMS:
        raise ValueError(f"norm must be one of {NORMS}, got {norm!r}")
    wrenches = contact_wrenches(
        points,
        normals,
        mu=mu,
        center=center,
        torque_scale=torque_scale,
        num_edges=num_edges,
        soft_finger_radius=soft_finger_radius,
    )  # (N, k, 6)
    n_contacts = wrenches.shape[0]
    if n_contacts < 2:
        return GraspQuality.zero(n_contacts, norm, wrenches.shape[0] * wrenches.shape[1])
    if norm == "L1":
        cloud = wrenches.reshape(-1, 6)
    else:
        origin = np.zeros((1, 6))
        sets = [np.concatenate([origin, w], axis=0) for w in wrenches]
        cloud = minkowski_points(sets, max_points=max_minkowski_points, reduce_last=False)
    measure = hull_measure(cloud)
    return GraspQuality(
        epsilon=measure.epsilon,
        volume=measure.volume,
        force_closure=measure.epsilon > 0.0,
        n_contacts=n_contacts,
        num_wrenches=len(cloud),
        norm=norm,
        nearest_facet_normal=measure.nearest_normal,
    )


__all__ = ["NORMS", "GraspQuality", "Norm", "grasp_quality"]
