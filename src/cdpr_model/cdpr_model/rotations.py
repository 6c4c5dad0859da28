"""The one home of rotation code: quaternions (ROS order qx, qy, qz, qw), rotation matrices,
slerp and the lerp + slerp pose motion (:func:`pose_motion`, with its scalar twin for compiled
kernels, :func:`pose_motion_into`).

Every other module imports these; none writes its own quaternion -> matrix or slerp.
"""
from __future__ import annotations

import math
from typing import Any, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]

#: Below this angle Ω [rad] slerp is replaced by normalized lerp (sin Ω → 0).
_SLERP_EPS = 1e-9


def _matrix_entries(x: Any, y: Any, z: Any, w: Any) -> tuple[Any, ...]:
    """The 9 entries (row-major) of the rotation matrix of the unit quaternion (x, y, z, w):
    floats or arrays (the one quaternion -> matrix formula of the tree)."""
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz = x * y, x * z, y * z
    wx, wy, wz = w * x, w * y, w * z
    return (1 - 2 * (yy + zz), 2 * (xy - wz), 2 * (xz + wy),
            2 * (xy + wz), 1 - 2 * (xx + zz), 2 * (yz - wx),
            2 * (xz - wy), 2 * (yz + wx), 1 - 2 * (xx + yy))


def matrix_entries(x: float, y: float, z: float, w: float) -> tuple[float, ...]:
    """The 9 row-major rotation-matrix entries of the unit quaternion (x, y, z, w), scalar math
    (for hot loops that keep the entries in locals, e.g. the simulator's RK4 stage)."""
    return cast("tuple[float, ...]", _matrix_entries(x, y, z, w))


def rotation_matrices(quaternions: NDArray[np.float64]) -> NDArray[np.float64]:
    """``(N, 4)`` unit quaternions (qx, qy, qz, qw) -> ``(N, 3, 3)`` rotation matrices."""
    q = np.asarray(quaternions, dtype=np.float64).reshape(-1, 4)
    rot = np.empty((q.shape[0], 9))
    for j, entry in enumerate(_matrix_entries(q[:, 0], q[:, 1], q[:, 2], q[:, 3])):
        rot[:, j] = entry
    return rot.reshape(-1, 3, 3)


def rotation_matrix(quaternion: ArrayLike) -> NDArray[np.float64]:
    """One unit quaternion ``(4,)`` -> ``(3, 3)`` (scalar math: no batch overhead, for the
    single-query paths of the collision checker)."""
    x, y, z, w = np.asarray(quaternion, dtype=np.float64).tolist()
    return np.array(_matrix_entries(x, y, z, w)).reshape(3, 3)


def rotation_z_to(u: NDArray[np.float64]) -> NDArray[np.float64]:
    """A rotation matrix ``(3, 3)`` whose third column is the unit vector ``u (3,)`` (or ``-u``:
    for symmetric bodies along z, e.g. the collision checker's capsules)."""
    if u[2] < 0:
        u = -u
    x, y, z = u
    k = 1.0 / (1.0 + z)
    return np.array([
        [1.0 - k * x * x, -k * x * y, x],
        [-k * x * y, 1.0 - k * y * y, y],
        [-x, -y, z],
    ])


def yaw_quaternion(beta: ArrayLike) -> NDArray[np.float64]:
    """Rotation by ``beta`` [rad] about z -> ``(..., 4)`` quaternion (qx, qy, qz, qw)."""
    b = np.asarray(beta, dtype=np.float64)
    out = np.zeros(b.shape + (4,))
    out[..., 2] = np.sin(b / 2)
    out[..., 3] = np.cos(b / 2)
    return out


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
    return cast(Array, np.arccos(np.clip(zz, -1.0, 1.0)))


def _hamilton(x1: Any, y1: Any, z1: Any, w1: Any, x2: Any, y2: Any, z2: Any, w2: Any) -> tuple[Any, Any, Any, Any]:
    """Components of the Hamilton product (x1, y1, z1, w1) (x2, y2, z2, w2): floats or arrays."""
    return (w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2)


def quaternion_multiply(q1: ArrayLike, q2: ArrayLike) -> Array:
    """Hamilton product of quaternions (qx, qy, qz, qw), broadcast over ``(..., 4)``."""
    a = np.asarray(q1, dtype=np.float64)
    b = np.asarray(q2, dtype=np.float64)
    return np.stack(_hamilton(*np.moveaxis(a, -1, 0), *np.moveaxis(b, -1, 0)), axis=-1)


