"""model_node's answers to inputs that used to be misreported (issue 26, item 8): another robot's
scenario is UNKNOWN_SCENARIO (as from PlanPath, was MALFORMED_REQUEST), and a platform pose in a
frame the node cannot transform (``world``) is refused instead of being republished as
``cdpr_base``; an empty frame_id is the base frame, explicitly."""
from __future__ import annotations

import pytest

pytest.importorskip("rclpy")  # collected only in the ROS environment (make test)

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import PoseStamped  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from cdpr_interfaces.srv import EvaluatePose  # noqa: E402

PARAMS = ["--ros-args", "--params-file", "config/model.yaml"]


@pytest.fixture
def model_node(launch, node_cmd):
    return launch(node_cmd("cdpr_model", "model_node") + PARAMS, "model_node", ready_line="model_node ready",
                  timeout=60)


def _request(scenario: str) -> EvaluatePose.Request:
    req = EvaluatePose.Request()
    req.pose.position.x, req.pose.position.y, req.pose.position.z = 1.8, 2.1, 1.0
    req.pose.orientation.w = 1.0
    req.scenario = scenario
    return req


def test_scenarios_that_cannot_be_used_are_unknown_scenario(model_node, ros_node):
    client = ros_node.create_client(EvaluatePose, "/cdpr/evaluate_pose")
    codes = EvaluatePose.Response
    res = ros_node.call_service(client, _request("cogiro_empty"), timeout=30)
    assert res.error_code == codes.UNKNOWN_SCENARIO, (res.error_code, res.message)
    assert "this scenario is for robot 'cogiro'" in res.message
    res = ros_node.call_service(client, _request("no_such_scene"), timeout=30)
    assert res.error_code == codes.UNKNOWN_SCENARIO and "no_such_scene" in res.message
    bad = _request("cogiro_empty")
    bad.pose.position.x = float("nan")            # the scenario is checked first, as PlanPath does
    assert ros_node.call_service(client, bad, timeout=30).error_code == codes.UNKNOWN_SCENARIO
    res = ros_node.call_service(client, _request("icra2021"), timeout=30)
    assert res.error_code == codes.SUCCESS, res.message


def test_a_pose_in_another_frame_is_refused(model_node, ros_node):
    lengths = ros_node.collect(JointState, "/cdpr/cable_lengths")
    diags = ros_node.collect(DiagnosticArray, "/diagnostics")
    pub = ros_node.create_publisher(PoseStamped, "/cdpr/platform_pose", 10)
    assert ros_node.spin_until(lambda: pub.get_subscription_count() > 0, 15)

    def pose(frame: str, sec: int) -> PoseStamped:
        msg = PoseStamped()
        msg.header.frame_id = frame
        msg.header.stamp.sec = sec
        msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = 1.8, 2.1, 1.0
        msg.pose.orientation.w = 1.0
        return msg

    # "world" is refused (a WARN on /diagnostics names it) ...
    assert ros_node.spin_until(lambda: (pub.publish(pose("world", 7)), ros_node.spin_for(0.1),
                                        any("'world'" in s.message for d in diags for s in d.status))[2], 20), \
        "no diagnostic for a pose in frame 'world'"
    # ... while "" and "cdpr_base" are the base frame: lengths come back, stamped in cdpr_base
    for frame, sec in (("", 8), ("cdpr_base", 9)):
        assert ros_node.spin_until(lambda: (pub.publish(pose(frame, sec)), ros_node.spin_for(0.1),
                                            any(js.header.stamp.sec == sec for js in lengths))[2], 20), frame
    assert [js.header.frame_id for js in lengths] == ["cdpr_base"] * len(lengths)
    assert not any(js.header.stamp.sec == 7 for js in lengths), "the 'world' pose was republished"
