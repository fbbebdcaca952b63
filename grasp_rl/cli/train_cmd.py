"""`grasp-rl train` and `grasp-rl bench`."""

from __future__ import annotations

import contextlib
import dataclasses
import shutil
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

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
from grasp_rl.cli.train_verify import has_unverified, verify_run_grasps
from grasp_rl.cli.verify_cmd import (
    FullHoldOption,
    HoldForceOption,
    RobustSamplesOption,
    verify_settings,
)
from grasp_rl.core.configio import from_dict, load_toml, merge, to_dict
from grasp_rl.core.cores import available_cores
from grasp_rl.core.errors import ConfigError, RunDirError
from grasp_rl.core.interrupt import EXIT_INTERRUPTED
from grasp_rl.training import registry, rundir
from grasp_rl.training.config import TrainConfig
from grasp_rl.training.outcomes import describe as describe_outcomes

if TYPE_CHECKING:
    from grasp_rl.verify.verifier import VerifySettings


def resolve_config(config_file: Path | None, overrides: dict[str, Any]) -> TrainConfig:
    """Defaults, then the TOML file, then the command-line flags."""
    data: dict[str, Any] = {}
    if config_file is not None:
        data = to_dict(load_toml(TrainConfig, config_file))
    return from_dict(TrainConfig, merge(data, overrides))


def _print_summary(summary: dict[str, Any], run_dir: Path, interrupted: bool) -> None:
    state = "interrupted, saved" if interrupted else "done"
    print(
        f"{state}: {summary['distinct_grasps']} stable grasps "
        f"({summary['physically_distinct_grasps']} physically distinct, "
        f"{summary['graspit_distinct_grasps']} distinct by GraspIt!'s rule, best epsilon "
        f"{summary['best_epsilon']:.4f}) in {summary['grasp_trials']} grasp trials "
        f"({describe_outcomes(summary['trial_outcomes'])}), "
        f"{summary['physics_evaluations']} physics evaluations, "
        f"{summary['q_table_entries']} Q-table entries, {summary['wall_time_s']:.1f} s "
        f"({summary['method']})"
    )
    print(f"run folder: {run_dir}")
    if interrupted:
        print(f"continue with: grasp-rl train --resume {run_dir}")


_RUN_OUTPUTS = (*rundir.RUN_FILES, "grasps.obj", "train.rrd")
"""What a new run writes into its folder (the mesh beside the grasps, the Rerun log)."""


@contextlib.contextmanager
def _discard_unsaved(run_dir: Path, created: Path | None) -> Iterator[None]:
    """A new run that stops before its first checkpoint (an error, a Ctrl-C) leaves no folder
    that `--resume` would refuse: what it wrote is removed, and `created`, the outermost
    folder made for it (None: the run folder existed before)."""
    try:
        yield
    except BaseException as exc:
        if (run_dir / rundir.CHECKPOINT).is_file():
            if isinstance(exc, KeyboardInterrupt):  # the second Ctrl-C: no wait for the episode
                raise KeyboardInterrupt(
                    f"stopped at once; {run_dir} holds the last checkpoint: continue with "
                    f"grasp-rl train --resume {run_dir}"
                ) from None
            raise
        if created is not None:
            shutil.rmtree(created, ignore_errors=True)
        else:
            for name in _RUN_OUTPUTS:
                (run_dir / name).unlink(missing_ok=True)
        if isinstance(exc, KeyboardInterrupt):
            raise KeyboardInterrupt(
                f"before the first episode ended; nothing was kept ({run_dir} "
                f"{'removed' if created is not None else 'left as it was'})"
            ) from None
        raise


def _new_root(path: Path) -> Path | None:
    """The outermost of `path` and its parents that does not exist yet (None: it exists)."""
    missing = [p for p in (path, *path.parents) if not p.exists()]
    return missing[-1] if missing else None


def _start(config: TrainConfig, out: Path | None) -> tuple[Any, Path | None]:
    """A new run of `config` in `out` (default: a new folder), and the outermost folder this
    made for it (None if the run folder existed)."""
    from grasp_rl.training.limits import check_run_size
    from grasp_rl.training.run import load_run_object, start_run

    obj = load_run_object(config)  # fail on a bad object or size before creating a folder
    check_run_size(config, obj)
    path = out or rundir.default_run_dir(config.object.name, config.method)
    created = _new_root(path)
    run_dir = rundir.prepare_new(path)
    with _discard_unsaved(run_dir, created):
        return start_run(config, run_dir, obj=obj), created


