"""`grasp-rl grasp`: execute one grasp and print what happened."""

from __future__ import annotations

import json
import math
from typing import Annotated

import numpy as np
import typer

from grasp_rl.cli.app import app
from grasp_rl.core.errors import ConfigError


def _degrees(joints: dict[str, float]) -> dict[str, float]:
    return {name: math.degrees(value) for name, value in joints.items()}


@app.command()
def grasp(
    object_: Annotated[str, typer.Option("--object", help="Built-in name or mesh file.")] = "mug",
    pose: Annotated[
        tuple[float, float, float, float, float, float],
        typer.Option(
            help="Palm pose in the object frame: X Y Z (m) ROLL PITCH YAW (deg), "
            "R = Rz(yaw) Ry(pitch) Rx(roll).",
        ),
    ] = (-0.09, 0.0, 0.06, 0.0, 90.0, 0.0),
    spread: Annotated[float, typer.Option(help="Spread angle in degrees, 0..180.")] = 0.0,
    lift: Annotated[bool, typer.Option("--lift", help="Also lift the hand 10 cm.")] = False,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
    scale: Annotated[float, typer.Option(help="Scale of a mesh file.")] = 1.0,
    mass: Annotated[float | None, typer.Option(help="Object mass, kg.")] = None,
    density: Annotated[float | None, typer.Option(help="Object density, kg/m^3.")] = None,
    keep_orientation: Annotated[
        bool,
        typer.Option(help="Keep the file's orientation instead of the most stable rest pose."),
    ] = False,
    any_size: Annotated[
        bool, typer.Option("--any-size", help="Load an object larger than 1 m or below 5 mm.")
    ] = False,
) -> None:
    """Execute one grasp: collision check, close the fingers, settle, read contacts, score.

    JSON output: positions in metres, angles in degrees, forces in newtons.
    """
    from grasp_rl.collision.checker import HandCollisionChecker
    from grasp_rl.core.pose import pose_matrix
    from grasp_rl.objects import load_object
    from grasp_rl.search.evaluation import score_outcome
    from grasp_rl.sim.executor import GraspExecutor

    values = np.asarray(pose, dtype=float)
    if not np.all(np.isfinite(values)):
        raise ConfigError(f"--pose must be six finite numbers, got {list(pose)}")
    if not (math.isfinite(spread) and 0.0 <= spread <= 180.0):
        raise ConfigError(f"--spread must lie within 0..180 degrees, got {spread}")
    obj = load_object(
        object_,
        scale=scale,
        mass=mass,
        density=density,
        keep_orientation=keep_orientation,
        any_size=any_size,
    )
    checker = HandCollisionChecker.for_object(obj)
    executor = GraspExecutor(obj, collision_checker=checker.collides)
    transform = pose_matrix(values[:3], np.radians(values[3:]))
    outcome = executor.execute(transform, math.radians(spread), lift=lift)
    reward, info = score_outcome(outcome, obj)
    result = outcome.to_dict()
    result["joint_positions"] = _degrees(outcome.joint_positions)
    result.update(
        object=obj.name,
        pose=[float(v) for v in values],
        spread=spread,
        outcome=info["outcome"],
        epsilon=float(info["epsilon"]),
        volume=float(info["volume"]),
        force_closure=bool(info["force_closure"]),
        reward=reward,
    )
    if as_json:
        print(json.dumps(result))
        return
    if outcome.collision:
        print(f"collision: the open hand intersects the {obj.name} or the table at this pose")
        print(f"reward {reward:g}")
        return
    fingers = ", ".join(outcome.fingers_in_contact) or "none"
    print(
        f"{outcome.n_contacts} contacts ({fingers}); outcome {info['outcome']}; "
        f"epsilon {info['epsilon']:.4f}, volume {info['volume']:.3g}, reward {reward:.4f}"
    )
    for c in outcome.contacts:
        p = ", ".join(f"{v:+.4f}" for v in c.position)
        n = ", ".join(f"{v:+.3f}" for v in c.normal)
        print(f"  {c.link:12s} at ({p}) m  normal ({n})  {c.force:.2f} N")
    joints = ", ".join(f"{k} {v:.1f}" for k, v in _degrees(outcome.joint_positions).items())
    print(f"joints (deg): {joints}")
    if lift:
        print(f"lift: {'held' if outcome.lift_ok else 'dropped'}")
