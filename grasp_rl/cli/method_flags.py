"""The method flags of `train`, `bench` and `batch` (--method, --distinct, and --stages and
--no-cutoff checked against the method they go with) and the overrides they make."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import typer

from grasp_rl.core.configio import load_toml
from grasp_rl.core.errors import ConfigError
from grasp_rl.training import registry
from grasp_rl.training.config import TrainConfig


def method_help() -> str:
    """The registered methods, for `--help`."""
    return "; ".join(f"{m}: {registry.get(m).summary}" for m in registry.names())


METHOD_OPTION = typer.Option(
    "--method",
    "--agent",
    help="Search method (default: cascade, or the config file's). " + method_help(),
)


DISTINCT_OPTION = typer.Option(
    "--distinct",
    help="Look for distinct grasps only (every method): a pose that is the same grasp by "
    "GraspIt!'s rule as one found already is answered without physics, as a grasp without "
    "force closure, and not kept; the learners then move on to new grasps ([env] distinct).",
)


def method_overrides(
    method: str | None,
    config_file: Path | None,
    *,
    stages: int | None = None,
    no_cutoff: bool = False,
    distinct: bool = False,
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
    if distinct:
        out["env"] = {"distinct": True}
    return out
