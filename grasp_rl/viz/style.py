"""Colours and sizes of every recording, in one place (no Rerun here).

Each kind of thing has a hue of its own, so that a person tells them apart at a glance and a
test finds them on screen: the object orange, the hand in blues and teals (a shade per part),
contacts magenta, friction cones violet, and the verification outcome in traffic-light
colours (green held in all six directions, yellow in some, red dropped, grey unverified).
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

RGB = tuple[int, int, int]
RGBA = tuple[int, int, int, int]

OBJECT_COLOR: RGB = (235, 110, 20)
"""Orange: the object (a hue nothing else in the scene or the viewer's chrome has)."""
TABLE_COLOR: RGB = (120, 120, 126)
BACKGROUND: RGB = (30, 34, 42)
"""Dark slate behind the 3D scenes: saturated colours (and see-through ones) stay saturated."""

HAND_PART_COLORS: dict[str, RGB] = {
    "palm": (60, 110, 200),
    "knuckle": (40, 150, 220),
    "proximal": (20, 190, 170),
    "distal": (100, 225, 185),
}
"""Palm, knuckles, proximal and distal links: neighbouring shades, so each link shows apart
from the next one along the finger."""
HAND_COLOR: RGB = HAND_PART_COLORS["proximal"]
HAND_ALPHA = 150
"""Opacity (of 255) of the hand in the grasp view: see-through, so the contacts show."""
OBJECT_ALPHA = 215
"""Opacity of the object in the grasp view: contacts behind a wall (inside a cup) show faintly."""
BREAKAWAY_COLOR: RGB = (255, 225, 40)
"""Yellow: a finger whose TorqueSwitch broke away (proximal link locked)."""

CONTACT_COLOR: RGB = (235, 60, 200)
"""Magenta: contact points and their inward normals."""
CONE_COLOR: RGB = (160, 100, 255)
"""Violet: the linearised friction cones."""

HELD_ALL: RGB = (40, 200, 80)
HELD_SOME: RGB = (245, 200, 30)
DROPPED: RGB = (230, 45, 45)
UNVERIFIED: RGB = (150, 150, 150)
VERIFICATION_COLORS: dict[str, RGB] = {
    "held": HELD_ALL,
    "some": HELD_SOME,
    "dropped": DROPPED,
    "unverified": UNVERIFIED,
}
"""By `verification_class`: held in all six directions, in some, in none, not verified."""
VERIFICATION_WORDS = {
    "held": "held in all 6 directions",
    "some": "held in some directions",
    "dropped": "dropped in every direction",
    "unverified": "not verified",
}

OUTCOME_COLORS: dict[str, RGB] = {
    "new": HELD_ALL,
    "known": (235, 235, 235),
    "no-closure": HELD_SOME,
    "missed": DROPPED,
    "no-grasp": UNVERIFIED,
}
"""How a training episode ended (`grasp_rl.viz.training_log.outcome_class`): a new stable
grasp, a stable grasp found before, contacts without force closure, a miss or collision, no
grasp at all."""

EVENT_COLORS: dict[str, RGB] = {
    "new_grasp": HELD_ALL,
    "cutoff": (160, 160, 160),
    "info": (255, 255, 255),
}

_VIRIDIS = np.array(
    [(68, 1, 84), (59, 82, 139), (33, 145, 140), (94, 201, 98), (253, 231, 37)], dtype=float
)


def verification_class(hold: npt.ArrayLike | None, object_in_gripper: float) -> str:
    """``held`` (all six directions), ``some``, ``dropped`` (none) or ``unverified``."""
    if hold is None:
        if math.isnan(object_in_gripper):
            return "unverified"
        return "held" if object_in_gripper >= 0.5 else "dropped"
    held = np.asarray(hold, dtype=bool)
    if held.all():
        return "held"
    return "some" if held.any() else "dropped"


def epsilon_colors(values: npt.ArrayLike, top: float | None = None) -> np.ndarray:
    """(n, 3) uint8 viridis colours of ε values from 0 (dark violet) to `top` (yellow; default
    the largest value). NaN (unknown) is grey."""
    v = np.asarray(values, dtype=float).reshape(-1)
    known = np.isfinite(v)
    hi = float(top) if top is not None else (float(v[known].max()) if known.any() else 1.0)
    t = np.clip(np.where(known, v, 0.0) / (hi if hi > 0 else 1.0), 0.0, 1.0)
    pos = t * (len(_VIRIDIS) - 1)
    lo = np.minimum(pos.astype(int), len(_VIRIDIS) - 2)
    frac = (pos - lo)[:, None]
    rgb = _VIRIDIS[lo] * (1.0 - frac) + _VIRIDIS[lo + 1] * frac
    rgb[~known] = UNVERIFIED
    return np.rint(rgb).astype(np.uint8)


def hand_part(name: str) -> str:
    """The part of a hand geom by its name: ``palm``, ``knuckle``, ``proximal`` or ``distal``."""
    for part in ("knuckle", "proximal", "distal"):
        if part in name:
            return part
    return "palm"
