"""Fixtures shared by the test folders (which mirror the package)."""

from __future__ import annotations

import contextlib
import io
import signal
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

EXIT_USER_ERROR = 2
GRASP_RL = [sys.executable, "-c", "from grasp_rl.cli import main; main()"]
"""The `grasp-rl` console entry point, as a user runs it (a command line for `subprocess`)."""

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


def grasp_rl(*args: object) -> tuple[int, str, str]:
    """Run the `grasp-rl` entry point in this process; (exit code, stdout, stderr)."""
    from grasp_rl.cli import main

    out, err = io.StringIO(), io.StringIO()
    argv, sys.argv = sys.argv, ["grasp-rl", *map(str, args)]
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            main()
        code = 0
    except SystemExit as exit_:
        code = exit_.code if isinstance(exit_.code, int) else int(exit_.code is not None)
    finally:
        sys.argv = argv
    return code, out.getvalue(), err.getvalue()


def assert_one_error_line(code: int, err: str, expected_code: int, message: str) -> None:
    """`grasp_rl(...)` failed with `expected_code` and one `grasp-rl: error:` line naming
    `message` (the in-process form of `assert_one_line_error`)."""
    lines = [line for line in err.splitlines() if line.strip()]
    assert code == expected_code, err
    assert len(lines) == 1 and lines[0].startswith("grasp-rl: error: "), err
    assert message in lines[0], lines[0]


@pytest.fixture(scope="module")
def cylinder_run(tmp_path_factory) -> Path:
    """The folder of a small training run with a few grasps (td-lambda on the cylinder, the
    default grid, 200 episodes, seed 0), trained once per test module: a module may write
    into it (an export), and another module does not see that."""
    from dataclasses import replace

    from grasp_rl.graspset import load_h5
    from grasp_rl.search.grid import GridConfig
    from grasp_rl.training.agent_run import AgentRun
    from grasp_rl.training.config import TrainConfig

    config = TrainConfig(
        method="td-lambda", grid=GridConfig(), episodes=200, seed=0, checkpoint_every=200
    )
    config = replace(config, object=replace(config.object, name="cylinder"))
    path = tmp_path_factory.mktemp("run")
    AgentRun(config, path).run(progress=False)
    assert len(load_h5(path / "grasps.h5")) >= 3  # the tests that use it need a few grasps
    return path


@pytest.fixture(scope="module")
def cylinder():
    """The built-in cylinder (docs/design.md's side power grasp is on it)."""
    from grasp_rl.objects import load_object

    return load_object("cylinder")


@pytest.fixture(scope="module")
def cylinder_grid(cylinder):
    """A 1 cm / 30° lattice with one spread around the cylinder, on which cell
    ``(-9, 0, 6, 0, 3, 0, 0)`` is the side power grasp."""
    from grasp_rl.search.grid import Grid, GridConfig

    config = GridConfig(position_step=0.01, angle_step_deg=30.0, spread_levels_deg=(0.0,))
    return Grid.around(config, cylinder.mesh.bounds)
