"""Where the hand's collision geoms sit in the palm frame, from MuJoCo's own kinematics.

`HandKinematics` sets the hand's joints in a compiled model (open: every hinge/slide joint of
the hand at 0; the spread joints at the spread; spread joints tied to another one by a joint
equality follow it through the equality's polynomial) and reads the geom frames relative to
the palm site after `mj_kinematics`. Nothing is re-derived, so it stays right when the model
changes.

`ClosingPath` is how the fingers move while the hand closes without touching anything (the
TorqueSwitch before any breakaway): each proximal joint from 0 to its upper limit, each distal
joint at `distal_ratio` times its proximal angle.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from grasp_rl import hand
from grasp_rl.collision.shapes import subtree_bodies


@dataclass(frozen=True)
class ClosingPath:
    """The fingers' path while closing freely, sampled every `step` radians of proximal angle."""

    proximal_joints: tuple[str, ...] = hand.PROXIMAL_JOINTS
    distal_joints: tuple[str, ...] = hand.DISTAL_JOINTS
    distal_ratio: float = hand.DISTAL_RATIO
    step: float = 0.06
    """Proximal radians between samples; the sweep check widens its margin to cover the gaps."""

    def samples(self, model: mujoco.MjModel) -> list[dict[str, float]]:
        """Joint angles at each sample, open (all 0) first, fully closed last."""
        if len(self.proximal_joints) != len(self.distal_joints):
            raise ValueError("one distal joint per proximal joint")
        if not self.step > 0.0:
            raise ValueError(f"step must be positive, got {self.step}")
        try:
            upper = [float(model.joint(name).range[1]) for name in self.proximal_joints]
            d_upper = [float(model.joint(name).range[1]) for name in self.distal_joints]
        except KeyError as err:
            raise ValueError(f"hand model lacks a closing joint: {err}") from None
        count = int(np.ceil(max(upper) / self.step)) + 1
        out = []
        for t in np.linspace(0.0, 1.0, count):
            angles = {}
            for p, d, hi, d_hi in zip(
                self.proximal_joints, self.distal_joints, upper, d_upper, strict=True
            ):
                angles[p] = t * hi
                angles[d] = min(self.distal_ratio * t * hi, d_hi)
            out.append(angles)
        return out


class HandKinematics:
    """Geom frames of the hand's collision geoms in the palm-site frame, for given joints."""

    def __init__(
        self,
        model: mujoco.MjModel,
        geom_ids: Sequence[int],
        *,
        palm_body: str,
        palm_site: str,
        spread_joints: tuple[str, ...],
    ) -> None:
        try:
            palm = model.body(palm_body).id
            self._site = model.site(palm_site).id
            self._spread = [model.joint(name).id for name in spread_joints]
        except KeyError as err:
            raise ValueError(f"hand model lacks a required element: {err}") from None
        self._model, self._data = model, mujoco.MjData(model)
        self._geom_ids = np.asarray(geom_ids, dtype=int)
        inside = subtree_bodies(model, palm)
        hinge_or_slide = (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE)
        joints = [
            j
            for j in range(model.njnt)
            if inside[model.jnt_bodyid[j]] and model.jnt_type[j] in hinge_or_slide
        ]
        self._open_qpos = model.qpos0.copy()
        self._open_qpos[model.jnt_qposadr[joints]] = 0.0
        first = self._spread[0]
        self.spread_range = model.jnt_range[first].copy() if model.jnt_limited[first] else None
        """(2,) the spread joint's limits, or None when it is unlimited."""
        self._followers = {}  # joint id -> (leader joint id, polycoef (5,))
        for e in range(model.neq):
            a, b = model.eq_obj1id[e], model.eq_obj2id[e]
            if (
                model.eq_type[e] == mujoco.mjtEq.mjEQ_JOINT
                and a in self._spread
                and b in self._spread
            ):
                self._followers[a] = (b, model.eq_data[e, :5].copy())

    def check_spread(self, spread: float) -> float:
        """The spread, clipped into the joint range; ValueError when it is outside (1e-6 slack)."""
        if not np.isfinite(spread):
            raise ValueError(f"spread must be finite, got {spread}")
        if self.spread_range is None:
            return float(spread)
        lo, hi = self.spread_range
        if not lo - 1e-6 <= spread <= hi + 1e-6:
            raise ValueError(f"spread {spread} outside the joint range [{lo}, {hi}]")
        return float(np.clip(spread, lo, hi))

    def geom_transforms(
        self, spread: float, joints: Mapping[str, float] | None = None
    ) -> np.ndarray:
        """(G, 4, 4) geom frames in the palm-site frame: the open hand at `spread`, with the
        named `joints` (e.g. a closing sample) set on top."""
        model, data = self._model, self._data
        spread = self.check_spread(spread)
        qpos = self._open_qpos.copy()
        adr = model.jnt_qposadr
        for j in self._spread:
            qpos[adr[j]] = spread
        for j, (leader, coef) in self._followers.items():  # MuJoCo: y - y0 = poly(x - x0)
            x = qpos[adr[leader]] - model.qpos0[adr[leader]]
            qpos[adr[j]] = model.qpos0[adr[j]] + np.polyval(coef[::-1], x)
        for name, angle in (joints or {}).items():
            qpos[model.joint(name).qposadr[0]] = angle
        data.qpos[:] = qpos
        mujoco.mj_kinematics(model, data)
        site = np.eye(4)
        site[:3, :3] = data.site_xmat[self._site].reshape(3, 3)
        site[:3, 3] = data.site_xpos[self._site]
        ids = self._geom_ids
        world = np.tile(np.eye(4), (len(ids), 1, 1))
        world[:, :3, :3] = data.geom_xmat[ids].reshape(-1, 3, 3)
        world[:, :3, 3] = data.geom_xpos[ids]
        return np.linalg.solve(site, world)  # site^-1 @ geom


def sampling_bound(transforms: Sequence[np.ndarray], radii: np.ndarray) -> float:
    """Half the largest move of any geom point between consecutive samples (G, 4, 4) each:
    every point of the swept volume lies this close to one of the samples. A point at most
    `radii` (G,) from its geom's origin moves at most |dc| + r * (rotation angle)."""
    bound = 0.0
    for a, b in zip(transforms[:-1], transforms[1:], strict=True):
        shift = np.linalg.norm(b[:, :3, 3] - a[:, :3, 3], axis=1)
        relative = np.einsum("gji,gjk->gik", a[:, :3, :3], b[:, :3, :3])
        cos = np.clip((np.trace(relative, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0)
        bound = max(bound, float(np.max(shift + radii * np.arccos(cos))))
    # Chord versus arc over one small step: a relative excess of theta^2 / 24, far below 1 %.
    return 0.5 * 1.01 * bound
