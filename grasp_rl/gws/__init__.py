"""Grasp wrench space (GWS): friction cones, wrench hulls, Ferrari-Canny epsilon and volume.

Pure numpy/scipy; nothing here knows about MuJoCo, the environment or the CLI. docs/gws.md
describes the conventions, the patch reduction and what epsilon is (and is not) sensitive to.
"""

from grasp_rl.gws.cones import (
    check_contacts,
    cone_edges,
    contact_wrenches,
    tangent_basis,
)
from grasp_rl.gws.hull import (
    MAX_MINKOWSKI_POINTS,
    HullMeasure,
    affine_rank,
    extreme_indices,
    extreme_points,
    hull_measure,
    minkowski_points,
)
from grasp_rl.gws.patches import (
    NO_REDUCTION,
    ContactReduction,
    ReducedContacts,
    reduce_contacts,
)
from grasp_rl.gws.quality import NORMS, GraspQuality, Norm, grasp_quality

__all__ = [
    "MAX_MINKOWSKI_POINTS",
    "NORMS",
    "NO_REDUCTION",
    "ContactReduction",
    "GraspQuality",
    "HullMeasure",
    "Norm",
    "ReducedContacts",
    "affine_rank",
    "check_contacts",
    "cone_edges",
    "contact_wrenches",
    "extreme_indices",
    "extreme_points",
    "grasp_quality",
    "hull_measure",
    "minkowski_points",
    "reduce_contacts",
    "tangent_basis",
]
