"""cdpr-review: summary, ``summary.json`` and plots of one recorded run.

Reads a bag directory written by the recorder (or any rosbag2/MCAP bag with the same topics)
without ROS: messages are decoded from the schemas stored in the MCAP file (``mcap_ros2``).
A bag whose recorder was killed is read up to its last complete chunk. Missing topics are
reported, never fatal. Keys of ``summary.json`` are documented in ``docs/recording.md``.
Plots use simulated time (header stamps) or path progress (arc length [m]), never the
recording's wall-clock time: the controller runs faster than real time.

Usage: ``cdpr-review <bag> [--no-plots] [--json-only] [--quiet]``
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable

import numpy as np
from mcap.records import Schema
from mcap_ros2.decoder import DecoderFactory

from .bagdir import BagError, is_finalized, iter_raw_messages, mcap_files

EXPECTED_TOPICS = {
    "/cdpr/plan_events": "std_msgs/msg/String",
    "/cdpr/planned_path": "nav_msgs/msg/Path",
    "/cdpr/cable_trajectory": "trajectory_msgs/msg/JointTrajectory",
    "/cdpr/joint_states": "sensor_msgs/msg/JointState",
    "/cdpr/platform_pose": "geometry_msgs/msg/PoseStamped",
    "/cdpr/controller_status": "cdpr_interfaces/msg/ControllerStatus",
    "/cdpr/margins": "cdpr_interfaces/msg/Margins",
    "/cdpr/cable_lengths": "sensor_msgs/msg/JointState",
    "/cdpr/scene": "visualization_msgs/msg/MarkerArray",
    "/clock": "rosgraph_msgs/msg/Clock",
    "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
}

PLAN_ERROR_NAMES = {0: "SUCCESS", 1: "MALFORMED_REQUEST", 2: "UNKNOWN_SCENARIO", 3: "UNKNOWN_OBJECTIVE",
                    4: "START_OUTSIDE_FRAME", 5: "GOAL_OUTSIDE_FRAME", 6: "START_IN_COLLISION",
                    7: "GOAL_IN_COLLISION", 8: "START_NOT_WRENCH_FEASIBLE", 9: "GOAL_NOT_WRENCH_FEASIBLE",
                    10: "NO_PATH_FOUND", 11: "POSTPROCESS_FAILED", 12: "INTERNAL_ERROR", 13: "TIMING_INFEASIBLE"}
CONTROLLER_STATES = {0: "IDLE", 1: "RUNNING", 2: "SUCCEEDED", 3: "FAULTED"}


@dataclass
class Recorded:
    """One decoded message: log time [ns] and the decoded object."""

    t_ns: int
    msg: Any


@dataclass
class BagContents:
    """Everything read from a bag, grouped by topic."""

    path: Path
    finalized: bool
    types: dict[str, str] = field(default_factory=dict)
    messages: dict[str, list[Recorded]] = field(default_factory=lambda: defaultdict(list))
    undecodable: dict[str, str] = field(default_factory=dict)

    def get(self, topic: str) -> list[Recorded]:
        return self.messages.get(topic, [])


def load_bag(bag: str | Path) -> BagContents:
    """Read and decode every message of a bag directory (or a single ``.mcap`` file)."""
    bag = Path(bag)
    if not bag.exists():
        raise BagError(f"{bag} does not exist", code="NOT_A_BAG")
    files = mcap_files(bag)
    contents = BagContents(path=bag if bag.is_dir() else bag.parent, finalized=all(is_finalized(f) for f in files))
    factory = DecoderFactory()
    decoders: dict[str, Any] = {}
    for f in files:
        for m in iter_raw_messages(f):
            contents.types.setdefault(m.topic, m.msgtype)
            if m.topic in contents.undecodable:
                continue
            dec = decoders.get(m.topic)
            if dec is None:
                try:
                    # the factory caches decoders by schema id: one id per topic keeps them apart
                    dec = factory.decoder_for("cdr", Schema(id=len(decoders) + 1, name=m.msgtype,
                                                            encoding="ros2msg", data=m.schema_text.encode()))
                except Exception as exc:  # noqa: BLE001 - a foreign schema must not stop the review
                    contents.undecodable[m.topic] = f"no decoder: {exc}"
                    continue
                decoders[m.topic] = dec
            try:
                contents.messages[m.topic].append(Recorded(m.log_time_ns, dec(m.data)))
            except Exception as exc:  # noqa: BLE001
                contents.undecodable[m.topic] = f"decode error: {exc}"
    return contents


# -- helpers ---------------------------------------------------------------------------------
def _stamp(header: Any) -> float:
    return float(header.stamp.sec) + 1e-9 * float(header.stamp.nanosec)


def _finite(x: float | None) -> float | None:
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def _stats(values: Iterable[float]) -> dict[str, float | None]:
    a = np.asarray(list(values), dtype=float)
    a = a[np.isfinite(a)]
    if a.size == 0:
        return {"mean": None, "min": None, "max": None}
    return {"mean": float(a.mean()), "min": float(a.min()), "max": float(a.max())}


def _path_length(xyz: np.ndarray) -> float:
    if len(xyz) < 2:
        return 0.0
    return float(np.linalg.norm(np.diff(xyz, axis=0), axis=1).sum())


def _pose_xyz(pose: Any) -> list[float]:
    return [float(pose.position.x), float(pose.position.y), float(pose.position.z)]


def _plan_events(contents: BagContents) -> list[dict[str, Any]]:
    events = []
    for rec in contents.get("/cdpr/plan_events"):
        try:
            doc = json.loads(rec.msg.data)
        except (ValueError, AttributeError):
            continue
        if isinstance(doc, dict):
            events.append(doc)
    return events


def _find(doc: Any, key: str) -> Any:
    """First value of ``key`` anywhere in a nested JSON document (planner events are free-form)."""
    if isinstance(doc, dict):
        if key in doc:
            return doc[key]
        for v in doc.values():
            found = _find(v, key)
            if found is not None:
                return found
    elif isinstance(doc, list):
        for v in doc:
            found = _find(v, key)
            if found is not None:
                return found
    return None


def trajectory_arrays(traj: Any) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """(times (T,) [s], positions (T, m) [m], joint names) of a JointTrajectory message."""
    names = list(traj.joint_names)
    times = np.array([float(p.time_from_start.sec) + 1e-9 * float(p.time_from_start.nanosec)
                      for p in traj.points], dtype=float)
    pos = np.array([list(p.positions) for p in traj.points], dtype=float).reshape(len(traj.points), len(names))
    return times, pos, names


# -- summary -----------------------------------------------------------------------------------
def summarize(contents: BagContents, t_bounds: tuple[float, float] | None = None) -> dict[str, Any]:
    """The run's summary as a JSON-ready dict (keys documented in docs/recording.md)."""
    notes: list[str] = []
    if not contents.finalized:
        notes.append("bag not finalized (recorder killed?): read up to the last complete chunk; "
                     "run `cdpr-review --reindex` or bagdir.reindex() to repair it for ros2 bag")
    all_t = [r.t_ns for msgs in contents.messages.values() for r in msgs]
    topics = {}
    for topic, msgtype in sorted(contents.types.items()):
        msgs = contents.get(topic)
        topics[topic] = {"type": msgtype, "count": len(msgs),
                         "first_time_ns": msgs[0].t_ns if msgs else None,
                         "last_time_ns": msgs[-1].t_ns if msgs else None}
    missing = [t for t in EXPECTED_TOPICS if t not in contents.types]
    wrong_type = {t: contents.types[t] for t, ty in EXPECTED_TOPICS.items()
                  if t in contents.types and contents.types[t] != ty}
    for t in missing:
        notes.append(f"topic {t} not in the bag")
    for t, reason in contents.undecodable.items():
        notes.append(f"topic {t}: {reason}")
    bag = {"path": str(contents.path), "finalized": contents.finalized,
           "start_time_ns": min(all_t) if all_t else None, "end_time_ns": max(all_t) if all_t else None,
           "duration_s": (max(all_t) - min(all_t)) * 1e-9 if all_t else 0.0,
           "message_count": len(all_t), "topics": topics, "missing_topics": missing,
           "unexpected_types": wrong_type}

    # planning
    events = _plan_events(contents)
    responses = [e for e in events if _find(e, "error_code") is not None]
    last = responses[-1] if responses else None
    stats = _find(last, "stats") if last else None
    if last is not None and not isinstance(stats, dict):
        # A flat response event: its numeric fields (iterations, total_time, ...) are the stats.
        stats = {k: v for k, v in last.items() if isinstance(v, (int, float)) and not isinstance(v, bool)
                 and k not in ("error_code", "request")}
    planning: dict[str, Any] = {"available": last is not None, "events": len(events),
                                "responses": len(responses)}
    if last is not None:
        code = int(_find(last, "error_code"))
        planning.update(error_code=code, error_name=PLAN_ERROR_NAMES.get(code, f"CODE_{code}"),
                        success=code == 0, message=str(_find(last, "message") or ""),
                        stats=stats if isinstance(stats, dict) else {})
    else:
        planning.update(error_code=None, error_name=None, success=None, message="", stats={})
        notes.append("no plan response on /cdpr/plan_events")
    paths = contents.get("/cdpr/planned_path")
    planned_xyz = np.array([_pose_xyz(p.pose) for p in paths[-1].msg.poses]) if paths else np.zeros((0, 3))
    planning["planned_path_poses"] = int(len(planned_xyz))
    planning["planned_path_length_m"] = _path_length(planned_xyz) if len(planned_xyz) else None
    query = _find(last, "query") if last is not None else None
    planning["query"] = query if isinstance(query, dict) else {}
    planning.update(_planning_numbers(planning["stats"], planning["query"], last, contents,
                                      planning["planned_path_length_m"]))

    # executed path
    poses = contents.get("/cdpr/platform_pose")
    exec_xyz = np.array([_pose_xyz(r.msg.pose) for r in poses]) if poses else np.zeros((0, 3))
    executed = {"poses": int(len(exec_xyz)), "length_m": _path_length(exec_xyz) if len(exec_xyz) else None,
                "start_position": exec_xyz[0].tolist() if len(exec_xyz) else None,
                "final_position": exec_xyz[-1].tolist() if len(exec_xyz) else None,
                "final_distance_to_planned_goal_m":
                    float(np.linalg.norm(exec_xyz[-1] - planned_xyz[-1])) if len(exec_xyz) and len(planned_xyz) else None}

    # controller
    statuses = contents.get("/cdpr/controller_status")
    final = statuses[-1].msg if statuses else None
    faults = sorted({f for r in statuses for f in r.msg.active_faults})
    controller: dict[str, Any] = {"available": final is not None}
    if final is not None:
        controller.update(final_state=CONTROLLER_STATES.get(int(final.state), str(final.state_name)),
                          state_name=str(final.state_name), progress=float(final.progress),
                          sim_time_s=float(final.sim_time), faults=faults, status_messages=len(statuses),
                          comparison_valid=bool(final.comparison_valid))
    else:
        controller.update(final_state=None, faults=[], status_messages=0)
        notes.append("no /cdpr/controller_status: execution result unknown")
    t0 = trajectory_start_offset(statuses, contents.get("/cdpr/joint_states"))
    controller["trajectory_start_stamp_s"] = t0

    # margins: along the executed path = inside the trajectory's time window when it is known
    # (the platform rests at the start before the plan arrives; those samples are not the path)
    exec_series, why = executed_margin_series(contents, statuses)
    if why:
        notes.append(why)
    st_num = stats if isinstance(stats, dict) else {}
    margins = {
        "planned": {k: _finite(st_num.get(k)) for k in ("mean_capacity", "min_capacity", "mean_dexterity",
                                                         "min_dexterity", "mean_global_index")},
        "executed": exec_series.stats() if exec_series is not None else
        {"samples": 0, "mean_capacity": None, "min_capacity": None, "mean_dexterity": None,
         "min_dexterity": None, "wrench_feasible_fraction": None},
        "controller_comparison": None,
        "planned_path": None,
    }
    planned_series, why = planned_margin_series(contents)
    if planned_series is not None:
        margins["planned_path"] = planned_series.stats()
        pc = margins["planned"]["mean_capacity"]
        if pc is not None and abs(pc - margins["planned_path"]["mean_capacity"]) > 1e-3 * max(1.0, abs(pc)):
            notes.append("margins recomputed along /cdpr/planned_path with the default robot differ from the "
                         "planner's statistics (was another robot file used?)")
    elif why:
        notes.append(why)
    margins["executed"]["source"] = exec_series.source if exec_series is not None else None
    if final is not None and final.comparison_valid:
        margins["controller_comparison"] = {
            "planned_mean_capacity": float(final.planned_mean_capacity),
            "executed_mean_capacity": float(final.executed_mean_capacity),
            "planned_mean_dexterity": float(final.planned_mean_dexterity),
            "executed_mean_dexterity": float(final.executed_mean_dexterity)}
        if margins["planned"]["mean_capacity"] is None:
            margins["planned"]["mean_capacity"] = float(final.planned_mean_capacity)
            margins["planned"]["mean_dexterity"] = float(final.planned_mean_dexterity)

    # tracking: desired lengths of the (last) trajectory vs measured lengths
    tracking = _tracking(contents, statuses)
    if final is not None:
        tracking["controller_rms_m"] = float(final.tracking_error_rms)
        tracking["controller_max_m"] = float(final.tracking_error_max)
    else:
        tracking.setdefault("controller_rms_m", None)
        tracking.setdefault("controller_max_m", None)

    # tensions
    t_min, t_max = t_bounds if t_bounds is not None else _tension_bounds()
    efforts = [list(r.msg.effort) for r in contents.get("/cdpr/joint_states") if len(r.msg.effort)]
    e = np.array(efforts, dtype=float) if efforts else np.zeros((0, 0))
    tensions = {"samples": int(e.shape[0]), "t_min_n": t_min, "t_max_n": t_max,
                "min_n": float(e.min()) if e.size else None, "max_n": float(e.max()) if e.size else None,
                "below_min_samples": int(np.any(e < t_min, axis=1).sum()) if e.size else 0,
                "above_max_samples": int(np.any(e > t_max, axis=1).sum()) if e.size else 0,
                "controller_min_n": float(final.min_tension) if final is not None else None,
                "controller_max_n": float(final.max_tension) if final is not None else None}
    if not e.size:
        notes.append("no tensions (JointState.effort) on /cdpr/joint_states")

    # clearances
    st = stats if isinstance(stats, dict) else {}
    clearances = {
        "planned_min_cable_obstacle_m": _finite(st.get("min_cable_obstacle_clearance")),
        "planned_min_platform_obstacle_m": _finite(st.get("min_platform_obstacle_clearance")),
        "planned_min_cable_cable_m": _finite(st.get("min_cable_cable_clearance")),
        "executed_min_cable_obstacle_m": None, "executed_min_platform_obstacle_m": None}
    if final is not None and final.comparison_valid:
        clearances["executed_min_cable_obstacle_m"] = float(final.executed_min_cable_obstacle_clearance)
        clearances["executed_min_platform_obstacle_m"] = float(final.executed_min_platform_obstacle_clearance)
        if clearances["planned_min_cable_obstacle_m"] is None:
            clearances["planned_min_cable_obstacle_m"] = float(final.planned_min_cable_obstacle_clearance)
            clearances["planned_min_platform_obstacle_m"] = float(final.planned_min_platform_obstacle_clearance)

    executed_ok = controller.get("final_state") == "SUCCEEDED"
    success = bool(planning.get("success")) and executed_ok
    return {"success": success, "plan_succeeded": planning.get("success"), "execution_succeeded":
            executed_ok if final is not None else None, "bag": bag, "planning": planning,
            "executed_path": executed, "controller": controller, "margins": margins, "tracking": tracking,
            "tensions": tensions, "clearances": clearances, "notes": notes, "plots": []}


