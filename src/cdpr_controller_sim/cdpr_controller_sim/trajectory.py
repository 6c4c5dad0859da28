"""Cable-length trajectories: the type the controller consumes, and test trajectories.

The shared :class:`cdpr_model.trajectory.CableTrajectory` (what the planner returns) is the
native type; any object with
``times (T,)`` [s], ``positions (T, m)`` [m], ``velocities (T, m)`` [m/s], ``accelerations
(T, m)`` [m/s²], ``poses (T, 7)`` and ``joint_names`` satisfies :class:`TrajectoryLike`.
:func:`pose_trajectory` builds one from a pose path (rest-to-rest quintic timing), used by
the tests and by the node when no planner is around.
"""
from __future__ import annotations

from typing import Protocol, Sequence, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cdpr_model import RobotModel, as_pose_batch, rotation_matrices
from cdpr_model.errors import CdprError
from cdpr_model.kinematics import forward_kinematics  # noqa: F401 (re-exported: the shared implementation)
from cdpr_model.trajectory import CableTrajectory


@runtime_checkable
class TrajectoryLike(Protocol):
    times: NDArray[np.float64]
    positions: NDArray[np.float64]
    velocities: NDArray[np.float64]
    accelerations: NDArray[np.float64]
    poses: NDArray[np.float64]
    joint_names: Sequence[str]


#: The controller's own name for the shared :class:`cdpr_model.trajectory.CableTrajectory`.
SimpleTrajectory = CableTrajectory


def quintic_profile(tau: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Rest-to-rest quintic ``s(τ) = 10τ³ − 15τ⁴ + 6τ⁵`` and its first two derivatives in τ."""
    s = tau ** 3 * (10 - 15 * tau + 6 * tau ** 2)
    ds = 30 * tau ** 2 * (1 - tau) ** 2
    dds = 60 * tau * (1 - tau) * (1 - 2 * tau)
    return s, ds, dds


def cable_kinematics(robot: RobotModel, poses: ArrayLike, lin_vel: ArrayLike, ang_vel: ArrayLike
                     ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Cable lengths ``(N, m)`` [m] and rates ``(N, m)`` [m/s] for poses and twists.

    ``lin_vel (N, 3)`` is the velocity of the platform's reference point and ``ang_vel (N, 3)``
    the angular velocity, both in F_b: ``l̇_i = u_i · (v + ω × R b_i)``.
    """
    p = as_pose_batch(poses)
    rot = rotation_matrices(p[:, 3:])
    rb = np.einsum("nij,mj->nmi", rot, robot.anchor_points)
    vec = p[:, None, :3] + rb - robot.exit_points[None]
    lengths = np.linalg.norm(vec, axis=2)
    u = vec / lengths[..., None]
    vb = np.asarray(lin_vel, dtype=np.float64)[:, None, :] + np.cross(np.asarray(ang_vel, dtype=np.float64)[:, None, :], rb)
    return lengths, np.einsum("nmi,nmi->nm", u, vb)


def pose_trajectory(robot: RobotModel, waypoints: ArrayLike, durations: ArrayLike | float, *,
                    rate: float = 100.0) -> SimpleTrajectory:
    """A cable-length trajectory through pose ``waypoints (K, 7)``, rest-to-rest per segment.

    Each segment moves on the straight line between consecutive waypoints (position and yaw
    about z; tilts are interpolated by normalized linear quaternion blending, fine for the
    small tilts allowed) with a quintic time law of the given duration [s]. Sampled at
    ``rate`` [Hz]; velocities exact from the twist, accelerations by differentiation.
    """
    wp = as_pose_batch(waypoints)
    if wp.shape[0] < 2:
        raise CdprError("pose_trajectory: need at least two waypoints", code="BAD_TRAJECTORY")
    n_seg = wp.shape[0] - 1
    dur = np.broadcast_to(np.asarray(durations, dtype=np.float64), (n_seg,))
    if not np.all(np.isfinite(dur)) or np.any(dur <= 0) or rate <= 0:
        raise CdprError("pose_trajectory: durations and rate must be positive", code="BAD_TRAJECTORY")
    times_l, poses_l, vel_l, omg_l = [], [], [], []
    t0 = 0.0
    for k in range(n_seg):
        n = max(2, int(round(dur[k] * rate)) + 1)
        tau = np.linspace(0.0, 1.0, n)
        if k > 0:
            tau = tau[1:]
        s, ds, _ = quintic_profile(tau)
        a, b = wp[k], wp[k + 1]
        qa, qb = a[3:], b[3:] if np.dot(a[3:], b[3:]) >= 0 else -b[3:]
        pos = a[:3] + s[:, None] * (b[:3] - a[:3])
        q = qa + s[:, None] * (qb - qa)
        q /= np.linalg.norm(q, axis=1, keepdims=True)
        vel = (ds / dur[k])[:, None] * (b[:3] - a[:3])
        # ω from the quaternion rate: ω = 2 Im(q̇ ⊗ q*)
        dq_ds = (qb - qa)[None, :] / np.linalg.norm(qa + s[:, None] * (qb - qa), axis=1, keepdims=True)
        dq_ds -= q * np.sum(q * dq_ds, axis=1, keepdims=True)
        qd = dq_ds * (ds / dur[k])[:, None]
        w = qd[:, 3:4] * -q[:, :3] + q[:, 3:4] * qd[:, :3] + np.cross(qd[:, :3], -q[:, :3])
        omg = 2.0 * w
        times_l.append(t0 + tau * dur[k])
        poses_l.append(np.hstack([pos, q]))
        vel_l.append(vel)
        omg_l.append(omg)
        t0 += dur[k]
    times = np.concatenate(times_l)
    poses = np.vstack(poses_l)
    lengths, rates = cable_kinematics(robot, poses, np.vstack(vel_l), np.vstack(omg_l))
    acc = np.gradient(rates, times, axis=0)
    acc[0] = 0.0
    acc[-1] = 0.0
    return SimpleTrajectory(times=times, positions=lengths, velocities=rates, accelerations=acc,
                            poses=poses, joint_names=list(robot.cable_names))


def trajectory_from_lengths(robot: RobotModel, times: ArrayLike, positions: ArrayLike, velocities: ArrayLike,
                            accelerations: ArrayLike, joint_names: Sequence[str], initial_pose: ArrayLike,
                            efforts: ArrayLike | None = None) -> SimpleTrajectory:
    """A :class:`SimpleTrajectory` from joint-space data only (e.g. a ``JointTrajectory``
    message), with the poses recovered by :func:`forward_kinematics`; ``efforts`` = the planned
    tensions [N] when the message carries them. Joint order is kept;
    values are not validated here (see :func:`~.faults.validate_trajectory`)."""
    names = list(joint_names)
    pos = np.asarray(positions, dtype=np.float64)
    order = [names.index(c) for c in robot.cable_names] if sorted(names) == sorted(robot.cable_names) else None
    if order is None or pos.ndim != 2 or pos.shape[0] == 0 or not np.all(np.isfinite(pos)):
        poses = np.zeros((pos.shape[0] if pos.ndim == 2 else 0, 7))     # the validator will reject it
    else:
        poses = forward_kinematics(robot, pos[:, order], initial_pose)
    return SimpleTrajectory(times=np.asarray(times, dtype=np.float64), positions=pos,
                            velocities=np.asarray(velocities, dtype=np.float64),
                            accelerations=np.asarray(accelerations, dtype=np.float64), poses=poses,
                            joint_names=names,
                            efforts=None if efforts is None else np.asarray(efforts, dtype=np.float64))
