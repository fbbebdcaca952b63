"""The verification at the end of `grasp-rl train`: the grasps of a run not verified yet are
verified as `grasp-rl verify` does, and a Ctrl-C keeps what is verified."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import typer

from grasp_rl.core.interrupt import EXIT_INTERRUPTED, deferred_interrupt
from grasp_rl.training import rundir

if TYPE_CHECKING:
    from grasp_rl.verify.verifier import VerifySettings


def verify_run_grasps(
    run_dir: Path, settings: VerifySettings, *, quiet: bool, workers: int | None = None
) -> None:
    """Verify the run's grasps not verified yet (`grasp_rl.verify.run_verify`) and print how
    many hold; a Ctrl-C keeps what is verified and exits 130 (`--resume` goes on)."""
    from grasp_rl.verify.run_verify import verify_run

    with deferred_interrupt() as flag:
        report = verify_run(
            run_dir,
            settings=settings,
            workers=workers,
            progress=not quiet,
            should_stop=lambda: flag.requested,
        )
    print(report.line())
    if report.interrupted:
        print(f"verification interrupted, saved; continue with: grasp-rl train --resume {run_dir}")
        raise typer.Exit(EXIT_INTERRUPTED)


def has_unverified(run_dir: Path) -> bool:
    """Whether the run in `run_dir` holds grasps not verified yet."""
    from grasp_rl.graspset import load_h5
    from grasp_rl.verify.run_verify import needs_verifying

    return any(needs_verifying(g) for g in load_h5(run_dir / rundir.GRASPS))