def _tension_bounds() -> tuple[float, float]:
    """(t_min, t_max) [N] of the default robot (config/robot), 1..86 N if it cannot be loaded."""
    try:
        from cdpr_model import RobotModel
        robot = RobotModel.default()
        return float(robot.t_min), float(robot.t_max)
    except Exception:  # noqa: BLE001 - review must work on a machine with only the bag
        return 1.0, 86.0


def _robot_frame() -> tuple[np.ndarray, np.ndarray] | None:
    """(frame_min, frame_max) [m] of the default robot, None if it cannot be loaded."""
    try:
        from cdpr_model import RobotModel
        robot = RobotModel.default()
        return np.asarray(robot.frame_min, dtype=float), np.asarray(robot.frame_max, dtype=float)
    except Exception:  # noqa: BLE001
        return None


def trajectory_start_offset(statuses: list[Recorded], joint_states: list[Recorded]) -> float | None:
    """Time on the joint-state clock [s] at which the trajectory started: header stamp minus
    ``sim_time`` of the controller's RUNNING/terminal statuses (robust to any real-time factor)."""
    offs = [_stamp(r.msg.header) - float(r.msg.sim_time) for r in statuses
            if int(r.msg.state) in (1, 2, 3) and (r.msg.header.stamp.sec or r.msg.header.stamp.nanosec)]
    if offs:
        return float(np.median(offs))
    if joint_states:
        return _stamp(joint_states[0].msg.header)
    return None


