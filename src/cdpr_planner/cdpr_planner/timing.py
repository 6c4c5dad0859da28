"""Time parameterization of a platform path into a cable-length trajectory.

Along a path parameter s (pose-metric arc length [m]) the cable lengths are l(s), so

    l̇ = l'(s) ṡ,        l̈ = l''(s) ṡ² + l'(s) s̈.

With u = ṡ² the per-cable bounds |l̇_i| ≤ v_i and |l̈_i| ≤ a_i become, at each grid point,
u ≤ (v_i / |l_i'|)² and, for s̈, an interval [max_i lo_i(u), min_i hi_i(u)] whose end points are
linear in u; it is non-empty up to u_acc (pairwise intersection of those lines). A forward
pass (maximum acceleration from rest) and a backward pass (maximum deceleration to rest) give
the time-optimal-like rest-to-rest profile on the grid (the classic TOPP numerical-integration
scheme on a discretized path, with constant s̈ per grid interval). Limits are scaled by
``speed_scale``/``acceleration_scale`` (< 1) to absorb discretization error.

The trajectory is then sampled uniformly at ``rate`` Hz: s(t), ṡ(t), s̈(t) exactly per interval,
pose at s(t) by linear position interpolation and slerp between grid poses, cable lengths
from the inverse kinematics at those poses (so they match ``robot.cable_lengths`` exactly).
"""
from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from cdpr_model.trajectory import CableTrajectory

from .transition import pose_distance, slerp

#: |l'| below this is treated as this (keeps the bounds finite and the pairwise formula valid).
_MIN_DERIVATIVE = 1e-9


def _pose_at(grid: NDArray[np.float64], s_grid: NDArray[np.float64], s: NDArray[np.float64]) -> NDArray[np.float64]:
    k = np.clip(np.searchsorted(s_grid, s, side="right") - 1, 0, len(s_grid) - 2)
    ds = s_grid[k + 1] - s_grid[k]
    f = np.clip((s - s_grid[k]) / np.where(ds > 0, ds, 1.0), 0.0, 1.0)
    out = np.empty((s.shape[0], 7))
    out[:, :3] = grid[k, :3] + f[:, None] * (grid[k + 1, :3] - grid[k, :3])
    out[:, 3:] = slerp(grid[k, 3:], grid[k + 1, 3:], f)
    return out


