"""The run's summary (``summary.json``): bag, planning, executed path, controller, margins,
tracking, tensions and clearances. Keys are documented in docs/recording.md."""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from .common import (BagContents, Recorded, find_key, finite, in_trajectory_window, path_length, plan_events,
                     pose_xyz, stamp_s, tension_bounds, trajectory_arrays, trajectory_span, trajectory_start_offset)
from .load import CONTROLLER_STATES, EXPECTED_TOPICS, PLAN_ERROR_NAMES
from .scene import scene_block
from .series import executed_margin_series, length_series, planned_margin_series

#: The executed path must start within this distance [m] of the planned path's start.
START_TOLERANCE_M = 0.02
#: A stamped stream misses messages when two consecutive header stamps (sim time) are further
#: apart than this many times its median period (and than MIN_GAP_S), or when it starts/ends
#: that far inside the trajectory's time span.
GAP_PERIODS = 10.0
MIN_GAP_S = 0.05
#: High-rate stamped topics checked for gaps during the trajectory.
STREAMS = {"/cdpr/platform_pose": "largest_pose_gap_s", "/cdpr/joint_states": "largest_joint_state_gap_s"}


def summarize(contents: BagContents, t_bounds: tuple[float, float] | None = None) -> dict[str, Any]:
    """The run's summary as a JSON-ready dict (keys documented in docs/recording.md)."""
    notes: list[str] = []
    bag = _bag_block(contents, notes)
    planning, last, stats = _planning_block(contents, notes)
    planned_xyz = _planned_xyz(contents)
    executed = _executed_block(contents, planned_xyz)
    statuses = contents.get("/cdpr/controller_status")
    final = statuses[-1].msg if statuses else None
    controller = _controller_block(contents, statuses, notes)
    margins = _margins_block(contents, statuses, final, stats, notes)
    tracking = _tracking(contents, statuses)
    if final is not None:
        tracking["controller_rms_m"] = float(final.tracking_error_rms)
        tracking["controller_max_m"] = float(final.tracking_error_max)
    else:
        tracking.setdefault("controller_rms_m", None)
        tracking.setdefault("controller_max_m", None)
    tensions = _tensions_block(contents, final, t_bounds, notes)
    clearances = _clearances_block(final, stats)
    recording = _recording_block(contents, statuses, planned_xyz, planning, notes)
    scene = scene_block(contents)

    executed_ok = controller.get("final_state") == "SUCCEEDED"
    success = bool(planning.get("success")) and executed_ok and recording["complete"]
    return {"success": success, "plan_succeeded": planning.get("success"), "execution_succeeded":
            executed_ok if final is not None else None, "bag": bag, "planning": planning,
            "executed_path": executed, "controller": controller, "margins": margins, "tracking": tracking,
            "tensions": tensions, "clearances": clearances, "recording": recording, "scene": scene, "notes": notes,
            "plots": []}


def _recording_block(contents: BagContents, statuses: list[Recorded], planned_xyz: np.ndarray,
                     planning: dict[str, Any], notes: list[str]) -> dict[str, Any]:
    """Is the recording whole? Every file of the bag must read whole (no damage, as many messages
    as its summary says: :mod:`cdpr_bringup.bagread`); the executed path (``/cdpr/platform_pose``
    inside the trajectory's time span) must start at the planned path's start, and the high-rate
    streams must cover the span without gaps (header stamps, i.e. sim time: independent of the
    real-time factor). A recorder that subscribed late, or lost messages, or a bag damaged
    afterwards fails this; so does the run's ``success``."""
    # damage that cost messages (or an unknown number) makes the recording incomplete; damage read
    # around without loss (e.g. a chunk read through the index) is a note of the bag block
    problems: list[str] = [f"the bag is damaged or short: {c.describe()}" for c in contents.checks
                           if c.lost or (c.lost is None and c.damage)]
    out: dict[str, Any] = {"complete": not problems, "problems": problems, "executed_start_offset_m": None,
                           **{key: None for key in STREAMS.values()}}
    if not planning.get("success"):
        notes.extend(f"recording incomplete: {p}" for p in problems)
        return out                  # nothing was to be executed: nothing (more) to miss
    poses = in_trajectory_window(contents, contents.get("/cdpr/platform_pose"), statuses)
    if not poses:
        problems.append("no /cdpr/platform_pose during the trajectory: the executed path is not recorded")
    elif len(planned_xyz):
        first = np.array(pose_xyz(poses[0].msg.pose))
        off = float(np.linalg.norm(first - planned_xyz[0]))
        out["executed_start_offset_m"] = off
        if off > START_TOLERANCE_M:
            problems.append(f"the executed path starts {off:.3f} m from the planned start "
                            f"(> {START_TOLERANCE_M} m): the recording misses its beginning")
    span = trajectory_span(contents, statuses)
    for topic, key in STREAMS.items():
        msgs = in_trajectory_window(contents, contents.get(topic), statuses)
        if len(msgs) < 2 or span is None:
            continue
        t0, a, b = span
        t = np.array([stamp_s(r.msg.header) - t0 for r in msgs], dtype=float)
        t.sort()
        period = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
        limit = max(GAP_PERIODS * period, MIN_GAP_S)
        gaps = np.diff(np.concatenate([[a], t, [b]]))
        k = int(np.argmax(gaps))
        out[key] = float(gaps[k])
        if gaps[k] > limit:
            where = ("at the start" if k == 0 else "at the end" if k == len(gaps) - 1 else
                     f"after trajectory time {t[k - 1]:.3f} s")
            problems.append(f"{topic} misses messages: a gap of {gaps[k]:.3f} s (sim) {where} "
                            f"(> {limit:.3f} s = {GAP_PERIODS:g} periods of {period:.4f} s)")
    out["complete"] = not problems
    notes.extend(f"recording incomplete: {p}" for p in problems)
    return out