_PLAN_NUMBERS = (  # summary key, PlannerStats field, type
    ("seed", "seed", int), ("objective", "objective", str),
    ("planning_time_s", "planning_time", float), ("postprocess_time_s", "postprocess_time", float),
    ("timing_time_s", "timing_time", float), ("total_time_s", "total_time", float),
    ("iterations", "iterations", int), ("tree_size", "tree_size", int),
    ("state_checks", "state_checks", int), ("motion_checks", "motion_checks", int),
    ("margin_evaluations", "margin_evaluations", int), ("best_cost", "best_cost", float),
    ("raw_path_nodes", "raw_path_nodes", int), ("smoothed_path_nodes", "smoothed_path_nodes", int),
    ("raw_path_length_m", "raw_path_length", float), ("path_length_m", "path_length", float),
    ("trajectory_duration_s", "trajectory_duration", float))


def _planning_numbers(stats: dict[str, Any], query: dict[str, Any], event: dict[str, Any] | None,
                      contents: BagContents, planned_length: float | None) -> dict[str, Any]:
    """The planner statistics as flat, unit-suffixed summary keys; where the response event lacks
    one, the value the bag itself shows (planned path, trajectory message, request) stands in."""
    out: dict[str, Any] = {}
    for key, field_name, kind in _PLAN_NUMBERS:
        v = stats.get(field_name)
        if v is None or isinstance(v, bool):
            out[key] = None
        elif kind is str:
            out[key] = str(v)
        elif kind is int:
            out[key] = int(v) if isinstance(v, (int, float)) and math.isfinite(v) else None
        else:
            out[key] = _finite(v) if isinstance(v, (int, float)) else None
    trajs = contents.get("/cdpr/cable_trajectory")
    times = trajectory_arrays(trajs[-1].msg)[0] if trajs else np.zeros(0)
    points = _find(event, "trajectory_points") if event is not None else None
    out["trajectory_points"] = int(points) if isinstance(points, int) else (int(len(times)) if trajs else None)
    if out["trajectory_duration_s"] is None and len(times):
        out["trajectory_duration_s"] = float(times[-1] - times[0])
    if out["path_length_m"] is None:
        out["path_length_m"] = planned_length
    if out["seed"] is None and isinstance(query.get("seed"), int) and query["seed"]:
        out["seed"] = int(query["seed"])
    if out["objective"] is None and query.get("objective"):
        out["objective"] = str(query["objective"])
    out["scenario"] = query.get("scenario_used") or query.get("scenario") or None
    out["start"] = query.get("start_used") or query.get("start")
    out["goal"] = query.get("goal_used") or query.get("goal")
    return out