def _acceleration_limited_u(dl: NDArray[np.float64], ddl: NDArray[np.float64],
                            amax: NDArray[np.float64]) -> NDArray[np.float64]:
    """Largest u = ṡ² at each grid point for which some s̈ satisfies every |l̈_i| ≤ a_i: (K,)."""
    # s̈ interval of cable i: [A_i + B u, C_i + B u] with slope B = -l''/l', half-width a/|l'|
    half = amax[None, :] / np.abs(dl)
    slope = -ddl / dl
    # pair (i, j): A_i + B_i u <= C_j + B_j u  <=>  (B_i - B_j) u <= half_i + half_j
    db = slope[:, :, None] - slope[:, None, :]
    rhs = half[:, :, None] + half[:, None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        bound = np.where(db > 0, rhs / db, np.inf)
    return bound.reshape(bound.shape[0], -1).min(axis=1)


def _sdd_bounds(dl: NDArray[np.float64], ddl: NDArray[np.float64], amax: NDArray[np.float64],
                u: float) -> tuple[float, float]:
    """[s̈_min, s̈_max] at one grid point (rows dl, ddl of shape (m,)) for a given u."""
    a = (-amax - ddl * u) / dl
    b = (amax - ddl * u) / dl
    return float(np.max(np.minimum(a, b))), float(np.min(np.maximum(a, b)))


def time_parameterize(robot: Any, poses: NDArray[np.float64], *, rate: float = 100.0,
                      speed_scale: float = 0.95, acceleration_scale: float = 0.95,
                      angle_weight: float = 0.25) -> CableTrajectory:
    """Rest-to-rest cable-length trajectory along the pose path ``poses (K, 7)`` (K ≥ 1).

    ``robot`` provides ``cable_lengths``, ``cable_max_speed``, ``cable_max_acceleration`` and
    ``cable_names``. The path should be sampled densely (≤ 1 cm): it is the timing grid.
    """
    poses = np.asarray(poses, dtype=np.float64)
    names = list(robot.cable_names)
    if poses.shape[0] >= 2:
        steps = pose_distance(poses[1:], poses[:-1], angle_weight)
        keep = np.concatenate([[True], steps > 1e-9])
        poses = poses[keep]
    if poses.shape[0] < 2:
        lengths = robot.cable_lengths(poses[:1])
        z = np.zeros_like(lengths)
        return CableTrajectory(np.zeros(1), lengths, z, z.copy(), poses[:1].copy(), names)

    s = np.concatenate([[0.0], np.cumsum(pose_distance(poses[1:], poses[:-1], angle_weight))])
    lengths = robot.cable_lengths(poses)                              # (K, m)
    dl = np.gradient(lengths, s, axis=0, edge_order=2)
    ddl = np.gradient(dl, s, axis=0, edge_order=2)
    dl = np.where(np.abs(dl) < _MIN_DERIVATIVE, np.where(dl < 0, -_MIN_DERIVATIVE, _MIN_DERIVATIVE), dl)
    vmax = np.asarray(robot.cable_max_speed, dtype=np.float64) * speed_scale
    amax = np.asarray(robot.cable_max_acceleration, dtype=np.float64) * acceleration_scale

    u_max = np.minimum(np.min((vmax[None, :] / np.abs(dl)) ** 2, axis=1),
                       _acceleration_limited_u(dl, ddl, amax))
    k_count = s.shape[0]
    ds = np.diff(s)
    u = np.empty(k_count)
    u[0] = 0.0
    for k in range(k_count - 1):                                     # forward: accelerate
        _, acc = _sdd_bounds(dl[k], ddl[k], amax, u[k])
        u[k + 1] = min(u_max[k + 1], max(0.0, u[k] + 2.0 * ds[k] * acc))
    u[-1] = 0.0
    for k in range(k_count - 2, -1, -1):                              # backward: decelerate
        dec, _ = _sdd_bounds(dl[k + 1], ddl[k + 1], amax, u[k + 1])
        u[k] = min(u[k], max(0.0, u[k + 1] - 2.0 * ds[k] * dec))
    sd = np.sqrt(np.maximum(u, 0.0))
    denom = sd[:-1] + sd[1:]
    if np.any(denom <= 0):
        # two consecutive rest points inside the path cannot happen with u_max > 0; guard anyway
        denom = np.maximum(denom, 1e-12)
    dt = 2.0 * ds / denom
    t_grid = np.concatenate([[0.0], np.cumsum(dt)])
    sdd = (u[1:] - u[:-1]) / (2.0 * ds)

    duration = float(t_grid[-1])
    n_samples = int(np.floor(duration * rate + 1e-9)) + 1
    times = np.arange(n_samples) / rate
    if duration - times[-1] > 1e-9:
        times = np.append(times, duration)
    k = np.clip(np.searchsorted(t_grid, times, side="right") - 1, 0, k_count - 2)
    tau = times - t_grid[k]
    s_dot = np.clip(sd[k] + sdd[k] * tau, 0.0, None)
    s_t = np.clip(s[k] + sd[k] * tau + 0.5 * sdd[k] * tau ** 2, s[k], s[k + 1])
    s_ddot = sdd[k]
    s_t[-1], s_dot[-1] = s[-1], 0.0
    traj_poses = _pose_at(poses, s, s_t)
    positions = robot.cable_lengths(traj_poses)
    f = np.clip((s_t - s[k]) / ds[k], 0.0, 1.0)[:, None]
    dl_t = dl[k] + f * (dl[k + 1] - dl[k])
    ddl_t = ddl[k] + f * (ddl[k + 1] - ddl[k])
    velocities = dl_t * s_dot[:, None]
    accelerations = ddl_t * (s_dot ** 2)[:, None] + dl_t * s_ddot[:, None]
    velocities[0] = 0.0
    velocities[-1] = 0.0
    return CableTrajectory(times, positions, velocities, accelerations, traj_poses, names)
