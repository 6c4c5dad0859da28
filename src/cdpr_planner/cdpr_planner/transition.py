"""Transition law between poses (paper §IV-C, eqs. 12–13) and the pose metric.

Poses are ``(7,)`` / ``(N, 7)`` arrays ``x y z qx qy qz qw`` (metres, unit quaternion).
Position is interpolated linearly (eq. 12), orientation by slerp (eq. 13) along the shorter
arc (the sign of Q₂ is flipped when Q₁·Q₂ < 0, since Q and −Q are the same rotation): the one
motion model :func:`cdpr_model.rotations.pose_motion`, which the planner uses everywhere (the
transition, edge samples, post-processing) and the compiled kernels as its scalar twin.
"""
from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cdpr_model.rotations import pose_motion, slerp  # noqa: F401 (eq. 13; re-exported)


def transition(pose_from: ArrayLike, pose_to: ArrayLike, lam: float) -> NDArray[np.float64]:
    """X_new = Transition(X_nearest, X_rand) with ratio ``lam`` (eqs. 12–13): ``(7,)``."""
    return pose_motion(pose_from, pose_to, lam)


def interpolate(pose_from: ArrayLike, pose_to: ArrayLike, fractions: ArrayLike) -> NDArray[np.float64]:
    """Poses along the motion at ``fractions`` in [0, 1]: ``(K, 7)`` (:func:`pose_motion`)."""
    return pose_motion(pose_from, pose_to, np.atleast_1d(np.asarray(fractions, dtype=np.float64)))


def rotation_angle(q1: ArrayLike, q2: ArrayLike) -> NDArray[np.float64]:
    """Angle [rad] in [0, π] of the rotation taking ``q1`` to ``q2`` (broadcasting)."""
    a = np.asarray(q1, dtype=np.float64)
    b = np.asarray(q2, dtype=np.float64)
    d = np.abs(np.sum(a * b, axis=-1))
    out: NDArray[np.float64] = 2.0 * np.arccos(np.clip(d, 0.0, 1.0))
    return out


def pose_distance(poses: ArrayLike, pose: ArrayLike, angle_weight: float) -> NDArray[np.float64]:
    """Pose metric d = ‖Δp‖ + w·Δθ [m] between each row of ``poses`` and ``pose``.

    ``w`` [m/rad] converts rotation into an equivalent platform-centre travel; with w ≈ the
    characteristic length r a rotation by θ counts like the anchors moving by about rθ.
    """
    p = np.asarray(poses, dtype=np.float64)
    q = np.asarray(pose, dtype=np.float64)
    dp = np.linalg.norm(p[..., :3] - q[..., :3], axis=-1)
    out: NDArray[np.float64] = dp + angle_weight * rotation_angle(p[..., 3:], q[..., 3:])
    return out


def edge_fractions(pose_from: ArrayLike, pose_to: ArrayLike, resolution: float,
                   angle_weight: float) -> tuple[NDArray[np.float64], float]:
    """Fractions in [0, 1] (both ends included) spaced ≤ ``resolution`` in the pose metric.

    Returns ``(fractions (K,), length)`` with ``length`` the edge's pose-metric length [m].
    """
    length = float(pose_distance(np.asarray(pose_from)[None], pose_to, angle_weight)[0])
    n = max(1, int(np.ceil(length / resolution - 1e-12)))
    return np.linspace(0.0, 1.0, n + 1), length
