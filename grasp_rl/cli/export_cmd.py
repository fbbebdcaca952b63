"""`grasp-rl export`: write a run's grasps (filtered, best ε first) with the object mesh."""

from __future__ import annotations

import filecmp
import math
from pathlib import Path
from typing import Annotated

import numpy as np
import typer

from grasp_rl.cli.app import app, fail
from grasp_rl.core.errors import ConfigError
from grasp_rl.graspset import GraspSet, GraspSetError, load_grasp_file, max_radius
from grasp_rl.graspset.counts import GraspCounts, grasp_counts, held_counts

FORMATS = {"h5": ".h5", "json": ".json"}
EXIT_NOTHING = 3
"""Exit code when there is nothing to export (or to verify): no grasps, or none pass."""
RUN_GRASPS = "grasps.h5"
"""The grasp file of a run folder (grasp_rl.training.rundir.GRASPS)."""


def grasp_file_of(source: Path) -> Path:
    """The grasp file named by `source`: a run folder's grasps.h5, or the file itself."""
    if source.is_dir():
        path = source / RUN_GRASPS
        if not path.is_file():
            raise GraspSetError(f"{source} holds no {RUN_GRASPS}: not a run folder")
        return path
    if not source.exists():
        raise GraspSetError(f"{source}: no such run folder or grasp file")
    return source


def _format(format_: str | None, out: Path | None) -> str:
    if format_ is not None and format_ not in FORMATS:
        raise ConfigError(f"--format must be one of {', '.join(FORMATS)}, got {format_!r}")
    if out is None:
        return format_ or "h5"
    suffix = out.suffix.lower()
    implied = "json" if suffix == ".json" else "h5" if suffix in (".h5", ".hdf5") else None
    if implied is None:
        raise ConfigError(f"--out {out} must end in .h5, .hdf5 or .json")
    if format_ is not None and format_ != implied:
        raise ConfigError(f"--format {format_} disagrees with --out {out}")
    return implied


def check_tolerances(position_tol: float, angle_tol: float, spread_tol: float) -> None:
    for flag, value, upper in (
        ("--position-tol", position_tol, math.inf),
        ("--angle-tol", angle_tol, 180.0),
        ("--spread-tol", spread_tol, math.inf),
    ):
        if not (math.isfinite(value) and 0.0 <= value <= upper):
            raise ConfigError(f"{flag} must lie in [0, {upper}], got {value}")


def distinct_count(
    grasp_set: GraspSet, position_tol: float, angle_tol: float, spread_tol: float
) -> int:
    """Physically distinct grasps at CLI tolerances (metres, degrees, degrees)."""
    from grasp_rl.graspset import n_distinct

    return n_distinct(
        grasp_set,
        position_tol=position_tol,
        angle_tol=math.radians(angle_tol),
        spread_tol=math.radians(spread_tol),
    )


PositionTol = Annotated[
    float, typer.Option(help="Grasps nearer than this (m) in palm position may be duplicates.")
]
AngleTol = Annotated[
    float, typer.Option(help="...and whose palm rotations differ by at most this (degrees)...")
]
SpreadTol = Annotated[
    float, typer.Option(help="...and whose spreads differ by at most this (degrees).")
]


