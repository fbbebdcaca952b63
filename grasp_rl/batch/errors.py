"""Errors of batch generation (user errors: the CLI prints them on one line, exit code 2)."""

from grasp_rl.core.errors import GraspRLError

INSTALL_HINT = 'pip install -e ".[cluster]"'
"""How to install Ray: the extra, as the README installs it in a checkout."""


class BatchError(GraspRLError):
    """Bad batch input: an unknown object, an empty folder, a dataset made with other settings."""


class RayMissingError(BatchError):
    """Ray, the optional dependency that runs the tasks, is not installed."""

    def __init__(self) -> None:
        super().__init__(
            f"'grasp-rl batch' runs its tasks on Ray, which is not installed: {INSTALL_HINT}"
        )
