"""The deep learner's user errors, and the one check that torch is there."""

from __future__ import annotations

from types import ModuleType

from grasp_rl.core.errors import ConfigError, GraspRLError

INSTALL_HINT = 'pip install -e ".[deep]"'
"""How to install the optional extra that brings torch (torch==2.13.0, CPU)."""


class TorchMissing(ConfigError):
    """The deep learner was asked for, and torch is not installed."""


class WeightsError(GraspRLError):
    """A weights file (or run folder given as weights) is unreadable or does not fit."""


def require_torch(what: str = "--method dqn") -> ModuleType:
    """The torch module; a `TorchMissing` naming the install command when it is absent."""
    try:
        import torch
    except ImportError:
        raise TorchMissing(
            f"{what} needs torch, an optional extra: install it with {INSTALL_HINT}"
        ) from None
    return torch
