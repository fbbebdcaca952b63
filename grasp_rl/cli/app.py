"""The `grasp-rl` command: one Typer app; each subcommand lives in its own module."""

from __future__ import annotations

import sys

import typer

from grasp_rl.core.errors import GraspRLError
from grasp_rl.core.interrupt import EXIT_INTERRUPTED

app = typer.Typer(
    name="grasp-rl",
    help="Learn, check and export grasps for a Barrett-like hand in MuJoCo.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


@app.callback()
def _root() -> None:
    """Learn, check and export grasps for a Barrett-like hand in MuJoCo."""
    # A callback keeps `grasp-rl` a group even while only one subcommand is registered.


def fail(message: str, code: int = 2) -> None:
    """Print one readable error line and exit non-zero (no traceback)."""
    print(f"grasp-rl: error: {message}", file=sys.stderr)
    raise SystemExit(code)


def main() -> None:
    try:
        app()
    except GraspRLError as exc:
        fail(str(exc))
    except KeyboardInterrupt:
        # Ctrl-C outside a command's own handling (e.g. while modules load): no traceback.
        print("grasp-rl: interrupted", file=sys.stderr)
        raise SystemExit(EXIT_INTERRUPTED) from None