def _finish(
    run: Any,
    *,
    quiet: bool,
    rerun: bool = True,
    guard: contextlib.AbstractContextManager[None] | None = None,
    verify: VerifySettings | None = None,
    verify_workers: int | None = None,
) -> None:
    """Run `run` to its end, print the summary, then verify its grasps (`verify`: the
    settings; None: no verification); `guard` wraps the run (a new run's
    `_discard_unsaved`)."""
    logger = None
    with guard or contextlib.nullcontext():
        if rerun:
            from grasp_rl.viz.training_log import TrainingLogger

            logger = TrainingLogger.for_run(run)
            run.on_episode = logger.on_episode
        try:
            result = run.run(progress=not quiet)
        finally:
            if logger is not None:
                logger.close()
    _print_summary(result.summary, result.run_dir, result.interrupted)
    if logger is not None:
        print(f"rerun log: {logger.path}")
    if result.interrupted:
        raise typer.Exit(EXIT_INTERRUPTED)
    if verify is not None:
        verify_run_grasps(result.run_dir, verify, quiet=quiet, workers=verify_workers)


@app.command()
def train(
    object_: Annotated[
        str | None, typer.Option("--object", help="Built-in name or mesh file (default: mug).")
    ] = None,
    episodes: Annotated[
        int | None,
        typer.Option(help="Most episodes (default 200000; the --budget usually ends a run first)."),
    ] = None,
    method: Annotated[str | None, METHOD_OPTION] = None,
    budget: Annotated[
        int | None, typer.Option(help="Grasp trials to spend (default: the config's).")
    ] = None,
    stages: Annotated[
        int | None, typer.Option(help="Cascade stages, coarse to fine (default 3).")
    ] = None,
    no_cutoff: Annotated[
        bool, typer.Option("--no-cutoff", help="Turn the value cutoff off.")
    ] = False,
    distinct: Annotated[bool, DISTINCT_OPTION] = False,
    seed: Annotated[int | None, typer.Option(help="Random seed (default 0).")] = None,
    workers: Annotated[
        int | None,
        typer.Option(
            help="Processes that simulate grasps while the search goes on (the cascade; "
            "default: one per CPU core; 1: none). A run is reproducible for the same seed and "
            "worker count."
        ),
    ] = None,
    scale: ScaleOption = None,
    mass: MassOption = None,
    density: DensityOption = None,
    keep_orientation: KeepOrientationOption = False,
    any_size: AnySizeOption = False,
    out: Annotated[
        Path | None, typer.Option(help="Run folder (default: a new folder under runs/).")
    ] = None,
    config: Annotated[
        Path | None,
        typer.Option("--config", help="TOML file with settings (see config.toml of a run)."),
    ] = None,
    init: Annotated[
        Path | None,
        typer.Option(
            "--init",
            help="--method dqn: start from these weights (a 'grasp-rl pretrain' file or a dqn "
            "run folder) instead of a random network.",
        ),
    ] = None,
    resume: Annotated[
        Path | None,
        typer.Option(
            help="Continue the run in this folder (optionally to a larger --budget or --episodes)."
        ),
    ] = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar.")] = False,
    no_rerun: Annotated[
        bool, typer.Option("--no-rerun", help="Do not write the Rerun log DIR/train.rrd.")
    ] = False,
    no_verify: Annotated[
        bool,
        typer.Option("--no-verify", help="Do not verify the grasps found (lift, six-way hold)."),
    ] = False,
    # The main job verifies the lift and the six holds only (about 0.4 CPU-s a grasp); the
    # pose-noise samples double that: `--robust-samples N` or `grasp-rl verify` adds them.
    robust_samples: RobustSamplesOption = 0,
    hold_force: HoldForceOption = 1.0,
    full_hold: FullHoldOption = False,
    verify_workers: Annotated[
        int | None,
        typer.Option(help="Worker processes of the verification (default: --workers)."),
    ] = None,
) -> None:
    """Learn grasps on an object (default: the learner cascade on the mug), then verify them.

    Writes DIR/config.toml, summary.json, curve.csv, grasps.h5 (with the mesh beside it),
    checkpoint.npz and the Rerun log train.rrd (a resumed run: train-resumed-N.rrd). At the
    end every grasp found is verified as 'grasp-rl verify' does (pose noise 2 mm / 2 degrees),
    on all cores, each result written into grasps.h5 at once; summary.json gets
    verified_grasps and held_grasps. Ctrl-C saves and stops (exit code 130), in the search or
    in the verification; --resume DIR continues (grasps verified already are not again).
    """
    if verify_workers is not None and verify_workers < 1:
        raise ConfigError(f"--verify-workers must be >= 1, got {verify_workers}")
    if workers is not None and workers < 1:
        raise ConfigError(f"--workers must be >= 1, got {workers}")
    if verify_workers is None:
        verify_workers = workers  # the processes the job may use (None: every core)
    verify = (
        None if no_verify else verify_settings(robust_samples, 2.0, 2.0, 0, hold_force, full_hold)
    )
    if resume is not None:
        others = {
            "--object": object_,
            "--seed": seed,
            "--out": out,
            "--config": config,
            "--init": init,
            "--method": method,
            "--stages": stages,
            "--scale": scale,
            "--mass": mass,
            "--density": density,
        }
        given = [flag for flag, value in others.items() if value is not None]
        switches = {
            "--no-cutoff": no_cutoff,
            "--distinct": distinct,
            "--keep-orientation": keep_orientation,
            "--any-size": any_size,
        }
        given += [flag for flag, on in switches.items() if on]
        if given:
            raise RunDirError(
                f"--resume continues a run with its own settings; drop {', '.join(given)}"
            )
        if episodes is not None and episodes < 1:
            raise ConfigError(f"episodes must be >= 1, got {episodes}")
        if budget is not None and budget < 1:
            raise ConfigError(f"--budget must be >= 1 grasp trial, got {budget}")
        from grasp_rl.training.run import resume_run

        run = resume_run(resume, episodes=episodes, budget=budget, workers=workers)
        if run.done() and verify is not None and has_unverified(resume):
            verify_run_grasps(resume, verify, quiet=quiet, workers=verify_workers)
            return
        if run.done():
            print(
                f"{resume} is finished ({run.episodes_done} episodes, "
                f"{run.summary()['grasp_trials']} grasp trials); pass --budget N (grasp trials) "
                "or --episodes N with a larger total to continue",
                file=sys.stderr,
            )
            raise typer.Exit(0)
        _finish(run, quiet=quiet, rerun=not no_rerun, verify=verify, verify_workers=verify_workers)
        return
    overrides = method_overrides(
        method, config, stages=stages, no_cutoff=no_cutoff, distinct=distinct
    )
    if budget is not None:
        overrides["budget"] = budget
    overrides["object"] = object_overrides(
        object_,
        scale=scale,
        mass=mass,
        density=density,
        keep_orientation=keep_orientation,
        any_size=any_size,
    )
    if episodes is not None:
        overrides["episodes"] = episodes
    if seed is not None:
        overrides["seed"] = seed
    if workers is not None:
        overrides["workers"] = workers
    if init is not None:
        overrides["dqn"] = {"init": str(init.resolve())}
    cfg = resolve_config(config, overrides)
    if workers is None and config is None and registry.get(cfg.method).parallel:
        cfg = dataclasses.replace(cfg, workers=available_cores())  # the main job: every core
    if init is not None:
        _check_init(cfg, init)
    run, created = _start(cfg, out)
    _finish(
        run,
        quiet=quiet,
        rerun=not no_rerun,
        guard=_discard_unsaved(run.run_dir, created),
        verify=verify,
        verify_workers=verify_workers,
    )


