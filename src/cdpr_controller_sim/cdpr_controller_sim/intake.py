"""The controller's trajectory intake (ROS-free): one FIFO that the topic and the action both
feed, the ``JointTrajectory`` → arrays conversion with the documented refusal reasons, and a
look at a serialized ``JointTrajectory``'s point count, so that an oversized one is refused
before it is deserialized (docs/controller.md "Goals" and "Trajectory refusals").

Policy (one queue, never a silent drop): items are taken in arrival order by one worker; the
first one starts when nothing runs; one that is taken while a trajectory runs or a stop is
under way is refused ``BUSY`` (the running one goes on). Every refusal is counted and reported;
a full queue (:data:`INTAKE_LIMIT` items waiting) refuses the newcomer ``BUSY`` at once.
"""
from __future__ import annotations

import struct
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cdpr_model import RobotModel
from cdpr_model.errors import CdprError

from .faults import TrajectoryError, check_limits
from .trajectory import SimpleTrajectory, trajectory_from_lengths

#: Refusal code of a trajectory arriving while another one runs (or a stop is under way).
BUSY = "BUSY"
#: Refusal code of a latched trajectory published before the node started.
STALE_TRAJECTORY = "STALE_TRAJECTORY"
#: Items that may wait in the intake at once (the worker takes them within milliseconds).
INTAKE_LIMIT = 32


@dataclass
class IntakeItem:
    """One trajectory to execute: from ``source`` "topic" (``message`` a JointTrajectory or its
    serialized bytes) or "action" (``goal`` = the node's goal context)."""

    source: str
    message: Any
    stale: str = ""
    goal: Any = None
    received: float = field(default_factory=time.monotonic)


class Intake:
    """Thread-safe FIFO of :class:`IntakeItem` with a bound (:data:`INTAKE_LIMIT`)."""

    def __init__(self, limit: int = INTAKE_LIMIT) -> None:
        self.limit = int(limit)
        self._items: deque[IntakeItem] = deque()
        self._cv = threading.Condition()
        self._closed = False

    def put(self, item: IntakeItem) -> str:
        """Queue ``item``; returns "" or, when the queue is full or closed, the refusal text."""
        with self._cv:
            if self._closed:
                return f"{BUSY}: the controller is shutting down"
            if len(self._items) >= self.limit:
                return f"{BUSY}: {len(self._items)} trajectories are already waiting in the intake"
            self._items.append(item)
            self._cv.notify()
            return ""

    def get(self, timeout: float | None = None) -> IntakeItem | None:
        """The oldest item, waiting up to ``timeout`` [s]; None on timeout or once closed."""
        with self._cv:
            if not self._items and not self._closed:
                self._cv.wait(timeout)
            if self._closed or not self._items:
                return None
            return self._items.popleft()

    def close(self) -> list[IntakeItem]:
        """Refuse every later put; returns the items still waiting (the caller answers them)."""
        with self._cv:
            self._closed = True
            left = list(self._items)
            self._items.clear()
            self._cv.notify_all()
            return left

    def __len__(self) -> int:
        with self._cv:
            return len(self._items)


# ------------------------------------------------------------------------------------ CDR peek
def cdr_point_count(data: bytes | bytearray | memoryview) -> int | None:
    """Number of points of a serialized ``trajectory_msgs/JointTrajectory`` (plain CDR, either
    endianness), read from its header without deserializing it; None if ``data`` does not look
    like one (then the full deserialization decides)."""
    buf = memoryview(data)
    if len(buf) < 4 or buf[0] != 0 or buf[1] not in (0, 1):
        return None
    fmt = "<I" if buf[1] == 1 else ">I"
    body = buf[4:]
    size = len(body)
    off = 8                                   # header.stamp: int32 sec, uint32 nanosec

    def u32(at: int) -> tuple[int, int]:
        at = (at + 3) & ~3
        if at + 4 > size:
            raise ValueError
        return struct.unpack_from(fmt, body, at)[0], at + 4

    try:
        n, off = u32(off)                     # header.frame_id
        off += n
        count, off = u32(off)                 # joint_names
        if count > size // 4:
            return None
        for _ in range(count):
            n, off = u32(off)
            off += n
        points, _ = u32(off)
    except ValueError:
        return None
    return int(points)


# ------------------------------------------------------------------------------------ arrays
@dataclass(frozen=True)
class TrajectoryArrays:
    """A ``JointTrajectory``'s data, columns in the message's joint order."""

    names: list[str]
    times: NDArray[np.float64]          # (T,) time_from_start [s]
    positions: NDArray[np.float64]      # (T, m)
    velocities: NDArray[np.float64]     # (T, m) or (0, m)
    accelerations: NDArray[np.float64]  # (T, m) or (0, m)
    efforts: NDArray[np.float64]        # (T, m) or (0, m)


