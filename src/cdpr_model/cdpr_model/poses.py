"""Pose arrays and rotations.

A pose is a length-7 vector ``x, y, z, qx, qy, qz, qw`` (ROS order, metres, unit quaternion
from the base frame F_b to the platform frame F_p). Batches are ``(N, 7)`` arrays. Every
function here accepts a single ``(7,)`` pose or an ``(N, 7)`` batch.
"""
from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import PoseError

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
    out = arr.copy()
    out[:, 3:] /= norms[:, None]
    return out


def rotation_matrices(quaternions: NDArray[np.float64]) -> NDArray[np.float64]:
    """``(N, 4)`` unit quaternions (qx, qy, qz, qw) -> ``(N, 3, 3)`` rotation matrices."""
    q = np.asarray(quaternions, dtype=np.float64).reshape(-1, 4)
    x, y, z, w = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz = x * y, x * z, y * z
    wx, wy, wz = w * x, w * y, w * z
    rot = np.empty((q.shape[0], 3, 3))
    rot[:, 0, 0] = 1 - 2 * (yy + zz)
    rot[:, 0, 1] = 2 * (xy - wz)
    rot[:, 0, 2] = 2 * (xz + wy)
    rot[:, 1, 0] = 2 * (xy + wz)
    rot[:, 1, 1] = 1 - 2 * (xx + zz)
    rot[:, 1, 2] = 2 * (yz - wx)
    rot[:, 2, 0] = 2 * (xz - wy)
    rot[:, 2, 1] = 2 * (yz + wx)
    rot[:, 2, 2] = 1 - 2 * (xx + yy)
    return rot


def yaw_quaternion(beta: ArrayLike) -> NDArray[np.float64]:
    """Rotation by ``beta`` [rad] about z -> ``(..., 4)`` quaternion (qx, qy, qz, qw)."""
    b = np.asarray(beta, dtype=np.float64)
    out = np.zeros(b.shape + (4,))
    out[..., 2] = np.sin(b / 2)
    out[..., 3] = np.cos(b / 2)
    return out


def pose_from_xyz_yaw(xyz: ArrayLike, beta: ArrayLike = 0.0) -> NDArray[np.float64]:
    """Position(s) ``(..., 3)`` and yaw(s) [rad] -> pose(s) ``(..., 7)``."""
    p = np.asarray(xyz, dtype=np.float64)
    q = yaw_quaternion(np.broadcast_to(np.asarray(beta, dtype=np.float64), p.shape[:-1]))
    return np.concatenate([p, q], axis=-1)


def yaw_of(poses: ArrayLike) -> NDArray[np.float64]:
    """Rotation angle about z [rad] of poses whose rotation is about z only."""
    arr = np.asarray(poses, dtype=np.float64)
    return 2.0 * np.arctan2(arr[..., 5], arr[..., 6])


def tilt_of(poses: ArrayLike) -> NDArray[np.float64]:
    """Angle [rad] between the platform's z axis and the base z axis (0 = rotation about z only)."""
    arr = np.asarray(poses, dtype=np.float64).reshape(-1, 7)
    q = arr[:, 3:] / np.linalg.norm(arr[:, 3:], axis=1, keepdims=True)
    # z axis of the platform in F_b: third column of R
    zz = 1 - 2 * (q[:, 0] ** 2 + q[:, 1] ** 2)
    return np.arccos(np.clip(zz, -1.0, 1.0))
