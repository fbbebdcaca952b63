"""Hand poses: the palm frame in the object frame, as 4x4 homogeneous transforms.

Convention (docs/design.md, Conventions): ROLL, PITCH, YAW rotate about the object frame's
x, y, z axes in that order, R = Rz(yaw) @ Ry(pitch) @ Rx(roll), which is SciPy's extrinsic
"xyz". Angles are radians here; the CLI converts from degrees.
"""

from __future__ import annotations

import warnings

import numpy as np
import numpy.typing as npt
from scipy.spatial.transform import Rotation


def pose_matrix(position: npt.ArrayLike, rpy: npt.ArrayLike) -> np.ndarray:
    """(4, 4) transform from a position (3,) in metres and roll/pitch/yaw (3,) in radians."""
    position = np.asarray(position, dtype=float).reshape(3)
    rpy = np.asarray(rpy, dtype=float).reshape(3)
    transform = np.eye(4)
    transform[:3, :3] = Rotation.from_euler("xyz", rpy).as_matrix()
    transform[:3, 3] = position
    return transform


def position_rpy(transform: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of `pose_matrix`: (position (3,), roll/pitch/yaw (3,) in radians)."""
    transform = np.asarray(transform, dtype=float)
    with warnings.catch_warnings():
        # At pitch = ±90° SciPy warns and picks one of the equivalent angle pairs; that is fine.
        warnings.simplefilter("ignore", UserWarning)
        rpy = Rotation.from_matrix(transform[:3, :3]).as_euler("xyz")
    return transform[:3, 3].copy(), rpy


def is_rigid(transform: npt.ArrayLike, atol: float = 1e-9) -> bool:
    """True for a proper rigid transform: orthonormal rotation, det +1, last row (0, 0, 0, 1)."""
    transform = np.asarray(transform, dtype=float)
    if transform.shape != (4, 4) or not np.all(np.isfinite(transform)):
        return False
    rot = transform[:3, :3]
    return (
        np.allclose(rot.T @ rot, np.eye(3), atol=atol)
        and abs(np.linalg.det(rot) - 1.0) < atol
        and np.allclose(transform[3], [0.0, 0.0, 0.0, 1.0], atol=atol)
    )


def quat_wxyz(transform: npt.ArrayLike) -> np.ndarray:
    """(4,) unit quaternion (w, x, y, z), MuJoCo's order, of a transform's rotation."""
    xyzw = Rotation.from_matrix(np.asarray(transform, dtype=float)[:3, :3]).as_quat()
    return np.array([xyzw[3], xyzw[0], xyzw[1], xyzw[2]])
