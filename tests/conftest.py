"""Fixtures shared by the test folders (which mirror the package)."""

from __future__ import annotations

import signal
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

EXIT_USER_ERROR = 2

# A shell starts background jobs with SIGINT ignored, and children inherit that: the tests that
# send a real Ctrl-C to a subprocess need it delivered, as a terminal does.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)


def run_cli(
    *args: object, cwd: Path | None = None, timeout: float = 600
) -> subprocess.CompletedProcess:
    """`grasp-rl ARGS...` in a subprocess (the installed entry point's module)."""
    return subprocess.run(
        [sys.executable, "-m", "grasp_rl.cli", *map(str, args)],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=timeout,
    )


@pytest.fixture
def cli() -> Callable[..., subprocess.CompletedProcess]:
    """Run the command line in a subprocess: ``cli("train", "--help")``."""
    return run_cli


def assert_one_line_error(result: subprocess.CompletedProcess, message: str, code: int = 2) -> None:
    """A user error: exit `code`, one `grasp-rl: error:` line naming `message`, no traceback."""
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert result.returncode == code, (result.returncode, result.stdout, result.stderr)
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("grasp-rl: error:"), lines[0]
    assert message in lines[0], lines[0]
    assert "Traceback" not in result.stderr
