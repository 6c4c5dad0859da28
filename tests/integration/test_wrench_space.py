"""The wrench_space parameter of model_node and planner_node, and far-out poses, over real DDS.

model_node with wrench_space:=task publishes the task-space γC of the library (and says so in
Margins.wrench_space); EvaluatePose at (1e308, 1e308, 1e308) is MALFORMED_REQUEST ("far outside
the frame") and the node keeps serving; planner_node plans with wrench_space:=task and labels
the response's margins; an unknown wrench_space stops model_node at start (exit code 2).
"""
from __future__ import annotations

import math
import subprocess

import numpy as np
import pytest

pytest.importorskip("rclpy")  # collected only in the ROS environment (make test)

from geometry_msgs.msg import PoseStamped  # noqa: E402

from cdpr_interfaces.msg import Margins  # noqa: E402
from cdpr_interfaces.srv import EvaluatePose, PlanPath  # noqa: E402
from cdpr_model import RobotModel  # noqa: E402

TASK = ["--ros-args", "--params-file", "config/model.yaml", "-p", "wrench_space:=task"]


@pytest.fixture
def task_model_node(launch, node_cmd):
    return launch(node_cmd("cdpr_model", "model_node") + TASK, "model_node", ready_line="model_node ready",
                  timeout=60)


def test_model_node_publishes_task_space_margins(task_model_node, ros_node):
    robot = RobotModel.default()
    beta = 0.3
    pose = np.array([1.7, 2.3, 0.9, 0.0, 0.0, math.sin(beta / 2), math.cos(beta / 2)])
    margins = ros_node.collect(Margins, "/cdpr/margins")
    pub = ros_node.create_publisher(PoseStamped, "/cdpr/platform_pose", 10)
    assert ros_node.spin_until(lambda: pub.get_subscription_count() > 0, 15)
    msg = PoseStamped()
    msg.header.frame_id = "cdpr_base"
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = (float(v) for v in pose[:3])
    msg.pose.orientation.z, msg.pose.orientation.w = float(pose[5]), float(pose[6])

    def received():
        if not margins:
            pub.publish(msg)
            ros_node.spin_for(0.1)
        return bool(margins)
    assert ros_node.spin_until(received, 20), "no margins received"
    ref, full = robot.margins(pose, wrench_space="task"), robot.margins(pose)
    got = margins[-1]
    assert got.wrench_space == "task"
    assert got.capacity_raw == pytest.approx(ref.capacity_raw[0], abs=1e-9)
    assert got.capacity == pytest.approx(ref.capacity[0], abs=1e-9)
    assert got.dexterity == pytest.approx(full.dexterity[0], abs=1e-9)
    assert abs(ref.capacity_raw[0] - full.capacity_raw[0]) > 1.0     # the two spaces really differ here


def test_evaluate_pose_far_outside_the_frame_is_malformed(task_model_node, ros_node):
    client = ros_node.create_client(EvaluatePose, "/cdpr/evaluate_pose")
    codes = EvaluatePose.Response
    for xyz in ((1e308, 1e308, 1e308), (1e200, 2.0, 1.0), (1.8, 2.0, 1.4e154)):
        req = EvaluatePose.Request()
        req.pose.position.x, req.pose.position.y, req.pose.position.z = xyz
        req.pose.orientation.w = 1.0
        res = ros_node.call_service(client, req, timeout=30)
        assert res.error_code == codes.MALFORMED_REQUEST, res.message
        assert "far outside the frame" in res.message
        assert not any(math.isinf(v) for v in res.cable_lengths)
    req = EvaluatePose.Request()
    req.pose.position.x, req.pose.position.y, req.pose.position.z = 1.8, 2.0, 1.0
    req.pose.orientation.w = 1.0
    res = ros_node.call_service(client, req, timeout=30)
    assert res.error_code == codes.SUCCESS and res.margins.wrench_space == "task"


def test_planner_node_labels_task_space_margins(launch, node_cmd, ros_node):
    launch(node_cmd("cdpr_planner", "planner_node") + ["--ros-args", "-p", "wrench_space:=task"], "planner",
           ready_line="planner_node ready", timeout=60)
    client = ros_node.create_client(PlanPath, "/cdpr/plan_path")
    req = PlanPath.Request()
    req.goal.position.x, req.goal.position.y, req.goal.position.z = 1.8, 3.6, 0.1
    req.goal.orientation.w = 1.0
    req.seed = 1
    res = ros_node.call_service(client, req, timeout=90)
    assert res.error_code == PlanPath.Response.SUCCESS, res.message
    assert res.margins and all(m.wrench_space == "task" for m in res.margins)
    robot = RobotModel.default()
    p = res.smoothed_path.poses[len(res.smoothed_path.poses) // 2].pose
    pose = [p.position.x, p.position.y, p.position.z, p.orientation.x, p.orientation.y, p.orientation.z,
            p.orientation.w]
    mid = res.margins[len(res.smoothed_path.poses) // 2]
    assert mid.capacity_raw == pytest.approx(robot.margins(pose, wrench_space="task").capacity_raw[0], abs=1e-6)


def test_unknown_wrench_space_stops_model_node(ros_env, node_cmd):
    """(planner_node validates its PlannerConfig per request; checking parameters at start and
    on set is issue 10 item 7, lane rel-suite.)"""
    expected = "'wrench_space' must be one of full | task, got 'sixdof'"     # its ParamSpec (issue 26)
    proc = subprocess.run(node_cmd("cdpr_model", "model_node") + ["--ros-args", "-p", "wrench_space:=sixdof"],
                          env=ros_env, capture_output=True, text=True, timeout=60)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 2, out
    assert expected in out and "Traceback" not in out, out
