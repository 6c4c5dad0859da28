"""cdpr_interfaces across processes: PlanPath and EvaluatePose over DDS, nested fields intact.

The server (helpers/echo_interfaces_server.py) answers with a documented function of each
request; the expected responses here are computed from that specification, independently of
the server's code. Also checks what colcon installed: the ament index entries, the generated
constants against the .srv sources, console scripts and the installed config tree.
"""
from __future__ import annotations

import importlib.metadata
import json
import math
import re
from pathlib import Path

import pytest
from cdpr_interfaces.action import ComputePath, FollowCableTrajectory
from cdpr_interfaces.msg import ControllerStatus, Margins, Obstacle, PlannerStats, SceneOperation
from cdpr_interfaces.srv import ApplyScene, CheckPath, EvaluatePose, PlanPath
from geometry_msgs.msg import Point, Pose, Quaternion
from shape_msgs.msg import SolidPrimitive

REPO = Path(__file__).resolve().parents[2]
INSTALL = REPO / "install"
SRC_INTERFACES = REPO / "src" / "cdpr_interfaces"

ENTRY_POINTS = {
    "cdpr_model": ["model_node", "workspace_map"],
    "cdpr_planner": ["planner_node"],
    "cdpr_controller_sim": ["controller_node"],
    "cdpr_bringup": ["bringup", "recorder_node", "cdpr-replay", "cdpr-review", "cdpr-go", "demo", "viz_node"],
}

