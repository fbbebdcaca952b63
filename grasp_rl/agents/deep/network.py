"""The Q-network: an MLP from a state's features to one value per action (torch).

Weights and optimizer state travel as numpy arrays (`weights_to_numpy`, `optimizer_state`),
so that a run's checkpoint stores them as plain arrays (no pickle) and a resumed network is
bit for bit the saved one.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import torch
from torch import nn


class QNetwork(nn.Module):
    """``features (n_features,) -> Q (n_actions,)`` through ReLU layers of widths `hidden`."""

    def __init__(self, n_features: int, n_actions: int, hidden: Sequence[int]) -> None:
        super().__init__()
        layers: list[nn.Module] = []
        width = n_features
        for size in hidden:
            layers += [nn.Linear(width, int(size)), nn.ReLU()]
            width = int(size)
        layers.append(nn.Linear(width, n_actions))
        self.layers = nn.Sequential(*layers)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.layers(x)

    @property
    def n_parameters(self) -> int:
        return sum(p.numel() for p in self.parameters())


def weights_to_numpy(module: nn.Module) -> dict[str, np.ndarray]:
    """The module's state dict as numpy arrays (copies)."""
    return {k: v.detach().cpu().numpy().copy() for k, v in module.state_dict().items()}


def load_numpy_weights(module: nn.Module, weights: dict[str, Any]) -> None:
    """Set the module's state from numpy arrays of the same names and shapes."""
    own = module.state_dict()
    if set(weights) != set(own):
        raise ValueError(f"weights for {sorted(weights)}, the network has {sorted(own)}")
    tensors = {}
    for name, value in weights.items():
        array = np.asarray(value, dtype=np.float32)
        if array.shape != tuple(own[name].shape):
            raise ValueError(
                f"{name}: shape {array.shape}, the network has {tuple(own[name].shape)}"
            )
        tensors[name] = torch.from_numpy(array.copy())
    module.load_state_dict(tensors)


def optimizer_state(optimizer: torch.optim.Optimizer) -> list[dict[str, np.ndarray]]:
    """Per parameter (in the optimizer's order) its state tensors as numpy arrays."""
    state = optimizer.state_dict()["state"]
    count = sum(len(g["params"]) for g in optimizer.param_groups)
    return [
        {k: v.detach().cpu().numpy().copy() for k, v in state.get(i, {}).items()}
        for i in range(count)
    ]


def load_optimizer_state(optimizer: torch.optim.Optimizer, saved: list[dict[str, Any]]) -> None:
    """Restore what `optimizer_state` returned into an optimizer built the same way."""
    groups = optimizer.state_dict()["param_groups"]
    state = {
        i: {k: torch.from_numpy(np.array(v, copy=True)) for k, v in entry.items()}
        for i, entry in enumerate(saved)
        if entry
    }
    optimizer.load_state_dict({"state": state, "param_groups": groups})
