"""The tabletop scene with an object: `scenes/tabletop.xml` (table, lights, cameras, hand) plus
a free body `object` composed in with `MjSpec`.

The object body's frame is the object frame (origin at the centre of its bottom face, z up),
so with `object_free` at the identity the object rests on the table top (world z = 0) and
object frame == world frame. Each convex part becomes one collision mesh geom (MuJoCo collides
a mesh as its convex hull, so the parts must be convex); the full mesh is added once more as a
visual geom that never collides. Mass, centre of mass and inertia come from the `GraspObject`,
never from the geoms.

Build the model once per object and reuse it for every trial: compiling costs milliseconds,
a trial needs only `mj_resetData`.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from grasp_rl import hand
from grasp_rl.core.paths import TABLETOP_XML
from grasp_rl.objects.model import GraspObject

OBJECT_BODY = "object"
OBJECT_JOINT = "object_free"
OBJECT_VISUAL_GEOM = "object_visual"
TABLE_BODY = "table"
TABLE_GEOM = "table"

OBJECT_TORSIONAL_FRICTION = 0.005
"""Torsional friction (metres, MuJoCo's friction[1]) of the object's contacts."""
OBJECT_ROLLING_FRICTION = 0.0001
OBJECT_SOLREF = (0.004, 1.0)
"""Stiff contacts: at MuJoCo's default 0.02 fingers sink ~2 mm into the object, at 0.004 ~0.3."""


def scene_spec(obj: GraspObject | None = None) -> mujoco.MjSpec:
    """The tabletop scene as an editable spec, with `obj` added as the free body `object`."""
    spec = mujoco.MjSpec.from_file(str(TABLETOP_XML))
    if obj is not None:
        add_object(spec, obj)
    return spec


def build_model(obj: GraspObject | None = None) -> mujoco.MjModel:
    """Compile the tabletop scene with `obj` (or without an object)."""
    return scene_spec(obj).compile()


def add_object(spec: mujoco.MjSpec, obj: GraspObject) -> mujoco.MjsBody:
    """Add `obj` to `spec` as a free body named `object` at the world origin."""
    _check_object(obj)
    body = spec.worldbody.add_body(name=OBJECT_BODY)
    body.add_freejoint(name=OBJECT_JOINT)
    body.explicitinertial = True
    body.mass = float(obj.mass)
    body.ipos = np.asarray(obj.com, dtype=float)
    inertia = np.asarray(obj.inertia, dtype=float)  # (3, 3)
    body.fullinertia = [
        inertia[0, 0],
        inertia[1, 1],
        inertia[2, 2],
        inertia[0, 1],
        inertia[0, 2],
        inertia[1, 2],
    ]
    # The object's geoms win the contact-parameter mix against the hand's (priority), so every
    # hand contact uses the object's friction: the coefficient the GWS assumes. The table
    # (priority 2) sets its own contacts with the object.
    friction = [float(obj.friction), OBJECT_TORSIONAL_FRICTION, OBJECT_ROLLING_FRICTION]
    for i, part in enumerate(obj.convex_parts):
        mesh = _add_mesh(spec, f"object_part_{i}", part)
        body.add_geom(
            name=f"object_part_{i}",
            type=mujoco.mjtGeom.mjGEOM_MESH,
            meshname=mesh.name,
            contype=hand.WORLD_CONTYPE,
            conaffinity=hand.WORLD_CONAFFINITY,
            condim=4,
            priority=1,
            friction=friction,
            solref=list(OBJECT_SOLREF),
            group=3,
            rgba=[0.9, 0.5, 0.2, 0.5],
        )
    visual = _add_mesh(spec, "object_visual", obj.mesh)
    body.add_geom(
        name=OBJECT_VISUAL_GEOM,
        type=mujoco.mjtGeom.mjGEOM_MESH,
        meshname=visual.name,
        contype=0,
        conaffinity=0,
        group=2,
        rgba=[0.85, 0.45, 0.2, 1.0],
    )
    return body


def _add_mesh(spec: mujoco.MjSpec, name: str, mesh) -> mujoco.MjsMesh:
    vertices = np.asarray(mesh.vertices, dtype=np.float64)  # (n, 3)
    faces = np.asarray(mesh.faces, dtype=np.int32)  # (m, 3)
    added = spec.add_mesh(name=name)
    added.uservert = vertices.ravel().tolist()
    added.userface = faces.ravel().tolist()
    # Inertia from the convex hull: never fails on open or non-manifold visual meshes, and the
    # body's inertial is explicit anyway.
    added.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_CONVEX
    return added


def _check_object(obj: GraspObject) -> None:
    if not obj.convex_parts:
        raise ValueError(f"object {obj.name!r} has no convex parts")
    if not (np.isfinite(obj.mass) and obj.mass > 0):
        raise ValueError(f"object {obj.name!r} has mass {obj.mass}; it must be positive")
    if np.asarray(obj.com).shape != (3,) or np.asarray(obj.inertia).shape != (3, 3):
        raise ValueError(f"object {obj.name!r}: com must be (3,) and inertia (3, 3)")
    if not obj.friction > 0:
        raise ValueError(f"object {obj.name!r} has friction {obj.friction}; it must be positive")


@dataclass(frozen=True)
class SceneIndex:
    """Ids and addresses into a compiled tabletop model, looked up once."""

    palm_body: int
    mocap_id: int
    palm_qpos: int
    """Address of `palm_free` in qpos (7 values: position, quaternion w x y z)."""
    palm_dof: int
    object_body: int
    object_qpos: int
    object_dof: int
    object_geoms: frozenset[int]
    hand_geoms: frozenset[int]
    table_geom: int
    joint_qpos: dict[str, int]
    joint_dof: dict[str, int]
    actuators: dict[str, int]
    equalities: dict[str, int]

    @classmethod
    def from_model(cls, model: mujoco.MjModel) -> SceneIndex:
        def jid(name: str) -> int:
            return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)

        def bid(name: str) -> int:
            return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)

        object_body = bid(OBJECT_BODY)
        if object_body < 0:
            raise ValueError("the model has no body named 'object'")
        hand_body_ids = {bid(name) for name in hand.HAND_BODIES}
        geom_body = model.geom_bodyid
        collides = (model.geom_contype != 0) | (model.geom_conaffinity != 0)
        palm = bid(hand.PALM_BODY)
        return cls(
            palm_body=palm,
            mocap_id=int(model.body_mocapid[bid(hand.MOCAP_BODY)]),
            palm_qpos=int(model.jnt_qposadr[jid(hand.PALM_FREE_JOINT)]),
            palm_dof=int(model.jnt_dofadr[jid(hand.PALM_FREE_JOINT)]),
            object_body=object_body,
            object_qpos=int(model.jnt_qposadr[jid(OBJECT_JOINT)]),
            object_dof=int(model.jnt_dofadr[jid(OBJECT_JOINT)]),
            object_geoms=frozenset(
                int(g) for g in np.flatnonzero((geom_body == object_body) & collides)
            ),
            hand_geoms=frozenset(
                int(g) for g in range(model.ngeom) if geom_body[g] in hand_body_ids and collides[g]
            ),
            table_geom=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, TABLE_GEOM),
            joint_qpos={n: int(model.jnt_qposadr[jid(n)]) for n in hand.FINGER_JOINTS},
            joint_dof={n: int(model.jnt_dofadr[jid(n)]) for n in hand.FINGER_JOINTS},
            actuators={
                n: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, n) for n in hand.ACTUATORS
            },
            equalities={
                n: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_EQUALITY, n)
                for n in (hand.HAND_WELD, hand.SPREAD_COUPLING, *hand.LOCK_EQUALITIES)
            },
        )
