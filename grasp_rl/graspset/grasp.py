"""One grasp: where the palm is, how the hand is closed, what touches, and how good it is.

Unknown values are NaN for floats and None for everything else, so that a grasp that was
never verified, or one read from a plain ACRONYM file, is still a `Grasp`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from grasp_rl.hand.constants import FINGER_JOINTS

JOINT_NAMES: tuple[str, ...] = FINGER_JOINTS
"""Order of `Grasp.joint_positions` (radians): the hand's own joint order."""

HOLD_DIRECTIONS: tuple[str, ...] = ("+x", "-x", "+y", "-y", "+z", "-z")
"""Order of `Grasp.hold`: the object-frame directions the verifier pulls the object along."""

RIGID_ATOL = 1e-6
"""Tolerance of the rigidity check on grasp transforms (orthonormality, det, last row)."""


def rigid_mask(transforms: npt.ArrayLike) -> np.ndarray:
    """(N,) bool: which of the (N, 4, 4) transforms are rigid within `RIGID_ATOL`."""
    t = np.asarray(transforms, dtype=float).reshape(-1, 4, 4)
    finite = np.all(np.isfinite(t), axis=(1, 2))  # (N,)
    t = np.where(finite[:, None, None], t, 0.0)  # keep NaN/inf out of the algebra below
    rot = t[:, :3, :3]
    gram = np.einsum("nji,njk->nik", rot, rot)  # (N, 3, 3) R^T R
    return (
        finite
        & np.all(np.abs(gram - np.eye(3)) <= RIGID_ATOL, axis=(1, 2))
        & (np.abs(np.linalg.det(rot) - 1.0) <= RIGID_ATOL)
        & np.all(np.abs(t[:, 3] - [0.0, 0.0, 0.0, 1.0]) <= RIGID_ATOL, axis=1)
    )


def as_float(name: str, value: Any) -> float:
    """`value` as a float that is finite or NaN (unknown); ValueError otherwise."""
    if isinstance(value, bool | np.bool_ | str | bytes):
        raise ValueError(f"{name} must be a number, got {value!r}")
    out = float(value)
    if math.isinf(out):
        raise ValueError(f"{name} must be finite or NaN, got {out}")
    return out


def as_array(name: str, value: npt.ArrayLike, shape: tuple[int, ...], finite: bool) -> np.ndarray:
    """A float64 copy of `value` with `shape`, finite (or, if not `finite`, finite or NaN)."""
    out = np.array(value, dtype=np.float64)  # a copy: callers keep their own arrays
    if out.shape != shape and not (out.size == 0 and math.prod(shape) == 0):
        raise ValueError(f"{name} must have shape {shape}, got {out.shape}")
    out = out.reshape(shape)
    bad = ~np.isfinite(out) if finite else np.isinf(out)
    if bad.any():
        raise ValueError(f"{name} must be {'finite' if finite else 'finite or NaN'}")
    return out


def _optional_int(name: str, value: Any) -> int | None:
    if value is None:
        return None
    if isinstance(value, bool | np.bool_) or int(value) != value or value < 0:
        raise ValueError(f"{name} must be a non-negative integer or None, got {value!r}")
    return int(value)


@dataclass(frozen=True, eq=False)
class Contacts:
    """The k contacts of one grasp, in the object frame."""

    positions: np.ndarray
    """(k, 3) contact points, metres."""
    normals: np.ndarray
    """(k, 3) contact normals pointing into the object."""
    forces: np.ndarray
    """(k,) normal force magnitudes, newtons."""
    links: tuple[str, ...]
    """(k,) names of the hand links that touch."""

    def __post_init__(self) -> None:
        k = len(self.links)
        object.__setattr__(self, "links", tuple(str(link) for link in self.links))
        for name, shape in (("positions", (k, 3)), ("normals", (k, 3)), ("forces", (k,))):
            object.__setattr__(
                self, name, as_array(f"contacts.{name}", getattr(self, name), shape, True)
            )

    @classmethod
    def empty(cls) -> Contacts:
        """No contacts."""
        return cls(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0), ())

    def __len__(self) -> int:
        return len(self.links)


