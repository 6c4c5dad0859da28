"""The live scene reaches the planner and the controller, over real DDS (issue 23 part 2):

* planner_node plans in model_node's scene and reports its version; a mesh added through
  /cdpr/apply_scene is planned around (dense re-check against the mesh's own triangles:
  tests/unit/collision/mesh_oracle.py, point and segment tests, no convex parts); a request naming
  another scenario plans in that scenario's file (scene_version 0, said in the message);
* a box that appears on the remaining path stops the run (SCENE_CHANGED, which obstacle and
  where), ``cdpr-go --replan`` plans again in the new scene and reaches the goal; an independent
  dense re-check of every executed pose (/cdpr/platform_pose) and of the motions between them
  against the final scene finds no collision;
* a scene change away from the remaining path does not stop the run;
* cdpr-go --replan sends the new plan during the stop, from the rest pose the controller announces
  in its feedback; a Ctrl-C then cancels both goals (the stop ends, the planner's goal is CANCELED).
"""
from __future__ import annotations

import json
import signal
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rclpy")  # collected only in the ROS environment (make test)

from geometry_msgs.msg import Point, PoseStamped  # noqa: E402
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from shape_msgs.msg import Mesh, MeshTriangle, SolidPrimitive  # noqa: E402

from cdpr_interfaces.msg import ControllerStatus, Obstacle, PlanningScene, SceneOperation  # noqa: E402
from cdpr_interfaces.srv import ApplyScene, PlanPath  # noqa: E402
from cdpr_model import RobotModel, Scene  # noqa: E402
from cdpr_model.meshes import TriangleMesh  # noqa: E402
from cdpr_model.rotations import interpolate_poses  # noqa: E402
from cdpr_model.scene_msgs import obstacles_from_planning_scene  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests" / "unit" / "collision"))
import mesh_oracle as mo  # noqa: E402

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                     history=HistoryPolicy.KEEP_LAST)
STREAM = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)
START, GOAL = (1.8, 0.4, 0.1), (1.8, 3.6, 0.1)


def _box(oid, pos, size):
    ob = Obstacle()
    ob.id = oid
    ob.shape.type = SolidPrimitive.BOX
    ob.shape.dimensions = [float(size)] * 3
    ob.pose.position.x, ob.pose.position.y, ob.pose.position.z = (float(v) for v in pos)
    ob.pose.orientation.w = 1.0
    return ob


def _apply(ros_node, client, *obstacles, kind=SceneOperation.ADD):
    req = ApplyScene.Request(operations=[SceneOperation(operation=kind, obstacle=o) for o in obstacles])
    return ros_node.call_service(client, req, timeout=60)


def _plan(ros_node, client, start=START, goal=GOAL, scenario="", seed=1, time_limit=30.0):
    req = PlanPath.Request()
    req.start.position.x, req.start.position.y, req.start.position.z = start
    req.start.orientation.w = 1.0
    req.goal.position.x, req.goal.position.y, req.goal.position.z = goal
    req.goal.orientation.w = 1.0
    req.scenario, req.seed, req.time_limit = scenario, seed, time_limit
    return ros_node.call_service(client, req, timeout=240)


def _intrude(ros_node, apply_cli, planned):
    """ADD a 0.2 m box on the remaining planned path ``planned (N, 7)``: the first point from 65 %
    of its arc length on where the scene owner accepts it (not overlapping the platform or a cable
    now); the scene version, or None."""
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(planned[:, :3], axis=0), axis=1))])
    for f in (0.7, 0.75, 0.65, 0.8, 0.6, 0.85):
        centre = [float(np.interp(f * arc[-1], arc, planned[:, i])) for i in range(3)]
        r = _apply(ros_node, apply_cli, _box("intruder", centre, 0.2))
        if list(r.codes) == [0]:
            return r.version
    return None


def _dense(path, step=0.005):
    return np.concatenate([interpolate_poses(a, b, np.linspace(0, 1, max(2, int(np.ceil(
        np.linalg.norm(b[:3] - a[:3]) / step)) + 1))[:-1]) for a, b in zip(path[:-1], path[1:])] + [path[-1:]])


def _poses(path_msg):
    return np.array([[p.pose.position.x, p.pose.position.y, p.pose.position.z, p.pose.orientation.x,
                      p.pose.orientation.y, p.pose.orientation.z, p.pose.orientation.w] for p in path_msg.poses])


