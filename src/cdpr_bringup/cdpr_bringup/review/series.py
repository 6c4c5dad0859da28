"""Time series along the run: margins (planned and executed, on path progress) and cable
lengths (desired vs measured, on trajectory time); the time base is :mod:`.common`'s."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .common import (BagContents, Recorded, arc_length, in_trajectory_window, pose_row, pose_xyz, stamp_s,
                     finite_stats, trajectory_arrays, trajectory_span, trajectory_start_offset)


def _mean_along(values: np.ndarray, s: np.ndarray, plain: float | None) -> float | None:
    """Arc-length mean of the finite samples (trapezoid over ``s``); ``plain`` without cdpr_model."""
    ok = np.isfinite(values) & np.isfinite(s)
    try:
        from cdpr_model.path_means import trapezoid_mean
        return trapezoid_mean(values[ok], s[ok]) if ok.any() and np.all(np.diff(s[ok]) >= 0) else plain
    except Exception:  # noqa: BLE001 - the review must work with only the bag
        return plain


@dataclass
class MarginSeries:
    """Margins along a path. ``s`` = arc length of the platform centre from the path's start [m];
    ``t`` = trajectory time [s] (sim time since execution started; None for the planned path)."""

    source: str
    s: np.ndarray
    capacity: np.ndarray
    dexterity: np.ndarray
    wrench_feasible: np.ndarray
    t: np.ndarray | None = None

    def stats(self) -> dict[str, Any]:
        sc, sd = finite_stats(self.capacity), finite_stats(self.dexterity)
        # means by arc length s (trapezoid, cdpr_model.path_means), as the planner's statistics
        sc["mean"] = _mean_along(self.capacity, self.s, sc["mean"])
        sd["mean"] = _mean_along(self.dexterity, self.s, sd["mean"])
        return {"samples": int(len(self.s)), "mean_capacity": sc["mean"], "min_capacity": sc["min"],
                "mean_dexterity": sd["mean"], "min_dexterity": sd["min"],
                "wrench_feasible_fraction": float(np.mean(self.wrench_feasible)) if len(self.s) else None}


def _model_margins(poses: np.ndarray) -> tuple[Any, str]:
    """Margins of (N, 7) poses with the default robot, or (None, why) when cdpr_model is not usable
    (the review must work with only the bag)."""
    try:
        from cdpr_model import RobotModel
    except Exception as exc:  # noqa: BLE001
        return None, f"cdpr_model not importable ({type(exc).__name__}): margins not recomputed from poses"
    try:
        return RobotModel.default().margins(poses), ""
    except Exception as exc:  # noqa: BLE001 - a bad pose in the bag must not stop the review
        return None, f"margins could not be recomputed from poses: {exc}"


def planned_margin_series(contents: BagContents) -> tuple[MarginSeries | None, str]:
    """γC, γD recomputed (default robot) at the poses of the last ``/cdpr/planned_path``: the
    planner's response margins are not in the bag. Returns (series, "") or (None, why)."""
    paths = contents.get("/cdpr/planned_path")
    if not paths or not paths[-1].msg.poses:
        return None, ""
    poses = np.array([pose_row(p.pose) for p in paths[-1].msg.poses], dtype=float)
    ms, why = _model_margins(poses)
    if ms is None:
        return None, why + " (no planned margin curve)"
    return MarginSeries("/cdpr/planned_path + cdpr_model", arc_length(poses[:, :3]),
                        np.asarray(ms.capacity, float), np.asarray(ms.dexterity, float),
                        np.asarray(ms.wrench_feasible, bool)), ""