def _check_init(config: TrainConfig, init: Path) -> None:
    """`--init` goes with a method that reads ``[dqn]``, and its weights must load and fit
    the run's network (checked before a run folder is made)."""
    if "dqn" not in registry.get(config.method).sections:
        raise ConfigError(f"--init goes with --method dqn, not {config.method}")
    from grasp_rl.training.dqn import check_init

    check_init(config, init)


@app.command()
def bench(
    object_: Annotated[str, typer.Option("--object", help="Built-in name or mesh file.")] = "mug",
    method: Annotated[str | None, METHOD_OPTION] = None,
    no_cutoff: Annotated[
        bool, typer.Option("--no-cutoff", help="A method without its value cutoff.")
    ] = False,
    distinct: Annotated[bool, DISTINCT_OPTION] = False,
    budget: Annotated[int, typer.Option(help="Grasp trials to spend.")] = 2000,
    seed: Annotated[int, typer.Option(help="Random seed.")] = 0,
    scale: ScaleOption = None,
    mass: MassOption = None,
    density: DensityOption = None,
    keep_orientation: KeepOrientationOption = False,
    any_size: AnySizeOption = False,
    out: Annotated[Path | None, typer.Option(help="Run folder (default: new under runs/).")] = None,
    config: Annotated[Path | None, typer.Option("--config", help="TOML settings file.")] = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar.")] = False,
    no_rerun: Annotated[
        bool, typer.Option("--no-rerun", help="Do not write the Rerun log DIR/train.rrd.")
    ] = False,
) -> None:
    """Run one search method for a fixed budget of grasp trials (for comparisons).

    Brute force stops when every cell is evaluated or the budget is spent. The learners run
    episodes until they have spent the budget (at most 50 episodes per trial of budget).
    """
    if budget < 1:
        raise ConfigError(f"--budget must be >= 1 grasp trial, got {budget}")
    overrides = method_overrides(method, config, no_cutoff=no_cutoff, distinct=distinct)
    flags = object_overrides(
        object_,
        scale=scale,
        mass=mass,
        density=density,
        keep_orientation=keep_orientation,
        any_size=any_size,
    )
    overrides.update(object=flags, budget=budget, seed=seed, episodes=budget * 50)
    cfg = resolve_config(config, overrides)
    run, created = _start(cfg, out)
    _finish(run, quiet=quiet, rerun=not no_rerun, guard=_discard_unsaved(run.run_dir, created))