def test_the_planner_plans_around_a_mesh_added_to_the_live_scene(launch, node_cmd, ros_node):
    scenes = ros_node.collect(PlanningScene, "/cdpr/planning_scene", LATCHED)
    launch(node_cmd("cdpr_model", "model_node") + ["--ros-args", "-p", "scenario:=empty"], "model",
           ready_line="model_node ready", timeout=60)
    planner = launch(node_cmd("cdpr_planner", "planner_node") + ["--ros-args", "-p", "scenario:=empty"], "planner",
                     ready_line="planner_node ready", timeout=120)
    apply_cli = ros_node.create_client(ApplyScene, "/cdpr/apply_scene")
    plan_cli = ros_node.create_client(PlanPath, "/cdpr/plan_path")
    assert ros_node.spin_until(lambda: scenes and scenes[-1].version == 1, 30)
    # the planner's own subscription gets the latched scene after discovery, not with its "ready"
    launch.wait_for_line(planner, "planning scene v1", timeout=60)

    # 1. the scene owner's scene v1 (the scenario as loaded): the planner reports it
    res = _plan(ros_node, plan_cli)
    assert res.error_code == 0 and res.stats.scene_version == 1, res.message

    # 2. ADD the machine part (an STL, as shape_msgs/Mesh) across the straight line
    mesh = TriangleMesh.load(ROOT / "config" / "scenarios" / "meshes" / "machine_part.stl")
    ob = Obstacle()
    ob.id = "fixture"
    ob.mesh = Mesh(vertices=[Point(x=x, y=y, z=z) for x, y, z in mesh.vertices.tolist()],
                   triangles=[MeshTriangle(vertex_indices=t) for t in mesh.triangles.astype(np.uint32)])
    ob.pose.position.x, ob.pose.position.y = 1.8, 2.0
    ob.pose.orientation.z, ob.pose.orientation.w = float(np.sin(0.1)), float(np.cos(0.1))
    r = _apply(ros_node, apply_cli, ob)
    assert list(r.codes) == [0] and r.version == 2, r.messages
    assert ros_node.spin_until(lambda: scenes[-1].version == 2, 30)
    launch.wait_for_line(planner, "planning scene v2", timeout=60)     # the planner has rebuilt it
    res = _plan(ros_node, plan_cli, seed=2, time_limit=120.0)
    assert res.error_code == 0, res.message
    assert res.stats.scene_version == 2, (res.stats.scene_version, res.message)

    # the dense re-check against the mesh's own triangles (not the convex parts the checks use)
    scene = Scene.load("empty", RobotModel.default())
    final = scene.replace_obstacles(obstacles_from_planning_scene(scenes[-1]))
    fixture = final.obstacle("fixture")
    tri = fixture.mesh.triangle_corners() @ fixture.rotation.T + fixture.pose[:3]
    dense = _dense(_poses(res.smoothed_path))
    r_c, c = final.robot.cable_radius, final.safety_clearance
    clear = np.array([mo.robot_mesh_clearance(final, q, tri, r_c, cutoff=0.05) for q in dense])
    assert clear.min() >= c - 1e-6, clear.min(axis=0)
    straight = interpolate_poses(final.start, final.goal, np.linspace(0, 1, 200))   # the mesh is in the way
    assert min(min(mo.robot_mesh_clearance(final, q, tri, r_c, cutoff=0.05)) for q in straight) < 0

    # 3. a request naming another scenario: planned in that file, scene_version 0, and said so
    res = _plan(ros_node, plan_cli, scenario="icra2021", seed=3)
    assert res.error_code == 0 and res.stats.scene_version == 0, res.message
    assert "is not the live scene's 'empty'" in res.message


def _executed_collision_free(final_scene, poses):
    """Every executed pose free and every motion between consecutive ones free (the scene's own
    exact checks: state_valid + the swept motion check), as a dense independent re-check."""
    p = np.asarray(poses)
    assert final_scene.state_valid(p).all()
    assert final_scene.motion_valid_batch(p[:-1], p[1:]).all()


