"""The grasp set users take away: grasps with their qualities, saved as HDF5 or JSON.

`Grasp` (grasp) and `GraspSet` (grasp_set), `save_h5`/`load_h5` in ACRONYM's HDF5 layout (hdf5),
`save_json`/`load_json` (jsonio), `export_grasp_set` with the mesh beside the file (export),
near-duplicate clustering, GraspIt!'s greedy duplicate count and its test against a growing
set (cluster),
`load_grasp_file`/`save_grasp_file` by suffix (files).
"""

from grasp_rl.graspset.cluster import (
    GraspItDuplicates,
    cluster_grasps,
    cluster_poses,
    distinct,
    graspit_distinct,
    max_radius,
    n_distinct,
    n_graspit_distinct,
)
from grasp_rl.graspset.errors import GraspSetError
from grasp_rl.graspset.export import export_grasp_set
from grasp_rl.graspset.files import load_grasp_file, save_grasp_file
from grasp_rl.graspset.grasp import HOLD_DIRECTIONS, JOINT_NAMES, Contacts, Grasp, rigid_mask
from grasp_rl.graspset.grasp_set import GRIPPER_TYPE, GraspSet
from grasp_rl.graspset.hdf5 import FORMAT, FORMAT_VERSION, load_h5, save_h5
from grasp_rl.graspset.jsonio import load_json, save_json

__all__ = [
    "FORMAT",
    "FORMAT_VERSION",
    "GRIPPER_TYPE",
    "HOLD_DIRECTIONS",
    "JOINT_NAMES",
    "Contacts",
    "Grasp",
    "GraspItDuplicates",
    "GraspSet",
    "GraspSetError",
    "cluster_grasps",
    "cluster_poses",
    "distinct",
    "export_grasp_set",
    "graspit_distinct",
    "load_grasp_file",
    "load_h5",
    "load_json",
    "max_radius",
    "n_distinct",
    "n_graspit_distinct",
    "rigid_mask",
    "save_grasp_file",
    "save_h5",
    "save_json",
]