@dataclass(frozen=True, eq=False)
class Grasp:
    """One stable grasp: where the palm is, how the hand is closed, and how good it is."""

    transform: np.ndarray
    """(4, 4) palm frame in the object frame; rigid (checked here and again on save)."""
    spread: float
    """Spread angle, radians (0 = F1 and F2 side by side opposite F3)."""
    joint_positions: np.ndarray
    """(8,) joint angles in radians, in the order of `JOINT_NAMES`."""
    contacts: Contacts = field(default_factory=Contacts.empty)
    epsilon: float = math.nan
    """GWS ε quality (0 = no force closure)."""
    volume: float = math.nan
    """GWS volume."""
    reward: float = math.nan
    """Reward the search received for this grasp."""
    episode: int | None = None
    """Episode in which the grasp was found."""
    trial: int | None = None
    """Index of the grasp trial (over the whole run) that found it."""
    state: tuple[int, ...] | None = None
    """The discrete state cell the grasp was executed from."""
    lift_ok: bool | None = None
    """Whether the object stayed in the hand when lifted; None when not lifted."""
    object_in_gripper: float = math.nan
    """Verification: 1 held, 0 lost (a fraction for repeated trials); NaN until verified."""
    hold: np.ndarray | None = None
    """(6,) bool, verification per pull direction (`HOLD_DIRECTIONS`); None until verified."""
    robust_epsilon: float = math.nan
    """Verification: mean ε over pose-noise samples (Dex-Net's robust Ferrari–Canny); NaN
    until computed."""
    p_force_closure: float = math.nan
    """Verification: share of pose-noise samples with force closure (ε > 0); NaN until
    computed."""

    def __post_init__(self) -> None:
        transform = as_array("transform", self.transform, (4, 4), True)
        if not rigid_mask(transform)[0]:
            raise ValueError("transform is not rigid (orthonormal rotation, det +1, last row 0001)")
        set_ = object.__setattr__
        set_(self, "transform", transform)
        set_(
            self, "joint_positions", as_array("joint_positions", self.joint_positions, (8,), False)
        )
        if not isinstance(self.contacts, Contacts):
            raise TypeError(f"contacts must be Contacts, got {type(self.contacts).__name__}")
        for name in ("spread", "epsilon", "volume", "reward", "robust_epsilon"):
            set_(self, name, as_float(name, getattr(self, name)))
        pfc = as_float("p_force_closure", self.p_force_closure)
        if not (math.isnan(pfc) or 0.0 <= pfc <= 1.0):
            raise ValueError(f"p_force_closure must lie in [0, 1] or be NaN, got {pfc}")
        set_(self, "p_force_closure", pfc)
        set_(self, "episode", _optional_int("episode", self.episode))
        set_(self, "trial", _optional_int("trial", self.trial))
        if self.state is not None:
            state = tuple(self.state)
            if not all(isinstance(v, int | np.integer) and not isinstance(v, bool) for v in state):
                raise ValueError(f"state must be a tuple of ints, got {self.state!r}")
            set_(self, "state", tuple(int(v) for v in state))
        if self.lift_ok is not None:
            if not isinstance(self.lift_ok, bool | np.bool_):
                raise ValueError(f"lift_ok must be a bool or None, got {self.lift_ok!r}")
            set_(self, "lift_ok", bool(self.lift_ok))
        oig = self.object_in_gripper
        oig = float(oig) if isinstance(oig, bool | np.bool_) else as_float("object_in_gripper", oig)
        if not (math.isnan(oig) or 0.0 <= oig <= 1.0):
            raise ValueError(f"object_in_gripper must lie in [0, 1] or be NaN, got {oig}")
        set_(self, "object_in_gripper", oig)
        if self.hold is not None:
            hold = np.asarray(self.hold)
            if hold.shape != (6,) or not (hold.dtype == bool or np.isin(hold, (0, 1)).all()):
                raise ValueError(f"hold must be None or a (6,) bool array, got {self.hold!r}")
            set_(self, "hold", hold.astype(bool))

    @property
    def position(self) -> np.ndarray:
        """(3,) palm position in the object frame."""
        return self.transform[:3, 3].copy()

    @property
    def verified(self) -> bool:
        """Whether the grasp has been verified (object_in_gripper is known)."""
        return not math.isnan(self.object_in_gripper)

    @property
    def held(self) -> bool:
        """Verified and kept the object in the gripper (object_in_gripper >= 0.5)."""
        return self.verified and self.object_in_gripper >= 0.5
