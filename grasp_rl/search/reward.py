"""The reward of a grasp trial (Baier-Löwenstein & Zhang 2007), as named terms.

=================  ===========================================  ====================
outcome            condition                                    reward (default)
=================  ===========================================  ====================
``"collision"``    the executor rejected the pose               ``collision`` (-100)
``"miss"``         fewer than ``min_contacts`` (2) contacts     ``miss`` (-100)
``"no_closure"``   GWS epsilon = 0 (no force closure)           ``no_closure`` (-1)
``"closure"``      epsilon > 0                                  ``epsilon_scale * eps``
=================  ===========================================  ====================

The reward is returned as ``(reward, info)``. ``info`` holds one float per name in `TERMS`
(exactly one of them is non-zero, and the reward is their sum), the ``"outcome"``, the GWS
figures ``"epsilon"``, ``"volume"``, ``"force_closure"``, ``"n_contacts"``, and the
`GraspQuality` itself under ``"gws"`` (None after a collision, where nothing is evaluated).

Contacts are given in the object frame, with normals pointing into the object; the integrator
passes the object's centre of mass as ``center``, ``GraspObject.torque_scale`` as
``torque_scale`` and ``GraspObject.friction`` as ``mu``. Nothing here imports MuJoCo.

Epsilon is computed from the contacts reduced to their patches' extreme points
(`grasp_rl.gws.patches`, on by default): the same L1 hull, independent of how many redundant
points the simulator reports. ``RewardConfig.reduction`` (``[reward.reduction]`` in a config
file, ``enabled = false`` to turn it off) sets it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy.typing as npt

from grasp_rl.core.errors import ConfigError
from grasp_rl.gws import NORMS, ContactReduction, GraspQuality, Norm, grasp_quality
from grasp_rl.gws.cones import contact_wrenches

TERMS: tuple[str, ...] = ("collision", "miss", "no_closure", "quality")
"""Names of the reward terms in ``info``; the reward is their sum."""

OUTCOMES: tuple[str, ...] = ("collision", "miss", "no_closure", "closure")


@dataclass(frozen=True)
class RewardConfig:
    """Constants of the reward rule."""

    miss: float = -100.0
    """Reward when the hand touches the object at fewer than ``min_contacts`` points."""
    no_closure: float = -1.0
    """Reward when the contacts do not achieve force closure (epsilon = 0)."""
    collision: float = -100.0
    """Reward when the executor rejects the pose (hand in collision before closing)."""
    epsilon_scale: float = 1.0
    """Factor on epsilon for a force-closure grasp (1 is the paper's rule)."""
    min_contacts: int = 2
    """Fewer contacts than this count as a miss."""
    reduction: ContactReduction = field(default_factory=ContactReduction)
    """Patch reduction of the contacts before the L1 hull (``enabled = false``: every
    reported contact as it is)."""

    def __post_init__(self) -> None:
        for name in ("miss", "no_closure", "collision", "epsilon_scale"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ConfigError(f"reward.{name} must be a number, got {value!r}")
            if not math.isfinite(value):
                raise ConfigError(f"reward.{name} must be finite, got {value!r}")
        if self.epsilon_scale <= 0:
            raise ConfigError(f"reward.epsilon_scale must be > 0, got {self.epsilon_scale!r}")
        if isinstance(self.min_contacts, bool) or not isinstance(self.min_contacts, int):
            raise ConfigError(f"reward.min_contacts must be an integer, got {self.min_contacts!r}")
        if self.min_contacts < 1:
            raise ConfigError(f"reward.min_contacts must be >= 1, got {self.min_contacts!r}")
        if not isinstance(self.reduction, ContactReduction):
            raise ConfigError(f"reward.reduction must be a table, got {self.reduction!r}")


def reward_from_quality(
    quality: GraspQuality | None,
    *,
    n_contacts: int,
    collision: bool = False,
    config: RewardConfig | None = None,
) -> tuple[float, dict[str, Any]]:
    """The reward rule applied to an already computed GWS quality.

    ``quality`` may be None for a collision or a miss (it is not needed to decide those).

    Raises:
        ValueError: if ``quality`` is None for a trial that needs it.
    """
    config = RewardConfig() if config is None else config
    terms = dict.fromkeys(TERMS, 0.0)
    if collision:
        outcome = "collision"
        terms["collision"] = float(config.collision)
    elif n_contacts < config.min_contacts:
        outcome = "miss"
        terms["miss"] = float(config.miss)
    elif quality is None:
        raise ValueError("a grasp with contacts needs its GraspQuality to be rewarded")
    elif quality.force_closure:
        outcome = "closure"
        terms["quality"] = float(config.epsilon_scale * quality.epsilon)
    else:
        outcome = "no_closure"
        terms["no_closure"] = float(config.no_closure)
    reward = float(sum(terms.values()))
    info: dict[str, Any] = {
        **terms,
        "outcome": outcome,
        "n_contacts": int(n_contacts),
        "epsilon": quality.epsilon if quality is not None else 0.0,
        "volume": quality.volume if quality is not None else 0.0,
        "force_closure": bool(quality.force_closure) if quality is not None else False,
        "gws": quality,
    }
    return reward, info


def grasp_reward(
    points: npt.ArrayLike,
    normals: npt.ArrayLike,
    *,
    mu: float,
    center: npt.ArrayLike,
    torque_scale: float,
    collision: bool = False,
    config: RewardConfig | None = None,
    num_edges: int = 8,
    norm: Norm = "L1",
    soft_finger_radius: float = 0.0,
) -> tuple[float, dict[str, Any]]:
    """Reward of a grasp trial from its contacts (see the module docstring for the rule).

    Args:
        points: (N, 3) contact points in the object frame.
        normals: (N, 3) contact normals pointing into the object.
        mu: friction coefficient (``GraspObject.friction``).
        center: (3,) centre of mass (``GraspObject.com``).
        torque_scale: rho (``GraspObject.torque_scale``).
        collision: the executor rejected the pose; no contacts are evaluated.
        config: reward constants and the contacts' patch reduction.
        num_edges, norm, soft_finger_radius: GWS options, see `grasp_rl.gws.grasp_quality`.

    Raises:
        ValueError: on malformed contacts (checked even for a collision or a miss).
    """
    config = RewardConfig() if config is None else config
    options = dict(mu=mu, center=center, torque_scale=torque_scale, num_edges=num_edges)
    if norm not in NORMS:
        raise ValueError(f"norm must be one of {NORMS}, got {norm!r}")
    if collision:
        # Nothing to evaluate, but malformed input is still the caller's bug.
        wrenches = contact_wrenches(
            points, normals, soft_finger_radius=soft_finger_radius, **options
        )
        return reward_from_quality(None, n_contacts=len(wrenches), collision=True, config=config)
    quality = grasp_quality(
        points,
        normals,
        norm=norm,
        soft_finger_radius=soft_finger_radius,
        reduction=config.reduction,
        **options,
    )
    return reward_from_quality(quality, n_contacts=quality.n_contacts, config=config)
