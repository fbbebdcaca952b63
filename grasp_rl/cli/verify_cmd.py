"""`grasp-rl verify`: re-simulate a grasp file's grasps (lift, six-direction hold), write back."""

from __future__ import annotations

import contextlib
import signal
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Annotated, Any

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
from grasp_rl.graspset import HOLD_DIRECTIONS, Grasp, GraspSet, load_grasp_file, save_grasp_file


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
    return lines


def _needs_verifying(grasp: Grasp) -> bool:
    return not grasp.verified or grasp.hold is None or grasp.lift_ok is None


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
    position_tol: PositionTol = 0.01,
    angle_tol: AngleTol = 15.0,
    spread_tol: SpreadTol = 10.0,
) -> None:
    """Re-simulate every grasp: lift it, then hold it against gravity along +-x, +-y, +-z.

    Writes the results back into the file (atomically): per grasp lift_ok, hold (per
    direction) and object_in_gripper = 1 if the object is held in all six directions, else 0.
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
    # From the start, so that a Ctrl-C while loading stops cleanly too.
    with _first_ctrl_c_stops() as stop:
        try:
            _verify(source, workers, force, quiet, (position_tol, angle_tol, spread_tol), stop)
        except KeyboardInterrupt:
            print("grasp-rl: aborted: nothing saved", file=sys.stderr)
            raise typer.Exit(EXIT_INTERRUPTED) from None


def _verify(
    source: Path,
    workers: int | None,
    force: bool,
    quiet: bool,
    tols: tuple[float, float, float],
    stop: _Stop,
) -> None:
    from tqdm import tqdm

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
    todo = [i for i, g in enumerate(grasp_set) if force or _needs_verifying(g)]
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