def _trajectory_span(contents: BagContents, statuses: list[Recorded]) -> tuple[float, float, float] | None:
    """(t0 [s] on the stamp clock, first and last trajectory time [s]) of the last trajectory."""
    trajs = contents.get("/cdpr/cable_trajectory")
    if not trajs:
        return None
    times, _, _ = trajectory_arrays(trajs[-1].msg)
    t0 = trajectory_start_offset(statuses, contents.get("/cdpr/joint_states"))
    if len(times) < 2 or t0 is None:
        return None
    return t0, float(times[0]), float(times[-1])


def _in_trajectory_window(contents: BagContents, msgs: list[Recorded], statuses: list[Recorded]) -> list[Recorded]:
    """The stamped messages whose header time falls inside the last trajectory's span (all of
    them when the trajectory or its start time is not in the bag)."""
    span = _trajectory_span(contents, statuses)
    if span is None or not msgs:
        return msgs
    t0, a, b = span
    inside = [r for r in msgs if a - 1e-9 <= _stamp(r.msg.header) - t0 <= b + 1e-9]
    return inside or msgs


def _pose_row(pose: Any) -> list[float]:
    p, q = pose.position, pose.orientation
    return [float(p.x), float(p.y), float(p.z), float(q.x), float(q.y), float(q.z), float(q.w)]


def _arc_length(xyz: np.ndarray) -> np.ndarray:
    """(N,) cumulative polyline length [m] of (N, 3) points, 0 at the first."""
    if len(xyz) == 0:
        return np.zeros(0)
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(xyz, axis=0), axis=1))])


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
        sc, sd = _stats(self.capacity), _stats(self.dexterity)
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
    poses = np.array([_pose_row(p.pose) for p in paths[-1].msg.poses], dtype=float)
    ms, why = _model_margins(poses)
    if ms is None:
        return None, why + " (no planned margin curve)"
    return MarginSeries("/cdpr/planned_path + cdpr_model", _arc_length(poses[:, :3]),
                        np.asarray(ms.capacity, float), np.asarray(ms.dexterity, float),
                        np.asarray(ms.wrench_feasible, bool)), ""


def executed_margin_series(contents: BagContents, statuses: list[Recorded],
                           max_model_samples: int = 2000) -> tuple[MarginSeries | None, str]:
    """Margins along the executed path, inside the trajectory's time span when it is known: the
    model node's ``/cdpr/margins``, else recomputed at the ``/cdpr/platform_pose`` poses. The arc
    length of a sample is that of the executed platform centre at the sample's header stamp
    (sim time), accumulated from the first pose inside the span."""
    span = _trajectory_span(contents, statuses)
    t0 = span[0] if span is not None else None
    poses = _in_trajectory_window(contents, contents.get("/cdpr/platform_pose"), statuses)
    p_t = np.array([_stamp(r.msg.header) for r in poses], dtype=float)
    p_s = _arc_length(np.array([_pose_xyz(r.msg.pose) for r in poses], dtype=float).reshape(-1, 3))
    margin_msgs = _in_trajectory_window(contents, contents.get("/cdpr/margins"), statuses)
    if margin_msgs:
        t = np.array([_stamp(r.msg.header) for r in margin_msgs], dtype=float)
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
    ms, why = _model_margins(np.array([_pose_row(poses[i].msg.pose) for i in idx], dtype=float))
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
        ts.append(_stamp(r.msg.header) - t0)
        rows.append([r.msg.position[idx[n]] for n in names])
    if not ts:
        return None
    t = np.array(ts, dtype=float)
    meas = np.array(rows, dtype=float)
    des = np.column_stack([np.interp(t, times, pos[:, k]) for k in range(len(names))])
    inside = (t >= times[0]) & (t <= times[-1])
    return LengthSeries(topic, names, t, meas, des, inside)


