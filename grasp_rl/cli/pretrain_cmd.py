"""`grasp-rl pretrain`: one deep Q-network over several objects, for `train --init`."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from grasp_rl.cli.app import app
from grasp_rl.cli.train_cmd import resolve_config
from grasp_rl.core.errors import ConfigError, OutputError
from grasp_rl.core.interrupt import EXIT_INTERRUPTED


@app.command()
def pretrain(
    objects: Annotated[
        list[str],
        typer.Argument(
            help="Built-in names, mesh files, or folders of meshes to train on.",
            show_default=False,
        ),
    ],
    out: Annotated[Path, typer.Option(help="Weights file to write (e.g. weights.pt).")],
    budget: Annotated[
        int | None, typer.Option(help="Grasp trials per object (default: the config's).")
    ] = None,
    episodes: Annotated[
        int | None, typer.Option(help="Most episodes per object (default: the config's).")
    ] = None,
    seed: Annotated[int | None, typer.Option(help="Random seed (default 0).")] = None,
    config: Annotated[
        Path | None,
        typer.Option("--config", help="TOML settings file (sections dqn, grid, env, ...)."),
    ] = None,
    init: Annotated[
        Path | None,
        typer.Option("--init", help="Continue from these weights (a weights file or dqn run)."),
    ] = None,
    no_cutoff: Annotated[
        bool, typer.Option("--no-cutoff", help="Let the learner retry grasps it has tried.")
    ] = False,
    force: Annotated[bool, typer.Option("--force", help="Overwrite an existing OUT.")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar.")] = False,
) -> None:
    """Train one dqn network over several objects in turn and write its weights.

    Every object gets its own env and its own tried grasps; one network, replay buffer and
    exploration schedule learn from all of them. Start a run from the result with
    'grasp-rl train --method dqn --init OUT'. Ctrl-C stops after the episode in progress,
    writes the weights learned so far and exits with code 130.
    """
    from grasp_rl.batch.objects import expand_objects
    from grasp_rl.training.pretrain import pretrain as run_pretrain

    if budget is not None and budget < 1:
        raise ConfigError(f"--budget must be >= 1 grasp trial, got {budget}")
    if out.exists() and not force:
        raise OutputError(f"{out} exists; pass --force to overwrite it")
    if out.exists() and out.is_dir():
        raise OutputError(f"--out {out} is a folder; give the weights file's path")
    overrides: dict = {"method": "dqn"}
    for key, value in (("budget", budget), ("episodes", episodes), ("seed", seed)):
        if value is not None:
            overrides[key] = value
    if init is not None:
        overrides["dqn"] = {"init": str(init.resolve())}
    if no_cutoff:
        overrides["agent"] = {"cutoff": False}
    cfg = resolve_config(config, overrides)
    sources = [o.source for o in expand_objects(objects)]
    out.parent.mkdir(parents=True, exist_ok=True)
    result = run_pretrain(cfg, sources, out, progress=not quiet)
    for row in result.objects:
        print(
            f"{row['object']}: {row['distinct_grasps']} stable grasps in {row['grasp_trials']} "
            f"grasp trials, {row['physics_evaluations']} physics evaluations, "
            f"{row['episodes']} episodes"
        )
    state = "interrupted, saved" if result.interrupted else "done"
    print(f"{state}: weights {result.weights} ({result.wall_time_s:.1f} s)")
    print(f"use with: grasp-rl train --method dqn --init {result.weights}")
    if result.interrupted:
        raise typer.Exit(EXIT_INTERRUPTED)
