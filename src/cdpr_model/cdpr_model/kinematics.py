"""Forward kinematics: platform poses from cable lengths (Gauss–Newton).

In ``cdpr_model`` so that the model's path checks (:mod:`cdpr_model.path_validity`, a
``trajectory_msgs/JointTrajectory`` of cable lengths) and the controller (its planned-vs-executed
comparison) share one implementation; :mod:`cdpr_controller_sim.trajectory` re-exports it.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import CdprError
from .poses import as_pose_batch
from .robot import RobotModel
from .rotations import quaternion_multiply


def forward_kinematics(robot: RobotModel, lengths: ArrayLike, initial_pose: ArrayLike, *,
                       tolerance: float = 1e-9, max_iterations: int = 50) -> NDArray[np.float64]:
    """Poses ``(N, 7)`` whose cable lengths are ``lengths (N, m)`` [m] (Gauss–Newton).

    All N problems are solved at once from ``initial_pose``, each step a least-squares twist
    ``J δ = l − l(pose)`` with the raw Jacobian (``l̇ = u·v + (R b × u)·ω``), position
    updated additively and orientation by the rotation vector. Raises :class:`CdprError`
    (code ``FK_FAILED``) if some point does not converge to ``tolerance`` [m].
    """
    target = np.asarray(lengths, dtype=np.float64)
    if target.ndim != 2 or target.shape[1] != robot.num_cables or not np.all(np.isfinite(target)):
        raise CdprError(f"forward_kinematics: lengths must be finite (N, {robot.num_cables})", code="FK_FAILED")
    n = target.shape[0]
    poses = np.repeat(as_pose_batch(initial_pose), n, axis=0)
    res = np.inf
    for _ in range(max_iterations):
        w_raw = robot.wrench_matrix(poses, homogenized=False)            # (N, 6, m) = Jᵀ
        err = target - robot.cable_lengths(poses)
        res = np.max(np.abs(err))
        if res < tolerance:
            break
        jtj = w_raw @ w_raw.transpose(0, 2, 1)
        delta = np.linalg.solve(jtj, np.einsum("nij,nj->ni", w_raw, err)[..., None])[..., 0]
        step = np.linalg.norm(delta, axis=1, keepdims=True)
        delta *= np.minimum(1.0, 0.5 / np.maximum(step, 1e-300))    # trust region: ≤ 0.5 per step
        poses[:, :3] += delta[:, :3]
        rv = delta[:, 3:]
        ang = np.linalg.norm(rv, axis=1, keepdims=True)
        axis = rv / np.maximum(ang, 1e-300)
        dq = np.hstack([axis * np.sin(ang / 2), np.cos(ang / 2)])
        q = quaternion_multiply(dq, poses[:, 3:])
        poses[:, 3:] = q / np.linalg.norm(q, axis=1, keepdims=True)
    if not res < tolerance * 10:
        raise CdprError(f"forward_kinematics did not converge (max length residual {res:.3g} m)", code="FK_FAILED")
    return poses


def ordered_lengths(robot: RobotModel, joint_names: Sequence[str], positions: ArrayLike) -> NDArray[np.float64]:
    """Cable lengths ``(T, m)`` in the robot's cable order from a joint-space table whose
    columns are ``joint_names`` (each of ``cable_1..cable_m`` once, any order). Raises
    :class:`CdprError` (code ``BAD_TRAJECTORY``) naming what is wrong."""
    names = [str(n) for n in joint_names]
    if sorted(names) != sorted(robot.cable_names):
        raise CdprError(f"joint names {names} are not the robot's cables {robot.cable_names}", code="BAD_TRAJECTORY")
    try:
        pos = np.asarray(positions, dtype=np.float64)
    except (TypeError, ValueError):
        raise CdprError("cable lengths must be numbers", code="BAD_TRAJECTORY") from None
    if pos.ndim != 2 or pos.shape[1] != len(names):
        raise CdprError(f"cable lengths must have shape (T, {len(names)}), got {pos.shape}", code="BAD_TRAJECTORY")
    if pos.shape[0] == 0:
        raise CdprError("the trajectory has no points", code="BAD_TRAJECTORY")
    bad = ~np.isfinite(pos).all(axis=1)
    if bad.any():
        raise CdprError(f"point {int(np.argmax(bad))} has a NaN or inf cable length", code="BAD_TRAJECTORY")
    if np.any(pos <= 0):
        raise CdprError(f"point {int(np.argmax((pos <= 0).any(axis=1)))} has a cable length <= 0",
                        code="BAD_TRAJECTORY")
    return pos[:, [names.index(c) for c in robot.cable_names]]
