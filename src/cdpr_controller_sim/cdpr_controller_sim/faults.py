"""Faults of the simulated controller, and the trajectory validation done before motion.

Codes (strings, stable): ``SLACK_CABLE``, ``OVER_TENSION``, ``COLLISION``,
``TRACKING_ERROR``, ``MALFORMED_TRAJECTORY``, ``INTERNAL_ERROR``. A fault's
:attr:`Fault.label` is what ``ControllerStatus.active_faults`` carries, e.g.
``"SLACK_CABLE cable_3"``. Refusals that are not faults (a trajectory arriving while another
runs, a stale latched one) are the intake's business: ``BUSY``, ``STALE_TRAJECTORY``
(:mod:`.intake`, ``docs/controller.md``).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np
from numpy.typing import NDArray

from cdpr_model import RobotModel, as_pose_batch
from cdpr_model.errors import CdprError, PoseError

SLACK_CABLE = "SLACK_CABLE"
OVER_TENSION = "OVER_TENSION"
COLLISION = "COLLISION"
TRACKING_ERROR = "TRACKING_ERROR"
MALFORMED_TRAJECTORY = "MALFORMED_TRAJECTORY"
INTERNAL_ERROR = "INTERNAL_ERROR"
FAULT_CODES = (SLACK_CABLE, OVER_TENSION, COLLISION, TRACKING_ERROR, MALFORMED_TRAJECTORY, INTERNAL_ERROR)

#: Default of ``FaultLimits.max_trajectory_duration`` [s].
DEFAULT_MAX_DURATION = 600.0
#: Default of ``FaultLimits.limit_tolerance``: speeds/accelerations may exceed the robot's
#: limits by this fraction (the planner uses 95 % of them).
DEFAULT_LIMIT_TOLERANCE = 0.1


class TrajectoryError(CdprError):
    """A trajectory rejected before motion; ``reason`` is a short machine-friendly tag."""

    code = MALFORMED_TRAJECTORY

    def __init__(self, message: str, *, reason: str):
        super().__init__(message)
        self.reason = reason


@dataclass(frozen=True)
class Fault:
    """A detected fault: ``code``, simulated ``time`` [s], the cable (1-based name) if any."""

    code: str
    time: float
    subject: str = ""          # "cable_3", "cable_2/box_07", or a reason
    value: float = float("nan")    # the offending tension [N] / error [m]
    detail: str = ""

    @property
    def label(self) -> str:
        if self.code == MALFORMED_TRAJECTORY:
            return f"{self.code}: {self.subject}" if self.subject else self.code
        return f"{self.code} {self.subject}".strip()


@dataclass(frozen=True)
class CheckedTrajectory:
    """A validated trajectory as contiguous float arrays (times start at 0)."""

    times: NDArray[np.float64]          # (T,) [s], strictly increasing, times[0] = 0
    positions: NDArray[np.float64]      # (T, m) [m]
    velocities: NDArray[np.float64]     # (T, m) [m/s]
    accelerations: NDArray[np.float64]  # (T, m) [m/s²]
    poses: NDArray[np.float64]          # (T, 7)
    joint_names: tuple[str, ...]
    time_offset: float                  # the original times[0] [s]
    efforts: NDArray[np.float64] | None = None   # (T, m) planned tensions [N], or None

    @property
    def duration(self) -> float:
        return float(self.times[-1])


def _field(traj: Any, name: str) -> NDArray[np.float64]:
    if not hasattr(traj, name):
        raise TrajectoryError(f"trajectory has no '{name}'", reason=f"missing {name}")
    try:
        return np.asarray(getattr(traj, name), dtype=np.float64)
    except (TypeError, ValueError):
        raise TrajectoryError(f"trajectory '{name}' is not numeric", reason=f"non-numeric {name}") from None


def cable_length_range(robot: RobotModel) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Per-cable ``(lo, hi)`` [m] of the lengths the robot can have with the platform's
    reference point inside its frame box: ``hi`` = farthest box corner + ``|b_i|``, ``lo`` = 0
    (a cable may be arbitrarily short near its exit point)."""
    lo_box, hi_box = np.asarray(robot.frame_min), np.asarray(robot.frame_max)
    corners = np.array([[x, y, z] for x in (lo_box[0], hi_box[0]) for y in (lo_box[1], hi_box[1])
                        for z in (lo_box[2], hi_box[2])])
    far = np.max(np.linalg.norm(corners[None, :, :] - robot.exit_points[:, None, :], axis=2), axis=1)
    return np.zeros(robot.num_cables), far + np.linalg.norm(robot.anchor_points, axis=1)


