"""Collision check of the open hand against the object and the table, without physics.

`HandCollisionChecker` answers "does the open hand, with its palm frame at `pose` in the object
frame and the given spread, intersect the object or the table?". The grasp executor uses it to
reject colliding poses before simulating, the search environment to mask moves.

How it is fast: every shape is built once (hand geoms as fcl primitives or convex hulls, object
convex parts as fcl convex hulls). The hand's geom poses relative to the palm frame depend only
on the spread; they come from MuJoCo's forward kinematics of the hand model (flexion joints at
0, i.e. straight) and are cached per spread value, so the hand is rigid per query. A query then
moves the object into the palm frame (one transform), lets fcl's broadphase (or a numpy bounds
prefilter) discard hand-geom / part pairs that are apart, and runs fcl's narrowphase on the
rest. The table (the half-space z < 0 of the object frame) needs no fcl call: each geom's lowest
point follows exactly from its support function.

`closing_sweep_hits` is the same question for the whole closing motion (the prescreen that
spares physics runs which could only miss): the closing path is sampled, and the distance test
is widened by the largest move of any geom point between samples, so it never misses.

Penetration depth between non-convex BVH meshes reads as 0 in fcl, and a BVH misses a geom that
lies wholly inside it; convex parts have neither problem, which is why the object is taken as
its convex parts (the union MuJoCo collides too).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import fcl
import mujoco
import numpy as np
import numpy.typing as npt

from grasp_rl import hand
from grasp_rl.collision.kinematics import ClosingPath, HandKinematics, sampling_bound
from grasp_rl.collision.shapes import HandGeoms, ObjectParts, PlacedGeoms
from grasp_rl.objects.model import GraspObject

_CACHE_LIMIT = 4096  # postures kept per checker; a posture is ~G fcl objects
SWEEP_MARGIN = 0.005
"""Default safety distance (m) of `closing_sweep_hits`, for servo lag and a yielding palm."""


@dataclass(frozen=True, eq=False)
class _Posture:
    """The hand in one joint configuration, rigid in the palm frame."""

    geoms: PlacedGeoms  # geom frames, bounds and support data in the palm frame
    objects: tuple[fcl.CollisionObject, ...]  # (G,) placed at `geoms.transforms`
    manager: fcl.DynamicAABBTreeCollisionManager


@dataclass(frozen=True, eq=False)
class _Sweep:
    """Samples of the closing hand at one spread, and bounds on their union."""

    postures: tuple[_Posture, ...]
    bound: float  # every swept point is this close to a sample (m)
    lo: np.ndarray  # (S G, 3) bounds of every geom in every sample, palm frame
    hi: np.ndarray  # (S G, 3)
    union_lo: np.ndarray  # (G, 3) bounds of each geom over all samples
    union_hi: np.ndarray  # (G, 3)


class HandCollisionChecker:
    """Open-hand collision queries against one object (and the table) with python-fcl.

    Args:
        model: compiled MuJoCo model holding the hand (the hand alone or a whole scene). Its
            collision geoms are those of the `palm_body` subtree with contype|conaffinity != 0.
        obj: the object; its `convex_parts` (object frame) are what the hand is checked against.
        table: also check against the table, the half-space z < 0 of the object frame.
        margin: safety distance in metres: a pose collides when any hand geom comes closer than
            this to the object or the table (fcl distance queries instead of boolean ones).
        method: ``"broadphase"`` (fcl's dynamic AABB tree manager against the parts),
            ``"pairwise"`` (a numpy bounds prefilter, then fcl per surviving pair), or
            ``"auto"``: broadphase for boolean queries (margin 0), pairwise for distance
            queries (margin > 0), the faster of the two in each case
            (scripts/bench/bench_collision.py).
        palm_body, palm_site, spread_joints: names in the hand model. Spread joints tied to
            another spread joint by a joint equality follow it through its polynomial; the
            others are set to the spread value.
        closing: how the fingers close, for `closing_sweep_hits`.

    Queries move shared fcl objects: use one checker per thread.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        obj: GraspObject,
        *,
        table: bool = True,
        margin: float = 0.0,
        method: Literal["auto", "pairwise", "broadphase"] = "auto",
        palm_body: str = hand.PALM_BODY,
        palm_site: str = hand.PALM_SITE,
        spread_joints: tuple[str, ...] = hand.SPREAD_JOINTS,
        closing: ClosingPath | None = None,
    ) -> None:
        if not np.isfinite(margin) or margin < 0.0:
            raise ValueError(f"margin must be finite and >= 0, got {margin}")
        if method not in ("auto", "pairwise", "broadphase"):
            raise ValueError(f"method must be auto, pairwise or broadphase, got {method!r}")
        if method == "auto":
            method = "pairwise" if margin > 0.0 else "broadphase"
        if not obj.convex_parts:
            raise ValueError(f"object {obj.name!r} has no convex parts")
        try:
            palm = model.body(palm_body).id
        except KeyError:
            raise ValueError(f"hand model lacks the body {palm_body!r}") from None
        self.table, self.margin, self.method = table, float(margin), method
        self._model = model
        self._geoms = HandGeoms.from_model(model, palm)
        self._kinematics = HandKinematics(
            model,
            self._geoms.geom_ids,
            palm_body=palm_body,
            palm_site=palm_site,
            spread_joints=spread_joints,
        )
        self._closing = closing if closing is not None else ClosingPath()
        self._closing_samples: list[dict[str, float]] | None = None

        self._parts = ObjectParts(obj.convex_parts)
        self._request = fcl.CollisionRequest()
        self._distance_request = fcl.DistanceRequest(enable_signed_distance=True)
        self._postures: dict[float, _Posture] = {}
        self._sweeps: dict[float, _Sweep] = {}

    @classmethod
    def from_model(cls, model: mujoco.MjModel, obj: GraspObject, **kwargs) -> HandCollisionChecker:
        """Same as the constructor: the checker for the hand in `model` against `obj`."""
        return cls(model, obj, **kwargs)

    @classmethod
    def for_object(cls, obj: GraspObject, **kwargs) -> HandCollisionChecker:
        """The checker for the project's Barrett-like hand (`grasp_rl.hand`) against `obj`."""
        return cls(hand.get_spec().compile(), obj, **kwargs)

    @property
    def hand_bodies(self) -> tuple[str, ...]:
        """(G,) hand body of each collision geom, in the order of `geom_transforms`."""
        return self._geoms.body_names

    def geom_transforms(self, spread: float) -> np.ndarray:
        """(G, 4, 4) the hand's collision geom frames in the palm frame of the open hand."""
        return self._posture(spread).geoms.transforms.copy()

    def collides(self, pose: npt.ArrayLike, spread: float) -> bool:
        """True if the open hand at `pose` (4, 4) (palm in object frame) hits object or table."""
        pose = _check_pose(pose)
        posture = self._posture(spread)
        if self.table and posture.geoms.lowest(pose[None, 2, :3])[0] + pose[2, 3] < self.margin:
            return True
        return self._hits_object(pose, posture)

    def collides_many(self, poses: npt.ArrayLike, spread: float) -> np.ndarray:
        """(K,) bool: `collides` for each of the poses (K, 4, 4) at one spread."""
        poses = np.asarray(poses, dtype=float)
        if poses.ndim != 3 or poses.shape[1:] != (4, 4):
            raise ValueError(f"poses must have shape (K, 4, 4), got {poses.shape}")
        posture = self._posture(spread)
        hit = np.zeros(len(poses), dtype=bool)
        if self.table and len(poses):
            hit = posture.geoms.lowest(poses[:, 2, :3]) + poses[:, 2, 3] < self.margin
        for k in np.flatnonzero(~hit):
            hit[k] = self._hits_object(poses[k], posture)
        return hit

    def distance(self, pose: npt.ArrayLike, spread: float, *, table: bool | None = None) -> float:
        """Signed minimum distance in metres from the open hand to the object (and the table
        when `table`, default: as constructed); negative is penetration depth."""
        pose = _check_pose(pose)
        posture = self._posture(spread)
        best = np.inf
        if self.table if table is None else table:
            best = float(posture.geoms.lowest(pose[None, 2, :3])[0] + pose[2, 3])
        lower = self._parts.box_gaps(pose, posture.geoms.lo, posture.geoms.hi)  # (P, G)
        self._parts.place(pose)
        for flat in np.argsort(lower, axis=None):
            p, g = np.unravel_index(flat, lower.shape)
            if lower[p, g] > 0.0 and lower[p, g] >= best:  # the rest are at least this far
                break
            pair = fcl.distance(posture.objects[g], self._parts.objects[p], self._distance_request)
            best = min(best, pair)
        return float(best)

    def contact_pairs(self, pose: npt.ArrayLike, spread: float) -> list[tuple[str, str]]:
        """Every (hand body, "table" | "part <i>") pair in collision (within the margin)."""
        pose = _check_pose(pose)
        posture = self._posture(spread)
        pairs: list[tuple[str, str]] = []
        if self.table:
            lowest = posture.geoms.heights(pose[None, 2, :3])[0] + pose[2, 3]
            pairs += [(self.hand_bodies[g], "table") for g in np.flatnonzero(lowest < self.margin)]
        self._parts.place(pose)
        for p, part in enumerate(self._parts.objects):
            for g, geom in enumerate(posture.objects):
                if self._pair_hits(geom, part):
                    pairs.append((self.hand_bodies[g], f"part {p}"))
        return list(dict.fromkeys(pairs))

    def closing_sweep_hits(
        self, pose: npt.ArrayLike, spread: float, *, margin: float = SWEEP_MARGIN
    ) -> bool:
        """True unless the whole volume the hand sweeps while closing freely (`closing`; palm
        fixed at `pose`, spread held; palm geoms included) stays farther than `margin` from
        the object.

        False means closing cannot touch the object: a physics run could only report a miss.
        Conservative: the closing path is sampled and the margin widened by the largest gap
        between samples, so no swept point is missed. The table is ignored. `margin` covers
        what the kinematic path leaves out (servo lag of the distal links, a yielding weld).
        """
        if not np.isfinite(margin) or margin < 0.0:
            raise ValueError(f"margin must be finite and >= 0, got {margin}")
        pose = _check_pose(pose)
        sweep = self._sweep(spread)
        reach = margin + sweep.bound
        near = self._parts.box_gaps(pose, sweep.union_lo, sweep.union_hi) <= reach  # (P, G)
        parts = np.flatnonzero(near.any(axis=1))
        if not len(parts):
            return False
        count = len(sweep.postures)
        gaps = self._parts.box_gaps(pose, sweep.lo, sweep.hi, parts).reshape(len(parts), count, -1)
        gaps[~np.broadcast_to(near[parts, None, :], gaps.shape)] = np.inf
        close = np.flatnonzero(gaps <= reach)
        close = close[np.argsort(gaps.flat[close])]  # nearest first: a hit ends the search early
        rows, samples, geoms = np.unravel_index(close, gaps.shape)
        self._parts.place(pose, parts)
        for p, s, g in zip(parts[rows], samples, geoms, strict=True):
            if fcl.distance(sweep.postures[s].objects[g], self._parts.objects[p]) < reach:
                return True
        return False

    # -- internals ---------------------------------------------------------------------------

    def _posture(self, spread: float) -> _Posture:
        key = round(float(spread), 9)  # nanoradians: far below any geometric effect
        posture = self._postures.get(key)
        if posture is None:
            if len(self._postures) >= _CACHE_LIMIT:
                self._postures.clear()
            posture = self._postures[key] = self._build_posture(key)
        return posture

    def _sweep(self, spread: float) -> _Sweep:
        key = round(float(spread), 9)
        sweep = self._sweeps.get(key)
        if sweep is None:
            if self._closing_samples is None:
                self._closing_samples = self._closing.samples(self._model)
            postures = tuple(self._build_posture(key, s) for s in self._closing_samples)
            transforms = [p.geoms.transforms for p in postures]
            if len(self._sweeps) >= _CACHE_LIMIT // len(postures):
                self._sweeps.clear()
            sweep = self._sweeps[key] = _Sweep(
                postures=postures,
                bound=sampling_bound(transforms, self._geoms.radii),
                lo=np.concatenate([p.geoms.lo for p in postures]),
                hi=np.concatenate([p.geoms.hi for p in postures]),
                union_lo=np.min([p.geoms.lo for p in postures], axis=0),
                union_hi=np.max([p.geoms.hi for p in postures], axis=0),
            )
        return sweep

    def _build_posture(self, spread: float, joints: dict[str, float] | None = None) -> _Posture:
        transforms = self._kinematics.geom_transforms(spread, joints)  # (G, 4, 4)
        objects = tuple(
            fcl.CollisionObject(shape, fcl.Transform(t[:3, :3], t[:3, 3]))
            for shape, t in zip(self._geoms.shapes, transforms, strict=True)
        )
        manager = fcl.DynamicAABBTreeCollisionManager()
        manager.registerObjects(list(objects))
        manager.setup()
        return _Posture(self._geoms.place(transforms), objects, manager)

    def _pair_hits(self, geom: fcl.CollisionObject, part: fcl.CollisionObject) -> bool:
        if self.margin > 0.0:  # unsigned request: -1 when penetrating, which is < margin too
            return fcl.distance(geom, part) < self.margin
        return fcl.collide(geom, part, self._request) > 0

    def _hits_object(self, pose: np.ndarray, posture: _Posture) -> bool:
        if self.method == "broadphase":
            return self._hits_object_broadphase(pose, posture)
        near = (
            self._parts.box_gaps(pose, posture.geoms.lo, posture.geoms.hi) <= self.margin
        )  # (P, G)
        candidates = np.flatnonzero(near.any(axis=1))
        if not len(candidates):
            return False
        self._parts.place(pose, candidates)
        for p in candidates:
            part = self._parts.objects[p]
            for g in np.flatnonzero(near[p]):
                if self._pair_hits(posture.objects[g], part):
                    return True
        return False

    def _hits_object_broadphase(self, pose: np.ndarray, posture: _Posture) -> bool:
        self._parts.place(pose)
        self._parts.manager.update()
        if self.margin > 0.0:
            data = fcl.DistanceData()
            posture.manager.distance(self._parts.manager, data, fcl.defaultDistanceCallback)
            return data.result.min_distance < self.margin
        data = fcl.CollisionData(request=self._request)
        posture.manager.collide(self._parts.manager, data, _stop_at_first_hit)
        return bool(data.done)


def _stop_at_first_hit(o1: fcl.CollisionObject, o2: fcl.CollisionObject, data) -> bool:
    # fcl's default callback collects contacts; a yes/no answer can stop at the first hit.
    if not data.done and fcl.collide(o1, o2, data.request) > 0:
        data.done = True
    return data.done


def _check_pose(pose: npt.ArrayLike) -> np.ndarray:
    pose = np.asarray(pose, dtype=float)
    if pose.shape != (4, 4):
        raise ValueError(f"pose must have shape (4, 4), got {pose.shape}")
    return pose