def _bag_block(contents: BagContents, notes: list[str]) -> dict[str, Any]:
    """Topics, counts and time span of the bag; notes on missing or undecodable topics."""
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
    for c in contents.checks:
        if c.damage and c.lost == 0:
            notes.append(f"bag damaged, every message recovered: {c.describe()}")
    for t in missing:
        notes.append(f"topic {t} not in the bag")
    for t, reason in contents.undecodable.items():
        notes.append(f"topic {t}: {reason}")
    read = [c.read for c in contents.checks]
    expected = [c.expected for c in contents.checks]
    lost = [c.lost for c in contents.checks]
    integrity = {"intact": contents.intact, "read_messages": sum(read),
                 "expected_messages": None if None in expected else sum(e for e in expected if e is not None),
                 "lost_messages": None if None in lost else sum(x for x in lost if x is not None),
                 "files": [c.as_dict() for c in contents.checks]}
    return {"path": str(contents.path), "finalized": contents.finalized, "integrity": integrity,
            "start_time_ns": min(all_t) if all_t else None, "end_time_ns": max(all_t) if all_t else None,
            "duration_s": (max(all_t) - min(all_t)) * 1e-9 if all_t else 0.0,
            "message_count": len(all_t), "topics": topics, "missing_topics": missing,
            "unexpected_types": wrong_type}


def _planning_block(contents: BagContents, notes: list[str]) -> tuple[dict[str, Any], dict | None, dict]:
    """(planning block, last plan response event or None, its statistics dict)."""
    events = plan_events(contents)
    responses = [e for e in events if find_key(e, "error_code") is not None]
    last = responses[-1] if responses else None
    stats = find_key(last, "stats") if last else None
    if last is not None and not isinstance(stats, dict):
        # A flat response event: its numeric fields (iterations, total_time, ...) are the stats.
        stats = {k: v for k, v in last.items() if isinstance(v, (int, float)) and not isinstance(v, bool)
                 and k not in ("error_code", "request")}
    stats = stats if isinstance(stats, dict) else {}
    planning: dict[str, Any] = {"available": last is not None, "events": len(events),
                                "responses": len(responses)}
    if last is not None:
        code = int(find_key(last, "error_code"))
        planning.update(error_code=code, error_name=PLAN_ERROR_NAMES.get(code, f"CODE_{code}"),
                        success=code == 0, message=str(find_key(last, "message") or ""), stats=stats)
    else:
        planning.update(error_code=None, error_name=None, success=None, message="", stats={})
        notes.append("no plan response on /cdpr/plan_events")
    planned_xyz = _planned_xyz(contents)
    planning["planned_path_poses"] = int(len(planned_xyz))
    planning["planned_path_length_m"] = path_length(planned_xyz) if len(planned_xyz) else None
    query = find_key(last, "query") if last is not None else None
    planning["query"] = query if isinstance(query, dict) else {}
    planning.update(_planning_numbers(planning["stats"], planning["query"], last, contents,
                                      planning["planned_path_length_m"]))
    return planning, last, stats