def _tracking(contents: BagContents, statuses: list[Recorded]) -> dict[str, Any]:
    """Desired lengths vs the geometric lengths of the executed pose (``/cdpr/cable_lengths``,
    from the model node) or, without it, the encoder lengths of ``/cdpr/joint_states`` (which
    include the cables' elastic stretch)."""
    out: dict[str, Any] = {"bag_rms_m": None, "bag_max_m": None, "samples": 0, "measured_topic": None,
                           "cable_names": None, "per_cable_rms_m": None, "per_cable_max_m": None,
                           "encoder_rms_m": None, "encoder_max_m": None, "encoder_mean_offset_m": None}
    topic = "/cdpr/cable_lengths" if contents.get("/cdpr/cable_lengths") else "/cdpr/joint_states"
    series = length_series(contents, topic, statuses)
    if series is not None and series.inside.any():
        e = np.abs(series.error[series.inside])
        out.update(bag_rms_m=float(np.sqrt(np.mean(e ** 2))), bag_max_m=float(e.max()), samples=int(len(e)),
                   measured_topic=topic, cable_names=series.names,
                   per_cable_rms_m=np.sqrt(np.mean(e ** 2, axis=0)).tolist(), per_cable_max_m=e.max(axis=0).tolist())
    enc = series if topic == "/cdpr/joint_states" else length_series(contents, "/cdpr/joint_states", statuses)
    if enc is not None and enc.inside.any():
        e = enc.error[enc.inside]
        out.update(encoder_rms_m=float(np.sqrt(np.mean(e ** 2))), encoder_max_m=float(np.abs(e).max()),
                   encoder_mean_offset_m=e.mean(axis=0).tolist())
    return out


# -- text ----------------------------------------------------------------------------------------
def _fmt(x: Any, unit: str = "", digits: int = 4) -> str:
    if x is None:
        return "n/a"
    if isinstance(x, float):
        return f"{x:.{digits}g}{unit}"
    return f"{x}{unit}"


def _fmt_mm(x_m: float | None) -> str:
    """A length [m] printed in mm (tracking errors are sub-millimetre)."""
    return "n/a" if x_m is None else f"{1e3 * float(x_m):.3g} mm"


def _fmt_xyz(pose: Any) -> str:
    """``[x, y, z]`` of a pose list (7 numbers) to the millimetre; yaw is left out (rarely set)."""
    if not isinstance(pose, list) or len(pose) < 3 or any(v is None for v in pose[:3]):
        return "n/a"
    return "[" + ", ".join(f"{float(v):.3f}" for v in pose[:3]) + "]"


def _margin_text(d: dict) -> str:
    """``gammaC mean .. min .., gammaD mean .. min ..`` of a margins block of the summary."""
    return (f"gammaC mean {_fmt(d['mean_capacity'])} min {_fmt(d['min_capacity'])}, "
            f"gammaD mean {_fmt(d['mean_dexterity'])} min {_fmt(d['min_dexterity'])}")


def format_summary(s: dict[str, Any]) -> str:
    """Human-readable text of :func:`summarize`'s result."""
    b, p, c = s["bag"], s["planning"], s["controller"]
    lines = [f"Run review: {b['path']}",
             f"  result           : {'SUCCESS' if s['success'] else 'FAILED'} "
             f"(plan: {p.get('error_name') or 'n/a'}, execution: {c.get('final_state') or 'n/a'})",
             f"  bag              : {b['message_count']} messages over {b['duration_s']:.2f} s, "
             f"{len(b['topics'])} topics{'' if b['finalized'] else ' (NOT finalized)'}"]
    if p["available"]:
        lines.append(f"  planning time    : total {_fmt(p.get('total_time_s'), ' s')} = search "
                     f"{_fmt(p.get('planning_time_s'), ' s')} + post-processing {_fmt(p.get('postprocess_time_s'), ' s')}"
                     f" + time parameterization {_fmt(p.get('timing_time_s'), ' s')} (wall clock)")
        lines.append(f"  search           : {_fmt(p.get('iterations'))} iterations, tree {_fmt(p.get('tree_size'))} "
                     f"nodes, {_fmt(p.get('state_checks'))} state / {_fmt(p.get('motion_checks'))} motion checks, "
                     f"{_fmt(p.get('margin_evaluations'))} margin evaluations, best cost {_fmt(p.get('best_cost'))}")
        lines.append(f"  planned path     : raw {_fmt(p.get('raw_path_nodes'))} nodes "
                     f"{_fmt(p.get('raw_path_length_m'), ' m')} -> smoothed {_fmt(p.get('smoothed_path_nodes'))} knots "
                     f"{_fmt(p.get('path_length_m'), ' m')} ({p['planned_path_poses']} poses on /cdpr/planned_path); "
                     f"trajectory {_fmt(p.get('trajectory_duration_s'), ' s')}, {_fmt(p.get('trajectory_points'))} points")
        lines.append(f"  query            : scenario {p.get('scenario') or 'n/a'}, start {_fmt_xyz(p.get('start'))}, "
                     f"goal {_fmt_xyz(p.get('goal'))}, seed {_fmt(p.get('seed'))}, objective {p.get('objective') or 'n/a'}")
    else:
        lines.append("  planning         : no plan response recorded")
    if p.get("message"):
        lines.append(f"                     message: {p['message']}")
    m = s["margins"]
    mp = m["planned"]
    lines.append(f"  margins planned  : {_margin_text(mp)}, "
                 f"gamma mean {_fmt(mp.get('mean_global_index'))} (planner statistics)")
    if m.get("planned_path"):
        pp = m["planned_path"]
        lines.append(f"                     recomputed at the {pp['samples']} poses of /cdpr/planned_path: "
                     f"{_margin_text(pp)}")
    ex_m = m["executed"]
    lines.append(f"  margins executed : {_margin_text(ex_m)} ({ex_m['samples']} samples"
                 f"{', ' + ex_m['source'] if ex_m.get('source') else ''})")
    t = s["tracking"]
    lines.append(f"  tracking error   : controller rms {_fmt_mm(t.get('controller_rms_m'))} max "
                 f"{_fmt_mm(t.get('controller_max_m'))}; from bag rms {_fmt_mm(t['bag_rms_m'])} max "
                 f"{_fmt_mm(t['bag_max_m'])} ({t['samples']} samples of {t.get('measured_topic') or 'n/a'})")
    if t.get("encoder_rms_m") is not None and t.get("measured_topic") != "/cdpr/joint_states":
        lines.append(f"                     encoder lengths (/cdpr/joint_states, incl. elastic stretch) - desired: "
                     f"rms {_fmt_mm(t['encoder_rms_m'])} max {_fmt_mm(t['encoder_max_m'])}")
    te = s["tensions"]
    lines.append(f"  tensions         : {_fmt(te['min_n'], ' N')} .. {_fmt(te['max_n'], ' N')} "
                 f"(bounds {te['t_min_n']:g} .. {te['t_max_n']:g} N; samples below {te['below_min_samples']}, "
                 f"above {te['above_max_samples']})")
    cl = s["clearances"]
    lines.append(f"  clearances       : cable-obstacle planned {_fmt(cl['planned_min_cable_obstacle_m'], ' m')} "
                 f"executed {_fmt(cl['executed_min_cable_obstacle_m'], ' m')}; platform-obstacle planned "
                 f"{_fmt(cl['planned_min_platform_obstacle_m'], ' m')} executed "
                 f"{_fmt(cl['executed_min_platform_obstacle_m'], ' m')}; cable-cable planned "
                 f"{_fmt(cl['planned_min_cable_cable_m'], ' m')}")
    lines.append(f"  faults           : {', '.join(c.get('faults') or []) or 'none'}")
    ex = s["executed_path"]
    lines.append(f"  executed path    : {ex['poses']} poses, {_fmt(ex['length_m'], ' m')}, final "
                 f"{_fmt([round(v, 3) for v in ex['final_position']] if ex['final_position'] else None)}")
    for n in s["notes"]:
        lines.append(f"  note: {n}")
    if s["plots"]:
        lines.append(f"  plots            : {', '.join(s['plots'])}")
    return "\n".join(lines)