def test_an_intrusion_stops_the_run_and_cdpr_go_replans_to_the_goal(launch, node_cmd, ros_node, ros_env):
    scenes = ros_node.collect(PlanningScene, "/cdpr/planning_scene", LATCHED)
    statuses = ros_node.collect(ControllerStatus, "/cdpr/controller_status", LATCHED)
    poses = ros_node.collect(PoseStamped, "/cdpr/platform_pose", STREAM)
    from nav_msgs.msg import Path as PathMsg
    paths = ros_node.collect(PathMsg, "/cdpr/planned_path", LATCHED)
    launch(node_cmd("cdpr_model", "model_node"), "model", ready_line="model_node ready", timeout=60)
    launch(node_cmd("cdpr_planner", "planner_node"), "planner", ready_line="planner_node ready", timeout=120)
    launch(node_cmd("cdpr_controller_sim", "controller_node") + ["--ros-args", "-p", "real_time_factor:=1.0"],
           "controller", ready_line="controller_node ready", timeout=60)
    apply_cli = ros_node.create_client(ApplyScene, "/cdpr/apply_scene")
    go = launch(node_cmd("cdpr_bringup", "cdpr-go") + [*map(str, GOAL), "--seed", "1", "--replan", "--quiet"],
                "go")
    # the first plan, then execution under way at 40 %
    assert ros_node.spin_until(lambda: paths, 240), go.log_text()[-3000:]
    first = _poses(paths[-1])
    assert ros_node.spin_until(lambda: statuses and statuses[-1].state_name == "RUNNING"
                               and statuses[-1].progress >= 0.4, 240), go.log_text()[-3000:]
    # a box on the remaining path
    version = _intrude(ros_node, apply_cli, first)
    assert version is not None, "no place on the remaining path accepted the box"
    n_before = len(poses)      # poses received up to the change (model_node refused a box on the robot then)
    assert ros_node.spin_until(lambda: go.poll() is not None, 300), go.log_text()[-4000:]
    assert go.returncode == 0, go.log_text()[-4000:]
    log = go.log_text()
    assert "replan 1/" in log and "SCENE_CHANGED" in log and "intruder" in log, log[-4000:]
    # planned during the stop from the predicted rest pose, and that plan was the one executed
    assert "planning from there now" in log and "replanned during the stop: path of" in log, log[-4000:]
    assert "(sent during the stop, answered" in log and "planning again from the measured pose" not in log, log[-4000:]
    ros_node.spin_for(1.0)
    stop = [s.last_scene_stop for s in statuses if s.last_scene_stop]
    assert stop and "obstacle 'intruder'" in stop[-1] and f"scene v{version}" in stop[-1], stop
    assert statuses[-1].state_name == "SUCCEEDED" and statuses[-1].scene_version == version
    p = poses[-1].pose.position
    np.testing.assert_allclose([p.x, p.y, p.z], GOAL, atol=3e-3)
    # a second plan was published on /cdpr/planned_path, in the new scene
    assert len(paths) >= 2 and not np.array_equal(_poses(paths[-1]), first)
    # no collision: every executed pose and motion from the change on against the final scene (with
    # the box), and those before it against the scene as it was then
    initial = Scene.load("icra2021", RobotModel.default())
    final = initial.replace_obstacles(obstacles_from_planning_scene(scenes[-1]))
    assert "intruder" in [o.id for o in final.obstacles] and scenes[-1].version == version
    executed = np.array([[m.pose.position.x, m.pose.position.y, m.pose.position.z, m.pose.orientation.x,
                          m.pose.orientation.y, m.pose.orientation.z, m.pose.orientation.w] for m in poses])
    assert n_before > 50 and len(executed) - n_before > 100
    _executed_collision_free(initial, executed[:n_before + 1])
    _executed_collision_free(final, executed[n_before:])


def test_a_scene_change_away_from_the_remaining_path_does_not_stop_the_run(launch, node_cmd, ros_node, ros_env):
    statuses = ros_node.collect(ControllerStatus, "/cdpr/controller_status", LATCHED)
    launch(node_cmd("cdpr_model", "model_node"), "model", ready_line="model_node ready", timeout=60)
    launch(node_cmd("cdpr_planner", "planner_node"), "planner", ready_line="planner_node ready", timeout=120)
    launch(node_cmd("cdpr_controller_sim", "controller_node") + ["--ros-args", "-p", "real_time_factor:=1.0"],
           "controller", ready_line="controller_node ready", timeout=60)
    apply_cli = ros_node.create_client(ApplyScene, "/cdpr/apply_scene")
    go = launch(node_cmd("cdpr_bringup", "cdpr-go") + [*map(str, GOAL), "--seed", "1", "--quiet"], "go")
    assert ros_node.spin_until(lambda: statuses and statuses[-1].state_name == "RUNNING"
                               and statuses[-1].progress >= 0.3, 240), go.log_text()[-3000:]
    r = _apply(ros_node, apply_cli, _box("far_away", (3.3, 3.7, 0.15), 0.2))
    assert list(r.codes) == [0], r.messages
    assert ros_node.spin_until(lambda: statuses[-1].scene_version == r.version, 20)
    assert statuses[-1].state_name == "RUNNING"
    assert ros_node.spin_until(lambda: go.poll() is not None, 300), go.log_text()[-4000:]
    assert go.returncode == 0, go.log_text()[-4000:]
    ros_node.spin_for(0.5)
    assert statuses[-1].state_name == "SUCCEEDED" and not statuses[-1].last_scene_stop


