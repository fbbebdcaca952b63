"""Objects a grasp is planned on: built-ins and user meshes, in the object frame, with mass
properties, friction and convex parts for MuJoCo.

    from grasp_rl.objects import load_object
    mug = load_object("mug")
    part = load_object("part.stl", scale=0.001, mass=0.12)
"""

from grasp_rl.objects.builtins import BuiltinInfo, builtin_info, builtin_names
from grasp_rl.objects.decompose import DecompositionParams, convex_parts, is_convex
from grasp_rl.objects.load import DEFAULT_FRICTION, load_object
from grasp_rl.objects.mass import DEFAULT_DENSITY, MassProperties, mass_properties
from grasp_rl.objects.mesh_io import MESH_SUFFIXES, read_mesh
from grasp_rl.objects.model import GraspObject
from grasp_rl.objects.placement import (
    drop_to_table,
    polygon_centre,
    rest_on_table,
    support_margin,
    support_polygon,
)
from grasp_rl.objects.stable_pose import StablePose, stable_poses

__all__ = [
    "DEFAULT_DENSITY",
    "DEFAULT_FRICTION",
    "MESH_SUFFIXES",
    "BuiltinInfo",
    "DecompositionParams",
    "GraspObject",
    "MassProperties",
    "StablePose",
    "builtin_info",
    "builtin_names",
    "convex_parts",
    "drop_to_table",
    "is_convex",
    "load_object",
    "mass_properties",
    "polygon_centre",
    "read_mesh",
    "rest_on_table",
    "stable_poses",
    "support_margin",
    "support_polygon",
]
