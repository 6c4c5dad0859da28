"""What every part of a review shares: the records of a loaded bag (:class:`Recorded`,
:class:`BagContents`) and the small helpers on its messages — header stamps, poses, plan events,
the last trajectory's arrays and time span, statistics that skip non-finite values, and the
default robot's bounds (with fallbacks: a review must work with only the bag).

Read a review top-down: :mod:`.load` fills a :class:`BagContents`, :mod:`.series` and
:mod:`.summary` compute from it with these helpers, :mod:`.text` and :mod:`.plots` present.
"""
from __future__ import annotations

import json
import math
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from ..bagread import FileCheck

# ---------------------------------------------------------------------------- records


@dataclass
class Recorded:
    """One decoded message: log time [ns] and the decoded object."""

    t_ns: int
    msg: Any


@dataclass
class BagContents:
    """Everything read from a bag, grouped by topic, and what reading it found (``checks``: one
    :class:`~cdpr_bringup.bagread.FileCheck` per MCAP file)."""

    path: Path
    finalized: bool
    types: dict[str, str] = field(default_factory=dict)
    messages: dict[str, list[Recorded]] = field(default_factory=lambda: defaultdict(list))
    undecodable: dict[str, str] = field(default_factory=dict)
    checks: list[FileCheck] = field(default_factory=list)

    def get(self, topic: str) -> list[Recorded]:
        return self.messages.get(topic, [])

    @property
    def intact(self) -> bool:
        """Every file read whole: nothing damaged, no message missing (bagread)."""
        return all(c.intact for c in self.checks)


# ---------------------------------------------------------------------------- message helpers


def stamp_s(header: Any) -> float:
    """A std_msgs/Header's stamp [s]."""
    return float(header.stamp.sec) + 1e-9 * float(header.stamp.nanosec)


def finite(x: float | None) -> float | None:
    """``float(x)``, None for None, NaN or inf."""
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def finite_stats(values: Iterable[float]) -> dict[str, float | None]:
    """mean, min, max of the finite values (all None when there are none)."""
    a = np.asarray(list(values), dtype=float)
    a = a[np.isfinite(a)]
    if a.size == 0:
        return {"mean": None, "min": None, "max": None}
    return {"mean": float(a.mean()), "min": float(a.min()), "max": float(a.max())}


def pose_xyz(pose: Any) -> list[float]:
    """[x, y, z] of a geometry_msgs/Pose."""
    return [float(pose.position.x), float(pose.position.y), float(pose.position.z)]


def pose_row(pose: Any) -> list[float]:
    """[x, y, z, qx, qy, qz, qw] of a geometry_msgs/Pose."""
    p, q = pose.position, pose.orientation
    return [float(p.x), float(p.y), float(p.z), float(q.x), float(q.y), float(q.z), float(q.w)]


def path_length(xyz: np.ndarray) -> float:
    """Length [m] of the polyline through (N, 3) points."""
    if len(xyz) < 2:
        return 0.0
    return float(np.linalg.norm(np.diff(xyz, axis=0), axis=1).sum())


def arc_length(xyz: np.ndarray) -> np.ndarray:
    """(N,) cumulative polyline length [m] of (N, 3) points, 0 at the first."""
    if len(xyz) == 0:
        return np.zeros(0)
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(xyz, axis=0), axis=1))])


def plan_events(contents: BagContents) -> list[dict[str, Any]]:
    """The JSON documents of ``/cdpr/plan_events`` (malformed ones skipped)."""
    events = []
    for rec in contents.get("/cdpr/plan_events"):
        try:
            doc = json.loads(rec.msg.data)
        except (ValueError, AttributeError):
            continue
        if isinstance(doc, dict):
            events.append(doc)
    return events


def find_key(doc: Any, key: str) -> Any:
    """First value of ``key`` anywhere in a nested JSON document (planner events are free-form)."""
    if isinstance(doc, dict):
        if key in doc:
            return doc[key]
        for v in doc.values():
            found = find_key(v, key)
            if found is not None:
                return found
    elif isinstance(doc, list):
        for v in doc:
            found = find_key(v, key)
            if found is not None:
                return found
    return None


# ---------------------------------------------------------------------------- the trajectory's time base


def trajectory_arrays(traj: Any) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """(times (T,) [s], positions (T, m) [m], joint names) of a JointTrajectory message."""
    names = list(traj.joint_names)
    times = np.array([float(p.time_from_start.sec) + 1e-9 * float(p.time_from_start.nanosec)
                      for p in traj.points], dtype=float)
    pos = np.array([list(p.positions) for p in traj.points], dtype=float).reshape(len(traj.points), len(names))
    return times, pos, names


def trajectory_start_offset(statuses: list[Recorded], joint_states: list[Recorded]) -> float | None:
    """Time on the joint-state clock [s] at which the trajectory started: header stamp minus
    ``sim_time`` of the controller's RUNNING/terminal statuses (robust to any real-time factor);
    without them the first joint state's stamp; None without either."""
    offs = [stamp_s(r.msg.header) - float(r.msg.sim_time) for r in statuses
            if int(r.msg.state) in (1, 2, 3) and (r.msg.header.stamp.sec or r.msg.header.stamp.nanosec)]
    if offs:
        return float(np.median(offs))
    if joint_states:
        return stamp_s(joint_states[0].msg.header)
    return None


def trajectory_span(contents: BagContents, statuses: list[Recorded]) -> tuple[float, float, float] | None:
    """(t0 [s] on the stamp clock, first and last trajectory time [s]) of the last trajectory."""
    trajs = contents.get("/cdpr/cable_trajectory")
    if not trajs:
        return None
    times, _, _ = trajectory_arrays(trajs[-1].msg)
    # the last trajectory's statuses (a run with a replan has several trajectories)
    last = [r for r in statuses if r.t_ns >= trajs[-1].t_ns] or statuses
    t0 = trajectory_start_offset(last, contents.get("/cdpr/joint_states"))
    if len(times) < 2 or t0 is None:
        return None
    return t0, float(times[0]), float(times[-1])


def in_trajectory_window(contents: BagContents, msgs: list[Recorded], statuses: list[Recorded]) -> list[Recorded]:
    """The stamped messages whose header time falls inside the last trajectory's span (all of
    them when the trajectory or its start time is not in the bag)."""
    span = trajectory_span(contents, statuses)
    if span is None or not msgs:
        return msgs
    t0, a, b = span
    inside = [r for r in msgs if a - 1e-9 <= stamp_s(r.msg.header) - t0 <= b + 1e-9]
    return inside or msgs


# ---------------------------------------------------------------------------- the robot (optional)


def tension_bounds() -> tuple[float, float]:
    """(t_min, t_max) [N] of the default robot (config/robot), 1..86 N if it cannot be loaded."""
    try:
        from cdpr_model import RobotModel
        robot = RobotModel.default()
        return float(robot.t_min), float(robot.t_max)
    except Exception:  # noqa: BLE001 - review must work on a machine with only the bag
        return 1.0, 86.0


def robot_frame() -> tuple[np.ndarray, np.ndarray] | None:
    """(frame_min, frame_max) [m] of the default robot, None if it cannot be loaded."""
    try:
        from cdpr_model import RobotModel
        robot = RobotModel.default()
        return np.asarray(robot.frame_min, dtype=float), np.asarray(robot.frame_max, dtype=float)
    except Exception:  # noqa: BLE001
        return None