def executed_margin_series(contents: BagContents, statuses: list[Recorded],
                           max_model_samples: int = 2000) -> tuple[MarginSeries | None, str]:
    """Margins along the executed path, inside the trajectory's time span when it is known: the
    model node's ``/cdpr/margins``, else recomputed at the ``/cdpr/platform_pose`` poses. The arc
    length of a sample is that of the executed platform centre at the sample's header stamp
    (sim time), accumulated from the first pose inside the span."""
    span = trajectory_span(contents, statuses)
    t0 = span[0] if span is not None else None
    poses = in_trajectory_window(contents, contents.get("/cdpr/platform_pose"), statuses)
    p_t = np.array([stamp_s(r.msg.header) for r in poses], dtype=float)
    p_s = arc_length(np.array([pose_xyz(r.msg.pose) for r in poses], dtype=float).reshape(-1, 3))
    margin_msgs = in_trajectory_window(contents, contents.get("/cdpr/margins"), statuses)
    if margin_msgs:
        t = np.array([stamp_s(r.msg.header) for r in margin_msgs], dtype=float)
        s = np.interp(t, p_t, p_s) if len(p_t) else np.full(len(t), np.nan)
        return MarginSeries("/cdpr/margins", s,
                            np.array([float(r.msg.capacity) for r in margin_msgs]),
                            np.array([float(r.msg.dexterity) for r in margin_msgs]),
                            np.array([bool(r.msg.wrench_feasible) for r in margin_msgs]),
                            t - t0 if t0 is not None else None), ""
    if not poses:
        return None, ""
    step = max(1, math.ceil(len(poses) / max_model_samples))
    idx = np.arange(0, len(poses), step)
    ms, why = _model_margins(np.array([pose_row(poses[i].msg.pose) for i in idx], dtype=float))
    if ms is None:
        return None, why + " (no executed margins: /cdpr/margins not in the bag)"
    return MarginSeries("/cdpr/platform_pose + cdpr_model", p_s[idx], np.asarray(ms.capacity, float),
                        np.asarray(ms.dexterity, float), np.asarray(ms.wrench_feasible, bool),
                        p_t[idx] - t0 if t0 is not None else None), ""


@dataclass
class LengthSeries:
    """Measured cable lengths with the desired ones at the same instants. ``t`` = trajectory time
    [s] (header stamp − start of execution); ``desired`` is the trajectory interpolated at ``t``
    (held at its end values outside its span); ``inside`` marks samples within the span."""

    topic: str
    names: list[str]
    t: np.ndarray
    measured: np.ndarray
    desired: np.ndarray
    inside: np.ndarray

    @property
    def error(self) -> np.ndarray:
        """(S, m) measured − desired [m]."""
        return self.measured - self.desired


def length_series(contents: BagContents, topic: str, statuses: list[Recorded] | None = None) -> LengthSeries | None:
    """Desired (last ``/cdpr/cable_trajectory``) vs measured lengths of ``topic`` (a JointState
    topic: ``/cdpr/joint_states`` or ``/cdpr/cable_lengths``); None without both."""
    trajs = contents.get("/cdpr/cable_trajectory")
    measured = contents.get(topic)
    if not trajs or not measured:
        return None
    times, pos, names = trajectory_arrays(trajs[-1].msg)
    if len(times) < 2:
        return None
    statuses = contents.get("/cdpr/controller_status") if statuses is None else statuses
    t0 = trajectory_start_offset(statuses, contents.get("/cdpr/joint_states") or measured)
    if t0 is None:
        return None
    ts, rows = [], []
    for r in measured:
        idx = {n: i for i, n in enumerate(r.msg.name)}
        if len(r.msg.position) < len(idx) or not all(n in idx for n in names):
            continue
        ts.append(stamp_s(r.msg.header) - t0)
        rows.append([r.msg.position[idx[n]] for n in names])
    if not ts:
        return None
    t = np.array(ts, dtype=float)
    meas = np.array(rows, dtype=float)
    des = np.column_stack([np.interp(t, times, pos[:, k]) for k in range(len(names))])
    inside = (t >= times[0]) & (t <= times[-1])
    return LengthSeries(topic, names, t, meas, des, inside)


