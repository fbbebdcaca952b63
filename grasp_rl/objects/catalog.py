"""What the built-in objects are: how each mesh is made, its mass, friction and description.

`scripts/assets/make_objects.py` turns this catalogue into the files under `assets/objects/`; the
loader reads those files only. Masses are those of the everyday objects (a ceramic mug, an
empty plastic handset, a full half-litre bottle); the density is derived from each mesh's
volume so that the mesh weighs that much.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import trimesh

from grasp_rl.objects import shapes
from grasp_rl.objects.decompose import DecompositionParams
from grasp_rl.objects.load import DEFAULT_FRICTION


@dataclass(frozen=True)
class BuiltinSpec:
    name: str
    make: Callable[[], trimesh.Trimesh]
    """Builds the watertight mesh in the object frame."""
    mass: float
    """Kilograms."""
    description: str
    friction: float = DEFAULT_FRICTION
    decomposition: DecompositionParams = field(default_factory=DecompositionParams)
    """How the convex parts are made (by scripts/assets/make_objects.py, never at load time)."""


BUILTINS: tuple[BuiltinSpec, ...] = (
    BuiltinSpec(
        name="mug",
        make=shapes.make_mug,
        mass=0.33,
        description="ceramic mug, 8 cm wide, 9.5 cm tall, 4.5 mm wall, C-shaped handle on +x",
        # The thin wall needs tighter parts than the default, or they fill the cavity.
        decomposition=DecompositionParams(threshold=0.03, max_convex_hull=32),
    ),
    BuiltinSpec(
        name="phone",
        make=shapes.make_phone,
        mass=0.20,
        description="telephone handset, 20 cm long, lying on its ear- and mouthpiece",
    ),
    BuiltinSpec(
        name="box",
        make=shapes.make_box,
        mass=0.25,
        description="closed cardboard box, 5 x 8 x 12 cm, standing on its small face",
    ),
    BuiltinSpec(
        name="cylinder",
        make=shapes.make_cylinder,
        mass=0.35,
        description="solid cylinder (a can), radius 3.5 cm, 12 cm tall",
    ),
    BuiltinSpec(
        name="sphere",
        make=shapes.make_sphere,
        mass=0.20,
        description="ball the size of an orange, radius 4 cm, resting on a 1.8 cm flat",
    ),
    BuiltinSpec(
        name="bottle",
        make=shapes.make_bottle,
        mass=0.52,
        description="full half-litre water bottle, 6.5 cm wide, 20.5 cm tall, with cap",
    ),
)
