"""Synthetic recorded runs for the review tests: messages serialized with rosbags (independent
of the code under test), written with closed-form values the tests can check against."""
from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.base import Nodetype

from cdpr_bringup.bagdir import BagWriter, qos_profile

REPO = Path(__file__).resolve().parents[3]
BASE_NS = 1_800_000_000_000_000_000
SIM_T0 = 100.0          # sim clock at trajectory start [s]
DURATION = 5.0          # trajectory duration [s]
M = 8
OFFSETS = np.array([0.001 * (k + 1) for k in range(M)])   # measured - desired [m], per cable


def desired_length(k: int, t: float) -> float:
    return 2.0 + 0.1 * k + 0.04 * t


_BASE_DEFAULTS = {"bool": False, "string": ""}


@pytest.fixture(scope="session")
def typestore():
    store = get_typestore(Stores.ROS2_JAZZY)
    types: dict = {}
    for name in ("Margins", "ControllerStatus"):
        text = (REPO / "src" / "cdpr_interfaces" / "msg" / f"{name}.msg").read_text()
        types.update(get_types_from_msg(text, f"cdpr_interfaces/msg/{name}"))
    store.register(types)
    return store


def make(ts, typename: str, **kw: Any):
    """A rosbags message with every field not given set to its zero value."""
    fields = {}
    for name, (nt, desc) in ts.fielddefs[typename][1]:
        if name in kw:
            fields[name] = kw[name]
            continue
        if nt == Nodetype.BASE:
            base = desc[0]
            fields[name] = _BASE_DEFAULTS.get(base, 0.0 if base.startswith("float") else 0)
        elif nt == Nodetype.NAME:
            fields[name] = make(ts, desc)
        elif nt == Nodetype.ARRAY:
            (snt, sdesc), n = desc
            if snt == Nodetype.BASE:
                dt = np.float64 if sdesc[0].startswith("float") else np.uint8 if sdesc[0] in ("uint8", "byte", "char") else np.int64
                fields[name] = np.zeros(n, dtype=dt) if sdesc[0] != "string" else [""] * n
            else:
                fields[name] = [make(ts, sdesc) for _ in range(n)]
        else:  # sequence
            (snt, sdesc), _ = desc
            if snt == Nodetype.BASE and sdesc[0] not in ("string", "bool"):
                dt = np.float64 if sdesc[0].startswith("float") else np.uint8 if sdesc[0] in ("uint8", "byte", "char") else np.int64
                fields[name] = np.zeros(0, dtype=dt)
            else:
                fields[name] = []
    return ts.types[typename](**fields)


def stamp(ts, t: float):
    sec = math.floor(t)
    return make(ts, "builtin_interfaces/msg/Time", sec=int(sec), nanosec=int(round((t - sec) * 1e9)) % 1_000_000_000)


def header(ts, t: float, frame: str = "cdpr_base"):
    return make(ts, "std_msgs/msg/Header", stamp=stamp(ts, t), frame_id=frame)


def pose(ts, xyz):
    return make(ts, "geometry_msgs/msg/Pose",
                position=make(ts, "geometry_msgs/msg/Point", x=float(xyz[0]), y=float(xyz[1]), z=float(xyz[2])),
                orientation=make(ts, "geometry_msgs/msg/Quaternion", w=1.0))


PLAN_STATS = {"seed": 7, "objective": "combined", "iterations": 321, "tree_size": 150, "state_checks": 4000,
              "motion_checks": 900, "margin_evaluations": 12000, "planning_time": 1.25, "postprocess_time": 0.2,
              "timing_time": 0.05, "total_time": 1.5, "best_cost": 6.5, "raw_path_nodes": 40,
              "smoothed_path_nodes": 6, "raw_path_length": 3.5, "path_length": 3.2,
              "trajectory_duration": DURATION, "mean_capacity": 0.31, "min_capacity": 0.12,
              "mean_dexterity": 0.09, "min_dexterity": 0.05, "mean_global_index": 0.40,
              "min_cable_obstacle_clearance": 0.041, "min_platform_obstacle_clearance": 0.25,
              "min_cable_cable_clearance": 0.03}