def _planned_xyz(contents: BagContents) -> np.ndarray:
    """(N, 3) positions of the last ``/cdpr/planned_path``."""
    paths = contents.get("/cdpr/planned_path")
    return np.array([pose_xyz(p.pose) for p in paths[-1].msg.poses]).reshape(-1, 3) if paths else np.zeros((0, 3))


def _executed_block(contents: BagContents, planned_xyz: np.ndarray) -> dict[str, Any]:
    poses = contents.get("/cdpr/platform_pose")
    exec_xyz = np.array([pose_xyz(r.msg.pose) for r in poses]) if poses else np.zeros((0, 3))
    return {"poses": int(len(exec_xyz)), "length_m": path_length(exec_xyz) if len(exec_xyz) else None,
            "start_position": exec_xyz[0].tolist() if len(exec_xyz) else None,
            "final_position": exec_xyz[-1].tolist() if len(exec_xyz) else None,
            "final_distance_to_planned_goal_m":
                float(np.linalg.norm(exec_xyz[-1] - planned_xyz[-1])) if len(exec_xyz) and len(planned_xyz) else None}


def _controller_block(contents: BagContents, statuses: list[Recorded], notes: list[str]) -> dict[str, Any]:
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
    controller["trajectory_start_stamp_s"] = trajectory_start_offset(statuses, contents.get("/cdpr/joint_states"))
    return controller


def _margins_block(contents: BagContents, statuses: list[Recorded], final: Any, stats: dict[str, Any],
                   notes: list[str]) -> dict[str, Any]:
    """Margins planned (planner statistics), recomputed along the planned path, and along the
    executed path = inside the trajectory's time window when it is known (the platform rests at
    the start before the plan arrives; those samples are not the path)."""
    exec_series, why = executed_margin_series(contents, statuses)
    if why:
        notes.append(why)
    margins: dict[str, Any] = {
        "planned": {k: finite(stats.get(k)) for k in ("mean_capacity", "min_capacity", "mean_dexterity",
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
    return margins


def _tensions_block(contents: BagContents, final: Any, t_bounds: tuple[float, float] | None,
                    notes: list[str]) -> dict[str, Any]:
    t_min, t_max = t_bounds if t_bounds is not None else tension_bounds()
    efforts = [list(r.msg.effort) for r in contents.get("/cdpr/joint_states") if len(r.msg.effort)]
    e = np.array(efforts, dtype=float) if efforts else np.zeros((0, 0))
    if not e.size:
        notes.append("no tensions (JointState.effort) on /cdpr/joint_states")
    return {"samples": int(e.shape[0]), "t_min_n": t_min, "t_max_n": t_max,
            "min_n": float(e.min()) if e.size else None, "max_n": float(e.max()) if e.size else None,
            "below_min_samples": int(np.any(e < t_min, axis=1).sum()) if e.size else 0,
            "above_max_samples": int(np.any(e > t_max, axis=1).sum()) if e.size else 0,
            "controller_min_n": float(final.min_tension) if final is not None else None,
            "controller_max_n": float(final.max_tension) if final is not None else None}


def _clearances_block(final: Any, st: dict[str, Any]) -> dict[str, Any]:
    clearances = {
        "planned_min_cable_obstacle_m": finite(st.get("min_cable_obstacle_clearance")),
        "planned_min_platform_obstacle_m": finite(st.get("min_platform_obstacle_clearance")),
        "planned_min_cable_cable_m": finite(st.get("min_cable_cable_clearance")),
        "executed_min_cable_obstacle_m": None, "executed_min_platform_obstacle_m": None}
    if final is not None and final.comparison_valid:
        clearances["executed_min_cable_obstacle_m"] = float(final.executed_min_cable_obstacle_clearance)
        clearances["executed_min_platform_obstacle_m"] = float(final.executed_min_platform_obstacle_clearance)
        if clearances["planned_min_cable_obstacle_m"] is None:
            clearances["planned_min_cable_obstacle_m"] = float(final.planned_min_cable_obstacle_clearance)
            clearances["planned_min_platform_obstacle_m"] = float(final.planned_min_platform_obstacle_clearance)
    return clearances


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
            out[key] = finite(v) if isinstance(v, (int, float)) else None
    trajs = contents.get("/cdpr/cable_trajectory")
    times = trajectory_arrays(trajs[-1].msg)[0] if trajs else np.zeros(0)
    points = find_key(event, "trajectory_points") if event is not None else None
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