def _duration_seconds(d: Any) -> float:
    return float(getattr(d, "sec", 0)) + 1e-9 * float(getattr(d, "nanosec", 0))


def trajectory_arrays(joint_names: Sequence[Any], points: Sequence[Any], cable_names: Sequence[str], *,
                      max_points: int | None = None) -> TrajectoryArrays:
    """Arrays of a ``JointTrajectory`` (``joint_names``, ``points[].positions/velocities/
    accelerations/effort/time_from_start``), or :class:`~.faults.TrajectoryError` with, in
    this order, the reasons ``missing joint_names``, ``wrong joint count k != m``, ``wrong joint
    names`` (not the robot's cables, or one twice), ``empty``, ``single point``, ``too many
    points`` (over ``max_points``), ``ragged points`` (a point whose positions/velocities/
    accelerations/effort do not have one value per joint), ``missing positions``, ``negative
    time`` (a ``time_from_start`` below 0)."""
    names = [str(n) for n in joint_names]
    m = len(cable_names)
    if not names:
        raise TrajectoryError("the trajectory has no joint_names", reason="missing joint_names")
    if len(names) != m:
        raise TrajectoryError(f"the trajectory has {len(names)} joints, the robot has {m} cables {list(cable_names)}",
                              reason=f"wrong joint count {len(names)} != {m}")
    if sorted(names) != sorted(cable_names):
        raise TrajectoryError(f"joint names {names} are not the robot's cables {list(cable_names)} (each once)",
                              reason="wrong joint names")
    n = len(points)
    if n == 0:
        raise TrajectoryError("trajectory is empty", reason="empty")
    if n == 1:
        raise TrajectoryError("trajectory needs at least two points", reason="single point")
    if max_points is not None and n > max_points:
        raise TrajectoryError(f"{n} points, more than max_trajectory_points = {max_points}", reason="too many points")

    def block(attr: str) -> NDArray[np.float64]:
        rows = [getattr(p, attr) for p in points]
        lengths = {len(r) for r in rows}
        if lengths == {0}:
            return np.zeros((0, m))
        if lengths != {m}:
            k = next(i for i, r in enumerate(rows) if len(r) != m)
            raise TrajectoryError(f"point {k} has {len(rows[k])} {attr}, expected {m} (one per joint)"
                                  + ("" if attr != "positions" else "; every point needs positions"),
                                  reason="ragged points")
        return np.array(rows, dtype=np.float64)

    pos = block("positions")
    vel = block("velocities")
    acc = block("accelerations")
    eff = block("effort")
    if pos.shape[0] != n:
        raise TrajectoryError("trajectory points have no positions", reason="missing positions")
    times = np.array([_duration_seconds(p.time_from_start) for p in points], dtype=np.float64)
    if np.any(times < 0):
        k = int(np.argmax(times < 0))
        raise TrajectoryError(f"point {k} has time_from_start {times[k]:.9g} s: times must be >= 0",
                              reason="negative time")
    return TrajectoryArrays(names=names, times=times, positions=pos, velocities=vel, accelerations=acc, efforts=eff)


def build_trajectory(robot: RobotModel, arrays: TrajectoryArrays, initial_pose: ArrayLike, *,
                     max_duration: float, limit_tolerance: float) -> SimpleTrajectory:
    """The trajectory the simulation loads: the robot's limits checked on the joint data first
    (:func:`~.faults.check_limits`, when the data are finite and the times increase; the rest
    is :func:`~.faults.validate_trajectory`'s), then the poses by forward kinematics from
    ``initial_pose`` (``unreachable lengths`` when it does not converge)."""
    names = arrays.names
    order = [names.index(c) for c in robot.cable_names]
    times, pos, vel, acc = arrays.times, arrays.positions, arrays.velocities, arrays.accelerations
    finite = all(np.all(np.isfinite(a)) for a in (times, pos, vel, acc))
    if finite and np.all(np.diff(times) > 0) and np.isfinite(limit_tolerance):
        check_limits(robot, times, pos[:, order], vel[:, order] if vel.size else vel,
                     acc[:, order] if acc.size else acc, max_duration=max_duration, tolerance=limit_tolerance)
    try:
        return trajectory_from_lengths(robot, times, pos, vel, acc, names, initial_pose,
                                       efforts=arrays.efforts if arrays.efforts.size else None)
    except CdprError as exc:
        raise TrajectoryError(f"cannot recover poses from the cable lengths: {exc}",
                              reason="unreachable lengths") from None
