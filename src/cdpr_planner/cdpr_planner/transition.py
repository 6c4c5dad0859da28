"""Transition law between poses (paper §IV-C, eqs. 12–13) and the pose metric.

Poses are ``(7,)`` / ``(N, 7)`` arrays ``x y z qx qy qz qw`` (metres, unit quaternion).
Position is interpolated linearly (eq. 12), orientation by slerp (eq. 13) along the shorter
arc (the sign of Q₂ is flipped when Q₁·Q₂ < 0, since Q and −Q are the same rotation).
"""
from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

#: Below this angle Ω [rad] slerp is replaced by normalized lerp (sin Ω → 0).
_SLERP_EPS = 1e-9


def slerp(q1: ArrayLike, q2: ArrayLike, lam: ArrayLike) -> NDArray[np.float64]:
    """Spherical linear interpolation (eq. 13) of unit quaternions ``(qx, qy, qz, qw)``.

    ``q1``, ``q2``: ``(4,)`` or ``(N, 4)`` (broadcast together); ``lam``: scalar or ``(K,)``.
    Scalar ``lam`` returns the shape of the broadcast quaternions; ``(K,)`` with ``(4,)``
    quaternions returns ``(K, 4)``, with ``(N, 4)`` (N == K) interpolates row-wise.
    """
    a = np.asarray(q1, dtype=np.float64)
    b = np.asarray(q2, dtype=np.float64)
    t = np.asarray(lam, dtype=np.float64)
    if a.ndim == 1 and b.ndim == 1 and t.ndim <= 1:
        return _slerp_pair(a, b, t)
    a, b = np.broadcast_arrays(a, b)
    if t.ndim == 1 and a.ndim == 1:
        a = np.broadcast_to(a, (t.shape[0], 4))
        b = np.broadcast_to(b, (t.shape[0], 4))
    dot = np.sum(a * b, axis=-1)
    sign = np.where(dot < 0.0, -1.0, 1.0)
    b = b * sign[..., None]
    dot = np.clip(dot * sign, -1.0, 1.0)
    omega = np.arccos(dot)
    so = np.sin(omega)
    small = so < _SLERP_EPS
    safe = np.where(small, 1.0, so)
    w1 = np.where(small, 1.0 - t, np.sin((1.0 - t) * omega) / safe)
    w2 = np.where(small, t, np.sin(t * omega) / safe)
    out = w1[..., None] * a + w2[..., None] * b
    return out / np.linalg.norm(out, axis=-1, keepdims=True)


def _slerp_pair(a: NDArray[np.float64], b: NDArray[np.float64], t: NDArray[np.float64]) -> NDArray[np.float64]:
    """Fast path of :func:`slerp` for one pair of quaternions (the planner's hot case)."""
    dot = float(a @ b)
    if dot < 0.0:
        b, dot = -b, -dot
    omega = math.acos(min(dot, 1.0))
    so = math.sin(omega)
    if so < _SLERP_EPS:
        w1, w2 = 1.0 - t, t
    else:
        w1, w2 = np.sin((1.0 - t) * omega) / so, np.sin(t * omega) / so
    out = np.multiply.outer(w1, a) + np.multiply.outer(w2, b)
    return out / np.linalg.norm(out, axis=-1, keepdims=True)


def transition(pose_from: ArrayLike, pose_to: ArrayLike, lam: float) -> NDArray[np.float64]:
    """X_new = Transition(X_nearest, X_rand) with ratio ``lam`` (eqs. 12–13): ``(7,)``."""
    a = np.asarray(pose_from, dtype=np.float64)
    b = np.asarray(pose_to, dtype=np.float64)
    out = np.empty(7)
    out[:3] = a[:3] + lam * (b[:3] - a[:3])
    out[3:] = slerp(a[3:], b[3:], lam)
    return out


def interpolate(pose_from: ArrayLike, pose_to: ArrayLike, fractions: ArrayLike) -> NDArray[np.float64]:
    """Poses along the transition path at ``fractions`` in [0, 1]: ``(K, 7)``."""
    a = np.asarray(pose_from, dtype=np.float64)
    b = np.asarray(pose_to, dtype=np.float64)
    t = np.atleast_1d(np.asarray(fractions, dtype=np.float64))
    out = np.empty((t.shape[0], 7))
    out[:, :3] = a[:3] + t[:, None] * (b[:3] - a[:3])
    out[:, 3:] = slerp(a[3:], b[3:], t)
    return out


def interpolate_rows(starts: ArrayLike, ends: ArrayLike, fractions: ArrayLike) -> NDArray[np.float64]:
    """Row-wise :func:`interpolate`: pose ``k`` on the motion ``starts[k] -> ends[k]`` at
    ``fractions[k]``; all three have R rows. ``(R, 7)``. Used to sample many edges in one go."""
    a = np.asarray(starts, dtype=np.float64)
    b = np.asarray(ends, dtype=np.float64)
    t = np.asarray(fractions, dtype=np.float64)
    out = np.empty((t.shape[0], 7))
    if t.shape[0] == 0:
        return out
    out[:, :3] = a[:, :3] + t[:, None] * (b[:, :3] - a[:, :3])
    out[:, 3:] = slerp(a[:, 3:], b[:, 3:], t)
    return out


def rotation_angle(q1: ArrayLike, q2: ArrayLike) -> NDArray[np.float64]:
    """Angle [rad] in [0, π] of the rotation taking ``q1`` to ``q2`` (broadcasting)."""
    a = np.asarray(q1, dtype=np.float64)
    b = np.asarray(q2, dtype=np.float64)
    d = np.abs(np.sum(a * b, axis=-1))
    return 2.0 * np.arccos(np.clip(d, 0.0, 1.0))


def pose_distance(poses: ArrayLike, pose: ArrayLike, angle_weight: float) -> NDArray[np.float64]:
    """Pose metric d = ‖Δp‖ + w·Δθ [m] between each row of ``poses`` and ``pose``.

    ``w`` [m/rad] converts rotation into an equivalent platform-centre travel; with w ≈ the
    characteristic length r a rotation by θ counts like the anchors moving by about rθ.
    """
    p = np.asarray(poses, dtype=np.float64)
    q = np.asarray(pose, dtype=np.float64)
    dp = np.linalg.norm(p[..., :3] - q[..., :3], axis=-1)
    return dp + angle_weight * rotation_angle(p[..., 3:], q[..., 3:])


def edge_fractions(pose_from: ArrayLike, pose_to: ArrayLike, resolution: float,
                   angle_weight: float) -> tuple[NDArray[np.float64], float]:
    """Fractions in [0, 1] (both ends included) spaced ≤ ``resolution`` in the pose metric.

    Returns ``(fractions (K,), length)`` with ``length`` the edge's pose-metric length [m].
    """
    length = float(pose_distance(np.asarray(pose_from)[None], pose_to, angle_weight)[0])
    n = max(1, int(np.ceil(length / resolution - 1e-12)))
    return np.linspace(0.0, 1.0, n + 1), length