def check_limits(robot: RobotModel, times: NDArray[np.float64], positions: NDArray[np.float64],
                 velocities: NDArray[np.float64], accelerations: NDArray[np.float64], *,
                 max_duration: float = DEFAULT_MAX_DURATION, tolerance: float = DEFAULT_LIMIT_TOLERANCE) -> None:
    """Refuse joint data outside the robot's limits (raise :class:`TrajectoryError`).

    Columns in the robot's cable order; ``velocities``/``accelerations`` may be empty.
    Checked, in this order: duration ``times[-1] − times[0]`` ≤ ``max_duration`` [s]
    (reason ``duration over the cap``); lengths positive (``non-positive length``) and in
    :func:`cable_length_range` (``length out of range``); ``|velocities|`` and the finite-difference rates of ``positions`` ≤
    ``cable_max_speed · (1 + tolerance)`` (``speed over the limit``); ``|accelerations|`` ≤
    ``cable_max_acceleration · (1 + tolerance)`` (``acceleration over the limit``).
    Inputs must already be finite and ``times`` strictly increasing.
    """
    _check_duration(times, max_duration)
    if np.any(positions <= 0):
        k, i = np.unravel_index(int(np.argmin(positions)), positions.shape)
        raise TrajectoryError(f"cable_{i + 1} length {positions[k, i]:.6g} m at point {k}: cable lengths must be "
                              "positive", reason="non-positive length")
    _, hi = cable_length_range(robot)
    over = positions > hi[None, :]
    if np.any(over):
        k, i = np.unravel_index(int(np.argmax(positions - hi[None, :])), positions.shape)
        raise TrajectoryError(f"cable_{i + 1} length {positions[k, i]:.6g} m at point {k} is beyond the "
                              f"{hi[i]:.3f} m the frame allows", reason="length out of range")
    factor = 1.0 + tolerance
    vmax = robot.cable_max_speed * factor
    rates = np.diff(positions, axis=0) / np.diff(times)[:, None]
    for label, arr in (("velocity", velocities), ("length rate between points", rates)):
        if arr.size:
            ratio = np.abs(arr) / vmax[None, :]
            if np.max(ratio) > 1.0:
                k, i = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
                raise TrajectoryError(
                    f"cable_{i + 1} {label} {arr[k, i]:.6g} m/s at point {k} exceeds max_speed "
                    f"{robot.cable_max_speed[i]:g} m/s (+{tolerance:.0%})", reason="speed over the limit")
    if accelerations.size:
        ratio = np.abs(accelerations) / (robot.cable_max_acceleration * factor)[None, :]
        if np.max(ratio) > 1.0:
            k, i = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
            raise TrajectoryError(
                f"cable_{i + 1} acceleration {accelerations[k, i]:.6g} m/s² at point {k} exceeds "
                f"max_acceleration {robot.cable_max_acceleration[i]:g} m/s² (+{tolerance:.0%})",
                reason="acceleration over the limit")


