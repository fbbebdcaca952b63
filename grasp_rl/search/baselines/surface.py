"""The surface-normal sampler of grasp-dataset pipelines (ACRONYM, Dex-Net), for this hand.

A sample is a point on the object's surface, drawn uniformly by area, and the palm on the
point's outward normal at a stand-off, facing the point (palm +z = the inward normal), turned
about the normal by a uniform angle, with a uniform spread: a continuous pose, not a lattice
cell. The searches then try it with the same executor and reward as every method.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import trimesh

from grasp_rl.core.errors import ConfigError


@dataclass(frozen=True)
class SurfaceConfig:
    """The ``surface`` method's sampler (grasp_rl.search.baselines.surface)."""

    standoff_min: float = 0.01
    """Smallest distance from the surface point to the palm along the normal, metres."""
    standoff_max: float = 0.18
    """Largest one; the stand-off is uniform in between. The open hand's fingers reach
    ~0.15 m beyond the palm, so near the surface they straddle the point, and farther out
    they clear the table: on the phone (5.5 cm tall) every allowed pose lies 14–18 cm out
    (with at most 6 cm, 1 pose in 7,000 draws was allowed there)."""
    spread_step_deg: float = 2.0
    """The spread is uniform over the multiples of this many degrees in [0, 180]
    (grasp_rl.search.pose_evaluation.snap_spread says why it is not finer)."""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.standoff_min) and self.standoff_min >= 0):
            raise ConfigError(f"surface.standoff_min must be >= 0, got {self.standoff_min}")
        if not (math.isfinite(self.standoff_max) and self.standoff_max >= self.standoff_min):
            raise ConfigError(
                f"surface.standoff_max must be >= standoff_min ({self.standoff_min}), "
                f"got {self.standoff_max}"
            )
        if not (math.isfinite(self.spread_step_deg) and 0 < self.spread_step_deg <= 180):
            raise ConfigError(
                f"surface.spread_step_deg must lie in (0, 180], got {self.spread_step_deg}"
            )


@dataclass(frozen=True)
class SurfaceSample:
    """One sampled pose, with the surface point and normal it came from."""

    pose: np.ndarray
    """(4, 4) palm frame in the object frame."""
    spread: float
    """Radians."""
    point: np.ndarray
    """(3,) the surface point."""
    normal: np.ndarray
    """(3,) its outward unit normal."""


def palm_facing(point: np.ndarray, normal: np.ndarray, standoff: float, turn: float) -> np.ndarray:
    """(4, 4) the palm at `standoff` along the outward `normal` of `point`, its +z toward the
    point, turned by `turn` radians about the normal (0: palm x as near object x as may be)."""
    z = -np.asarray(normal, dtype=float) / np.linalg.norm(normal)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x0 = helper - z * (helper @ z)
    x0 /= np.linalg.norm(x0)
    y0 = np.cross(z, x0)
    x = math.cos(turn) * x0 + math.sin(turn) * y0
    pose = np.eye(4)
    pose[:3, 0], pose[:3, 1], pose[:3, 2] = x, np.cross(z, x), z
    pose[:3, 3] = np.asarray(point, dtype=float) - standoff * z
    return pose


class SurfaceSampler:
    """Draws `SurfaceSample`s on one object mesh (object frame, outward face normals)."""

    def __init__(self, mesh: trimesh.Trimesh, config: SurfaceConfig | None = None) -> None:
        self.config = config if config is not None else SurfaceConfig()
        self.triangles = np.asarray(mesh.triangles, dtype=float)  # (F, 3, 3)
        self.normals = np.asarray(mesh.face_normals, dtype=float)  # (F, 3)
        areas = np.asarray(mesh.area_faces, dtype=float)
        if not (areas.size and areas.sum() > 0):
            raise ValueError("the mesh has no surface to sample")
        self.cumulative = np.cumsum(areas) / areas.sum()

    def sample(self, rng: np.random.Generator) -> SurfaceSample:
        c = self.config
        face = int(np.searchsorted(self.cumulative, rng.random(), side="right"))
        face = min(face, len(self.cumulative) - 1)
        r1, r2 = rng.random(2)
        s = math.sqrt(r1)  # uniform over the triangle
        a, b, t = self.triangles[face]
        point = (1.0 - s) * a + s * (1.0 - r2) * b + s * r2 * t
        normal = self.normals[face]
        standoff = c.standoff_min + (c.standoff_max - c.standoff_min) * rng.random()
        turn = 2.0 * math.pi * rng.random()
        levels = math.floor(180.0 / c.spread_step_deg + 1e-9) + 1
        spread = min(math.radians(c.spread_step_deg * int(rng.integers(levels))), math.pi)
        pose = palm_facing(point, normal, standoff, turn)
        return SurfaceSample(pose, spread, point, normal.copy())
