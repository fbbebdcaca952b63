"""The package's exceptions. `GraspRLError` and its subclasses are user errors: the CLI
prints their message on one line and exits non-zero, without a traceback."""


class GraspRLError(Exception):
    """Base of every error the user can fix (bad input, bad file, bad option)."""


class ObjectLoadError(GraspRLError):
    """An object name is unknown, or a mesh file is missing, unreadable or degenerate."""


class ConfigError(GraspRLError):
    """A configuration value or file is invalid."""


class RunDirError(GraspRLError):
    """A run folder is missing, not a run, or cannot be written."""


class OutputError(GraspRLError):
    """An output file or folder cannot be written (missing folder, no permission, exists)."""
