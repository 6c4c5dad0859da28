"""Pose arrays and rotations.

A pose is a length-7 vector ``x, y, z, qx, qy, qz, qw`` (ROS order, metres, unit quaternion
from the base frame F_b to the platform frame F_p). Batches are ``(N, 7)`` arrays. Every
function here accepts a single ``(7,)`` pose or an ``(N, 7)`` batch.
"""
from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import PoseError
from .rotations import rotation_matrices as rotation_matrices  # re-exported
from .rotations import tilt_of as tilt_of  # re-exported
from .rotations import yaw_of as yaw_of  # re-exported
from .rotations import yaw_quaternion as yaw_quaternion  # re-exported

#: Relative tolerance on |q| - 1 beyond which a quaternion is rejected, not renormalized.
QUATERNION_TOLERANCE = 1e-3


def as_pose_batch(poses: ArrayLike, *, tolerance: float = QUATERNION_TOLERANCE) -> NDArray[np.float64]:
    """Validate poses and return a ``(N, 7)`` float array with unit quaternions.

    Quaternions within ``tolerance`` of unit norm are renormalized; anything else (zero,
    far from unit, NaN, inf, wrong shape) raises :class:`PoseError` with a clear message.
    """
    arr = np.asarray(poses, dtype=np.float64)
    if arr.ndim == 1:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != 7:
        raise PoseError(f"poses must have shape (7,) or (N, 7) [x y z qx qy qz qw], got {np.shape(poses)}")
    if not np.all(np.isfinite(arr)):
        bad = int(np.argmax(~np.all(np.isfinite(arr), axis=1)))
        raise PoseError(f"pose {bad} contains NaN or inf: {arr[bad].tolist()}")
    norms = np.linalg.norm(arr[:, 3:], axis=1)
    off = np.abs(norms - 1.0) > tolerance
    if np.any(off):
        bad = int(np.argmax(off))
        raise PoseError(
            f"pose {bad} has a quaternion of norm {norms[bad]:.6g}; a unit quaternion "
            f"(qx, qy, qz, qw) is required (tolerance {tolerance:g})"
        )
    out: NDArray[np.float64] = arr.copy()
    out[:, 3:] /= norms[:, None]
    return out






def pose_from_xyz_yaw(xyz: ArrayLike, beta: ArrayLike = 0.0) -> NDArray[np.float64]:
    """Position(s) ``(..., 3)`` and yaw(s) [rad] -> pose(s) ``(..., 7)``."""
    p = np.asarray(xyz, dtype=np.float64)
    q = yaw_quaternion(np.broadcast_to(np.asarray(beta, dtype=np.float64), p.shape[:-1]))
    return np.concatenate([p, q], axis=-1)


def rounded(values: ArrayLike, digits: int = 4) -> list[float]:
    """``values`` as a list of floats rounded to ``digits`` decimals, for messages. Unlike
    ``np.round`` (which scales by 10**digits and overflows: 1e308 printed as inf), a number is
    printed as it was sent: ``rounded([1e308, 3.6]) == [1e308, 3.6]``; NaN and inf stay."""
    return [round(float(v), digits) for v in np.ravel(np.asarray(values, dtype=np.float64))]
