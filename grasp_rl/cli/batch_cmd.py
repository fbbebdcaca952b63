"""`grasp-rl batch`: grasp sets for many objects and seeds, one training run each, on Ray."""

from __future__ import annotations

import contextlib
import sys
from pathlib import Path
from typing import Annotated

import typer

from grasp_rl.cli.app import app
from grasp_rl.cli.method_flags import DISTINCT_OPTION, METHOD_OPTION, method_overrides
from grasp_rl.cli.object_flags import (
    AnySizeOption,
    DensityOption,
    KeepOrientationOption,
    MassOption,
    ScaleOption,
    object_overrides,
)
from grasp_rl.cli.train_cmd import resolve_config
from grasp_rl.core.errors import ConfigError
from grasp_rl.core.interrupt import EXIT_INTERRUPTED

EXIT_FAILED_TASKS = 1


@app.command()
def batch(
    objects: Annotated[
        list[str],
        typer.Argument(
            help="Built-in names, mesh files, or folders of meshes (.stl .obj .ply .glb ...).",
            show_default=False,
        ),
    ],
    out: Annotated[Path, typer.Option(help="Dataset folder (created, or continued).")],
    seeds: Annotated[int, typer.Option(help="Seeds per object: SEED .. SEED+N-1.")] = 1,
    seed: Annotated[int | None, typer.Option(help="First seed (default 0).")] = None,
    workers: Annotated[
        int | None,
        typer.Option(
            help="Local Ray: CPUs to start it with (default: all). "
            "Cluster: most tasks at once (default: the cluster's CPUs)."
        ),
    ] = None,
    address: Annotated[
        str | None,
        typer.Option(
            envvar="RAY_ADDRESS",
            help="Ray cluster to run on (e.g. 10.0.0.1:6379 or auto); default: a local Ray.",
        ),
    ] = None,
    task_memory: Annotated[
        float | None,
        typer.Option("--task-memory", help="MB of memory each task asks Ray for (default 512)."),
    ] = None,
    episodes: Annotated[
        int | None, typer.Option(help="Episodes per run (default: as grasp-rl train).")
    ] = None,
    method: Annotated[str | None, METHOD_OPTION] = None,
    budget: Annotated[
        int | None, typer.Option(help="Grasp trials per run (default: as grasp-rl train).")
    ] = None,
    no_cutoff: Annotated[
        bool, typer.Option("--no-cutoff", help="Turn the value cutoff off.")
    ] = False,
    distinct: Annotated[bool, DISTINCT_OPTION] = False,
    scale: ScaleOption = None,
    mass: MassOption = None,
    density: DensityOption = None,
    keep_orientation: KeepOrientationOption = False,
    any_size: AnySizeOption = False,
    config: Annotated[
        Path | None,
        typer.Option("--config", help="TOML file with settings (as config.toml of a run)."),
    ] = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar.")] = False,
) -> None:
    """Search every object with every seed (any --method), one Ray task each, into one dataset.

    Writes OUT/grasps/OBJECT-sSEED.h5 (mesh beside it), OUT/runs/OBJECT-sSEED/ (the run
    folder), OUT/index.json (object, seed, grasps, trials, time, status, error per task;
    rewritten after every task) and OUT/summary.json. A failing object is recorded as failed
    and the others go on; the exit code is then 1. Rerunning the command skips the finished
    tasks and retries the failed ones. Ctrl-C keeps every finished task (exit code 130).
    """
    from grasp_rl.batch import (
        DEFAULT_TASK_MEMORY_MB,
        Dataset,
        dataset_lock,
        expand_objects,
        import_ray,
        plan_tasks,
        ray_session,
        run_batch,
    )

    import_ray()  # say how to install Ray before anything else
    for flag, value in (("--seeds", seeds), ("--workers", workers)):
        if value is not None and value < 1:
            raise ConfigError(f"{flag} must be >= 1, got {value}")
    if task_memory is not None and not task_memory > 0:
        raise ConfigError(f"--task-memory must be > 0 MB, got {task_memory}")
    overrides = method_overrides(method, config, no_cutoff=no_cutoff, distinct=distinct)
    if budget is not None:
        if budget < 1:
            raise ConfigError(f"--budget must be >= 1 grasp trial, got {budget}")
        overrides["budget"] = budget
    if episodes is not None:
        overrides["episodes"] = episodes
    if seed is not None:
        overrides["seed"] = seed
    overrides["object"] = object_overrides(
        None,
        scale=scale,
        mass=mass,
        density=density,
        keep_orientation=keep_orientation,
        any_size=any_size,
    )
    base = resolve_config(config, overrides)
    tasks = plan_tasks(expand_objects(objects), base, seeds)
    with dataset_lock(out):  # one batch per dataset at a time
        dataset = Dataset.open(out, base)
        # Start Ray only when there is something to run.
        todo = any(not dataset.is_done(task) for task in tasks)
        with ray_session(workers, address) if todo else contextlib.nullcontext(1) as slots:
            report = run_batch(
                tasks,
                dataset,
                slots=slots,
                task_memory_mb=task_memory or DEFAULT_TASK_MEMORY_MB,
                progress=not quiet,
            )
    state = "interrupted" if report.interrupted else "done"
    print(
        f"{state}: {report.ok} tasks ok, {report.failed} failed, {report.skipped} done before, "
        f"{report.tasks - report.skipped - report.ran} not run; {report.grasps} grasps in "
        f"{report.tasks} tasks; {report.wall_time_s:.1f} s"
    )
    print(f"dataset: {out}")
    for key, error in report.failures.items():
        print(f"failed: {key}: {error}", file=sys.stderr)
    if report.interrupted:
        print(
            f"continue with the same command (it skips the {report.ok + report.skipped} "
            "finished tasks)"
        )
        raise typer.Exit(EXIT_INTERRUPTED)
    if report.failed:
        raise typer.Exit(EXIT_FAILED_TASKS)
