"""The object flags of `train`, `bench` and `batch` (--scale --mass --density
--keep-orientation --any-size) and the ``[object]`` overrides they make."""

from __future__ import annotations

from typing import Annotated, Any

import typer

ScaleOption = Annotated[
    float | None, typer.Option(help="Scale of a mesh file to metres (0.001 for millimetres).")
]
MassOption = Annotated[
    float | None, typer.Option(help="Object mass, kg (default: the built-in's, or by density).")
]
DensityOption = Annotated[
    float | None, typer.Option(help="Object density, kg/m^3 (default 500), instead of --mass.")
]
KeepOrientationOption = Annotated[
    bool,
    typer.Option(
        "--keep-orientation", help="Keep a mesh file's orientation, not its most stable rest."
    ),
]
AnySizeOption = Annotated[
    bool,
    typer.Option("--any-size", help="Load an object larger than 1 m or smaller than 5 mm."),
]


def object_overrides(
    name: str | None,
    *,
    scale: float | None = None,
    mass: float | None = None,
    density: float | None = None,
    keep_orientation: bool = False,
    any_size: bool = False,
) -> dict[str, Any]:
    """The ``[object]`` settings of the object flags, only those given (a config file's hold
    otherwise); a mass given drops a density from the file and the other way round."""
    out: dict[str, Any] = {}
    for key, value in (("name", name), ("scale", scale), ("mass", mass), ("density", density)):
        if value is not None:
            out[key] = value
    if mass is not None and density is None:
        out["density"] = None
    if density is not None and mass is None:
        out["mass"] = None
    if keep_orientation:
        out["keep_orientation"] = True
    if any_size:
        out["any_size"] = True
    return out
