"""How many grasps a set holds, three ways, for the run summaries and the export report.

- ``grasps``: every grasp (a lattice search keeps one per cell, so this is the per-cell count);
- ``physically_distinct``: clusters of near-duplicates (`grasp_rl.graspset.cluster.n_distinct`,
  its default tolerances);
- ``graspit_distinct``: GraspIt!'s greedy count (`n_graspit_distinct`), two grasps being the
  same when max(|dt| / maxRadius, 0.5 angle / pi) < 0.2, counted in the order the grasps were
  found (by `Grasp.trial`; the set's order where trials are unknown).

The same three among the grasps that hold in all six directions of the verifier
(``object_in_gripper == 1``) when any grasp of the set was verified.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import asdict, dataclass
from typing import Any

from grasp_rl.graspset.cluster import n_distinct, n_graspit_distinct
from grasp_rl.graspset.grasp import Grasp
from grasp_rl.graspset.grasp_set import GraspSet


@dataclass(frozen=True)
class GraspCounts:
    grasps: int
    physically_distinct: int
    graspit_distinct: int

    def as_dict(self) -> dict[str, int]:
        return asdict(self)


def found_order(grasps: GraspSet | Iterable[Grasp]) -> list[Grasp]:
    """The grasps in the order they were found: by trial (stable; unknown trials last)."""
    items = list(grasps)
    return sorted(items, key=lambda g: (g.trial is None, g.trial or 0))


def held_all_six(grasps: GraspSet | Iterable[Grasp]) -> list[Grasp]:
    """The grasps the verifier found holding in all six directions."""
    return [g for g in grasps if g.object_in_gripper == 1.0]


def grasp_counts(
    grasps: GraspSet | Iterable[Grasp], max_radius: float, **tolerances: Any
) -> GraspCounts:
    """The three counts of `grasps` (module docstring); `max_radius` is the object's
    largest centre-of-mass-to-vertex distance, `tolerances` go to `n_distinct`."""
    ordered = found_order(grasps)
    if not ordered:
        return GraspCounts(0, 0, 0)
    return GraspCounts(
        len(ordered),
        n_distinct(ordered, **tolerances),
        n_graspit_distinct(ordered, max_radius),
    )


def held_counts(
    grasps: GraspSet | Iterable[Grasp], max_radius: float, **tolerances: Any
) -> GraspCounts | None:
    """The three counts among the grasps that hold in all six directions; None when no grasp
    was verified."""
    items = list(grasps)
    if not any(g.verified for g in items):
        return None
    return grasp_counts(held_all_six(items), max_radius, **tolerances)
