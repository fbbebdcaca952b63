"""`grasp-rl verify`: re-simulate a grasp file's grasps (lift, six-direction hold), write back."""

from __future__ import annotations

import contextlib
import math
import signal
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import numpy as np
import typer

from grasp_rl.cli.app import app, fail
from grasp_rl.cli.export_cmd import (
    EXIT_NOTHING,
    AngleTol,
    PositionTol,
    SpreadTol,
    check_tolerances,
    distinct_count,
    grasp_file_of,
)
from grasp_rl.core.errors import ConfigError
from grasp_rl.core.interrupt import EXIT_INTERRUPTED
from grasp_rl.graspset import HOLD_DIRECTIONS, GraspSet, load_grasp_file, save_grasp_file

if TYPE_CHECKING:
    from grasp_rl.verify.verifier import VerifySettings

GRAVITY = 9.81
"""m/s^2: one object weight of hold force (`HoldSettings.acceleration`)."""

RobustSamplesOption = Annotated[
    int,
    typer.Option(
        help="Pose-noise samples per grasp for the robust epsilon and P(force closure) "
        "(each closes the hand once; 0: skip).",
    ),
]
SigmaPositionOption = Annotated[
    float, typer.Option(help="Pose noise: standard deviation of the palm position, mm.")
]
SigmaAngleOption = Annotated[
    float, typer.Option(help="Pose noise: standard deviation of the palm rotation, degrees.")
]
RobustSeedOption = Annotated[int, typer.Option(help="Seed of the pose noise.")]
HoldForceOption = Annotated[
    float,
    typer.Option(help="Hold-test pull as a multiple of the object's weight (10: 10x weight)."),
]
FullHoldOption = Annotated[
    bool,
    typer.Option(
        "--full-hold",
        help="Pull every held direction for the whole second (default: stop once the object "
        "is at rest in the hand).",
    ),
]


def verify_settings(
    robust_samples: int,
    sigma_position: float,
    sigma_angle: float,
    robust_seed: int,
    hold_force: float,
    full_hold: bool = False,
) -> VerifySettings:
    """The verifier's settings from the command-line units (mm, degrees, weights)."""
    from grasp_rl.sim.hold import HoldSettings
    from grasp_rl.verify.verifier import RobustSettings, VerifySettings

    for flag, value in (
        ("--sigma-position", sigma_position),
        ("--sigma-angle", sigma_angle),
    ):
        if not (math.isfinite(value) and value >= 0):
            raise ConfigError(f"{flag} must be a finite number >= 0, got {value}")
    if robust_samples < 0:
        raise ConfigError(f"--robust-samples must be >= 0, got {robust_samples}")
    if robust_seed < 0:
        raise ConfigError(f"--robust-seed must be >= 0, got {robust_seed}")
    if not (math.isfinite(hold_force) and hold_force > 0):
        raise ConfigError(f"--hold-force must be a finite number > 0, got {hold_force}")
    return VerifySettings(
        hold=HoldSettings(acceleration=hold_force * GRAVITY, early_stop=not full_hold),
        robust=RobustSettings(
            samples=robust_samples,
            sigma_position=sigma_position / 1000.0,
            sigma_angle=math.radians(sigma_angle),
            seed=robust_seed,
        ),
    )


class _Stop:
    requested = False


@contextlib.contextmanager
def _first_ctrl_c_stops() -> Iterator[_Stop]:
    """The first SIGINT asks to stop (what is verified is saved); a second one aborts."""
    stop = _Stop()
    previous = signal.getsignal(signal.SIGINT)

    def handler(signum: int, frame: Any) -> None:
        if stop.requested:
            signal.signal(signal.SIGINT, previous)
            raise KeyboardInterrupt
        stop.requested = True

    signal.signal(signal.SIGINT, handler)
    try:
        yield stop
    finally:
        signal.signal(signal.SIGINT, previous)


def _summary(
    gs: GraspSet, indices: list[int], reproduced: int | None, tols: tuple[float, float, float]
) -> list[str]:
    """Lines on the verified grasps `indices` of `gs`."""
    done = [gs[i] for i in indices]
    lifted = sum(bool(g.lift_ok) for g in done)
    held = [g for g in done if g.held]
    per_direction = np.sum([g.hold for g in done], axis=0).astype(int)
    directions = ", ".join(f"{d} {n}" for d, n in zip(HOLD_DIRECTIONS, per_direction, strict=True))
    distinct = distinct_count(gs.with_grasps(held), *tols) if held else 0
    lines = [
        f"lift: {lifted} of {len(done)} grasps hold; "
        f"all six directions: {len(held)} of {len(done)} hold ({directions})",
        f"physically distinct: {distinct_count(gs, *tols)} in the file, "
        f"{distinct} among those holding in all six directions",
    ]
    if reproduced is not None:
        lines.append(
            f"epsilon and contact count re-simulated exactly for {reproduced} of {len(done)}"
        )
    robust = [g for g in done if not math.isnan(g.robust_epsilon)]
    if robust:
        lines.append(
            f"under pose noise ({len(robust)} grasps): mean robust epsilon "
            f"{np.mean([g.robust_epsilon for g in robust]):.4f}, mean P(force closure) "
            f"{np.mean([g.p_force_closure for g in robust]):.2f}"
        )
    return lines


