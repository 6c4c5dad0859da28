"""model_node over real DDS: lengths and margins equal the library's; evaluate_pose; scene markers."""
from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("rclpy")  # collected only in the ROS environment (make test)

from geometry_msgs.msg import PoseStamped  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from visualization_msgs.msg import MarkerArray  # noqa: E402

from cdpr_interfaces.msg import Margins  # noqa: E402
from cdpr_interfaces.srv import EvaluatePose  # noqa: E402
from cdpr_model import RobotModel, Scene  # noqa: E402

PARAMS = ["--ros-args", "--params-file", "config/model.yaml"]


@pytest.fixture
def model_node(launch, node_cmd):
    return launch(node_cmd("cdpr_model", "model_node") + PARAMS, "model_node", ready_line="model_node ready",
                  timeout=60)


def _pose_msg(p):
    msg = PoseStamped()
    msg.header.frame_id = "cdpr_base"
    msg.header.stamp.sec, msg.header.stamp.nanosec = 12, 345
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = (float(v) for v in p[:3])
    o = msg.pose.orientation
    o.x, o.y, o.z, o.w = (float(v) for v in p[3:])
    return msg


def test_pose_in_lengths_and_margins_out(model_node, ros_node):
    robot = RobotModel.default()
    beta = 0.3
    pose = np.array([1.7, 2.3, 0.9, 0.0, 0.0, math.sin(beta / 2), math.cos(beta / 2)])
    lengths = ros_node.collect(JointState, "/cdpr/cable_lengths")
    margins = ros_node.collect(Margins, "/cdpr/margins")
    pub = ros_node.create_publisher(PoseStamped, "/cdpr/platform_pose", 10)
    assert ros_node.spin_until(lambda: pub.get_subscription_count() > 0, 15)
    msg = _pose_msg(pose)

    def received():
        if not (lengths and margins):
            pub.publish(msg)
            ros_node.spin_for(0.1)
        return lengths and margins
    assert ros_node.spin_until(received, 20), "no cable lengths / margins received"
    js, mg = lengths[-1], margins[-1]
    assert list(js.name) == robot.cable_names
    np.testing.assert_allclose(js.position, robot.cable_lengths(pose)[0], rtol=0, atol=1e-9)
    ref = robot.margins(pose)
    assert mg.capacity == pytest.approx(ref.capacity[0], abs=1e-9)
    assert mg.capacity_raw == pytest.approx(ref.capacity_raw[0], abs=1e-9)
    assert mg.dexterity == pytest.approx(ref.dexterity[0], abs=1e-9)
    assert mg.global_index == pytest.approx(ref.global_index[0], abs=1e-9)
    assert mg.wrench_feasible == bool(ref.wrench_feasible[0])
    for header in (js.header, mg.header):
        assert (header.stamp.sec, header.stamp.nanosec) == (12, 345) and header.frame_id == "cdpr_base"


def test_evaluate_pose_good_bad_and_still_serving(model_node, ros_node):
    robot = RobotModel.default()
    scene = Scene.load("icra2021", robot)
    client = ros_node.create_client(EvaluatePose, "/cdpr/evaluate_pose")
    codes = EvaluatePose.Response

    req = EvaluatePose.Request()
    req.pose.position.x, req.pose.position.y, req.pose.position.z = 1.8, 0.4, 0.1
    req.pose.orientation.w = 0.0          # all-zero quaternion = identity
    res = ros_node.call_service(client, req, timeout=30)
    assert res.error_code == codes.SUCCESS, res.message
    start = np.array([1.8, 0.4, 0.1, 0, 0, 0, 1.0])
    np.testing.assert_allclose(res.cable_lengths, robot.cable_lengths(start)[0], rtol=0, atol=1e-9)
    assert list(res.cable_names) == robot.cable_names
    ref = robot.margins(start)
    assert res.margins.capacity == pytest.approx(ref.capacity[0], abs=1e-9)
    assert res.margins.dexterity == pytest.approx(ref.dexterity[0], abs=1e-9)
    assert res.margins.wrench_feasible and res.inside_frame
    clr = scene.clearance(start)
    assert res.min_cable_obstacle_clearance == pytest.approx(float(clr.cable_obstacle), abs=1e-9)
    assert res.in_collision == bool(scene.collisions(start))

    bad = EvaluatePose.Request()
    bad.pose.position.x = float("nan")
    bad.pose.orientation.w = 1.0
    res = ros_node.call_service(client, bad, timeout=30)
    assert res.error_code == codes.MALFORMED_REQUEST and "NaN" in res.message

    singular = EvaluatePose.Request()
    a, b = robot.exit_points[0], robot.anchor_points[0]
    singular.pose.position.x, singular.pose.position.y, singular.pose.position.z = (float(v) for v in a - b)
    singular.pose.orientation.w = 1.0
    assert ros_node.call_service(client, singular, timeout=30).error_code == codes.SINGULAR_POSE

    unknown = EvaluatePose.Request()
    unknown.pose.orientation.w = 1.0
    unknown.scenario = "no_such_scenario"
    assert ros_node.call_service(client, unknown, timeout=30).error_code == codes.UNKNOWN_SCENARIO

    again = ros_node.call_service(client, req, timeout=30)          # the node survived
    assert again.error_code == codes.SUCCESS
    assert model_node.poll() is None


