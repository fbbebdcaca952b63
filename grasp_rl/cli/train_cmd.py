"""`grasp-rl train` and `grasp-rl bench`."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated, Any

import typer

from grasp_rl.cli.app import app
from grasp_rl.core.configio import from_dict, load_toml, merge, to_dict
from grasp_rl.core.errors import ConfigError, RunDirError
from grasp_rl.training import rundir
from grasp_rl.training.config import TrainConfig

AGENTS = ("td-lambda", "cascade")
EXIT_INTERRUPTED = 130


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
        f"({summary['physically_distinct_grasps']} physically distinct, best epsilon "
        f"{summary['best_epsilon']:.4f}) in {summary['grasp_trials']} grasp trials, "
        f"{summary['physics_evaluations']} physics evaluations, "
        f"{summary['q_table_entries']} Q-table entries, {summary['wall_time_s']:.1f} s"
    )
    print(f"run folder: {run_dir}")
    if interrupted:
        print(f"continue with: grasp-rl train --resume {run_dir}")


def _start(config: TrainConfig, out: Path | None, *, quiet: bool) -> tuple[Any, Path]:
    from grasp_rl.training.cascade import CascadeRun
    from grasp_rl.training.run import BruteForceRun, TrainingRun, load_run_object

    obj = load_run_object(config)  # fail on a bad object before creating a folder
    run_dir = rundir.prepare_new(out or rundir.default_run_dir(config.object.name, config.method))
    cls = {"td-lambda": TrainingRun, "brute-force": BruteForceRun, "cascade": CascadeRun}
    return cls[config.method](config, run_dir, obj=obj), run_dir


def _resume(run_dir: Path, episodes: int | None) -> Any:
    """Reopen the run in `run_dir` with the run class its config names."""
    from grasp_rl.training.cascade import CascadeRun
    from grasp_rl.training.run import TrainingRun

    rundir.require_run(run_dir)
    method = load_toml(TrainConfig, run_dir / rundir.CONFIG).method
    cls = CascadeRun if method == "cascade" else TrainingRun
    return cls.resume(run_dir, episodes=episodes)


def _finish(run: Any, *, quiet: bool, rerun: bool = False) -> None:
    from grasp_rl.training.run import TrainingRun

    logger = None
    if rerun and not isinstance(run, TrainingRun):
        print("(the Rerun training log covers td-lambda runs; see the grasps with grasp-rl replay)")
    elif rerun:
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


@app.command()
def train(
    object_: Annotated[
        str | None, typer.Option("--object", help="Built-in name or mesh file (default: mug).")
    ] = None,
    episodes: Annotated[int | None, typer.Option(help="Episodes to train (default 3000).")] = None,
    agent: Annotated[
        str,
        typer.Option(
            help="Learner: td-lambda (one agent) or cascade (translation and rotation "
            "learners, coarse to fine)."
        ),
    ] = "td-lambda",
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
    """Learn grasps on an object with TD(lambda) and the automatic value cutoff.

    Writes DIR/config.toml, summary.json, curve.csv, grasps.h5 (with the mesh beside it),
    checkpoint.npz and the Rerun log train.rrd (a resumed run: train-resumed-N.rrd). Ctrl-C
    saves and stops (exit code 130); --resume DIR continues.
    """
    if agent not in AGENTS:
        raise ConfigError(f"unknown agent {agent!r}; known: {', '.join(AGENTS)}")
    if resume is not None:
        others = {
            "--object": object_,
            "--seed": seed,
            "--out": out,
            "--config": config,
        }
        others["--stages"] = stages
        given = [flag for flag, value in others.items() if value is not None]
        if no_cutoff:
            given.append("--no-cutoff")
        if given:
            raise RunDirError(
                f"--resume continues a run with its own settings; drop {', '.join(given)}"
            )
        if episodes is not None and episodes < 1:
            raise ConfigError(f"episodes must be >= 1, got {episodes}")
        run = _resume(resume, episodes)
        if run.episodes_done >= run.config.episodes:
            print(
                f"{resume} already ran {run.episodes_done} of {run.config.episodes} episodes; "
                "pass --episodes N with a larger total to continue",
                file=sys.stderr,
            )
            raise typer.Exit(0)
        _finish(run, quiet=quiet, rerun=not no_rerun)
        return
    overrides: dict[str, Any] = {"method": agent}
    if stages is not None:
        if agent != "cascade":
            raise ConfigError("--stages goes with --agent cascade")
        overrides["cascade"] = {"stages": stages}
    if object_ is not None:
        overrides["object"] = {"name": object_}
    if episodes is not None:
        overrides["episodes"] = episodes
    if seed is not None:
        overrides["seed"] = seed
    if no_cutoff:
        overrides["agent"] = {"cutoff": False}
    cfg = resolve_config(config, overrides)
    run, _ = _start(cfg, out, quiet=quiet)
    _finish(run, quiet=quiet, rerun=not no_rerun)


@app.command()
def bench(
    object_: Annotated[str, typer.Option("--object", help="Built-in name or mesh file.")] = "mug",
    method: Annotated[str, typer.Option(help="td-lambda, cascade or brute-force.")] = "td-lambda",
    no_cutoff: Annotated[
        bool, typer.Option("--no-cutoff", help="TD(lambda) without the cutoff.")
    ] = False,
    budget: Annotated[int, typer.Option(help="Grasp trials to spend.")] = 2000,
    seed: Annotated[int, typer.Option(help="Random seed.")] = 0,
    out: Annotated[Path | None, typer.Option(help="Run folder (default: new under runs/).")] = None,
    config: Annotated[Path | None, typer.Option("--config", help="TOML settings file.")] = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar.")] = False,
) -> None:
    """Run one search method for a fixed budget of grasp trials (for comparisons).

    Brute force stops when every cell is evaluated or the budget is spent. TD(lambda) runs
    episodes until it has spent the budget (at most 50 episodes per trial of budget).
    """
    if budget < 1:
        raise ConfigError(f"--budget must be >= 1 grasp trial, got {budget}")
    overrides: dict[str, Any] = {
        "method": method,
        "object": {"name": object_},
        "budget": budget,
        "seed": seed,
        "episodes": budget * 50,
    }
    if no_cutoff:
        overrides["agent"] = {"cutoff": False}
    cfg = resolve_config(config, overrides)
    run, _ = _start(cfg, out, quiet=quiet)
    _finish(run, quiet=quiet)
