"""Contacts to wrenches: linearised friction cones and the soft-finger torsion model.

Conventions:

- A contact is a point ``p`` on the object and a normal ``n`` pointing **into** the object,
  the direction the finger pushes. Normals are normalised here.
- Each friction cone is replaced by ``num_edges`` edges with **unit normal force** (GraspIt!,
  Dex-Net): ``f_k = n + mu * (cos t_k * t1 + sin t_k * t2)``, ``t_k = 2 pi k / num_edges``.
  The normal component of every edge is exactly 1 and the polygon is inscribed in the
  circular cone, so the linearised GWS is an inner approximation: it contains the GWS of the
  cone of coefficient ``mu * cos(pi / num_edges)`` and is contained in that of ``mu``.
- The tangent basis is a fixed function of ``n``, continuous everywhere but at ``n = +z``
  (see `tangent_basis`), so the polygon turns with the normal instead of jumping: a
  linearised cone is an inner approximation whose shortfall depends on how the polygon is
  turned, and a basis that switches axes made epsilon jump by tens of percent under a 1e-9
  change of one normal. For a normal along a coordinate axis both tangents lie on
  coordinate axes, so edges ``k = 0, m/4, m/2, 3m/4`` (``m`` a multiple of 4) lie exactly on
  the tangent axes.
- Wrench of a force ``f`` at ``p``: ``(f, (p - c) x f / rho)`` with ``c`` the centre of mass
  and ``rho`` the torque scale (GraspIt!: the largest distance from ``c`` to a mesh vertex).
- Soft finger (``soft_finger_radius = r > 0``): the contact patch can also transmit a moment
  about the normal of magnitude up to ``mu * r`` per unit normal force (torsional friction
  coefficient ``mu * r``, a length). Linearised by two extra wrenches per contact, unit normal
  force with moment ``+-mu * r * n`` added: ``(n, ((p - c) x n +- mu * r * n) / rho)``. Their
  convex hull with the cone edges lies inside the elliptic soft-finger limit surface
  ``|f_t|^2 / mu^2 + m_n^2 / (mu r)^2 <= f_n^2``, so it is an inner approximation as well.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

MIN_EDGES = 3
"""Fewer edges than this do not enclose any tangential force."""

_NORMAL_EPS = 1e-12
"""Normals shorter than this (in the caller's units) are rejected as zero-length."""


def _as_contact_array(value: npt.ArrayLike, name: str) -> np.ndarray:
    array = np.asarray(value, dtype=float)
    if array.size == 0:
        return np.zeros((0, 3))
    if array.ndim != 2 or array.shape[1] != 3:
        raise ValueError(f"{name} must have shape (N, 3), got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} contains NaN or infinite values")
    return array


def _as_positive_scalar(value: float, name: str, *, allow_zero: bool) -> float:
    number = float(value)
    if not np.isfinite(number):
        raise ValueError(f"{name} must be finite, got {value!r}")
    if number < 0.0 or (number == 0.0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{name} must be {bound}, got {value!r}")
    return number


def check_contacts(
    points: npt.ArrayLike,
    normals: npt.ArrayLike,
    center: npt.ArrayLike,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Validate contacts and return ``(points (N, 3), unit normals (N, 3), center (3,))``.

    Raises:
        ValueError: on wrong shapes, mismatched counts, NaN/inf or zero-length normals.
    """
    p = _as_contact_array(points, "points")
    n = _as_contact_array(normals, "normals")
    if p.shape != n.shape:
        raise ValueError(f"points {p.shape} and normals {n.shape} must have the same shape")
    c = np.asarray(center, dtype=float)
    if c.shape != (3,):
        raise ValueError(f"center must have shape (3,), got {c.shape}")
    if not np.all(np.isfinite(c)):
        raise ValueError("center contains NaN or infinite values")
    length = np.linalg.norm(n, axis=1)  # (N,)
    if np.any(length < _NORMAL_EPS):
        bad = np.flatnonzero(length < _NORMAL_EPS).tolist()
        raise ValueError(f"normals must be non-zero; zero-length normal(s) at index {bad}")
    return p, n / length[:, None], c


def tangent_basis(normals: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Two unit tangents per unit normal, ``(t1, t2)``, each (N, 3), with ``(t1, t2, n)``
    right-handed.

    The frame is the smallest rotation that carries ``-z`` onto ``n``, applied to the frame
    ``(x, -y, -z)`` (Duff et al. 2017, "Building an orthonormal basis, revisited", with the
    branch fixed): a rational function of ``n``, smooth everywhere but at ``n = +z``, where
    it is set to its limit from the ``+x`` side, ``(-x, -y)``. Any tangent field on the sphere
    has such a point (hairy-ball theorem); ``+z`` is put where it is least likely to matter,
    a finger pushing straight up into the object from underneath, which the table hides in
    the object frame (z up).

    A basis that is a discontinuous function of ``n`` (switching reference axes where two
    components of ``n`` tie) turns the cone polygon by a finite angle under a vanishing change
    of the normal, and epsilon with it; near-equal normals also need near-equal edges for the
    patch reduction (`grasp_rl.gws.patches`) to be nearly exact.
    """
    n = np.asarray(normals, dtype=float).reshape(-1, 3)  # (N, 3)
    x, y, z = n[:, 0], n[:, 1], n[:, 2]
    off_axis = x * x + y * y  # (N,) = 1 - z^2 for unit normals
    # 1 - z, computed without cancellation on both hemispheres.
    upper = z >= 0.0
    gap = np.where(upper, off_axis / np.where(upper, 1.0 + z, 1.0), 1.0 - z)  # (N,)
    pole = gap <= 0.0
    a = 1.0 / np.where(pole, 1.0, gap)
    b = x * y * a
    t1 = np.column_stack([1.0 - x * x * a, -b, x])
    t2 = np.column_stack([b, y * y * a - 1.0, -y])
    t1[pole] = (-1.0, 0.0, 0.0)
    t2[pole] = (0.0, -1.0, 0.0)
    # Orthonormal to round-off already; renormalising keeps |t| = 1 to the last bit.
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    t2 /= np.linalg.norm(t2, axis=1, keepdims=True)
    return t1, t2


def cone_edges(normals: npt.ArrayLike, mu: float, num_edges: int) -> np.ndarray:
    """(N, num_edges, 3) edge forces of the linearised friction cones of unit normals."""
    n = np.asarray(normals, dtype=float).reshape(-1, 3)  # (N, 3)
    t1, t2 = tangent_basis(n)
    angles = 2.0 * np.pi * np.arange(num_edges) / num_edges  # (m,)
    cos, sin = np.cos(angles)[None, :, None], np.sin(angles)[None, :, None]
    return n[:, None, :] + mu * (cos * t1[:, None, :] + sin * t2[:, None, :])


def contact_wrenches(
    points: npt.ArrayLike,
    normals: npt.ArrayLike,
    *,
    mu: float,
    center: npt.ArrayLike,
    torque_scale: float,
    num_edges: int = 8,
    soft_finger_radius: float = 0.0,
) -> np.ndarray:
    """Primitive wrenches of each contact, (N, k, 6) with ``k = num_edges`` (+2 for a soft
    finger); rows are ``(force, torque / rho)`` as described in the module docstring.

    With ``mu = 0`` every edge is the normal force, so each contact keeps a single edge.

    Raises:
        ValueError: on bad contacts (see `check_contacts`), ``mu < 0``, ``torque_scale <= 0``,
            ``soft_finger_radius < 0`` or ``num_edges < 3``.
    """
    p, n, c = check_contacts(points, normals, center)
    mu = _as_positive_scalar(mu, "mu", allow_zero=True)
    rho = _as_positive_scalar(torque_scale, "torque_scale", allow_zero=False)
    radius = _as_positive_scalar(soft_finger_radius, "soft_finger_radius", allow_zero=True)
    if int(num_edges) != num_edges or num_edges < MIN_EDGES:
        raise ValueError(f"num_edges must be an integer >= {MIN_EDGES}, got {num_edges!r}")
    forces = cone_edges(n, mu, int(num_edges) if mu > 0.0 else 1)  # (N, m, 3)
    arm = (p - c)[:, None, :]  # (N, 1, 3)
    torques = np.cross(arm, forces) / rho  # (N, m, 3)
    if radius > 0.0 and mu > 0.0:
        spin = (mu * radius / rho) * n[:, None, :]  # (N, 1, 3)
        base = np.cross(arm, n[:, None, :]) / rho  # (N, 1, 3)
        forces = np.concatenate([forces, n[:, None, :], n[:, None, :]], axis=1)
        torques = np.concatenate([torques, base + spin, base - spin], axis=1)
    return np.concatenate([forces, torques], axis=2)
