"""Where the replay's cameras stand and what its grasp markers look like (no Rerun here).

**The framing camera of a grasp** (`grasp_camera`) looks at the contact centroid from the side
the fingers face: the fingers close in the palm's y-z plane (design.md, Conventions), so the
camera faces that plane, along the palm's x axis or near it, and perpendicular to the approach
(palm z), so that neither the palm nor the object stands between it and the contacts. Among
the directions of that plane it prefers the palm's ±x axis and a view from 25° to 70° above
the table; where the plane holds none (a grasp from above) it tilts back over the see-through
palm by at most 40°. It stands as near as it can while the object (its convex hull) stays
within its vertical field of view, so the object is large in the frame.

**A gripper marker** (`marker_strips`) draws a grasp in the overview as ACRONYM's scripts do: a
stem behind the palm, a bar across the palm along y (from F1/F2 to F3), and two prongs along
the approach that reach as far as the contacts, in the grasp's palm frame.

`rotations` gives many cameras' rotations at once (the replay has one camera per grasp).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

FOV_Y = math.radians(40.0)
"""Vertical field of view of the framing cameras."""
FILL = 0.85
"""Share of the half field of view the object's farthest point may take."""
MAX_TILT = math.radians(40.0)
"""Largest tilt of a framing camera out of the plane perpendicular to the approach."""
ELEVATION_RANGE = (math.radians(25.0), math.radians(70.0))
"""Preferred elevation of a framing camera above the table."""
MARKER_HALF_WIDTH = 0.025
MARKER_STEM = 0.03
MARKER_DEPTH_RANGE = (0.02, 0.12)
"""Prong length bounds of a gripper marker (m): the contacts' depth along the approach."""

_PHI = np.radians(np.arange(0.0, 360.0, 5.0))
_TILT = np.radians(np.arange(0.0, 41.0, 5.0))


@dataclass(frozen=True)
class CameraPose:
    """A camera looking from `eye` at `target` (object frame), `up` roughly upward on screen."""

    eye: np.ndarray
    target: np.ndarray
    up: np.ndarray
    fov_y: float = FOV_Y


def rotations(cameras: list[CameraPose]) -> np.ndarray:
    """(n, 3, 3) camera-to-object rotations, columns right, down, forward (Rerun's RDF)."""
    if not cameras:
        return np.zeros((0, 3, 3))
    eye = np.array([c.eye for c in cameras])
    forward = np.array([c.target for c in cameras]) - eye
    forward /= np.linalg.norm(forward, axis=1, keepdims=True)
    right = np.cross(forward, np.array([c.up for c in cameras]))
    right /= np.linalg.norm(right, axis=1, keepdims=True)
    return np.stack([right, np.cross(forward, right), forward], axis=2)


def contact_target(transform: npt.ArrayLike, points: npt.ArrayLike) -> np.ndarray:
    """What a grasp's camera looks at: the contact centroid, or without contacts the point
    6 cm in front of the palm."""
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    if len(p):
        return p.mean(axis=0)
    t = np.asarray(transform, dtype=float)
    return t[:3, 3] + 0.06 * t[:3, 2]


def _direction(x: np.ndarray, y: np.ndarray, z: np.ndarray) -> np.ndarray:
    """The unit direction from the target to the eye, by the rule of the module docstring."""
    in_plane = np.cos(_PHI)[:, None] * x + np.sin(_PHI)[:, None] * y  # (P, 3), all ⟂ z
    d = (
        np.cos(_TILT)[None, :, None] * in_plane[:, None, :]
        - np.sin(_TILT)[None, :, None] * z[None, None, :]
    )  # (P, T, 3)
    elevation = np.arcsin(np.clip(d[..., 2], -1.0, 1.0))
    lo, hi = ELEVATION_RANGE
    score = (
        np.cos(_PHI)[:, None] ** 2
        - 0.4 * _TILT[None, :] / MAX_TILT
        - 2.0 * np.maximum(0.0, lo - elevation) / (math.pi / 2)
        - np.maximum(0.0, elevation - hi) / (math.pi / 2)
    )
    # Of equal scores the first: the smallest φ (from +x toward +y, F3's side), then tilt.
    p, t = np.unravel_index(int(np.argmax(np.round(score, 9))), score.shape)
    return d[p, t]


def grasp_camera(
    transform: npt.ArrayLike,
    points: npt.ArrayLike,
    outline: npt.ArrayLike,
    *,
    fov_y: float = FOV_Y,
) -> CameraPose:
    """The framing camera of the grasp at `transform` ((4, 4) palm in object frame) with
    contacts `points` (k, 3), on an object whose `outline` (m, 3) points (its hull's vertices,
    or its box's corners) must stay in view."""
    t = np.asarray(transform, dtype=float)
    x, y, z = t[:3, 0], t[:3, 1], t[:3, 2]
    target = contact_target(t, points)
    d = _direction(x, y, z)
    # The nearest eye along d that sees every outline point within 85 % of the half field of
    # view: a point `along` toward the eye and `off` from the axis needs distance >=
    # along + off / tan(angle).
    rel = np.reshape(outline, (-1, 3)) - target
    along = rel @ d
    off = np.linalg.norm(rel - along[:, None] * d, axis=1)
    distance = float(np.max(along + off / math.tan(FILL * fov_y / 2)))
    eye = target + distance * d
    # Up on screen: the world's up where the camera does not look straight along it.
    up = np.array([0.0, 0.0, 1.0]) if abs(d[2]) < 0.98 else -y
    return CameraPose(eye, target, up, fov_y)


def overview_camera(bounds: npt.ArrayLike, *, fov_y: float = FOV_Y) -> CameraPose:
    """A camera from the front right, 35° up, on the box `bounds` (2, 3), filling its view
    (the box's far corners may leave it)."""
    b = np.asarray(bounds, dtype=float).reshape(2, 3)
    centre = b.mean(axis=0)
    radius = 0.5 * float(np.linalg.norm(b[1] - b[0]))
    el, az = math.radians(35.0), math.radians(-40.0)
    d = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
    distance = 0.9 * radius / math.tan(0.5 * fov_y)
    return CameraPose(centre + distance * d, centre, np.eye(3)[2], fov_y)


def marker_depth(transform: npt.ArrayLike, points: npt.ArrayLike) -> float:
    """How far along the approach a grasp's contacts lie (m), bounded: its marker's prongs."""
    t = np.asarray(transform, dtype=float)
    target = contact_target(t, points)
    depth = float((target - t[:3, 3]) @ t[:3, 2])
    return float(np.clip(depth, *MARKER_DEPTH_RANGE))


def marker_strips(transform: npt.ArrayLike, depth: float) -> np.ndarray:
    """The gripper marker of a grasp as two line strips of 4 points each (object frame): the
    stem behind the palm, and the bar across it with its two prongs. (2, 4, 3)."""
    t = np.asarray(transform, dtype=float)
    w, s = MARKER_HALF_WIDTH, MARKER_STEM
    local = np.array(
        [
            [[0.0, 0.0, -s], [0.0, 0.0, -2 * s / 3], [0.0, 0.0, -s / 3], [0.0, 0.0, 0.0]],
            [[0.0, -w, depth], [0.0, -w, 0.0], [0.0, w, 0.0], [0.0, w, depth]],
        ]
    )
    return local @ t[:3, :3].T + t[:3, 3]