# -- plots ---------------------------------------------------------------------------------------
def _box_edges(center: np.ndarray, rot: np.ndarray, size: np.ndarray) -> list[np.ndarray]:
    h = 0.5 * size
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * h
    pts = corners @ rot.T + center
    edges = []
    for i in range(8):
        for j in range(i + 1, 8):
            if np.sum(corners[i] != corners[j]) == 1:
                edges.append(pts[[i, j]])
    return edges


def _quat_matrix(q: Any) -> np.ndarray:
    x, y, z, w = float(q.x), float(q.y), float(q.z), float(q.w)
    n = math.sqrt(x * x + y * y + z * z + w * w)
    if n < 1e-12:
        return np.eye(3)
    x, y, z, w = x / n, y / n, z / n, w / n
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def write_plots(contents: BagContents, summary: dict[str, Any], out_dir: Path) -> list[str]:
    """Write the PNG plots into ``out_dir``; returns the file names written. A plot that fails
    is skipped with a note in ``summary["notes"]``: the others are still written."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written: list[str] = []
    for name, fn in (("scene_3d.png", _plot_scene), ("margins.png", _plot_margins),
                     ("cable_lengths.png", _plot_cable_lengths), ("tensions.png", _plot_tensions),
                     *_planned_tensions_plot(contents)):
        try:
            fn(contents, summary, out_dir, plt)
        except Exception as exc:  # noqa: BLE001 - the summary and the other plots matter more
            plt.close("all")
            summary.setdefault("notes", []).append(f"plot {name} failed: {type(exc).__name__}: {exc}")
            continue
        written.append(name)
    return written


def _planned_tensions_plot(contents: BagContents) -> tuple:
    """planned_tensions.png (issue 13) when the trajectory carries planned tensions, else nothing."""
    from .tension_plot import has_planned_tensions, plot_planned_vs_executed
    return (("planned_tensions.png", plot_planned_vs_executed),) if has_planned_tensions(contents) else ()


def _plot_scene(contents: BagContents, summary: dict[str, Any], out_dir: Path, plt: Any) -> None:
    """scene_3d.png: obstacles, planned and executed paths."""
    fig = plt.figure(figsize=(8, 7))
    ax = fig.add_subplot(111, projection="3d")
    scenes = contents.get("/cdpr/scene")
    if scenes:
        for mk in scenes[-1].msg.markers:
            if int(mk.action) != 0:
                continue
            c = np.array([mk.pose.position.x, mk.pose.position.y, mk.pose.position.z])
            rot = _quat_matrix(mk.pose.orientation)
            size = np.array([mk.scale.x, mk.scale.y, mk.scale.z])
            color = (mk.color.r, mk.color.g, mk.color.b) if (mk.color.r + mk.color.g + mk.color.b) > 0 else "gray"
            if int(mk.type) in (1, 2, 3):  # CUBE, SPHERE, CYLINDER: the bounding box is enough to see them
                for e in _box_edges(c, rot, size):
                    ax.plot(e[:, 0], e[:, 1], e[:, 2], color=color, lw=0.8)
            elif int(mk.type) in (4, 5):  # LINE_STRIP / LINE_LIST (frame, cables)
                pts = np.array([[p.x, p.y, p.z] for p in mk.points]) @ rot.T + c if len(mk.points) else None
                if pts is not None:
                    if int(mk.type) == 4:
                        ax.plot(pts[:, 0], pts[:, 1], pts[:, 2], color=color, lw=0.5)
                    else:
                        for k in range(0, len(pts) - 1, 2):
                            ax.plot(pts[k:k + 2, 0], pts[k:k + 2, 1], pts[k:k + 2, 2], color=color, lw=0.5)
    paths = contents.get("/cdpr/planned_path")
    if paths:
        xyz = np.array([_pose_xyz(p.pose) for p in paths[-1].msg.poses])
        if len(xyz):
            ax.plot(xyz[:, 0], xyz[:, 1], xyz[:, 2], "b-", lw=2, label="planned")
    poses = contents.get("/cdpr/platform_pose")
    if poses:
        xyz = np.array([_pose_xyz(r.msg.pose) for r in poses])
        ax.plot(xyz[:, 0], xyz[:, 1], xyz[:, 2], "r--", lw=1.5, label="executed")
    frame = _robot_frame()
    if frame is not None:
        lo, hi = frame
        for e in _box_edges((lo + hi) / 2, np.eye(3), hi - lo):
            ax.plot(e[:, 0], e[:, 1], e[:, 2], color="k", lw=0.4, alpha=0.5)
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_zlim(lo[2], hi[2])
        ax.set_box_aspect(tuple(hi - lo))
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_title("Scene, planned and executed paths" + ("" if scenes else " (no /cdpr/scene)"))
    if paths or poses:
        ax.legend()
    fig.savefig(out_dir / "scene_3d.png", dpi=110)
    plt.close(fig)


def _plot_margins(contents: BagContents, summary: dict[str, Any], out_dir: Path, plt: Any) -> None:
    """margins.png: γC and γD against path progress (arc length), so planned and executed line
    up at any real-time factor."""
    statuses = contents.get("/cdpr/controller_status")
    planned, why_planned = planned_margin_series(contents)
    executed, why_exec = executed_margin_series(contents, statuses)
    fig, axes = plt.subplots(2, 1, figsize=(10, 7.5), sharex=True)
    pl = summary["margins"]["planned"]
    panels = ((axes[0], "capacity", "mean_capacity", r"$\gamma_C$", r"capacity margin $\gamma_C$ (normalized)"),
              (axes[1], "dexterity", "mean_dexterity", r"$\gamma_D$", r"dexterity margin $\gamma_D$"))
    for a, attr, key, sym, ylabel in panels:
        if planned is not None:
            a.plot(planned.s, getattr(planned, attr), "b-", lw=2.0, label=f"planned {sym} (/cdpr/planned_path)")
        if executed is not None and np.isfinite(executed.s).any():
            a.plot(executed.s, getattr(executed, attr), "r--", lw=1.3, label=f"executed {sym} ({executed.source})")
        if pl.get(key) is not None:
            a.axhline(pl[key], color="b", ls=":", lw=1.0, label=f"planner mean {sym} = {pl[key]:.3f}")
        a.set_ylabel(ylabel)
        a.grid(True, alpha=0.3)
    axes[0].axhline(0.0, color="k", lw=1.2, label=r"wrench-feasibility limit $\gamma_C = 0$")
    lo = min(axes[0].get_ylim()[0], -0.05)
    axes[0].axhspan(lo, 0.0, color="r", alpha=0.08, lw=0)
    axes[0].set_ylim(bottom=lo)
    axes[0].text(0.01, 0.5 * lo, "not wrench-feasible", transform=axes[0].get_yaxis_transform(),
                 va="center", fontsize=8, color="r")
    for a in axes:
        if a.get_legend_handles_labels()[0]:
            a.legend(loc="best", fontsize=8)
    axes[1].set_xlabel("path progress: arc length of the platform centre from the start [m]")
    missing = [w for w in (why_planned if planned is None else "",
                           why_exec if executed is None else "") if w]
    if executed is None and not why_exec:
        missing.append("no executed margins in the bag")
    if planned is None and not why_planned:
        missing.append("no /cdpr/planned_path")
    title = "Kinematic-stability margins along the path"
    if executed is not None and executed.source == "/cdpr/margins":
        title += "\n(executed: samples inside the trajectory's sim-time span, placed by header stamp)"
    fig.suptitle(title, fontsize=11)
    if missing:
        fig.text(0.5, 0.005, "; ".join(missing), ha="center", va="bottom", fontsize=7, color="0.35", wrap=True)
    fig.tight_layout(rect=(0, 0.03 if missing else 0, 1, 1))
    fig.savefig(out_dir / "margins.png", dpi=110)
    plt.close(fig)


def _plot_cable_lengths(contents: BagContents, summary: dict[str, Any], out_dir: Path, plt: Any) -> None:
    """cable_lengths.png: desired vs measured lengths and the tracking error [mm] on trajectory
    (sim) time."""
    statuses = contents.get("/cdpr/controller_status")
    js = contents.get("/cdpr/joint_states")
    trajs = contents.get("/cdpr/cable_trajectory")
    t0 = trajectory_start_offset(statuses, js)
    enc = length_series(contents, "/cdpr/joint_states", statuses)
    geo = length_series(contents, "/cdpr/cable_lengths", statuses)
    times, pos, names = trajectory_arrays(trajs[-1].msg) if trajs else (np.zeros(0), np.zeros((0, 0)), [])
    x_lo, x_hi = _time_window(times)
    err_panels = [(sr, lab) for sr, lab in (
        (geo, "geometric length of the executed pose\n(/cdpr/cable_lengths) - desired [mm]"),
        (enc, "encoder length (/cdpr/joint_states,\nincl. elastic stretch) - desired [mm]")) if sr is not None]
    fig, axes = plt.subplots(1 + len(err_panels), 1, figsize=(10, 5 + 2.4 * len(err_panels)), sharex=True,
                             gridspec_kw={"height_ratios": [2.2] + [1.0] * len(err_panels)}, squeeze=False)
    axes = axes[:, 0]
    for k in range(pos.shape[1] if trajs else 0):
        axes[0].plot(times, pos[:, k], "-", lw=1.6, color=f"C{k % 10}", label=names[k])
    meas = enc if enc is not None else geo
    if meas is not None:
        keep = (meas.t >= x_lo) & (meas.t <= x_hi)
        for k in range(meas.measured.shape[1]):
            axes[0].plot(meas.t[keep], meas.measured[keep, k], ":", lw=1.8, color=f"C{k % 10}")
    elif js and t0 is not None:
        tj = np.array([_stamp(r.msg.header) - t0 for r in js])
        width = max(len(r.msg.position) for r in js)
        raw = np.array([list(r.msg.position) + [np.nan] * (width - len(r.msg.position)) for r in js])
        keep = (tj >= x_lo) & (tj <= x_hi)
        for k in range(raw.shape[1]):
            axes[0].plot(tj[keep], raw[keep, k], ":", lw=1.8, color=f"C{k % 10}")
    axes[0].set_ylabel("cable length [m]")
    axes[0].set_title("Cable lengths: desired (solid, /cdpr/cable_trajectory) vs measured (dotted, "
                      f"{meas.topic if meas is not None else '/cdpr/joint_states'})", fontsize=10)
    if trajs:
        axes[0].legend(fontsize=7, ncol=4, loc="best")
    for a, (sr, lab) in zip(axes[1:], err_panels):
        keep = (sr.t >= x_lo) & (sr.t <= x_hi)
        for k in range(sr.error.shape[1]):
            a.plot(sr.t[keep], 1e3 * sr.error[keep, k], "-", lw=1.0, color=f"C{k % 10}")
        e = sr.error[sr.inside]
        if e.size:
            a.text(0.01, 0.95, f"during the trajectory: rms {1e3 * np.sqrt(np.mean(e ** 2)):.3g} mm, "
                   f"max |e| {1e3 * np.abs(e).max():.3g} mm", transform=a.transAxes, va="top", fontsize=8,
                   bbox={"facecolor": "white", "alpha": 0.8, "lw": 0})
        a.axhline(0.0, color="k", lw=0.6)
        a.set_ylabel(lab, fontsize=8)
    for a in axes:
        a.grid(True, alpha=0.3)
        _mark_trajectory(a, times)
    if len(times) >= 2:
        axes[-1].set_xlim(x_lo, x_hi)
    axes[-1].set_xlabel("trajectory time (sim time since execution started) [s]" if trajs else
                        "sim time since the first joint state [s] (no /cdpr/cable_trajectory in the bag)")
    fig.tight_layout()
    fig.savefig(out_dir / "cable_lengths.png", dpi=110)
    plt.close(fig)


def _plot_tensions(contents: BagContents, summary: dict[str, Any], out_dir: Path, plt: Any) -> None:
    """tensions.png: cable tensions with t_min and t_max on trajectory (sim) time."""
    statuses = contents.get("/cdpr/controller_status")
    js = contents.get("/cdpr/joint_states")
    trajs = contents.get("/cdpr/cable_trajectory")
    t0 = trajectory_start_offset(statuses, js)
    times = trajectory_arrays(trajs[-1].msg)[0] if trajs else np.zeros(0)
    x_lo, x_hi = _time_window(times)
    fig, ax = plt.subplots(figsize=(10, 5))
    te = summary["tensions"]
    if js and any(len(r.msg.effort) for r in js):
        tj = np.array([_stamp(r.msg.header) - (t0 or 0.0) for r in js])
        width = max(len(r.msg.effort) for r in js)
        eff = np.array([list(r.msg.effort) + [np.nan] * (width - len(r.msg.effort)) for r in js])
        keep = (tj >= x_lo) & (tj <= x_hi) if len(times) else np.ones(len(tj), bool)
        names = list(js[-1].msg.name)
        for k in range(eff.shape[1]):
            ax.plot(tj[keep], eff[keep, k], lw=1.0, label=names[k] if k < len(names) else f"cable_{k + 1}")
    ax.axhline(te["t_min_n"], color="k", ls="--", lw=1, label=f"t_min = {te['t_min_n']:g} N")
    ax.axhline(te["t_max_n"], color="k", ls="-.", lw=1, label=f"t_max = {te['t_max_n']:g} N")
    _mark_trajectory(ax, times)
    if len(times) >= 2:
        ax.set_xlim(x_lo, x_hi)
    ax.set_xlabel("trajectory time (sim time since execution started) [s]")
    ax.set_ylabel("tension [N]")
    ax.set_title("Cable tensions (/cdpr/joint_states effort) and their bounds")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(out_dir / "tensions.png", dpi=110)
    plt.close(fig)


def _time_window(times: np.ndarray) -> tuple[float, float]:
    """Trajectory-time axis range [s]: the trajectory plus a margin to see the start and settling."""
    if len(times) < 2:
        return -math.inf, math.inf
    span = float(times[-1] - times[0])
    return float(times[0]) - 0.05 * span, float(times[-1]) + 0.15 * span


def _mark_trajectory(ax: Any, times: np.ndarray) -> None:
    if len(times) >= 2:
        for x in (times[0], times[-1]):
            ax.axvline(float(x), color="0.5", lw=0.8, ls="--")


def review(bag: str | Path, plots: bool = True, write_json: bool = True) -> dict[str, Any]:
    """Load, summarize, and (optionally) write ``summary.json`` and plots into the bag directory."""
    contents = load_bag(bag)
    summary = summarize(contents)
    if plots:
        try:
            summary["plots"] = write_plots(contents, summary, contents.path)
        except Exception as exc:  # noqa: BLE001 - the summary is more important than the pictures
            summary["notes"].append(f"plots failed: {exc!r}")
    if write_json:
        (contents.path / "summary.json").write_text(json.dumps(summary, indent=2, default=_json_default) + "\n")
    return summary


def _json_default(o: Any) -> Any:
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)


def main(argv: list[str] | None = None) -> int:
    """``cdpr-review <bag> [--no-plots] [--quiet] [--reindex]``; exit 0 if the run succeeded."""
    ap = argparse.ArgumentParser(prog="cdpr-review", description=__doc__.split("\n")[0])
    ap.add_argument("bag", help="bag directory (runs/<name>/) or .mcap file")
    ap.add_argument("--no-plots", action="store_true", help="do not write PNG plots")
    ap.add_argument("--quiet", action="store_true", help="do not print the summary")
    ap.add_argument("--reindex", action="store_true",
                    help="first repair a bag whose recorder was killed (rewrites its index and metadata)")
    args = ap.parse_args(argv)
    try:
        if args.reindex:
            from .bagdir import reindex
            reindex(args.bag)
        summary = review(args.bag, plots=not args.no_plots)
    except BagError as exc:
        print(f"cdpr-review: {exc}", file=sys.stderr)
        return 2
    if not args.quiet:
        print(format_summary(summary))
        print(f"  summary.json     : {Path(summary['bag']['path']) / 'summary.json'}")
    return 0 if summary["success"] else 1


if __name__ == "__main__":
    sys.exit(main())
