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

In the L1 norm the contacts are first reduced to the extreme points of their patches
(`grasp_rl.gws.patches`), which leaves the hull unchanged where that is exact and makes it
independent of how many redundant points the simulator reports; ``reduction=NO_REDUCTION``
turns that off. The L-infinity norm always uses every contact.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt

from grasp_rl.gws.cones import check_contacts, contact_wrenches
from grasp_rl.gws.hull import MAX_MINKOWSKI_POINTS, hull_measure, minkowski_points
from grasp_rl.gws.patches import ContactReduction, reduce_contacts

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
    n_used: int | None = None
    """Contacts the wrenches were built from after the patch reduction (None: not reduced)."""

    @classmethod
    def zero(
        cls, n_contacts: int, norm: str, num_wrenches: int = 0, n_used: int | None = None
    ) -> GraspQuality:
        """The quality of a grasp without force closure and without a hull."""
        return cls(0.0, 0.0, False, n_contacts, num_wrenches, norm, n_used=n_used)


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
    reduction: ContactReduction = ContactReduction(),  # noqa: B008 (frozen, immutable)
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
        reduction: the patch reduction of the L1 norm (`grasp_rl.gws.patches`);
            ``NO_REDUCTION`` uses every contact as given. Ignored for L-infinity.

    Fewer than 2 contacts, ``mu = 0``, and flat wrench sets (collinear or otherwise degenerate
    contacts) give epsilon 0 without error.

    Raises:
        ValueError: on malformed input (shapes, NaN/inf, zero normals, ``mu < 0``,
            ``torque_scale <= 0``, unknown norm) or an L-infinity sum over the size guard.
    """
    if norm not in NORMS:
        raise ValueError(f"norm must be one of {NORMS}, got {norm!r}")
    p, n, c = check_contacts(points, normals, center)
    # A Minkowski sum with the zero wrench is full of coplanar subsets (`hull_measure`).
    n_contacts, n_used, flat_faces = len(p), None, norm == "Linf"
    if norm == "L1" and n_contacts >= 2:
        # Patches are found either way: contacts that share a normal make many coplanar
        # wrench subsets, which decides how the hull is best computed (`hull_measure`).
        reduced = reduce_contacts(
            p, n, torque_scale=torque_scale, settings=reduction, keep_all=not reduction.enabled
        )
        flat_faces = bool(np.any(np.bincount(reduced.patch[reduced.kept]) >= 2))
        if reduction.enabled:
            p, n, n_used = reduced.points, reduced.normals, len(reduced.kept)
    wrenches = contact_wrenches(
        p,
        n,
        mu=mu,
        center=c,
        torque_scale=torque_scale,
        num_edges=num_edges,
        soft_finger_radius=soft_finger_radius,
    )  # (M, k, 6)
    if n_contacts < 2:
        return GraspQuality.zero(n_contacts, norm, wrenches.shape[0] * wrenches.shape[1])
    if norm == "L1":
        cloud = wrenches.reshape(-1, 6)
    else:
        origin = np.zeros((1, 6))
        sets = [np.concatenate([origin, w], axis=0) for w in wrenches]
        cloud = minkowski_points(sets, max_points=max_minkowski_points, reduce_last=False)
    measure = hull_measure(cloud, flat_faces=flat_faces)
    return GraspQuality(
        epsilon=measure.epsilon,
        volume=measure.volume,
        force_closure=measure.epsilon > 0.0,
        n_contacts=n_contacts,
        num_wrenches=len(cloud),
        norm=norm,
        nearest_facet_normal=measure.nearest_normal,
        n_used=n_used,
    )


__all__ = ["NORMS", "GraspQuality", "Norm", "grasp_quality"]
