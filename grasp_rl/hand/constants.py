"""Barrett-like hand constants: the MJCF, its names, limits and where the numbers come from.

One module for the robot's facts, in the style of mjlab's robot constants. The model itself is
`assets/barrett_hand/barrett_hand.xml`; how it was derived is in that folder's README.md.

Frames: the `palm` body frame is the palm frame of docs/design.md (origin at the palm centre on the
palm surface, +z out of the palm, +y toward F3; at spread 0 F1 sits at x = +25 mm and F2 at
x = -25 mm, both on the -y side). Angles are radians; 0 is open, positive closes.

Sources:
  - ROS barrett_hand_description, ``bh282.urdf.xacro``: joint origins (spread axes at +-25 mm,
    50 mm knuckle, proximal axes 33.9 mm above the knuckle base, 69.9 mm proximal link) and
    limits (spread 0..pi, proximal 0..2.44, distal 0..0.84).
  - GraspIt! ``models/robots/Barrett/Barrett.xml``: DH chain (a = 50, 70, 55 mm), the distal
    coupling ``theta = d/3 + 40 deg`` (TorqueSwitch ratio and the 40 deg fingertip bend) and
    the breakaway DOF type.
  - Barrett Technology wiki, Hand/280 kinematics and specifications: 125:1 / 93.75:1 gearing
    behind the 1/3 distal ratio, 0.6 kg base, 0.18 kg per finger.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from grasp_rl.core.paths import HAND_XML

if TYPE_CHECKING:
    import mujoco

__all__ = [
    "XML_PATH",
    "MOCAP_BODY",
    "PALM_BODY",
    "FINGERS",
    "FINGER_BODIES",
    "HAND_BODIES",
    "PALM_FREE_JOINT",
    "SPREAD_JOINTS",
    "PROXIMAL_JOINTS",
    "DISTAL_JOINTS",
    "FINGER_JOINTS",
    "SPREAD_RANGE",
    "PROXIMAL_RANGE",
    "DISTAL_RANGE",
    "JOINT_RANGES",
    "DISTAL_RATIO",
    "DISTAL_BEND",
    "SPREAD_ACTUATOR",
    "PROXIMAL_ACTUATORS",
    "DISTAL_ACTUATORS",
    "ACTUATORS",
    "PROXIMAL_TORQUE_LIMIT",
    "DISTAL_TORQUE_LIMIT",
    "SPREAD_TORQUE_LIMIT",
    "HAND_WELD",
    "SPREAD_COUPLING",
    "LOCK_EQUALITIES",
    "PALM_SITE",
    "TIP_SITES",
    "SPREAD_AXES",
    "KNUCKLE_LENGTH",
    "PROXIMAL_AXIS_HEIGHT",
    "F3_PROXIMAL_AXIS",
    "PROXIMAL_LENGTH",
    "DISTAL_LENGTH",
    "HAND_CONTYPE",
    "HAND_CONAFFINITY",
    "WORLD_CONTYPE",
    "WORLD_CONAFFINITY",
    "TIMESTEP",
    "IMPRATIO",
    "NOSLIP_ITERATIONS",
    "get_spec",
]

XML_PATH = HAND_XML
"""The hand's MJCF file."""

# Bodies.
MOCAP_BODY = "hand_mocap"
PALM_BODY = "palm"
FINGERS = ("f1", "f2", "f3")
FINGER_BODIES: dict[str, tuple[str, ...]] = {
    "f1": ("f1_knuckle", "f1_proximal", "f1_distal"),
    "f2": ("f2_knuckle", "f2_proximal", "f2_distal"),
    "f3": ("f3_proximal", "f3_distal"),
}
HAND_BODIES = (PALM_BODY, *(b for bodies in FINGER_BODIES.values() for b in bodies))

# Joints.
PALM_FREE_JOINT = "palm_free"
SPREAD_JOINTS = ("f1_spread", "f2_spread")
PROXIMAL_JOINTS = ("f1_proximal", "f2_proximal", "f3_proximal")
DISTAL_JOINTS = ("f1_distal", "f2_distal", "f3_distal")
FINGER_JOINTS = (
    *SPREAD_JOINTS,
    *(joint for pair in zip(PROXIMAL_JOINTS, DISTAL_JOINTS, strict=True) for joint in pair),
)
"""Every finger joint, in the one order the project uses (grasp files' ``joint_positions``
included): the spreads, then each finger's proximal and distal joint."""

# Joint limits (radians), from bh282.urdf.xacro.
SPREAD_RANGE = (0.0, math.pi)
PROXIMAL_RANGE = (0.0, 2.44)
DISTAL_RANGE = (0.0, 0.84)
JOINT_RANGES: dict[str, tuple[float, float]] = {
    **dict.fromkeys(SPREAD_JOINTS, SPREAD_RANGE),
    **dict.fromkeys(PROXIMAL_JOINTS, PROXIMAL_RANGE),
    **dict.fromkeys(DISTAL_JOINTS, DISTAL_RANGE),
}

DISTAL_RATIO = 1.0 / 3.0
"""Distal angle per proximal angle while the TorqueSwitch is engaged (125:1 vs 93.75:1 / 3)."""
DISTAL_BEND = math.radians(40.0)
"""Fixed inward bend of the distal link at joint angle 0 (GraspIt!'s theta offset)."""

# Actuators (MuJoCo position servos with force limits, N m).
SPREAD_ACTUATOR = "spread_motor"
PROXIMAL_ACTUATORS = ("f1_proximal_motor", "f2_proximal_motor", "f3_proximal_motor")
DISTAL_ACTUATORS = ("f1_distal_motor", "f2_distal_motor", "f3_distal_motor")
ACTUATORS = (SPREAD_ACTUATOR, *PROXIMAL_ACTUATORS, *DISTAL_ACTUATORS)
PROXIMAL_TORQUE_LIMIT = 1.5
DISTAL_TORQUE_LIMIT = 0.5
SPREAD_TORQUE_LIMIT = 3.0

# Equalities.
HAND_WELD = "hand_weld"
SPREAD_COUPLING = "spread_coupling"
LOCK_EQUALITIES = ("f1_lock", "f2_lock", "f3_lock")
"""Inactive joint equalities that hold a proximal joint after breakaway (eq_data[0] = angle)."""

# Sites.
PALM_SITE = "palm_site"
TIP_SITES = ("f1_tip", "f2_tip", "f3_tip")

# Geometry (metres), palm frame.
SPREAD_AXES = {"f1": (0.025, 0.0), "f2": (-0.025, 0.0)}
KNUCKLE_LENGTH = 0.050
PROXIMAL_AXIS_HEIGHT = 0.034
F3_PROXIMAL_AXIS = (0.0, 0.050, PROXIMAL_AXIS_HEIGHT)
PROXIMAL_LENGTH = 0.070
DISTAL_LENGTH = 0.055

# Collision filtering: hand geoms collide with bit 0 of the world, never with each other.
HAND_CONTYPE = 2
HAND_CONAFFINITY = 1
WORLD_CONTYPE = 1
WORLD_CONAFFINITY = 3
"""contype/conaffinity for non-hand geoms (table, object) so that they touch the hand and
each other."""

# Simulation settings shared by every scene that carries the hand (docs/design.md, Simulation).
TIMESTEP = 0.002
IMPRATIO = 10.0
NOSLIP_ITERATIONS = 2


def get_spec() -> mujoco.MjSpec:
    """A fresh, editable `MjSpec` of the hand alone."""
    import mujoco  # here, so that the hand's constants load without MuJoCo

    return mujoco.MjSpec.from_file(str(XML_PATH))