def test_ctrl_c_while_replanning_during_the_stop_cancels_both_goals(launch, node_cmd, ros_node, ros_env):
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient
    from std_msgs.msg import String
    from nav_msgs.msg import Path as PathMsg
    statuses = ros_node.collect(ControllerStatus, "/cdpr/controller_status", LATCHED)
    paths = ros_node.collect(PathMsg, "/cdpr/planned_path", LATCHED)
    events = ros_node.collect(String, "/cdpr/plan_events", QoSProfile(
        depth=100, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL,
        history=HistoryPolicy.KEEP_LAST))
    launch(node_cmd("cdpr_model", "model_node"), "model", ready_line="model_node ready", timeout=60)
    launch(node_cmd("cdpr_planner", "planner_node"), "planner", ready_line="planner_node ready", timeout=120)
    launch(node_cmd("cdpr_controller_sim", "controller_node") + ["--ros-args", "-p", "real_time_factor:=1.0"],
           "controller", ready_line="controller_node ready", timeout=60)
    apply_cli = ros_node.create_client(ApplyScene, "/cdpr/apply_scene")
    go = launch(node_cmd("cdpr_bringup", "cdpr-go") + [*map(str, GOAL), "--seed", "1", "--replan", "--quiet"], "go")
    assert ros_node.spin_until(lambda: paths, 240), go.log_text()[-3000:]
    # the replan must still be running when Ctrl-C comes: 10x finer edge checks make it take seconds
    params = AsyncParameterClient(ros_node.node, "planner_node")
    assert ros_node.spin_until(params.services_are_ready, 30)
    fut = params.set_parameters([Parameter("edge_resolution", value=0.001)])
    assert ros_node.spin_until(fut.done, 15) and fut.result().results[0].successful
    assert ros_node.spin_until(lambda: statuses and statuses[-1].state_name == "RUNNING"
                               and statuses[-1].progress >= 0.4, 240), go.log_text()[-3000:]
    assert _intrude(ros_node, apply_cli, _poses(paths[-1])) is not None
    # the stop is announced with its rest pose: cdpr-go plans from there at once
    launch.wait_for_line(go, "planning from there now", timeout=30)
    go.send_signal(signal.SIGINT)
    assert go.wait(timeout=60) == 130, go.log_text()[-4000:]
    log = go.log_text()
    assert "stopping (SCENE_CHANGED: scene changed: scene v" in log and "planned during the stop" not in log, log
    assert "during the stop: canceled" in log, log[-3000:]
    assert "Traceback" not in log
    # the controller: at rest, no fault, nothing new started
    ros_node.spin_for(1.0)
    assert statuses[-1].state == ControllerStatus.STATE_STOPPED and list(statuses[-1].active_faults) == []
    # the stopped run was answered before its executed-vs-planned comparison; the final status
    # with it follows
    assert ros_node.spin_until(lambda: any(s.comparison_valid and s.state == ControllerStatus.STATE_STOPPED
                                           for s in statuses), 30)
    # the planner: the plan sent during the stop, from the announced rest pose, was stopped by the
    # cancel (its response event: no path, the search cut short; the goal itself ended CANCELED: the
    # "canceled" line above is cdpr-go's reading of the goal status)
    assert ros_node.spin_until(lambda: sum(1 for m in events if json.loads(m.data)["event"] == "response") >= 2, 30)
    responses = [d for d in (json.loads(m.data) for m in events) if d["event"] == "response"]
    assert len(responses) == 2 and responses[0]["error_code"] == 0, responses
    assert responses[1]["error_code"] in (10, 14), responses[1]        # NO_PATH_FOUND (stopped) | CANCELED
    rest = [float(v) for v in log.split("planning from there now")[0].rsplit("at [", 1)[1].split("]")[0].split(",")]
    np.testing.assert_allclose(responses[1]["query"]["start"][:3], rest, atol=1e-3)