def relative_rotation(qa: ArrayLike, qb: ArrayLike) -> tuple[Array, Array]:
    """Angle [rad] and unit world axis of the shortest rotation taking ``qa`` to ``qb``.

    ``qb = exp(angle · axis) qa`` with the axis in the base frame; the axis is +z when the
    angle is (numerically) zero. Shapes ``(..., 4) -> (...), (..., 3)``.
    """
    a = np.asarray(qa, dtype=np.float64)
    b = np.asarray(qb, dtype=np.float64)
    conj = a * np.array([-1.0, -1.0, -1.0, 1.0])
    rel = quaternion_multiply(b, conj)                     # world-frame delta: b = rel * a
    rel = np.where(rel[..., 3:4] < 0.0, -rel, rel)         # shortest arc
    s = np.linalg.norm(rel[..., :3], axis=-1)
    angle = 2.0 * np.arctan2(s, np.clip(rel[..., 3], -1.0, 1.0))
    axis = np.where(s[..., None] > 1e-12, rel[..., :3] / np.maximum(s, 1e-300)[..., None],
                    np.array([0.0, 0.0, 1.0]))
    return angle, axis


def relative_rotation_one(qa: ArrayLike, qb: ArrayLike) -> tuple[float, Array]:
    """:func:`relative_rotation` of one pair of quaternions ``(4,)`` (scalar math, for the
    single-query paths): ``(angle, axis (3,))``."""
    x1, y1, z1, w1 = np.asarray(qb, dtype=np.float64).tolist()
    x2, y2, z2, w2 = np.asarray(qa, dtype=np.float64).tolist()
    rx, ry, rz, rw = _hamilton(x1, y1, z1, w1, -x2, -y2, -z2, w2)
    if rw < 0.0:
        rx, ry, rz, rw = -rx, -ry, -rz, -rw
    s = math.sqrt(rx * rx + ry * ry + rz * rz)
    angle = 2.0 * math.atan2(s, min(max(rw, -1.0), 1.0))
    if s > 1e-12:
        return angle, np.array([rx / s, ry / s, rz / s])
    return angle, np.array([0.0, 0.0, 1.0])


def rotate_quaternions(q: ArrayLike, axis: ArrayLike, angle: ArrayLike) -> Array:
    """``q`` turned by ``angle`` [rad] about the world ``axis`` (unit): ``exp(angle·axis) q``.

    Broadcasts ``q (..., 4)``, ``axis (..., 3)``, ``angle (...)``. With ``angle = f·θ`` this is
    the slerp from ``q`` at the fraction ``f`` of a rotation by θ about ``axis``.
    """
    half = 0.5 * np.asarray(angle, dtype=np.float64)
    dq = np.concatenate([np.sin(half)[..., None] * axis, np.cos(half)[..., None]], axis=-1)
    return quaternion_multiply(dq, q)


def rotate_vectors(v: ArrayLike, axis: ArrayLike, angles: ArrayLike) -> Array:
    """Vectors ``v (..., n, 3)`` turned by each of ``angles (..., T)`` [rad] about the world
    unit ``axis (..., 3)`` (Rodrigues): ``(..., T, n, 3)``, the vector form of
    :func:`rotate_quaternions`. (For a rotation matrix R, ``rotate_vectors(R.T, ...)`` gives
    the transposed turned matrices.)"""
    v = np.asarray(v, dtype=np.float64)
    Kt = (np.asarray(axis, dtype=np.float64) @ _SKEW_T).reshape(v.shape[:-2] + (3, 3))   # x @ Kt = axis × x
    u1 = (v @ Kt)[..., None, :, :]
    u2 = u1 @ Kt[..., None, :, :]
    phi = np.asarray(angles, dtype=np.float64)[..., None, None]
    return cast(Array, v[..., None, :, :] + np.sin(phi) * u1 + (1.0 - np.cos(phi)) * u2)


#: ``(w @ _SKEW_T).reshape(3, 3)`` is the transposed cross-product matrix of ``w``: ``x @ it = w × x``.
_SKEW_T = np.array([[0, 0, 0, 0, 0, 1, 0, -1, 0],
                    [0, 0, -1, 0, 0, 0, 1, 0, 0],
                    [0, 1, 0, -1, 0, 0, 0, 0, 0]], dtype=np.float64)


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
    return cast(Array, out / np.linalg.norm(out, axis=-1, keepdims=True))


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
    return cast(Array, out / np.linalg.norm(out, axis=-1, keepdims=True))