# A request exercising every kind of nested field: poses, a list of obstacles with each
# primitive type, unsigned/float scalars, strings.
START = {"position": {"x": 1.8, "y": 0.4, "z": 0.1}, "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}
GOAL = {"position": {"x": 1.8, "y": 3.6, "z": 0.4},
        "orientation": {"x": 0.0, "y": 0.0, "z": math.sin(0.25), "w": math.cos(0.25)}}
OBSTACLES = [
    {"id": "box_07", "shape": {"type": SolidPrimitive.BOX, "dimensions": [0.3, 0.4, 1.2]},
     "pose": {"position": {"x": 1.0, "y": 2.0, "z": 0.6}, "orientation": {"w": 1.0}}},
    {"id": "ball", "shape": {"type": SolidPrimitive.SPHERE, "dimensions": [0.25]},
     "pose": {"position": {"x": 2.5, "y": 1.5, "z": 1.0}, "orientation": {"w": 1.0}}},
    {"id": "pillar", "shape": {"type": SolidPrimitive.CYLINDER, "dimensions": [2.0, 0.1]},
     "pose": {"position": {"x": 0.5, "y": 3.0, "z": 1.0}, "orientation": {"z": 1.0, "w": 0.0}}},
]
PLAN_REQUEST = {"start": START, "goal": GOAL, "scenario": "icra2021", "extra_obstacles": OBSTACLES,
                "seed": 4_000_000_000, "time_limit": 12.5, "objective": "capacity", "anytime": True}


def _pose_msg(d: dict) -> Pose:
    o = {"x": 0.0, "y": 0.0, "z": 0.0, "w": 0.0, **d["orientation"]}
    return Pose(position=Point(**d["position"]), orientation=Quaternion(**o))


def _plan_request_msg() -> PlanPath.Request:
    req = PlanPath.Request()
    req.start, req.goal = _pose_msg(START), _pose_msg(GOAL)
    req.scenario = PLAN_REQUEST["scenario"]
    req.extra_obstacles = [Obstacle(id=o["id"], shape=SolidPrimitive(type=o["shape"]["type"],
                                                                      dimensions=o["shape"]["dimensions"]),
                                    pose=_pose_msg(o["pose"])) for o in OBSTACLES]
    req.seed, req.time_limit = PLAN_REQUEST["seed"], PLAN_REQUEST["time_limit"]
    req.objective, req.anytime = PLAN_REQUEST["objective"], PLAN_REQUEST["anytime"]
    return req


def _xyz(d: dict) -> tuple[float, float, float]:
    return d["x"], d["y"], d["z"]


def _quat(d: dict) -> tuple[float, float, float, float]:
    return tuple(d.get(k, 0.0) for k in ("x", "y", "z", "w"))  # type: ignore[return-value]


def check_plan_response(resp: dict) -> None:
    """Compare a PlanPath response (as nested dicts) with the echo server's specification."""
    k_count = 5
    assert resp["error_code"] == 0
    assert resp["message"] == "echo icra2021 box_07,ball,pillar"

    raw = resp["raw_path"]
    assert raw["header"]["frame_id"] == "cdpr_base"
    expected_raw = [START] + [o["pose"] for o in OBSTACLES] + [GOAL]
    assert len(raw["poses"]) == len(expected_raw) == 5
    for got, want in zip(raw["poses"], expected_raw):
        assert got["header"]["frame_id"] == "cdpr_base"
        assert _xyz(got["pose"]["position"]) == pytest.approx(_xyz(want["position"]), abs=0)
        assert _quat(got["pose"]["orientation"]) == pytest.approx(_quat(want["orientation"]), abs=0)

    smooth = resp["smoothed_path"]["poses"]
    assert len(smooth) == k_count
    s, g = _xyz(START["position"]), _xyz(GOAL["position"])
    for k, got in enumerate(smooth):
        f = k / (k_count - 1)
        assert _xyz(got["pose"]["position"]) == pytest.approx([a + (b - a) * f for a, b in zip(s, g)], abs=1e-12)
        assert _quat(got["pose"]["orientation"]) == pytest.approx(_quat(GOAL["orientation"]), abs=0)

    traj = resp["trajectory"]
    assert traj["joint_names"] == [f"cable_{j}" for j in range(1, 9)]
    assert len(traj["points"]) == k_count
    for k, pt in enumerate(traj["points"]):
        assert pt["positions"] == pytest.approx([1.0 + 0.1 * k + 0.01 * j for j in range(8)], abs=1e-12)
        assert pt["velocities"] == pytest.approx([0.1 * j for j in range(8)], abs=1e-12)
        assert pt["accelerations"] == [] and pt["effort"] == []
        assert (pt["time_from_start"]["sec"], pt["time_from_start"]["nanosec"]) == (k, 250_000_000)

    assert len(resp["margins"]) == k_count
    for k, m in enumerate(resp["margins"]):
        assert (m["capacity"], m["capacity_raw"], m["dexterity"], m["global_index"]) == pytest.approx(
            (0.1 * k, 10.0 * k, 0.05 * k, 0.15 * k), abs=1e-12)
        assert m["wrench_feasible"] is (k % 2 == 0)

    st = resp["stats"]
    assert st["seed"] == 4_000_000_000  # > 2**31: the uint32 survives
    assert st["objective"] == "capacity"
    assert st["iterations"] == 1003
    assert st["tree_size"] == 2**20 + 1
    assert st["state_checks"] == 2**40 + 3  # needs the uint64
    assert st["planning_time"] == 12.5
    assert (st["raw_path_nodes"], st["smoothed_path_nodes"]) == (5, 5)
    assert st["path_length"] == pytest.approx(math.dist(s, g), abs=1e-12)
    assert st["min_cable_obstacle_clearance"] == pytest.approx(0.3 + 0.4 + 1.2 + 0.25 + 2.0 + 0.1, abs=1e-12)
    assert st["motion_checks"] == 0 and st["mean_capacity"] == 0.0  # defaults left alone


def _msg_to_dict(msg):
    if hasattr(msg, "get_fields_and_field_types"):
        return {name: _msg_to_dict(getattr(msg, name)) for name in msg.get_fields_and_field_types()}
    if isinstance(msg, (list, tuple)) or type(msg).__name__ in ("array", "ndarray"):
        return [_msg_to_dict(x) for x in msg]
    return msg


# --------------------------------------------------------------------------------------------
def _srv_constants(path: Path) -> dict[str, int]:
    """int32 NAME=VALUE lines of a .srv/.msg file (independent of the generated code)."""
    pattern = re.compile(r"^\s*u?int\d+\s+([A-Z_][A-Z0-9_]*)\s*=\s*(-?\d+)", re.MULTILINE)
    return {name: int(value) for name, value in pattern.findall(path.read_text())}


def test_ament_index_lists_the_interfaces():
    index = INSTALL / "cdpr_interfaces" / "share" / "ament_index" / "resource_index"
    listed = set((index / "rosidl_interfaces" / "cdpr_interfaces").read_text().split())
    sources = {p.relative_to(SRC_INTERFACES).as_posix() for p in SRC_INTERFACES.glob("*/*.*") if p.suffix in (".msg", ".srv", ".action")}
    assert {"srv/PlanPath.srv", "srv/EvaluatePose.srv", "msg/Margins.msg", "msg/Obstacle.msg",
            "msg/PlannerStats.msg", "msg/ControllerStatus.msg", "msg/SceneOperation.msg", "msg/PlanningScene.msg",
            "msg/JointTolerance.msg", "srv/ApplyScene.srv", "srv/CheckPath.srv",
            "action/FollowCableTrajectory.action", "action/ComputePath.action"} <= sources
    assert sources <= listed
    assert (index / "packages" / "cdpr_interfaces").is_file()
    share = INSTALL / "cdpr_interfaces" / "share" / "cdpr_interfaces"
    assert (share / "srv" / "PlanPath.srv").read_text() == (SRC_INTERFACES / "srv" / "PlanPath.srv").read_text()
    for pkg in ENTRY_POINTS:
        assert (INSTALL / pkg / "share" / "ament_index" / "resource_index" / "packages" / pkg).is_file(), pkg


@pytest.mark.parametrize("srv_type, source", [(PlanPath, "srv/PlanPath.srv"), (EvaluatePose, "srv/EvaluatePose.srv"),
                                              (ControllerStatus, "msg/ControllerStatus.msg"),
                                              (SceneOperation, "msg/SceneOperation.msg"),
                                              (ApplyScene, "srv/ApplyScene.srv"), (CheckPath, "srv/CheckPath.srv"),
                                              (FollowCableTrajectory, "action/FollowCableTrajectory.action"),
                                              (ComputePath, "action/ComputePath.action")])
def test_generated_constants_match_sources(srv_type, source):
    constants = _srv_constants(SRC_INTERFACES / source)
    holder = srv_type.Result if hasattr(srv_type, "Result") else (
        srv_type.Response if hasattr(srv_type, "Response") else srv_type)
    assert len(constants) >= 3
    for name, value in constants.items():
        assert getattr(holder, name) == value, name


def test_message_defaults_and_types():
    m = Margins()
    assert (m.capacity, m.capacity_raw, m.dexterity, m.global_index, m.wrench_feasible) == (0.0, 0.0, 0.0, 0.0, False)
    fields = PlannerStats.get_fields_and_field_types()
    assert (fields["seed"], fields["state_checks"], fields["planning_time"]) == ("uint32", "uint64", "double")
    req = PlanPath.Request()
    # geometry_msgs/Quaternion defaults to w = 1, so a request that leaves start/goal out (or a
    # `ros2 service call` YAML without them) carries the pose (0,0,0 | 0,0,0,1), not an
    # all-zero quaternion: servers must read that exact pose as "scenario default" too.
    for pose in (req.start, req.goal):
        assert (pose.position.x, pose.position.y, pose.position.z) == (0.0, 0.0, 0.0)
        assert (pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w) == (0.0, 0.0, 0.0, 1.0)
    assert (req.seed, req.time_limit, req.objective, req.scenario, req.anytime) == (0, 0.0, "", "", False)


def test_plan_path_between_two_processes(launch, helper_cmd, tmp_path):
    launch(helper_cmd("echo_interfaces_server.py"), "server", ready_line="READY")
    request_file, out_file = tmp_path / "request.json", tmp_path / "response.json"
    request_file.write_text(json.dumps(PLAN_REQUEST))
    client = launch(helper_cmd("interfaces_client.py", "plan", str(request_file), str(out_file), "--timeout", "30"),
                    "client")
    assert client.wait(timeout=60) == 0, client.log_text()
    check_plan_response(json.loads(out_file.read_text()))


def test_evaluate_pose_between_two_processes(launch, helper_cmd, tmp_path):
    launch(helper_cmd("echo_interfaces_server.py"), "server", ready_line="READY")
    request = {"pose": {"position": {"x": 1.0, "y": 2.0, "z": 2.0}, "orientation": {"w": 1.0}}, "scenario": "collide"}
    (tmp_path / "req.json").write_text(json.dumps(request))
    client = launch(helper_cmd("interfaces_client.py", "evaluate", str(tmp_path / "req.json"),
                               str(tmp_path / "resp.json")), "client")
    assert client.wait(timeout=60) == 0, client.log_text()
    resp = json.loads((tmp_path / "resp.json").read_text())
    assert resp["error_code"] == 0
    assert resp["cable_names"] == [f"cable_{j}" for j in range(1, 9)]
    assert resp["cable_lengths"] == pytest.approx([3.0 + j for j in range(8)], abs=1e-12)  # |(1,2,2)| = 3
    assert (resp["margins"]["capacity"], resp["margins"]["dexterity"], resp["margins"]["capacity_raw"],
            resp["margins"]["global_index"], resp["margins"]["wrench_feasible"]) == (1.0, 2.0, 2.0, 3.0, True)
    assert resp["in_collision"] is True and resp["collisions"] == ["cable_3/box_07"]
    assert resp["min_cable_platform_clearance"] == -1.0


def test_plan_path_from_the_test_node(launch, helper_cmd, ros_node):
    launch(helper_cmd("echo_interfaces_server.py", "--plan-service", "/echo/plan"), "server", ready_line="READY")
    client = ros_node.create_client(PlanPath, "/echo/plan")
    response = ros_node.call_service(client, _plan_request_msg(), timeout=30)
    check_plan_response(_msg_to_dict(response))

    bad = PlanPath.Request(objective="shortest")
    response = ros_node.call_service(client, bad, timeout=30)
    assert response.error_code == PlanPath.Response.UNKNOWN_OBJECTIVE == 3
    assert "shortest" in response.message


def test_evaluate_pose_from_the_test_node(launch, helper_cmd, ros_node):
    launch(helper_cmd("echo_interfaces_server.py"), "server", ready_line="READY")
    client = ros_node.create_client(EvaluatePose, "/cdpr/evaluate_pose")
    ok = ros_node.call_service(client, EvaluatePose.Request(
        pose=Pose(position=Point(x=-0.6, y=0.0, z=0.8), orientation=Quaternion(w=1.0))), timeout=30)
    assert ok.error_code == EvaluatePose.Response.SUCCESS
    assert list(ok.cable_lengths) == pytest.approx([1.0 + j for j in range(8)], abs=1e-12)
    assert ok.margins.wrench_feasible is False and ok.in_collision is False and list(ok.collisions) == []
    assert (ok.min_cable_obstacle_clearance, ok.min_platform_obstacle_clearance, ok.min_cable_cable_clearance,
            ok.min_cable_platform_clearance) == (0.25, 0.5, 0.75, 1.0)
    bad = ros_node.call_service(client, EvaluatePose.Request(pose=Pose(orientation=Quaternion(w=2.0))), timeout=30)
    assert bad.error_code == EvaluatePose.Response.MALFORMED_REQUEST == 1
    assert list(bad.cable_lengths) == []


def test_console_scripts_and_config_are_installed():
    for pkg, exes in ENTRY_POINTS.items():
        for exe in exes:
            path = INSTALL / pkg / "lib" / pkg / exe
            assert path.is_file() and path.stat().st_mode & 0o111, path
            assert path.read_text().startswith(f"#!{REPO}/.venv/bin/python"), path
        dist = importlib.metadata.distribution(pkg)
        scripts = {ep.name: ep.value for ep in dist.entry_points if ep.group == "console_scripts"}
        module = {"cdpr-replay": "replay", "cdpr-review": "review", "cdpr-go": "go"}
        assert scripts == {exe: f"{pkg}.{module.get(exe, exe)}:main" for exe in exes}
    installed = INSTALL / "cdpr_model" / "share" / "cdpr_model" / "config"
    for src in (REPO / "config").rglob("*.yaml"):
        dst = installed / src.relative_to(REPO / "config")
        assert dst.is_file(), dst
        assert dst.read_bytes() == src.read_bytes()
