"""cdpr-review: summary, ``summary.json`` and plots of one recorded run.

Reads a bag directory written by the recorder (or any rosbag2/MCAP bag with the same topics)
without ROS: messages are decoded from the schemas stored in the MCAP file (``mcap_ros2``).
A bag whose recorder was killed is read up to its last complete chunk. Missing topics are
reported, never fatal. Keys of ``summary.json`` are documented in ``docs/recording.md``.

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
                    10: "NO_PATH_FOUND", 11: "POSTPROCESS_FAILED", 12: "INTERNAL_ERROR"}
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

    # margins: along the executed path = inside the trajectory's time window when it is known
    # (the platform rests at the start before the plan arrives; those samples are not the path)
    margin_msgs = _in_trajectory_window(contents, contents.get("/cdpr/margins"), statuses)
    exec_c = [r.msg.capacity for r in margin_msgs]
    exec_d = [r.msg.dexterity for r in margin_msgs]
    sc, sd = _stats(exec_c), _stats(exec_d)
    margins = {
        "planned": {"mean_capacity": _finite((stats or {}).get("mean_capacity")) if isinstance(stats, dict) else None,
                    "min_capacity": _finite((stats or {}).get("min_capacity")) if isinstance(stats, dict) else None,
                    "mean_dexterity": _finite((stats or {}).get("mean_dexterity")) if isinstance(stats, dict) else None,
                    "min_dexterity": _finite((stats or {}).get("min_dexterity")) if isinstance(stats, dict) else None},
        "executed": {"samples": len(margin_msgs), "mean_capacity": sc["mean"], "min_capacity": sc["min"],
                     "mean_dexterity": sd["mean"], "min_dexterity": sd["min"],
                     "wrench_feasible_fraction":
                         float(np.mean([bool(r.msg.wrench_feasible) for r in margin_msgs])) if margin_msgs else None},
        "controller_comparison": None,
    }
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


def _in_trajectory_window(contents: BagContents, msgs: list[Recorded], statuses: list[Recorded]) -> list[Recorded]:
    """The stamped messages whose header time falls inside the last trajectory's span (all of
    them when the trajectory or its start time is not in the bag)."""
    trajs = contents.get("/cdpr/cable_trajectory")
    if not trajs or not msgs:
        return msgs
    times, _, _ = trajectory_arrays(trajs[-1].msg)
    t0 = trajectory_start_offset(statuses, contents.get("/cdpr/joint_states"))
    if len(times) < 2 or t0 is None:
        return msgs
    inside = [r for r in msgs if times[0] - 1e-9 <= _stamp(r.msg.header) - t0 <= times[-1] + 1e-9]
    return inside or msgs


def _tracking(contents: BagContents, statuses: list[Recorded]) -> dict[str, Any]:
    """Desired lengths vs the geometric lengths of the executed pose (``/cdpr/cable_lengths``,
    from the model node) or, without it, the encoder lengths of ``/cdpr/joint_states`` (which
    include the cables' elastic stretch)."""
    out: dict[str, Any] = {"bag_rms_m": None, "bag_max_m": None, "samples": 0, "measured_topic": None}
    trajs = contents.get("/cdpr/cable_trajectory")
    js = contents.get("/cdpr/joint_states")
    measured_topic = "/cdpr/cable_lengths" if contents.get("/cdpr/cable_lengths") else "/cdpr/joint_states"
    measured = contents.get(measured_topic)
    if not trajs or not measured:
        return out
    times, pos, names = trajectory_arrays(trajs[-1].msg)
    if len(times) < 2:
        return out
    t0 = trajectory_start_offset(statuses, js or measured)
    out["measured_topic"] = measured_topic
    js = measured
    err = []
    for r in js:
        t = _stamp(r.msg.header) - t0
        if t < times[0] or t > times[-1]:
            continue
        idx = {n: i for i, n in enumerate(r.msg.name)}
        if not all(n in idx for n in names):
            continue
        meas = np.array([r.msg.position[idx[n]] for n in names], dtype=float)
        des = np.array([np.interp(t, times, pos[:, k]) for k in range(len(names))])
        err.append(des - meas)
    if err:
        e = np.abs(np.array(err))
        out.update(bag_rms_m=float(np.sqrt(np.mean(e ** 2))), bag_max_m=float(e.max()), samples=len(err))
    return out


# -- text ----------------------------------------------------------------------------------------
def _fmt(x: Any, unit: str = "", digits: int = 4) -> str:
    if x is None:
        return "n/a"
    if isinstance(x, float):
        return f"{x:.{digits}g}{unit}"
    return f"{x}{unit}"


def format_summary(s: dict[str, Any]) -> str:
    """Human-readable text of :func:`summarize`'s result."""
    b, p, c = s["bag"], s["planning"], s["controller"]
    st = p.get("stats") or {}
    lines = [f"Run review: {b['path']}",
             f"  result           : {'SUCCESS' if s['success'] else 'FAILED'} "
             f"(plan: {p.get('error_name') or 'n/a'}, execution: {c.get('final_state') or 'n/a'})",
             f"  bag              : {b['message_count']} messages over {b['duration_s']:.2f} s, "
             f"{len(b['topics'])} topics{'' if b['finalized'] else ' (NOT finalized)'}"]
    lines.append("  planning         : " + (
        f"planning {_fmt(st.get('planning_time'), ' s')}, total {_fmt(st.get('total_time'), ' s')}, "
        f"{_fmt(st.get('iterations'))} iterations, tree {_fmt(st.get('tree_size'))}, "
        f"path {_fmt(st.get('path_length'), ' m')}, trajectory {_fmt(st.get('trajectory_duration'), ' s')}"
        if p["available"] else "no plan response recorded"))
    if p.get("message"):
        lines.append(f"                     message: {p['message']}")
    m = s["margins"]
    lines.append(f"  margins planned  : gammaC mean {_fmt(m['planned']['mean_capacity'])} min "
                 f"{_fmt(m['planned']['min_capacity'])}, gammaD mean {_fmt(m['planned']['mean_dexterity'])} "
                 f"min {_fmt(m['planned']['min_dexterity'])}")
    lines.append(f"  margins executed : gammaC mean {_fmt(m['executed']['mean_capacity'])} min "
                 f"{_fmt(m['executed']['min_capacity'])}, gammaD mean {_fmt(m['executed']['mean_dexterity'])} "
                 f"min {_fmt(m['executed']['min_dexterity'])} ({m['executed']['samples']} samples)")
    t = s["tracking"]
    lines.append(f"  tracking error   : controller rms {_fmt(t.get('controller_rms_m'), ' m')} max "
                 f"{_fmt(t.get('controller_max_m'), ' m')}; from bag rms {_fmt(t['bag_rms_m'], ' m')} max "
                 f"{_fmt(t['bag_max_m'], ' m')} ({t['samples']} samples)")
    te = s["tensions"]
    lines.append(f"  tensions         : {_fmt(te['min_n'], ' N')} .. {_fmt(te['max_n'], ' N')} "
                 f"(bounds {te['t_min_n']:g} .. {te['t_max_n']:g} N; samples below {te['below_min_samples']}, "
                 f"above {te['above_max_samples']})")
    cl = s["clearances"]
    lines.append(f"  clearances       : cable-obstacle planned {_fmt(cl['planned_min_cable_obstacle_m'], ' m')} "
                 f"executed {_fmt(cl['executed_min_cable_obstacle_m'], ' m')}; platform-obstacle planned "
                 f"{_fmt(cl['planned_min_platform_obstacle_m'], ' m')} executed "
                 f"{_fmt(cl['executed_min_platform_obstacle_m'], ' m')}")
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
    """Write the PNG plots into ``out_dir``; returns the file names written."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written: list[str] = []
    # 1. scene + paths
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
    written.append("scene_3d.png")

    # 2. margins
    fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    margins = contents.get("/cdpr/margins")
    if margins:
        t0 = margins[0].t_ns
        t = np.array([(r.t_ns - t0) * 1e-9 for r in margins])
        axes[0].plot(t, [r.msg.capacity for r in margins], "r-", label="executed gammaC")
        axes[1].plot(t, [r.msg.dexterity for r in margins], "r-", label="executed gammaD")
    pl = summary["margins"]["planned"]
    for a, key, name in ((axes[0], "mean_capacity", "gammaC"), (axes[1], "mean_dexterity", "gammaD")):
        if pl.get(key) is not None:
            a.axhline(pl[key], color="b", ls="--", label=f"planned mean {name}")
        a.set_ylabel(name)
        a.grid(True, alpha=0.3)
        if a.lines:
            a.legend(loc="best")
    axes[0].axhline(0.0, color="k", lw=0.5)
    axes[1].set_xlabel("recording time [s]")
    axes[0].set_title("Kinematic-stability margins along the path" + ("" if margins else " (no /cdpr/margins)"))
    fig.savefig(out_dir / "margins.png", dpi=110)
    plt.close(fig)
    written.append("margins.png")

    # 3. desired vs measured cable lengths, 4. tensions
    js = contents.get("/cdpr/joint_states")
    trajs = contents.get("/cdpr/cable_trajectory")
    statuses = contents.get("/cdpr/controller_status")
    t0 = trajectory_start_offset(statuses, js)
    fig, ax = plt.subplots(figsize=(9, 5))
    if trajs:
        times, pos, names = trajectory_arrays(trajs[-1].msg)
        for k in range(pos.shape[1]):
            ax.plot(times, pos[:, k], "-", lw=1.5, color=f"C{k % 10}", label=f"{names[k]} desired")
    if js:
        tj = np.array([_stamp(r.msg.header) - (t0 or 0.0) for r in js])
        width = max(len(r.msg.position) for r in js)
        meas = np.array([list(r.msg.position) + [np.nan] * (width - len(r.msg.position)) for r in js])
        for k in range(meas.shape[1]):
            ax.plot(tj, meas[:, k], ":", lw=1.2, color=f"C{k % 10}")
    ax.set_xlabel("trajectory time [s]")
    ax.set_ylabel("cable length [m]")
    ax.set_title("Desired (solid) vs measured (dotted) cable lengths")
    ax.grid(True, alpha=0.3)
    if trajs:
        ax.legend(fontsize=7, ncol=2)
    fig.savefig(out_dir / "cable_lengths.png", dpi=110)
    plt.close(fig)
    written.append("cable_lengths.png")

    fig, ax = plt.subplots(figsize=(9, 5))
    te = summary["tensions"]
    if js and any(len(r.msg.effort) for r in js):
        tj = np.array([_stamp(r.msg.header) - (t0 or 0.0) for r in js])
        width = max(len(r.msg.effort) for r in js)
        eff = np.array([list(r.msg.effort) + [np.nan] * (width - len(r.msg.effort)) for r in js])
        names = list(js[-1].msg.name)
        for k in range(eff.shape[1]):
            ax.plot(tj, eff[:, k], lw=1.0, label=names[k] if k < len(names) else f"cable_{k + 1}")
    ax.axhline(te["t_min_n"], color="k", ls="--", lw=1, label="t_min")
    ax.axhline(te["t_max_n"], color="k", ls="-.", lw=1, label="t_max")
    ax.set_xlabel("trajectory time [s]")
    ax.set_ylabel("tension [N]")
    ax.set_title("Cable tensions and their bounds")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    fig.savefig(out_dir / "tensions.png", dpi=110)
    plt.close(fig)
    written.append("tensions.png")
    return written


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