@app.command()
def verify(
    source: Annotated[
        Path, typer.Argument(help="Grasp file (.h5, .json) or run folder (its grasps.h5).")
    ],
    workers: Annotated[
        int | None, typer.Option(help="Worker processes (default: one per CPU core).")
    ] = None,
    force: Annotated[
        bool, typer.Option("--force", help="Verify again grasps that are already verified.")
    ] = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar.")] = False,
    robust_samples: RobustSamplesOption = 10,
    sigma_position: SigmaPositionOption = 2.0,
    sigma_angle: SigmaAngleOption = 2.0,
    robust_seed: RobustSeedOption = 0,
    hold_force: HoldForceOption = 1.0,
    full_hold: FullHoldOption = False,
    position_tol: PositionTol = 0.01,
    angle_tol: AngleTol = 15.0,
    spread_tol: SpreadTol = 10.0,
) -> None:
    """Re-simulate every grasp: lift it, hold it against gravity along +-x, +-y, +-z, and
    close the hand at poses perturbed by noise (robust quality).

    Writes the results back into the file (atomically): per grasp lift_ok, hold (per
    direction), object_in_gripper = 1 if the object is held in all six directions, else 0,
    robust_epsilon (mean epsilon over the noise samples) and p_force_closure (their share
    with force closure).
    The object is the mesh beside the file with the file's mass, centre of mass and friction.
    Grasps already verified are skipped unless --force, so a second run goes on where an
    interrupted one stopped. Ctrl-C stops: the grasps verified so far are saved, the rest
    stay unverified (exit code 130); a second Ctrl-C aborts without saving.

    Exit codes: 0 verified; 2 bad input (unreadable, corrupt or foreign file, missing mesh,
    bad option); 3 nothing to verify (no grasps); 130 interrupted (verified part saved).
    """
    if workers is not None and workers < 1:
        raise ConfigError(f"--workers must be >= 1, got {workers}")
    check_tolerances(position_tol, angle_tol, spread_tol)
    settings = verify_settings(
        robust_samples, sigma_position, sigma_angle, robust_seed, hold_force, full_hold
    )
    tols = (position_tol, angle_tol, spread_tol)
    # From the start, so that a Ctrl-C while loading stops cleanly too.
    with _first_ctrl_c_stops() as stop:
        try:
            _verify(source, workers, force, quiet, tols, settings, stop)
        except KeyboardInterrupt:
            print("grasp-rl: aborted: nothing saved", file=sys.stderr)
            raise typer.Exit(EXIT_INTERRUPTED) from None


def _verify(
    source: Path,
    workers: int | None,
    force: bool,
    quiet: bool,
    tols: tuple[float, float, float],
    settings: VerifySettings,
    stop: _Stop,
) -> None:
    from tqdm import tqdm

    from grasp_rl.verify.run_verify import needs_verifying
    from grasp_rl.verify.verifier import (
        apply_verifications,
        default_workers,
        verification_object,
        verify_grasps,
    )

    path = grasp_file_of(source)
    grasp_set = load_grasp_file(path)
    if len(grasp_set) == 0:
        fail(f"{path} holds no grasps: nothing to verify", EXIT_NOTHING)
    obj = verification_object(grasp_set)
    todo = [i for i, g in enumerate(grasp_set) if force or needs_verifying(g)]
    if not todo:
        print(f"all {len(grasp_set)} grasps in {path} are verified already (--force: again)")
        for line in _summary(grasp_set, list(range(len(grasp_set))), None, tols):
            print(line)
        return
    n_workers = min(workers or default_workers(), len(todo))

    with tqdm(total=len(todo), unit="grasp", desc="verify", disable=quiet) as bar:
        result = verify_grasps(
            grasp_set,
            obj,
            indices=todo,
            workers=n_workers,
            settings=settings,
            on_result=lambda i, v: bar.update(1),
            should_stop=lambda: stop.requested,
        )
    done = sorted(result.results)
    verified = apply_verifications(grasp_set, result.results)
    if done:
        save_grasp_file(verified, path)
    reproduced = sum(result.results[i].reproduces(grasp_set[i]) for i in done)
    rate = len(done) / result.wall_time_s if result.wall_time_s > 0 else 0.0
    state = "interrupted" if result.interrupted else "done"
    print(
        f"{state}: verified {len(done)} of {len(todo)} grasps in {result.wall_time_s:.1f} s "
        f"with {result.workers} worker{'s' * (result.workers > 1)} ({rate:.2f} grasps/s)"
    )
    if done:
        for line in _summary(verified, done, reproduced, tols):
            print(line)
    if result.interrupted:
        left = len(todo) - len(done)
        saved = f"saved the {len(done)} verified grasps to {path}" if done else "nothing saved"
        print(f"{saved}; {left} stay unverified: run 'grasp-rl verify {path}' again to go on")
        raise typer.Exit(EXIT_INTERRUPTED)
    print(f"written: {path}")