def test_scene_markers_latched(model_node, ros_node):
    qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    got = ros_node.collect(MarkerArray, "/cdpr/scene", qos)
    assert ros_node.spin_until(lambda: got, 20), "no latched /cdpr/scene"
    namespaces = {m.ns for m in got[-1].markers}
    assert {"frame", "exit_points", "cables", "platform", "obstacles"} <= namespaces
    robot = RobotModel.default()
    exits = next(m for m in got[-1].markers if m.ns == "exit_points")
    np.testing.assert_allclose([[p.x, p.y, p.z] for p in exits.points], robot.exit_points)
    assert sum(m.ns == "obstacles" for m in got[-1].markers) == len(Scene.load("icra2021", robot).obstacles)


def test_scene_markers_not_republished_for_a_held_pose(model_node, ros_node):
    """A pose held with 1e-13 jitter (what the controller streams at rest) does not republish the
    markers; a 1 cm move does, once, at the new pose."""
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    got = ros_node.collect(MarkerArray, "/cdpr/scene", qos)
    lengths = ros_node.collect(JointState, "/cdpr/cable_lengths")
    pub = ros_node.create_publisher(PoseStamped, "/cdpr/platform_pose", 10)
    assert ros_node.spin_until(lambda: got and pub.get_subscription_count() > 0, 20)
    robot = RobotModel.default()
    start = np.asarray(Scene.load("icra2021", robot).start, dtype=float)
    n0 = len(got)
    for k in range(30):                                  # 3 s at 10 Hz: ~30 republishes before
        pub.publish(_pose_msg(start + np.r_[1e-13 * (k % 3), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]))
        ros_node.spin_for(0.1)
    assert ros_node.spin_until(lambda: len(lengths) >= 30, 20), "model_node did not answer the poses"
    ros_node.spin_for(0.5)
    assert len(got) == n0, f"{len(got) - n0} marker arrays for a held pose"
    moved = start + np.r_[0.01, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    pub.publish(_pose_msg(moved))
    assert ros_node.spin_until(lambda: len(got) > n0, 20), "no markers after a 1 cm move"
    platform = next(m for m in got[-1].markers if m.ns == "platform")
    p = platform.pose.position
    np.testing.assert_allclose([p.x, p.y, p.z], moved[:3], rtol=0, atol=1e-12)
    cables = next(m for m in got[-1].markers if m.ns == "cables")
    ends = np.array([[q.x, q.y, q.z] for q in cables.points])[1::2]     # LINE_LIST: exit, anchor pairs
    np.testing.assert_allclose(ends, robot.anchor_positions(moved)[0], rtol=0, atol=1e-12)


def test_unknown_scenario_stops_the_node_with_a_clear_error(ros_env, node_cmd):
    import subprocess

    proc = subprocess.run(node_cmd("cdpr_model", "model_node") + ["--ros-args", "-p", "scenario:=no_such_scene"],
                          env=ros_env, capture_output=True, text=True, timeout=60)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 2, out
    assert "unknown scenario 'no_such_scene'" in out and "Traceback" not in out, out
