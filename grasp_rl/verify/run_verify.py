"""Verification of a run's grasps at the end of `grasp-rl train`: `verify_run`.

The grasps a search calls stable are not all held (a fifth to a third fail the six-direction
hold), so the main job verifies them before it reports. What is verified is written back into
the run's grasps.h5 after every grasp (atomically), so a Ctrl-C loses at most the grasps in
flight, and a later call (`grasp-rl train --resume`) verifies only the rest. The run's
summary.json then gets ``verified_grasps``, ``held_grasps`` (all six directions),
``held_per_direction`` and ``verification`` (settings and wall time), and its held counts
(``held_all_six``, ``trial_outcomes.held``) are brought up to date.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from grasp_rl.core.atomic import write_bytes_atomic
from grasp_rl.graspset import HOLD_DIRECTIONS, Grasp, GraspSet, load_h5, max_radius, save_h5
from grasp_rl.graspset.counts import held_counts
from grasp_rl.verify.verifier import (
    Verification,
    VerifySettings,
    default_workers,
    verification_object,
    verify_grasps,
)

__all__ = ["RunVerification", "needs_verifying", "verify_run"]

GRASPS = "grasps.h5"
"""A run folder's grasp file (grasp_rl.training.rundir.GRASPS; training sits beside verify)."""
SUMMARY = "summary.json"
"""A run folder's summary (grasp_rl.training.rundir.SUMMARY)."""


def needs_verifying(grasp: Grasp) -> bool:
    """Whether `grasp` lacks a verification (lift, hold or the all-six verdict)."""
    return not grasp.verified or grasp.hold is None or grasp.lift_ok is None


@dataclass(frozen=True)
class RunVerification:
    """What `verify_run` did and what the run's grasps now show."""

    grasps: int
    """Grasps in the run."""
    verified: int
    """Of them verified, before or now."""
    held: int
    """Of them held in all six directions."""
    held_per_direction: tuple[int, ...]
    """Verified grasps held per direction of `HOLD_DIRECTIONS`."""
    newly_verified: int
    """Verified by this call."""
    already_verified: int
    """Verified before this call (skipped)."""
    interrupted: bool
    workers: int
    wall_time_s: float

    def line(self) -> str:
        """One line for the end of `grasp-rl train`."""
        dirs = ", ".join(
            f"{d} {n}" for d, n in zip(HOLD_DIRECTIONS, self.held_per_direction, strict=True)
        )
        share = f" ({100 * self.held / self.verified:.0f} %)" if self.verified else ""
        left = self.grasps - self.verified
        rest = f"; {left} not verified yet" if left else ""
        return (
            f"verified: {self.held} of {self.verified} grasps hold in all six directions{share} "
            f"(per direction: {dirs}){rest}; {self.newly_verified} verified now in "
            f"{self.wall_time_s:.1f} s with {self.workers} worker{'s' * (self.workers != 1)}"
        )


def verify_run(
    run_dir: Path,
    *,
    settings: VerifySettings | None = None,
    workers: int | None = None,
    progress: bool = True,
    should_stop: Callable[[], bool] | None = None,
) -> RunVerification:
    """Verify the grasps of the run in `run_dir` that are not verified yet, writing each result
    into its grasps.h5 as it comes, then the figures into its summary.json.

    workers: processes (default: one per CPU core, at most one per grasp to verify).
    should_stop(): polled between results (a Ctrl-C flag): no new grasp starts, the ones
        running are finished and saved, and the result says `interrupted`.
    """
    from tqdm import tqdm

    settings = settings if settings is not None else VerifySettings()
    path = run_dir / GRASPS
    grasp_set = load_h5(path)
    todo = [i for i, g in enumerate(grasp_set) if needs_verifying(g)]
    grasps = list(grasp_set)
    n_workers, wall, interrupted = 0, 0.0, False
    if todo:
        obj = verification_object(grasp_set)

        def keep(index: int, verification: Verification) -> None:
            grasps[index] = verification.applied_to(grasps[index])
            save_h5(grasp_set.with_grasps(grasps), path)
            bar.update(1)

        with tqdm(total=len(todo), unit="grasp", desc="verify", disable=not progress) as bar:
            result = verify_grasps(
                grasp_set,
                obj,
                indices=todo,
                workers=min(workers or default_workers(), len(todo)),
                settings=settings,
                on_result=keep,
                should_stop=should_stop,
            )
        n_workers, wall, interrupted = result.workers, result.wall_time_s, result.interrupted
        newly = len(result.results)
    else:
        newly = 0
    done = grasp_set.with_grasps(grasps)
    report = _report(done, len(grasp_set) - len(todo), newly, interrupted, n_workers, wall)
    _update_summary(run_dir, done, report, settings)
    return report


def _report(
    grasp_set: GraspSet,
    already: int,
    newly: int,
    interrupted: bool,
    workers: int,
    wall: float,
) -> RunVerification:
    verified = [g for g in grasp_set if not needs_verifying(g)]
    per_direction = np.sum([g.hold for g in verified], axis=0) if verified else np.zeros(6)
    return RunVerification(
        grasps=len(grasp_set),
        verified=len(verified),
        held=sum(g.object_in_gripper == 1.0 for g in verified),
        held_per_direction=tuple(int(n) for n in per_direction),
        newly_verified=newly,
        already_verified=already,
        interrupted=interrupted,
        workers=workers,
        wall_time_s=wall,
    )


def _update_summary(
    run_dir: Path, grasp_set: GraspSet, report: RunVerification, settings: VerifySettings
) -> None:
    """Add the verification figures to summary.json (kept as it is where it is missing)."""
    path = run_dir / SUMMARY
    if not path.is_file():
        return
    summary: dict[str, Any] = json.loads(path.read_text())
    previous = summary.get("verification") or {}
    robust = settings.robust
    summary.update(
        verified_grasps=report.verified,
        held_grasps=report.held,
        held_per_direction=dict(zip(HOLD_DIRECTIONS, report.held_per_direction, strict=True)),
        verification={
            "hold_acceleration": settings.hold.acceleration,
            "hold_early_stop": settings.hold.early_stop,
            "robust_samples": robust.samples,
            "robust_sigma_position": robust.sigma_position,
            "robust_sigma_angle_deg": math.degrees(robust.sigma_angle),
            "robust_seed": robust.seed,
            "workers": report.workers,
            "wall_time_s": round(float(previous.get("wall_time_s", 0.0)) + report.wall_time_s, 3),
        },
    )
    mesh = grasp_set.load_mesh()
    com = grasp_set.com if np.all(np.isfinite(grasp_set.com)) else mesh.centroid
    held = held_counts(grasp_set, max_radius(mesh, com))
    if "held_all_six" in summary:
        summary["held_all_six"] = None if held is None else held.as_dict()
    if isinstance(summary.get("trial_outcomes"), dict) and "held" in summary["trial_outcomes"]:
        summary["trial_outcomes"]["held"] = None if held is None else held.grasps
    write_bytes_atomic(path, (json.dumps(summary, indent=2) + "\n").encode())
