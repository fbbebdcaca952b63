"""Weights files of the deep Q-learner: what `grasp-rl pretrain` writes and `--init` reads.

A weights file is a torch state dict inside a small dict that says what the inputs and
outputs mean (feature names, action names, hidden widths), written with `torch.save` and read
with ``torch.load(..., weights_only=True)``: tensors, strings and numbers only, so loading a
file never runs code (a pickled object is refused). A run's own checkpoint keeps the same
content as numpy arrays (`Weights.from_state`).
"""

from __future__ import annotations

import pickle
import zipfile
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from grasp_rl.agents.deep.errors import WeightsError
from grasp_rl.core.atomic import atomic_write

WEIGHTS_FORMAT = "grasp_rl.dqn_weights"
WEIGHTS_VERSION = 1


def _brief(items: Sequence[Any]) -> str:
    shown = ", ".join(str(x) for x in list(items)[:4])
    return f"{len(items)}: {shown}{', ...' if len(items) > 4 else ''}"


@dataclass(frozen=True)
class Weights:
    """A Q-network's weights (numpy, by state-dict name) and what they mean."""

    network: dict[str, np.ndarray]
    feature_names: tuple[str, ...]
    actions: tuple[str, ...]
    hidden: tuple[int, ...]
    source: str = ""
    """Where they came from (for messages)."""
    meta: dict[str, Any] = field(default_factory=dict)
    """Plain data saved with them (`grasp-rl pretrain`: the objects and trials)."""

    def check_fits(
        self, feature_names: Sequence[str], actions: Sequence[str], hidden: Sequence[int]
    ) -> None:
        """A `WeightsError` unless these weights were learned on the same features, actions
        and hidden layers (a network over other inputs would load and mean nothing)."""
        for what, theirs, ours in (
            ("features", self.feature_names, tuple(feature_names)),
            ("actions", self.actions, tuple(actions)),
            ("hidden layers", self.hidden, tuple(int(w) for w in hidden)),
        ):
            if tuple(theirs) != ours:
                raise WeightsError(
                    f"{self.source or 'the weights'} were learned with other {what} than this "
                    f"run's ({_brief(theirs)} vs {_brief(ours)}); use the same [dqn] and [env] "
                    "settings as the run that made them"
                )

    @classmethod
    def from_state(cls, state: dict[str, Any], source: str = "") -> Weights:
        """The online network of a `DQNLearner.state_dict()`."""
        return cls(
            {k: np.asarray(v) for k, v in state["online"].items()},
            tuple(state["feature_names"]),
            tuple(state["actions"]),
            tuple(int(w) for w in state["hidden"]),
            source,
        )


def save_weights(path: Path, weights: Weights) -> None:
    """Write `weights` (with their plain `meta`) atomically."""
    data = {
        "format": WEIGHTS_FORMAT,
        "version": WEIGHTS_VERSION,
        "feature_names": list(weights.feature_names),
        "actions": list(weights.actions),
        "hidden": [int(w) for w in weights.hidden],
        "state_dict": {
            k: torch.from_numpy(np.array(v, copy=True)) for k, v in weights.network.items()
        },
        "meta": dict(weights.meta),
    }
    with atomic_write(path) as tmp:
        torch.save(data, tmp)


def load_weights(path: Path) -> Weights:
    """Read a weights file (`weights_only=True`); a `WeightsError` in one line otherwise."""
    try:
        data = torch.load(path, map_location="cpu", weights_only=True)
    except FileNotFoundError:
        raise WeightsError(f"weights file not found: {path}") from None
    except (pickle.UnpicklingError, RuntimeError, EOFError, zipfile.BadZipFile, OSError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise WeightsError(
            f"{path} is not a readable weights file (grasp-rl pretrain writes them): {first}"
        ) from None
    if not isinstance(data, dict) or data.get("format") != WEIGHTS_FORMAT:
        raise WeightsError(f"{path} is not a grasp_rl weights file (grasp-rl pretrain writes them)")
    if int(data.get("version", 0)) != WEIGHTS_VERSION:
        raise WeightsError(
            f"{path} has weights layout version {data.get('version')}, "
            f"this grasp-rl reads {WEIGHTS_VERSION}"
        )
    return Weights(
        {k: v.numpy() for k, v in data["state_dict"].items()},
        tuple(data["feature_names"]),
        tuple(data["actions"]),
        tuple(int(w) for w in data["hidden"]),
        str(path),
        dict(data.get("meta", {})),
    )
