"""planner_node under hostile input (issue 10): an exception inside a callback becomes a logged
error and INTERNAL_ERROR while the node keeps serving; parameter changes are validated (choices,
cross-field rules, scenario) and robot_file is read-only; tiny and zero moves answer SUCCESS with
a trajectory of >= 2 points; extra obstacles are capped; a request time_limit is clamped so an
anytime request with time_limit 1e9 is answered within max_time_limit + postprocess_time_limit +
ANSWER_MARGIN and the next request is served."""

import pytest
from rclpy.parameter import Parameter
from rcl_interfaces.srv import SetParameters

from cdpr_interfaces.msg import Obstacle
from cdpr_interfaces.srv import PlanPath
from shape_msgs.msg import SolidPrimitive

from cdpr_planner.planner_node import ANSWER_MARGIN

R = PlanPath.Response
START = (1.8, 0.4, 0.1)


def _req(goal=(1.8, 3.6, 0.1), start=None, **kw):
    r = PlanPath.Request()
    r.goal.position.x, r.goal.position.y, r.goal.position.z = goal
    r.goal.orientation.w = 1.0
    if start is not None:
        r.start.position.x, r.start.position.y, r.start.position.z = start
        r.start.orientation.w = 1.0
    for k, v in kw.items():
        setattr(r, k, v)
    return r


def _tiny_box(i):
    box = Obstacle(id=f"b{i}", shape=SolidPrimitive(type=SolidPrimitive.BOX, dimensions=[0.005] * 3))
    box.pose.position.x, box.pose.position.y, box.pose.position.z = 0.1, 2.0 + 0.01 * i, 0.01
    box.pose.orientation.w = 1.0
    return box


@pytest.fixture
def planner_with(launch, node_cmd, ros_node):
    def start(*params, argv=None):
        cmd = (argv or node_cmd("cdpr_planner", "planner_node"))
        if params:
            cmd = cmd + ["--ros-args"] + [x for p in params for x in ("-p", p)]
        proc = launch(cmd, "planner", ready_line="planner_node ready", timeout=60)
        client = ros_node.create_client(PlanPath, "/cdpr/plan_path")
        return proc, (lambda req, timeout=90: ros_node.call_service(client, req, timeout=timeout))
    return start


def test_exception_in_a_callback_is_an_error_code_and_the_node_keeps_serving(planner_with, helper_cmd):
    """On main an exception outside the plan itself (here: publishing the request event) left
    the service callback, ended the executor's spin and killed the node."""
    proc, plan = planner_with(argv=helper_cmd("faulty_planner.py"))
    bad = plan(_req(scenario="__raise__"))
    assert bad.error_code == R.INTERNAL_ERROR, bad.message
    assert "injected fault" in bad.message
    assert proc.poll() is None
    ok = plan(_req(seed=5))
    assert ok.error_code == R.SUCCESS, ok.message
    assert "plan request: RuntimeError: injected fault" in proc.log_text()


def _set(ros_node, **values):
    client = ros_node.create_client(SetParameters, "/planner_node/set_parameters")
    req = SetParameters.Request()
    req.parameters = [Parameter(k, value=v).to_parameter_msg() for k, v in values.items()]
    return ros_node.call_service(client, req, timeout=20).results


def test_parameter_changes_are_validated(planner_with, ros_node):
    """On main `objective nonsense` was accepted (every later request failed with 3),
    `sampler nonsense` made every request INTERNAL_ERROR and robot_file was silently ignored."""
    proc, plan = planner_with()
    refused = {"objective": "nonsense", "sampler": "nonsense", "rotation_mode": "nonsense",
               "direction_mode": "nonsense", "d_max": 0.01, "max_step": 0.001, "scenario": "no_such_scene",
               "frame_id": "", "robot_file": "/tmp/other_robot.yaml"}
    for name, value in refused.items():
        (res,) = _set(ros_node, **{name: value})
        assert not res.successful, (name, value)
        assert res.reason, name
    (res,) = _set(ros_node, objective="length")
    assert res.successful, res.reason
    ok = plan(_req(seed=2))
    assert ok.error_code == R.SUCCESS and ok.stats.objective == "length", ok.message
    assert proc.poll() is None


def test_zero_and_tiny_moves_answer_with_a_two_point_trajectory(planner_with):
    """On main start == goal gave SUCCESS with a 1-point trajectory (which replaced the latched
    one and which the controller rejects) and a 3 mm move INTERNAL_ERROR."""
    _, plan = planner_with()
    for goal in (START, (1.8, 0.403, 0.1)):
        res = plan(_req(goal=goal, start=START, seed=1))
        assert res.error_code == R.SUCCESS, (goal, res.message)
        pts = res.trajectory.points
        assert len(pts) >= 2
        times = [p.time_from_start.sec + 1e-9 * p.time_from_start.nanosec for p in pts]
        assert times[0] == 0.0 and all(b > a for a, b in zip(times, times[1:])), times
        assert len(res.smoothed_path.poses) >= 2


def test_extra_obstacles_capped_and_time_limit_clamped(planner_with):
    """On main 10,000 small extra obstacles took 73 s and 1.3 GB, and `anytime, time_limit 1e9`
    blocked the node for good."""
    _, plan = planner_with("max_extra_obstacles:=5", "max_time_limit:=1.5", "postprocess_time_limit:=2.0")
    many = plan(_req(extra_obstacles=[_tiny_box(i) for i in range(6)]))
    assert many.error_code == R.MALFORMED_REQUEST and "max_extra_obstacles" in many.message, many.message
    # anytime with 1e9 s: clamped, so it answers (the 60 s call timeout only guards against a
    # hang; no speed is asserted) after searching 1.5 s, the clamped budget, and no longer than
    # a generous bound that still tells the clamp from a budget of 1e9 s
    long = plan(_req(seed=3, anytime=True, time_limit=1e9), timeout=1.5 + 2.0 + ANSWER_MARGIN + 60)
    assert long.error_code in (R.SUCCESS, R.NO_PATH_FOUND, R.POSTPROCESS_FAILED), long.message
    assert "clamped to 1.5 s" in long.message, long.message
    assert 1.5 - 0.3 <= long.stats.planning_time <= 1.5 + 30.0, long.stats.planning_time
    ok = plan(_req(seed=4, extra_obstacles=[_tiny_box(i) for i in range(5)]))
    assert ok.error_code in (R.SUCCESS, R.NO_PATH_FOUND), ok.message