def pose_motion(pose_a: ArrayLike, pose_b: ArrayLike, t: ArrayLike) -> Array:
    """THE motion model: poses at fractions ``t`` of the motion ``a -> b``.

    Position: linear interpolation; orientation: :func:`slerp` along the shortest arc (constant
    angular velocity about a fixed base-frame axis). This is the motion
    :meth:`cdpr_model.Scene.motion_valid` certifies, the transition law of the planner (eqs.
    12-13), its edge samples and its post-processing polylines; the compiled planner kernels
    use its scalar twin :func:`pose_motion_into` (``tests/unit/planner/test_backend.py`` pins
    the two together to 1e-12).

    Shapes broadcast like :func:`slerp`: ``a``, ``b`` ``(..., 7)``, ``t`` scalar or an array
    that broadcasts against their leading axes. ``(7,), (7,), scalar -> (7,)`` (one pose);
    ``(7,), (7,), (K,) -> (K, 7)`` (samples of one motion); ``(R, 7), (R, 7), (R,) -> (R, 7)``
    (row-wise: one fraction on each of R motions); ``(N, 1, 7), (N, 1, 7), (T,) -> (N, T, 7)``.
    """
    a = np.asarray(pose_a, dtype=np.float64)
    b = np.asarray(pose_b, dtype=np.float64)
    tt = np.asarray(t, dtype=np.float64)
    quat = slerp(a[..., 3:], b[..., 3:], tt)
    pos = a[..., :3] + tt[..., None] * (b[..., :3] - a[..., :3])
    return np.concatenate([pos, quat], axis=-1)


def interpolate_poses(pose_a: ArrayLike, pose_b: ArrayLike, ts: ArrayLike) -> Array:
    """Poses along the motion ``a -> b`` at fractions ``ts`` in [0, 1]: ``(..., T, 7)``.

    :func:`pose_motion` (the one motion model) for every fraction of every motion:
    ``pose_a``/``pose_b`` are ``(..., 7)``, ``ts`` ``(T,)``. Planners should move with the same
    interpolation, since it is what :meth:`cdpr_model.Scene.motion_valid` certifies.
    """
    a = np.asarray(pose_a, dtype=np.float64)
    b = np.asarray(pose_b, dtype=np.float64)
    t = np.asarray(ts, dtype=np.float64).reshape(-1)
    if a.ndim == 1 and b.ndim == 1:
        return pose_motion(a, b, t)
    return pose_motion(a[..., None, :], b[..., None, :], t)


# ---------------------------------------------------------------------------------- scalar twins
# Plain-math versions of slerp and of the motion model for one pose, written so that numba can
# compile them (``cdpr_planner.kernels`` does; without numba they are ordinary Python). They are
# the twins of :func:`slerp` / :func:`pose_motion` above: the same formulas, the same threshold.

def slerp_into(a: NDArray[np.float64], b: NDArray[np.float64], t: float, out: NDArray[np.float64],
               o: int) -> None:
    """``out[o:o+4]`` = slerp(a, b, t) of unit quaternions ``a``, ``b`` (:func:`slerp`'s math)."""
    dot = a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3]
    sign = 1.0
    if dot < 0.0:
        sign = -1.0
        dot = -dot
    if dot > 1.0:
        dot = 1.0
    omega = math.acos(dot)
    so = math.sin(omega)
    if so < _SLERP_EPS:
        w1 = 1.0 - t
        w2 = t
    else:
        w1 = math.sin((1.0 - t) * omega) / so
        w2 = math.sin(t * omega) / so
    w2 *= sign
    x0 = w1 * a[0] + w2 * b[0]
    x1 = w1 * a[1] + w2 * b[1]
    x2 = w1 * a[2] + w2 * b[2]
    x3 = w1 * a[3] + w2 * b[3]
    nrm = math.sqrt(x0 * x0 + x1 * x1 + x2 * x2 + x3 * x3)
    out[o] = x0 / nrm
    out[o + 1] = x1 / nrm
    out[o + 2] = x2 / nrm
    out[o + 3] = x3 / nrm


def pose_motion_into(a: NDArray[np.float64], b: NDArray[np.float64], t: float, out: NDArray[np.float64]) -> None:
    """``out[:7]`` = :func:`pose_motion` ``(a, b, t)`` for one pose pair and one fraction."""
    for k in range(3):
        out[k] = a[k] + t * (b[k] - a[k])
    slerp_into(a[3:], b[3:], t, out, 3)
