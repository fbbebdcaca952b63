"""`grasp-rl train` and `grasp-rl bench`."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated, Any

import typer

from grasp_rl.cli.app import app
from grasp_rl.core.configio import from_dict, load_toml, merge, to_dict
from grasp_rl.core.errors import ConfigError, RunDirError
from grasp_rl.core.interrupt import EXIT_INTERRUPTED
from grasp_rl.training import registry, rundir
from grasp_rl.training.config import TrainConfig


def method_help() -> str:
    """The registered methods, for `--help`."""
    return "; ".join(f"{m}: {registry.get(m).summary}" for m in registry.names())


def resolve_config(config_file: Path | None, overrides: dict[str, Any]) -> TrainConfig:
    """Defaults, then the TOML file, then the command-line flags."""
    data: dict[str, Any] = {}
    if config_file is not None:
        data = to_dict(load_toml(TrainConfig, config_file))
    return from_dict(TrainConfig, merge(data, overrides))


def method_overrides(
    method: str | None,
    config_file: Path | None,
    *,
    stages: int | None = None,
    no_cutoff: bool = False,
) -> dict[str, Any]:
    """The overrides of the method flags: `method` only when given (a config file's method
    holds otherwise), and the method-specific flags checked against the method they go with."""
    if method is not None:
        registry.get(method)  # unknown: a ConfigError naming the known ones
    chosen = method
    if chosen is None:
        chosen = (
            load_toml(TrainConfig, config_file).method
            if config_file is not None
            else registry.DEFAULT_METHOD
        )
    spec = registry.get(chosen)
    out: dict[str, Any] = {} if method is None else {"method": method}
    if stages is not None:
        if "cascade" not in spec.sections:
            raise ConfigError(f"--stages goes with --method cascade, not {chosen}")
        out["cascade"] = {"stages": stages}
    if no_cutoff:
        if not spec.uses_cutoff:
            raise ConfigError(f"--no-cutoff goes with a method that has the cutoff, not {chosen}")
        out["agent"] = {"cutoff": False}
    return out


def _print_summary(summary: dict[str, Any], run_dir: Path, interrupted: bool) -> None:
    state = "interrupted, saved" if interrupted else "done"
    print(
        f"{state}: {summary['distinct_grasps']} stable grasps "
        f"({summary['physically_distinct_grasps']} physically distinct, best epsilon "
        f"{summary['best_epsilon']:.4f}) in {summary['grasp_trials']} grasp trials, "
        f"{summary['physics_evaluations']} physics evaluations, "
        f"{summary['q_table_entries']} Q-table entries, {summary['wall_time_s']:.1f} s "
        f"({summary['method']})"
    )
    print(f"run folder: {run_dir}")
    if interrupted:
        print(f"continue with: grasp-rl train --resume {run_dir}")


def _start(config: TrainConfig, out: Path | None) -> Any:
    from grasp_rl.training.run import load_run_object, start_run

    obj = load_run_object(config)  # fail on a bad object before creating a folder
    run_dir = rundir.prepare_new(out or rundir.default_run_dir(config.object.name, config.method))
    return start_run(config, run_dir, obj=obj)


def _finish(run: Any, *, quiet: bool, rerun: bool = True) -> None:
    logger = None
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


METHOD_OPTION = typer.Option(
    "--method",
    "--agent",
    help="Search method (default: cascade, or the config file's). " + method_help(),
)


@app.command()
def train(
    object_: Annotated[
        str | None, typer.Option("--object", help="Built-in name or mesh file (default: mug).")
    ] = None,
    episodes: Annotated[int | None, typer.Option(help="Episodes to train (default 3000).")] = None,
    method: Annotated[str | None, METHOD_OPTION] = None,
    budget: Annotated[
        int | None, typer.Option(help="Grasp trials to spend (default: the config's).")
    ] = None,
    stages: Annotated[
        int | None, typer.Option(help="Cascade stages, coarse to fine (default 2).")
    ] = None,
    no_cutoff: Annotated[
        bool, typer.Option("--no-cutoff", help="Turn the value cutoff off.")
    ] = False,
    seed: Annotated[int | None, typer.Option(help="Random seed (default 0).")] = None,
    out: Annotated[
        Path | None, typer.Option(help="Run folder (default: a new folder under runs/).")
    ] = None,
    config: Annotated[
        Path | None,
        typer.Option("--config", help="TOML file with settings (see config.toml of a run)."),
    ] = None,
    resume: Annotated[
        Path | None,
        typer.Option(help="Continue the run in this folder (optionally with --episodes)."),
    ] = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar.")] = False,
    no_rerun: Annotated[
        bool, typer.Option("--no-rerun", help="Do not write the Rerun log DIR/train.rrd.")
    ] = False,
) -> None:
    """Learn grasps on an object (default: the learner cascade on the mug).

    Writes DIR/config.toml, summary.json, curve.csv, grasps.h5 (with the mesh beside it),
    checkpoint.npz and the Rerun log train.rrd (a resumed run: train-resumed-N.rrd). Ctrl-C
    saves and stops (exit code 130); --resume DIR continues.
    """
    if resume is not None:
        others = {
            "--object": object_,
            "--seed": seed,
            "--out": out,
            "--config": config,
            "--method": method,
            "--budget": budget,
            "--stages": stages,
        }
        given = [flag for flag, value in others.items() if value is not None]
        if no_cutoff:
            given.append("--no-cutoff")
        if given:
            raise RunDirError(
                f"--resume continues a run with its own settings; drop {', '.join(given)}"
            )
        if episodes is not None and episodes < 1:
            raise ConfigError(f"episodes must be >= 1, got {episodes}")
        from grasp_rl.training.run import resume_run

        run = resume_run(resume, episodes=episodes)
        if run.done():
            print(
                f"{resume} is finished ({run.episodes_done} episodes, "
                f"{run.summary()['grasp_trials']} grasp trials); pass --episodes N with a larger "
                "total to continue",
                file=sys.stderr,
            )
            raise typer.Exit(0)
        _finish(run, quiet=quiet, rerun=not no_rerun)
        return
    overrides = method_overrides(method, config, stages=stages, no_cutoff=no_cutoff)
    if budget is not None:
        overrides["budget"] = budget
    if object_ is not None:
        overrides["object"] = {"name": object_}
    if episodes is not None:
        overrides["episodes"] = episodes
    if seed is not None:
        overrides["seed"] = seed
    cfg = resolve_config(config, overrides)
    _finish(_start(cfg, out), quiet=quiet, rerun=not no_rerun)


@app.command()
def bench(
    object_: Annotated[str, typer.Option("--object", help="Built-in name or mesh file.")] = "mug",
    method: Annotated[str | None, METHOD_OPTION] = None,
    no_cutoff: Annotated[
        bool, typer.Option("--no-cutoff", help="A method without its value cutoff.")
    ] = False,
    budget: Annotated[int, typer.Option(help="Grasp trials to spend.")] = 2000,
    seed: Annotated[int, typer.Option(help="Random seed.")] = 0,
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
    overrides = method_overrides(method, config, no_cutoff=no_cutoff)
    overrides.update(object={"name": object_}, budget=budget, seed=seed, episodes=budget * 50)
    cfg = resolve_config(config, overrides)
    _finish(_start(cfg, out), quiet=quiet, rerun=not no_rerun)