def validate_trajectory(robot: RobotModel, traj: Any, *, consistency_tolerance: float = 0.01,
                        start_lengths: Sequence[float] | np.ndarray | None = None, start_tolerance: float = 0.005,
                        max_duration: float = DEFAULT_MAX_DURATION,
                        limit_tolerance: float | None = DEFAULT_LIMIT_TOLERANCE) -> CheckedTrajectory:
    """Check a :class:`~.trajectory.TrajectoryLike` against ``robot``; raise :class:`TrajectoryError`.

    Rejected: wrong joint names or count, empty, non-monotonic or non-finite times, NaN/inf
    anywhere, shape mismatches, missing or malformed poses, cable lengths inconsistent with
    the poses by more than ``consistency_tolerance`` [m], and (when ``start_lengths`` is
    given) a first point farther than ``start_tolerance`` [m] from the current lengths.
    ``velocities``/``accelerations`` may be empty (then taken as derived / zero). The robot's
    limits are checked by :func:`check_limits` (``limit_tolerance=None`` skips the speed,
    acceleration and length checks, not the duration cap).
    """
    m = robot.num_cables
    names = getattr(traj, "joint_names", None)
    if names is None:
        raise TrajectoryError("trajectory has no joint_names", reason="missing joint_names")
    names = tuple(str(n) for n in names)
    if len(names) != m:
        raise TrajectoryError(f"trajectory has {len(names)} joints, the robot has {m} cables {robot.cable_names}",
                              reason=f"wrong joint count {len(names)} != {m}")
    if set(names) != set(robot.cable_names) or len(set(names)) != m:
        raise TrajectoryError(f"joint names {list(names)} do not match the robot's {robot.cable_names}",
                              reason="wrong joint names")
    times = _field(traj, "times").reshape(-1)
    positions = _field(traj, "positions")
    if times.size == 0:
        raise TrajectoryError("trajectory is empty", reason="empty")
    if times.size < 2:
        raise TrajectoryError("trajectory needs at least two points", reason="single point")
    if positions.shape != (times.size, m):
        raise TrajectoryError(f"positions must be ({times.size}, {m}), got {positions.shape}", reason="positions shape")
    velocities = _field(traj, "velocities")
    accelerations = _field(traj, "accelerations")
    for name, arr in (("velocities", velocities), ("accelerations", accelerations)):
        if arr.size and arr.shape != (times.size, m):
            raise TrajectoryError(f"{name} must be ({times.size}, {m}) or empty, got {arr.shape}", reason=f"{name} shape")
    for name, arr in (("times", times), ("positions", positions), ("velocities", velocities),
                      ("accelerations", accelerations)):
        if not np.all(np.isfinite(arr)):
            raise TrajectoryError(f"trajectory {name} contain NaN or inf", reason=f"NaN in {name}")
    if np.any(np.diff(times) <= 0):
        k = int(np.argmax(np.diff(times) <= 0))
        raise TrajectoryError(f"times must increase strictly: t[{k}]={times[k]} then t[{k + 1}]={times[k + 1]}",
                              reason="non-monotonic time")
    if np.any(positions <= 0):
        raise TrajectoryError("cable lengths must be positive", reason="non-positive length")
    poses_raw = _field(traj, "poses")
    if poses_raw.shape != (times.size, 7):
        raise TrajectoryError(f"poses must be ({times.size}, 7), got {poses_raw.shape}", reason="poses shape")
    try:
        poses = as_pose_batch(poses_raw)
    except PoseError as exc:
        raise TrajectoryError(f"trajectory poses: {exc}", reason="bad pose") from None
    # Names may come in any order (JointTrajectory allows it): reorder to cable_1..cable_m.
    order = [names.index(n) for n in robot.cable_names]
    positions = positions[:, order]
    velocities = velocities[:, order] if velocities.size else np.gradient(positions, times, axis=0)
    accelerations = accelerations[:, order] if accelerations.size else np.zeros_like(positions)
    if limit_tolerance is None:
        _check_duration(times, max_duration)
    else:
        check_limits(robot, times, positions, velocities, accelerations, max_duration=max_duration,
                     tolerance=limit_tolerance)
    try:
        expected = robot.cable_lengths(poses)
    except CdprError as exc:
        raise TrajectoryError(f"trajectory poses: {exc}", reason="bad pose") from None
    mismatch = np.abs(expected - positions)
    if mismatch.max() > consistency_tolerance:
        k, i = (int(v) for v in np.unravel_index(int(np.argmax(mismatch)), mismatch.shape))
        raise TrajectoryError(
            f"positions disagree with the cable lengths of the poses by {mismatch[k, i] * 1000:.1f} mm "
            f"(point {k}, cable_{i + 1}; tolerance {consistency_tolerance * 1000:.1f} mm)",
            reason="positions inconsistent with poses")
    if start_lengths is not None:
        off = np.abs(positions[0] - np.asarray(start_lengths, dtype=np.float64))
        if off.max() > start_tolerance:
            raise TrajectoryError(
                f"trajectory starts {off.max() * 1000:.1f} mm (cable_{int(np.argmax(off)) + 1}) away from the "
                f"current cable lengths (tolerance {start_tolerance * 1000:.1f} mm)", reason="does not start at current pose")
    efforts = getattr(traj, "efforts", None)
    if efforts is not None:
        efforts = _field(traj, "efforts")
        if efforts.size == 0:
            efforts = None
        elif efforts.shape != (times.size, m):
            raise TrajectoryError(f"efforts must be ({times.size}, {m}) or empty, got {efforts.shape}",
                                  reason="efforts shape")
        elif not np.all(np.isfinite(efforts)):
            raise TrajectoryError("trajectory efforts contain NaN or inf", reason="NaN in efforts")
        elif np.any(efforts < 0):
            raise TrajectoryError("planned tensions (efforts) must be >= 0: a cable cannot push",
                                  reason="negative effort")
        else:
            efforts = np.ascontiguousarray(efforts[:, order])
    t0 = float(times[0])
    return CheckedTrajectory(times=times - t0, positions=np.ascontiguousarray(positions),
                             velocities=np.ascontiguousarray(velocities),
                             accelerations=np.ascontiguousarray(accelerations), poses=poses,
                             joint_names=tuple(robot.cable_names), time_offset=t0, efforts=efforts)


def _check_duration(times: NDArray[np.float64], max_duration: float) -> None:
    duration = float(times[-1] - times[0])
    if not duration <= max_duration:
        raise TrajectoryError(f"trajectory lasts {duration:.6g} s, more than max_trajectory_duration = "
                              f"{max_duration:g} s", reason="duration over the cap")
