"""Hand-object contacts read from MuJoCo, expressed in the object frame.

MuJoCo's contact frame has its normal (frame[0:3]) pointing from geom1 to geom2, and
`mj_contactForce` returns the force in that frame with the normal component first. Here every
normal is flipped, where needed, to point INTO the object (the GWS convention), and positions
and normals are rotated into the object body's current frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np


@dataclass(frozen=True, eq=False)
class Contact:
    """One contact between a hand link and the object."""

    link: str
    """Name of the hand body whose geom touches the object (``palm``, ``f1_distal``...)."""
    position: np.ndarray
    """(3,) contact point in the object frame, metres."""
    normal: np.ndarray
    """(3,) unit normal in the object frame, pointing into the object."""
    force: float
    """Normal force magnitude, newtons (from `mj_contactForce`)."""

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Contact):
            return NotImplemented
        return (
            self.link == other.link
            and np.array_equal(self.position, other.position)
            and np.array_equal(self.normal, other.normal)
            and self.force == other.force
        )

    __hash__ = None  # type: ignore[assignment]

    @property
    def finger(self) -> str:
        """``f1``, ``f2``, ``f3`` or ``palm``: the part of the hand the link belongs to."""
        return self.link.split("_", 1)[0]

    def to_dict(self) -> dict[str, object]:
        return {
            "link": self.link,
            "position": [float(v) for v in self.position],
            "normal": [float(v) for v in self.normal],
            "force": float(self.force),
        }


def _active_hand_contacts(
    data: mujoco.MjData, hand_geoms: frozenset[int], object_geoms: frozenset[int]
) -> list[tuple[int, int, float]]:
    """(contact index, hand geom, sign that turns its frame's normal into the object) of every
    active hand-object contact, in MuJoCo's order."""
    found = []
    for i in range(data.ncon):
        con = data.contact[i]
        g1, g2 = int(con.geom[0]), int(con.geom[1])
        if g1 in hand_geoms and g2 in object_geoms:
            hand_geom, sign = g1, 1.0  # normal already points from hand into object
        elif g2 in hand_geoms and g1 in object_geoms:
            hand_geom, sign = g2, -1.0
        else:
            continue
        if con.efc_address < 0:  # excluded or inactive: no force was computed
            continue
        found.append((i, hand_geom, sign))
    return found


def _reported(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    hand_geoms: frozenset[int],
    object_geoms: frozenset[int],
    object_body: int,
) -> list[tuple[int, Contact]]:
    """(hand geom, contact) of every active hand-object contact, in MuJoCo's order."""
    rot = data.xmat[object_body].reshape(3, 3)  # world from object
    origin = data.xpos[object_body]
    wrench = np.zeros(6)
    found = []
    for i, hand_geom, sign in _active_hand_contacts(data, hand_geoms, object_geoms):
        con = data.contact[i]
        mujoco.mj_contactForce(model, data, i, wrench)
        normal_world = sign * con.frame[:3]
        contact = Contact(
            link=model.body(int(model.geom_bodyid[hand_geom])).name,
            position=rot.T @ (con.pos - origin),
            normal=rot.T @ normal_world,
            force=float(wrench[0]),
        )
        found.append((hand_geom, contact))
    return found


def hand_object_contacts(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    hand_geoms: frozenset[int],
    object_geoms: frozenset[int],
    object_body: int,
) -> tuple[Contact, ...]:
    """Every active contact between a hand geom and an object geom, in MuJoCo's order."""
    return tuple(c for _, c in _reported(model, data, hand_geoms, object_geoms, object_body))


def max_penetration(
    data: mujoco.MjData, hand_geoms: frozenset[int], other_geoms: frozenset[int]
) -> float:
    """Deepest penetration (metres, >= 0) between a hand geom and any of `other_geoms`."""
    deepest = 0.0
    for i in range(data.ncon):
        con = data.contact[i]
        g1, g2 = int(con.geom[0]), int(con.geom[1])
        if (g1 in hand_geoms and g2 in other_geoms) or (g2 in hand_geoms and g1 in other_geoms):
            deepest = max(deepest, -float(con.dist))
    return deepest


REGION_MIN_ALIGNMENT = 0.866
"""A touching box's face is used for its region only when its outward normal is within 30°
of the reported normals' mean; an edge or corner contact keeps MuJoCo's points."""

_REGION_BACKOFF = 0.003
"""Rays start this far (m) inside the link, so that a face already pressed into the object
by up to that much still sees the object's surface ahead."""


def contact_regions(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    hand_geoms: frozenset[int],
    object_geoms: frozenset[int],
    object_body: int,
    *,
    depth: float = 5e-4,
    samples: int = 9,
) -> tuple[Contact, ...]:
    """Contacts of every touching hand box as the region of its face that lies within `depth`
    of the object's surface, instead of the points MuJoCo reports.

    MuJoCo reports one to four corners of a touching patch, and which ones depends on a hair
    (a link at the edge of touching, the order of a mesh's vertices), so the reported points'
    hull is an unstable inner approximation of the touching region. Here, for each hand geom
    with an active contact on the object: the face of its box that points along the reported
    normals is sampled on a `samples` × `samples` grid (edges included), a ray is cast from
    each sample (started `_REGION_BACKOFF` inside the link) along the face normal, and every
    sample whose ray meets an object geom no farther than `depth` beyond the face becomes a
    contact at the hit point, with the face's normal (into the object). The link's reported
    normal force is shared evenly among its region's points. A geom that is not a box, whose
    face is not within 30° of the reported normals, or whose region is empty keeps MuJoCo's
    reported contacts.

    The result is a function of where the links are, not of how MuJoCo's collision chose its
    points: the built-in cylinder and the same cylinder loaded from an OBJ give ε within
    0.3 % on the power grasp whose reported contacts differ by 16 % (docs/gws.md).
    """
    if depth < 0 or samples < 2:
        raise ValueError("depth must be >= 0 and samples >= 2")
    by_geom: dict[int, list[Contact]] = {}
    for hand_geom, contact in _reported(model, data, hand_geoms, object_geoms, object_body):
        by_geom.setdefault(hand_geom, []).append(contact)
    rot = data.xmat[object_body].reshape(3, 3)  # world from object
    origin = data.xpos[object_body]
    # Rays see the groups of the object's geoms (MuJoCo's rays skip geoms of other groups and
    # geoms with alpha 0; the object's collision parts are drawn half transparent).
    group = np.zeros(6, dtype=np.uint8)
    for g in object_geoms:
        group[min(max(int(model.geom_group[g]), 0), 5)] = 1
    hit_geom = np.zeros(1, dtype=np.int32)
    grid = np.linspace(-1.0, 1.0, samples)
    found: list[Contact] = []
    for hand_geom, contacts in by_geom.items():
        region = _face_region(
            model, data, hand_geom, contacts, (rot, origin), object_geoms, group, hit_geom, grid,
            depth,
        )  # fmt: skip
        if not region:
            found.extend(contacts)
            continue
        share = sum(c.force for c in contacts) / len(region)
        link = contacts[0].link
        found.extend(Contact(link, p, n, share) for p, n in region)
    return tuple(found)


def _face_region(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    hand_geom: int,
    contacts: list[Contact],
    frame: tuple[np.ndarray, np.ndarray],
    object_geoms: frozenset[int],
    group: np.ndarray,
    hit_geom: np.ndarray,
    grid: np.ndarray,
    depth: float,
) -> list[tuple[np.ndarray, np.ndarray]]:
    """(position, normal) pairs in the object frame of one box's touching face region; empty
    where the region rule does not apply (see `contact_regions`). `frame`: the object's
    rotation (world from object) and origin."""
    rot, origin = frame
    if model.geom_type[hand_geom] != mujoco.mjtGeom.mjGEOM_BOX:
        return []
    mean = rot @ np.mean([c.normal for c in contacts], axis=0)  # world, into the object
    norm = float(np.linalg.norm(mean))
    if norm == 0.0:
        return []
    mean /= norm
    axes = data.geom_xmat[hand_geom].reshape(3, 3)  # columns: the box's axes in world
    size = model.geom_size[hand_geom]
    alignment = axes.T @ mean  # (3,)
    axis = int(np.argmax(np.abs(alignment)))
    if abs(alignment[axis]) < REGION_MIN_ALIGNMENT:
        return []
    face = np.sign(alignment[axis]) * axes[:, axis]
    u, v = (k for k in range(3) if k != axis)
    centre = data.geom_xpos[hand_geom] + face * size[axis]
    body = int(model.geom_bodyid[hand_geom])
    normal = rot.T @ face
    region = []
    for a in grid:
        for b in grid:
            sample = centre + axes[:, u] * (a * size[u]) + axes[:, v] * (b * size[v])
            start = sample - _REGION_BACKOFF * face
            distance = mujoco.mj_ray(model, data, start, face, group, 0, body, hit_geom)
            if distance < 0 or int(hit_geom[0]) not in object_geoms:
                continue
            if distance - _REGION_BACKOFF <= depth:
                region.append((rot.T @ (start + distance * face - origin), normal))
    return region
