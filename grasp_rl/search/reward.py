"""The reward of a grasp trial (Baier-Löwenstein & Zhang 2007), as named terms.

=================  ===========================================  ====================
outcome            condition                                    reward (default)
=================  ===========================================  ====================
``"collision"``    the executor rejected the pose               ``collision`` (-100)
``"miss"``         fewer than ``min_contacts`` (2) contacts     ``miss`` (-100)
``"no_closure"``   GWS epsilon = 0 (no force closure)           ``no_closure`` (-1)
``"weak"``         epsilon > 0, but below ``min_epsilon``       ``no_closure`` (-1)
                   (0.015), or fewer than ``min_fingers`` (0)
                   fingers touching
``"closure"``      epsilon > 0 and the minimums met             ``epsilon_scale * eps``
=================  ===========================================  ====================

Only a ``"closure"`` is a stable grasp (`grasp_rl.search.evaluation.Evaluation.stable`): the
search collects it and the cascade's next stage starts there. A ``"weak"`` grasp has force
closure, but too little to trust: it is rewarded like one without, so the learners cut it off
and move on. By default a stable grasp needs epsilon >= 0.015 (``min_epsilon``; no minimum
of fingers): below it, about half the grasps fall out of the hand in the six-direction hold
test. ``min_epsilon = 0`` (``[reward]`` in a config file) gives the paper's rule, where every
epsilon > 0 is a stable grasp; docs/stable_rule.md has the measurements behind the default.

The reward is returned as ``(reward, info)``. ``info`` holds one float per name in `TERMS`
(exactly one of them is non-zero, and the reward is their sum), the ``"outcome"``, the GWS
figures ``"epsilon"``, ``"volume"``, ``"force_closure"`` (of the GWS, also for a ``"weak"``
grasp), ``"n_contacts"``, ``"n_fingers"`` (None when the links were not given), and the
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
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy.typing as npt

from grasp_rl.core.errors import ConfigError
from grasp_rl.gws import NORMS, ContactReduction, GraspQuality, Norm, grasp_quality
from grasp_rl.gws.cones import contact_wrenches

TERMS: tuple[str, ...] = ("collision", "miss", "no_closure", "quality")
"""Names of the reward terms in ``info``; the reward is their sum."""

OUTCOMES: tuple[str, ...] = ("collision", "miss", "no_closure", "weak", "closure")

FINGERS: tuple[str, ...] = ("f1", "f2", "f3")
"""The hand's fingers, as the prefixes of their link names (``f1_knuckle``, ``f2_distal``...)."""


def fingers_touching(links: Iterable[str]) -> int:
    """How many of the three fingers have a link among `links` (the palm is not a finger)."""
    return len({link.split("_", 1)[0] for link in links} & set(FINGERS))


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
    min_epsilon: float = 0.015
    """A force-closure grasp with epsilon below this is ``"weak"``: rewarded ``no_closure``
    and not stable (0: every epsilon > 0 is stable, the paper's rule). 0.015 gave the most
    grasps holding in all six directions per CPU-minute on the mug and the phone
    (docs/stable_rule.md)."""
    min_fingers: int = 0
    """A force-closure grasp with fewer fingers touching (of the three; the palm does not
    count) is ``"weak"`` (0: no minimum)."""
    reduction: ContactReduction = field(default_factory=ContactReduction)
    """Patch reduction of the contacts before the L1 hull (``enabled = false``: every
    reported contact as it is)."""

    def __post_init__(self) -> None:
        for name in ("miss", "no_closure", "collision", "epsilon_scale", "min_epsilon"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ConfigError(f"reward.{name} must be a number, got {value!r}")
            if not math.isfinite(value):
                raise ConfigError(f"reward.{name} must be finite, got {value!r}")
        if self.epsilon_scale <= 0:
            raise ConfigError(f"reward.epsilon_scale must be > 0, got {self.epsilon_scale!r}")
        if self.min_epsilon < 0:
            raise ConfigError(f"reward.min_epsilon must be >= 0, got {self.min_epsilon!r}")
        for name, least in (("min_contacts", 1), ("min_fingers", 0)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int):
                raise ConfigError(f"reward.{name} must be an integer, got {value!r}")
            if value < least:
                raise ConfigError(f"reward.{name} must be >= {least}, got {value!r}")
        if self.min_fingers > len(FINGERS):
            raise ConfigError(
                f"reward.min_fingers must be <= {len(FINGERS)}, got {self.min_fingers!r}"
            )
        if not isinstance(self.reduction, ContactReduction):
            raise ConfigError(f"reward.reduction must be a table, got {self.reduction!r}")


def reward_from_quality(
    quality: GraspQuality | None,
    *,
    n_contacts: int,
    n_fingers: int | None = None,
    collision: bool = False,
    config: RewardConfig | None = None,
) -> tuple[float, dict[str, Any]]:
    """The reward rule applied to an already computed GWS quality.

    ``quality`` may be None for a collision or a miss (it is not needed to decide those).
    ``n_fingers`` (`fingers_touching`) is needed only when ``config.min_fingers`` > 0.

    Raises:
        ValueError: if ``quality`` is None for a trial that needs it, or ``n_fingers`` is
            None for a force-closure grasp under a ``min_fingers`` rule.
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
    elif quality.force_closure and not _weak(quality.epsilon, n_fingers, config):
        outcome = "closure"
        terms["quality"] = float(config.epsilon_scale * quality.epsilon)
    elif quality.force_closure:
        outcome = "weak"
        terms["no_closure"] = float(config.no_closure)
    else:
        outcome = "no_closure"
        terms["no_closure"] = float(config.no_closure)
    reward = float(sum(terms.values()))
    info: dict[str, Any] = {
        **terms,
        "outcome": outcome,
        "n_contacts": int(n_contacts),
        "n_fingers": None if n_fingers is None else int(n_fingers),
        "epsilon": quality.epsilon if quality is not None else 0.0,
        "volume": quality.volume if quality is not None else 0.0,
        "force_closure": bool(quality.force_closure) if quality is not None else False,
        "gws": quality,
    }
    return reward, info


def _weak(epsilon: float, n_fingers: int | None, config: RewardConfig) -> bool:
    """True when a force-closure grasp falls short of the config's minimums."""
    if epsilon < config.min_epsilon:
        return True
    if config.min_fingers > 0:
        if n_fingers is None:
            raise ValueError("reward.min_fingers needs the links of the contacts")
        return n_fingers < config.min_fingers
    return False


def grasp_reward(
    points: npt.ArrayLike,
    normals: npt.ArrayLike,
    *,
    mu: float,
    center: npt.ArrayLike,
    torque_scale: float,
    collision: bool = False,
    links: Iterable[str] | None = None,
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
        links: the hand link of each contact (`Contact.link`), for ``config.min_fingers``.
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
    n_fingers = None if links is None else fingers_touching(links)
    quality = grasp_quality(
        points,
        normals,
        norm=norm,
        soft_finger_radius=soft_finger_radius,
        reduction=config.reduction,
        **options,
    )
    return reward_from_quality(
        quality, n_contacts=quality.n_contacts, n_fingers=n_fingers, config=config
    )