@app.command("export")
def export_(
    source: Annotated[
        Path, typer.Argument(help="Run folder (its grasps.h5) or a grasp file (.h5, .json).")
    ],
    format_: Annotated[
        str | None, typer.Option("--format", help="h5 or json (default: from --out, else h5).")
    ] = None,
    out: Annotated[
        Path | None,
        typer.Option(help="Output file (default: FOLDER/export/OBJECT_grasps.FORMAT)."),
    ] = None,
    min_epsilon: Annotated[
        float | None, typer.Option(help="Keep grasps with epsilon >= this.")
    ] = None,
    verified_only: Annotated[
        bool,
        typer.Option(
            "--verified-only",
            help="Keep grasps that 'grasp-rl verify' found holding in all six directions.",
        ),
    ] = False,
    min_robust_epsilon: Annotated[
        float | None,
        typer.Option(help="Keep grasps whose robust epsilon ('grasp-rl verify') is >= this."),
    ] = None,
    min_p_force_closure: Annotated[
        float | None,
        typer.Option(
            help="Keep grasps whose probability of force closure under pose noise is >= this."
        ),
    ] = None,
    top: Annotated[int | None, typer.Option(help="Keep at most this many (best first).")] = None,
    force: Annotated[bool, typer.Option("--force", help="Overwrite existing files.")] = False,
    position_tol: PositionTol = 0.01,
    angle_tol: AngleTol = 15.0,
    spread_tol: SpreadTol = 10.0,
) -> None:
    """Export grasps with the object mesh beside them, best epsilon first.

    Writes the grasp file (ACRONYM's HDF5 layout, or JSON) and the object mesh as
    OUT_STEM.obj beside it; the file's object/file names the mesh. Near-duplicate grasps are
    counted as one physically distinct grasp (tolerances below). Every file is written
    atomically; existing files are kept unless --force.

    Exit codes: 0 exported; 2 bad input (unreadable, corrupt or foreign file, missing mesh,
    bad option, output exists without --force); 3 nothing to export (no grasps, or none pass
    the filters).
    """
    from grasp_rl.graspset import export_grasp_set

    fmt = _format(format_, out)
    if top is not None and top < 1:
        raise ConfigError(f"--top must be >= 1, got {top}")
    for flag, value in (
        ("--min-epsilon", min_epsilon),
        ("--min-robust-epsilon", min_robust_epsilon),
        ("--min-p-force-closure", min_p_force_closure),
    ):
        if value is not None and not math.isfinite(value):
            raise ConfigError(f"{flag} must be a finite number, got {value}")
    check_tolerances(position_tol, angle_tol, spread_tol)
    path = grasp_file_of(source)
    grasp_set = load_grasp_file(path)
    if len(grasp_set) == 0:
        fail(f"{path} holds no grasps: nothing to export", EXIT_NOTHING)
    kept = grasp_set.filter(
        min_epsilon=min_epsilon,
        verified_only=verified_only,
        top=top,
        min_robust_epsilon=min_robust_epsilon,
        min_p_force_closure=min_p_force_closure,
    )
    if len(kept) == 0:
        verified = sum(g.verified for g in grasp_set)
        needs_verify = verified_only or min_robust_epsilon is not None
        needs_verify = needs_verify or min_p_force_closure is not None
        hint = f" ({verified} verified: run 'grasp-rl verify {path}')" if needs_verify else ""
        fail(
            f"none of the {len(grasp_set)} grasps in {path} passes the filters{hint}: "
            "nothing to export",
            EXIT_NOTHING,
        )
    mesh = grasp_set.mesh_path()
    if not mesh.is_file():
        raise GraspSetError(f"{path}: object mesh {mesh} is missing")

    if out is None:
        out = path.parent / "export" / f"{grasp_set.name}_grasps{FORMATS[fmt]}"
    mesh_out = out.parent / f"{out.stem}{mesh.suffix.lower()}"
    if not force:
        existing = [out] if out.exists() else []
        # The same mesh already there (e.g. from an export in the other format) is no loss.
        if mesh_out.exists() and not _same_content(mesh_out, mesh):
            existing.append(mesh_out)
        if existing:
            raise GraspSetError(
                f"{' and '.join(map(str, existing))} already exist{'s' * (len(existing) == 1)}; "
                "pass --force to overwrite"
            )
    if out.parent == path.parent / "export":
        out.parent.mkdir(exist_ok=True)
    written = export_grasp_set(kept, out, mesh)

    n = distinct_count(kept, position_tol, angle_tol, spread_tol)
    verified = [g for g in kept if g.verified]
    held = f", {sum(g.held for g in verified)} of {len(verified)} verified hold" if verified else ""
    print(
        f"exported {len(kept)} of {len(grasp_set)} grasps ({n} physically distinct{held}; "
        f"best epsilon {kept[0].epsilon:.4f}) to {out}"
    )
    for line in count_lines(kept, position_tol, angle_tol, spread_tol):
        print(line)
    unverified = len(kept) - len(verified)
    if unverified:
        print(
            f"unverified: {unverified} of the {len(kept)} exported grasps "
            f"(run 'grasp-rl verify {path}' to verify them)"
        )
    print(f"object mesh: {written.mesh_path()}")


def count_lines(
    grasp_set: GraspSet, position_tol: float, angle_tol: float, spread_tol: float
) -> list[str]:
    """The grasps, the physically distinct ones and those distinct by GraspIt!'s rule (counted
    in the order found), and the same among the grasps holding in all six directions when
    any was verified (grasp_rl.graspset.counts)."""
    mesh = grasp_set.load_mesh()
    com = grasp_set.com if np.all(np.isfinite(grasp_set.com)) else mesh.centroid
    radius = max_radius(mesh, com)
    tolerances = {
        "position_tol": position_tol,
        "angle_tol": math.radians(angle_tol),
        "spread_tol": math.radians(spread_tol),
    }

    def show(c: GraspCounts) -> str:
        return (
            f"{c.grasps} grasps, {c.physically_distinct} physically distinct, "
            f"{c.graspit_distinct} by GraspIt!'s rule"
        )

    lines = [f"distinct: {show(grasp_counts(grasp_set, radius, **tolerances))}"]
    held = held_counts(grasp_set, radius, **tolerances)
    if held is not None:
        lines.append(f"holding in all six directions: {show(held)}")
    return lines


def _same_content(a: Path, b: Path) -> bool:
    try:
        return filecmp.cmp(a, b, shallow=False)
    except OSError:
        return False