START = [1.8, 0.4, 0.1, 0.0, 0.0, 0.0, 1.0]
GOAL = [1.8, 3.6, 0.1, 0.0, 0.0, 0.0, 1.0]
# as planner_node publishes it: the request, then what was used
PLAN_QUERY = {"start": [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0], "goal": GOAL, "scenario": "", "extra_obstacles": 0,
              "seed": 7, "time_limit": 0.0, "objective": "", "anytime": False, "scenario_used": "icra2021",
              "start_used": START, "goal_used": GOAL}
GEO_OFFSETS = np.array([-0.0001 * (k + 1) for k in range(M)])   # /cdpr/cable_lengths - desired [m]
TRAJ_POINTS = 51


def write_run(ts, bag: Path, topics: set[str] | None = None, finalize: bool = True,
              cable_lengths: bool = False, drop=None) -> dict[str, Any]:
    """Write a synthetic successful run; ``topics`` limits which topics are written;
    ``cable_lengths`` adds the model node's ``/cdpr/cable_lengths`` (desired + GEO_OFFSETS);
    ``drop(topic, t)`` True leaves out that message of the execution (trajectory time t [s]),
    as a recorder that subscribed late or lost messages would."""
    def want(t: str) -> bool:
        return topics is None or t in topics

    exec_t = [None]

    def dropped(topic: str) -> bool:
        return drop is not None and exec_t[0] is not None and drop(topic, exec_t[0])

    info: dict[str, Any] = {}
    w = BagWriter(bag, chunk_size=16 * 1024, chunk_interval=100.0)
    now = [BASE_NS]

    def put(topic: str, msgtype: str, msg, latched: bool = False, dt_ns: int = 1_000_000):
        if not want(topic) or dropped(topic):
            return
        if not w.has_topic(topic):
            w.add_topic(topic, msgtype, offered_qos=[qos_profile(durability="transient_local" if latched else "volatile")])
        now[0] += dt_ns
        w.write(topic, bytes(ts.serialize_cdr(msg, msgtype)), now[0])

    S = "std_msgs/msg/String"
    req = {k: v for k, v in PLAN_QUERY.items() if not k.endswith("_used")}
    put("/cdpr/plan_events", S, make(ts, S, data=json.dumps({"event": "request", "request": 1, **req})), True)
    put("/cdpr/plan_events", S, make(ts, S, data=json.dumps({
        "event": "response", "request": 1, "query": PLAN_QUERY, "error_code": 0, "message": "path found",
        "stats": PLAN_STATS, "iterations": PLAN_STATS["iterations"], "total_time": PLAN_STATS["total_time"],
        "smoothed_poses": 33, "trajectory_points": TRAJ_POINTS})), True)
    line = np.array([[1.8, 0.4 + 3.2 * s, 0.1] for s in np.linspace(0, 1, 33)])
    ps = [make(ts, "geometry_msgs/msg/PoseStamped", header=header(ts, 0.0), pose=pose(ts, p)) for p in line]
    put("/cdpr/planned_path", "nav_msgs/msg/Path", make(ts, "nav_msgs/msg/Path", header=header(ts, 0.0), poses=ps), True)
    times = np.linspace(0.0, DURATION, TRAJ_POINTS)
    pts = []
    for t in times:
        sec = math.floor(t)
        pts.append(make(ts, "trajectory_msgs/msg/JointTrajectoryPoint",
                        positions=np.array([desired_length(k, t) for k in range(M)]),
                        velocities=np.full(M, 0.04),
                        time_from_start=make(ts, "builtin_interfaces/msg/Duration", sec=int(sec),
                                             nanosec=int(round((t - sec) * 1e9)) % 1_000_000_000)))
    names = [f"cable_{k + 1}" for k in range(M)]
    put("/cdpr/cable_trajectory", "trajectory_msgs/msg/JointTrajectory",
        make(ts, "trajectory_msgs/msg/JointTrajectory", header=header(ts, 0.0), joint_names=names, points=pts), True)
    cube = make(ts, "visualization_msgs/msg/Marker", header=header(ts, 0.0), ns="obstacles", id=1, type=1, action=0,
                pose=pose(ts, [1.0, 2.0, 0.5]), scale=make(ts, "geometry_msgs/msg/Vector3", x=0.2, y=0.3, z=1.0),
                color=make(ts, "std_msgs/msg/ColorRGBA", r=0.5, g=0.5, b=0.5, a=1.0))
    put("/cdpr/scene", "visualization_msgs/msg/MarkerArray", make(ts, "visualization_msgs/msg/MarkerArray", markers=[cube]), True)

    CS = "cdpr_interfaces/msg/ControllerStatus"
    n_js = 0
    low_effort_at = 123
    for i in range(501):
        t = i * 0.01
        exec_t[0] = t
        simt = SIM_T0 + t
        put("/clock", "rosgraph_msgs/msg/Clock", make(ts, "rosgraph_msgs/msg/Clock", clock=stamp(ts, simt)))
        effort = np.array([20.0 + k + 10.0 * t / DURATION for k in range(M)])
        if i == low_effort_at:
            effort[3] = 0.5
        put("/cdpr/joint_states", "sensor_msgs/msg/JointState",
            make(ts, "sensor_msgs/msg/JointState", header=header(ts, simt), name=names,
                 position=np.array([desired_length(k, t) for k in range(M)]) + OFFSETS,
                 velocity=np.full(M, 0.04), effort=effort))
        n_js += 1
        if cable_lengths and i % 2 == 0:
            put("/cdpr/cable_lengths", "sensor_msgs/msg/JointState",
                make(ts, "sensor_msgs/msg/JointState", header=header(ts, simt), name=names,
                     position=np.array([desired_length(k, t) for k in range(M)]) + GEO_OFFSETS))
        if i % 10 == 0:
            xyz = [1.8, 0.4 + 3.2 * t / DURATION, 0.1]
            put("/cdpr/platform_pose", "geometry_msgs/msg/PoseStamped",
                make(ts, "geometry_msgs/msg/PoseStamped", header=header(ts, simt), pose=pose(ts, xyz)))
            cap = 0.2 if (i // 10) % 2 == 0 else 0.4
            put("/cdpr/margins", "cdpr_interfaces/msg/Margins",
                make(ts, "cdpr_interfaces/msg/Margins", header=header(ts, simt), capacity=cap, capacity_raw=cap * 44.8,
                     dexterity=0.1, global_index=cap + 0.1, wrench_feasible=True))
            put("/cdpr/controller_status", CS, make(ts, CS, header=header(ts, simt), state=1, state_name="RUNNING",
                                                    progress=t / DURATION, sim_time=t))
    exec_t[0] = None
    put("/cdpr/controller_status", CS, make(
        ts, CS, header=header(ts, SIM_T0 + DURATION + 0.5), state=2, state_name="SUCCEEDED", progress=1.0,
        sim_time=DURATION + 0.5, tracking_error_rms=0.0049, tracking_error_max=0.0081, min_tension=0.5,
        max_tension=37.0, comparison_valid=True, planned_mean_capacity=0.31, executed_mean_capacity=0.30,
        planned_mean_dexterity=0.09, executed_mean_dexterity=0.1, planned_min_cable_obstacle_clearance=0.041,
        executed_min_cable_obstacle_clearance=0.038, planned_min_platform_obstacle_clearance=0.25,
        executed_min_platform_obstacle_clearance=0.24))
    if finalize:
        w.close()
    else:
        w.flush()  # everything on disk, but no summary/footer: as after a SIGKILL
        w._file.flush()
    info["joint_states"] = n_js
    info["writer"] = w
    return info


class _Synthetic:
    """What the tests need from this module (conftest is not importable under importlib mode)."""

    SIM_T0 = SIM_T0
    DURATION = DURATION
    OFFSETS = OFFSETS
    PLAN_STATS = PLAN_STATS
    PLAN_QUERY = PLAN_QUERY
    GEO_OFFSETS = GEO_OFFSETS
    TRAJ_POINTS = TRAJ_POINTS
    M = M

    def __init__(self, ts):
        self.ts = ts

    def write_run(self, bag: Path, topics: set[str] | None = None, finalize: bool = True,
                  cable_lengths: bool = False, drop=None) -> dict[str, Any]:
        return write_run(self.ts, bag, topics, finalize, cable_lengths, drop)


@pytest.fixture
def synthetic(typestore):
    return _Synthetic(typestore)
