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


def hand_object_contacts(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    hand_geoms: frozenset[int],
    object_geoms: frozenset[int],
    object_body: int,
) -> tuple[Contact, ...]:
    """Every active contact between a hand geom and an object geom, in MuJoCo's order."""
    rot = data.xmat[object_body].reshape(3, 3)  # world from object
    origin = data.xpos[object_body]
    wrench = np.zeros(6)
    found: list[Contact] = []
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
        mujoco.mj_contactForce(model, data, i, wrench)
        normal_world = sign * con.frame[:3]
        found.append(
            Contact(
                link=model.body(int(model.geom_bodyid[hand_geom])).name,
                position=rot.T @ (con.pos - origin),
                normal=rot.T @ normal_world,
                force=float(wrench[0]),
            )
        )
    return tuple(found)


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
