"""The `grasp-rl` command: one Typer app; each subcommand lives in its own module.

`main` runs the app itself instead of leaving that to Typer, so that every way a command can
fail ends the same way: a parse error of any command, a user error (`GraspRLError`) and a
Ctrl-C each print one line on stderr (``grasp-rl: error: ...``, ``grasp-rl: interrupted...``)
and exit with 2 or 130, never with a traceback or a multi-line box.
"""

from __future__ import annotations

import logging
import sys
from collections.abc import Sequence

import typer

from grasp_rl.core.errors import GraspRLError
from grasp_rl.core.interrupt import EXIT_INTERRUPTED

EXIT_USER_ERROR = 2
"""Exit code of bad input: a parse error, a bad value, file or option."""

ParseError: type[Exception] = next(
    c for c in typer.BadParameter.__mro__ if c.__name__ == "ClickException"
)
"""The base of every parse error of the CLI library (Typer's own Click, or Click itself)."""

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


def fail(message: str, code: int = EXIT_USER_ERROR) -> None:
    """Print one readable error line and exit non-zero (no traceback)."""
    print(f"grasp-rl: error: {one_line(message)}", file=sys.stderr)
    raise SystemExit(code)


def one_line(text: str) -> str:
    """`text` with its lines joined by '; ' (a message must fit the one-line format)."""
    return "; ".join(line.strip() for line in str(text).splitlines() if line.strip())


def usage_message(exc: Exception) -> str:
    """The one line of a parse error: the library's message, and where to read the usage."""
    message = one_line(exc.format_message()).rstrip(".")  # type: ignore[attr-defined]
    ctx = getattr(exc, "ctx", None)
    if ctx is None:
        return message
    return f"{message} (see '{ctx.command_path} --help')"


class _StderrHandler(logging.Handler):
    """Notes and warnings of the package as ``grasp-rl: LEVEL: message`` lines on the stderr
    of the moment (looked up per record, so that a redirected stderr is honoured)."""

    def emit(self, record: logging.LogRecord) -> None:
        level = "warning: " if record.levelno >= logging.WARNING else ""
        try:
            print(f"grasp-rl: {level}{one_line(record.getMessage())}", file=sys.stderr)
        except Exception:  # noqa: BLE001  (logging must never break the command)
            self.handleError(record)


def _show_package_messages() -> None:
    """Route the package's log records (decomposition progress, repaired meshes) to stderr."""
    logger = logging.getLogger("grasp_rl")
    if not any(isinstance(h, _StderrHandler) for h in logger.handlers):
        logger.addHandler(_StderrHandler())
    logger.setLevel(logging.INFO)
    logger.propagate = False


def main(argv: Sequence[str] | None = None) -> None:
    """Run `grasp-rl` with `argv` (default: the process's arguments) and exit with its code."""
    _show_package_messages()
    args = list(sys.argv[1:] if argv is None else argv)
    command = typer.main.get_command(app)
    code = 0
    try:
        with command.make_context("grasp-rl", args) as ctx:
            command.invoke(ctx)
    except typer.Exit as exc:
        code = exc.exit_code
    except ParseError as exc:  # UsageError, BadParameter, NoSuchOption, ...
        if type(exc).__name__ == "NoArgsIsHelpError":  # bare `grasp-rl`: the overview
            print(exc.format_message(), file=sys.stderr)  # type: ignore[attr-defined]
            raise SystemExit(EXIT_USER_ERROR) from None
        fail(usage_message(exc))
    except GraspRLError as exc:
        fail(str(exc))
    except (KeyboardInterrupt, typer.Abort) as exc:
        # A Ctrl-C outside a command's own handling (modules loading, a decomposition, the
        # first episode): what the interrupted step kept comes with the exception, if it said.
        said = one_line(str(exc)) if isinstance(exc, KeyboardInterrupt) else ""
        print(f"grasp-rl: interrupted{': ' + said if said else ''}", file=sys.stderr)
        code = EXIT_INTERRUPTED
    raise SystemExit(code)
