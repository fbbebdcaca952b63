"""`grasp-rl objects`: the built-in objects; `grasp-rl objects show OBJECT`: one object loaded."""

from __future__ import annotations

import json
import time

import numpy as np
import typer

from grasp_rl.cli.app import app
from grasp_rl.objects.builtins import builtin_info, builtin_names

objects_app = typer.Typer(no_args_is_help=False)
app.add_typer(objects_app, name="objects")


def _rows() -> list[dict]:
    rows = []
    for name in builtin_names():
        info = builtin_info(name)
        rows.append(
            {
                "name": info.name,
                "extents_cm": [round(100.0 * x, 2) for x in info.extents],
                "mass_kg": info.mass,
                "friction": info.friction,
                "parts": len(info.parts),
                "description": info.description,
            }
        )
    return rows


@objects_app.callback(invoke_without_command=True)
def objects(
    ctx: typer.Context,
    as_json: bool = typer.Option(False, "--json", help="Print a JSON list instead of a table."),
) -> None:
    """List the built-in objects: size (x, y, z extents in cm), mass, friction, convex parts.

    Any of these names, or the path of a mesh file (STL, OBJ, PLY, GLB), is accepted
    wherever a command takes an object; `grasp-rl objects show OBJECT` loads one.
    """
    if ctx.invoked_subcommand is not None:
        return
    rows = _rows()
    if as_json:
        typer.echo(json.dumps(rows, indent=2))
        return
    sizes = [" x ".join(f"{x:.1f}" for x in r["extents_cm"]) for r in rows]
    w_name = max(len("name"), *(len(r["name"]) for r in rows))
    w_size = max(len("size (cm)"), *(len(s) for s in sizes))
    typer.echo(
        f"{'name':<{w_name}}  {'size (cm)':<{w_size}}  {'mass (kg)':>9}  {'mu':>4}  "
        f"{'parts':>5}  description"
    )
    for r, size in zip(rows, sizes, strict=True):
        typer.echo(
            f"{r['name']:<{w_name}}  {size:<{w_size}}  {r['mass_kg']:>9.3f}  "
            f"{r['friction']:>4.2f}  {r['parts']:>5d}  {r['description']}"
        )


@objects_app.command("show")
def show(
    obj: str = typer.Argument(..., help="A built-in name or the path of a mesh file."),
    scale: float = typer.Option(1.0, help="Scale to metres (0.001 for a file in mm)."),
    mass: float | None = typer.Option(None, help="Mass in kg (default: from density)."),
    density: float | None = typer.Option(None, help="Density in kg/m^3 (default 500)."),
    keep_orientation: bool = typer.Option(
        False, help="Keep the file's orientation instead of the most stable rest pose."
    ),
    any_size: bool = typer.Option(
        False, "--any-size", help="Load an object larger than 1 m or smaller than 5 mm."
    ),
    as_json: bool = typer.Option(False, "--json", help="Print JSON instead of text."),
) -> None:
    """Load one object as the planner will see it and print its size, mass properties and
    convex parts (a mesh file's decomposition is computed once and cached)."""
    from grasp_rl.objects import load_object  # trimesh and scipy: only when needed

    t0 = time.perf_counter()
    o = load_object(
        obj,
        scale=scale,
        mass=mass,
        density=density,
        keep_orientation=keep_orientation,
        any_size=any_size,
    )
    info = {
        "name": o.name,
        "source": o.source,
        "extents_cm": [round(100.0 * float(x), 3) for x in o.extents],
        "mass_kg": float(f"{o.mass:.6g}"),
        "com_cm": [round(100.0 * float(x), 3) for x in o.com],
        "inertia_diag_kg_m2": [float(f"{x:.4g}") for x in np.diag(o.inertia)],
        "friction": o.friction,
        "watertight": bool(o.mesh.is_watertight),
        "faces": len(o.mesh.faces),
        "parts": len(o.convex_parts),
        "load_s": round(time.perf_counter() - t0, 3),
    }
    if as_json:
        typer.echo(json.dumps(info, indent=2))
        return
    for key, value in info.items():
        typer.echo(f"{key:<20} {value}")
