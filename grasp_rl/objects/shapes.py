"""Watertight meshes of the built-in objects, made from primitives and manifold3d booleans.

Every builder returns a mesh already in the object frame: resting on its bottom face at z = 0,
z up, the centre of the bottom face at x = y = 0 (checked by the tests, not assumed). Sizes are
those of the everyday objects they stand for, in metres. `scripts/assets/make_objects.py` runs these
once and ships the result under `assets/objects/`; nothing here runs when an object is loaded.
"""

from __future__ import annotations

import numpy as np
import trimesh
from trimesh.creation import box, capsule, cylinder, icosphere, revolve, torus
from trimesh.transformations import rotation_matrix, translation_matrix

from grasp_rl.objects.placement import drop_to_table

_SECTIONS = 64
"""Polygon sides of a round body: the chord error is r(1 - cos(pi/64)) ~ 0.05 mm at r = 4 cm."""


def _upright_cylinder(radius: float, z0: float, z1: float, sections: int = _SECTIONS):
    return cylinder(
        radius=radius,
        height=z1 - z0,
        sections=sections,
        transform=translation_matrix([0.0, 0.0, 0.5 * (z0 + z1)]),
    )


def _union(*meshes: trimesh.Trimesh) -> trimesh.Trimesh:
    return trimesh.boolean.union(list(meshes), engine="manifold")


def make_mug(
    radius: float = 0.040,
    height: float = 0.095,
    wall: float = 0.0045,
    bottom: float = 0.006,
    handle_radius: float = 0.025,
    handle_thickness: float = 0.006,
) -> trimesh.Trimesh:
    """A ceramic mug: an open cylindrical shell with a bottom and a C-shaped handle on +x.

    The handle is the outer half of a torus (major radius `handle_radius`, tube radius
    `handle_thickness`) standing in the xz plane, centred on the outer wall at 53 % of the
    height; the part of the torus inside the cup is cut away with the cavity.
    """
    outer = _upright_cylinder(radius, 0.0, height)
    # The cavity pokes out above the rim so that the boolean leaves a clean open top.
    cavity = _upright_cylinder(radius - wall, bottom, height + 0.01)
    handle = torus(
        handle_radius,
        handle_thickness,
        major_sections=48,
        minor_sections=16,
        transform=translation_matrix([radius, 0.0, 0.53 * height])
        @ rotation_matrix(np.pi / 2, [1.0, 0.0, 0.0]),
    )
    solid = _union(outer, handle)
    return trimesh.boolean.difference([solid, cavity], engine="manifold")


def make_phone(
    length: float = 0.20,
    ear_radius: float = 0.027,
    mouth_radius: float = 0.025,
    cup_height: float = 0.036,
    handle_width: float = 0.036,
    handle_thickness: float = 0.025,
    handle_top: float = 0.055,
) -> trimesh.Trimesh:
    """A telephone handset lying on its earpiece and mouthpiece, the handle bridging above.

    The cups are truncated cones (their faces on the table, tapering by 20 % upwards); the
    handle is a capsule of elliptical section along x joining the tops of the cups. The gap
    between the handle and the table lets fingers close around the handle.
    """
    ear_x = -0.5 * length + ear_radius
    mouth_x = 0.5 * length - mouth_radius

    def cup(x: float, r: float) -> trimesh.Trimesh:
        profile = [[0.0, 0.0], [r, 0.0], [0.8 * r, cup_height], [0.0, cup_height]]
        mesh = revolve(profile, sections=_SECTIONS)
        return mesh.apply_translation([x, 0.0, 0.0])

    # A capsule along z with radius = half the thickness, squeezed into an ellipse in y.
    r = 0.5 * handle_thickness
    bar = capsule(height=mouth_x - ear_x, radius=r, count=[32, 16])
    bar.apply_transform(rotation_matrix(np.pi / 2, [0.0, 1.0, 0.0]))
    bar.apply_scale([1.0, handle_width / handle_thickness, 1.0])
    bar.apply_translation([0.5 * (ear_x + mouth_x), 0.0, handle_top - r])
    mesh = _union(cup(ear_x, ear_radius), cup(mouth_x, mouth_radius), bar)
    # The two cups differ, so the centre of the support polygon is not exactly at x = 0.
    placed, _ = drop_to_table(mesh)
    return placed


def make_box(size: tuple[float, float, float] = (0.05, 0.08, 0.12)) -> trimesh.Trimesh:
    """A closed cardboard box (x, y, z sizes) standing on its smallest face."""
    sx, sy, sz = size
    return box([sx, sy, sz], transform=translation_matrix([0.0, 0.0, 0.5 * sz]))


def make_cylinder(radius: float = 0.035, height: float = 0.12) -> trimesh.Trimesh:
    """A solid can-sized cylinder standing on one end."""
    return _upright_cylinder(radius, 0.0, height)


def make_sphere(radius: float = 0.04, flat: float = 0.001) -> trimesh.Trimesh:
    """A ball (an icosphere, 1280 faces) with a cap of height `flat` cut off where it rests.

    A true sphere touches the table at one point and rolls at the slightest push; the 1 mm cut
    leaves a flat of radius sqrt(2 r flat) ~ 9 mm, as the table flattens an orange, so the ball
    stays put until the hand pushes it.
    """
    ball = icosphere(subdivisions=3, radius=radius).apply_translation([0, 0, radius - flat])
    below = box([4 * radius] * 3, transform=translation_matrix([0.0, 0.0, -2 * radius]))
    return trimesh.boolean.difference([ball, below], engine="manifold")


def make_bottle(
    radius: float = 0.0325,
    shoulder: float = 0.14,
    neck_radius: float = 0.0135,
    neck: float = 0.182,
    cap_radius: float = 0.0155,
    cap: float = 0.188,
    height: float = 0.205,
) -> trimesh.Trimesh:
    """A half-litre water bottle: body, a rounded shoulder, a neck and a screw cap.

    A solid of revolution of the (radius, z) profile; `shoulder`, `neck` and `cap` are the
    heights where the shoulder starts, the neck starts and the cap starts.
    """
    t = np.linspace(0.0, 1.0, 12)
    # Cosine shoulder: tangent to the body below and to the neck above.
    shoulder_r = neck_radius + (radius - neck_radius) * 0.5 * (1.0 + np.cos(np.pi * t))
    shoulder_z = shoulder + (neck - shoulder) * t
    profile = np.vstack(
        [
            [[0.0, 0.0], [radius, 0.0]],
            np.column_stack([shoulder_r, shoulder_z]),
            [[neck_radius, cap], [cap_radius, cap], [cap_radius, height], [0.0, height]],
        ]
    )
    return revolve(profile, sections=48)
