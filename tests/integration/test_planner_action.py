"""planner_node's ComputePath action over DDS (issue 20): the same implementation as the
/cdpr/plan_path service (same seed, same answer), feedback while planning, and a cancel of an
anytime goal: CANCELED at once, with the best tree path found before the cancel in raw_path
(canceled true) or none. The action does not publish the trajectory on the execution
topic; the service does.

No wall-clock speed assertions: the cancel is answered within a generous timeout (3 s); the
measured latency is printed (docs/interfaces.md gives the figure).
"""
from __future__ import annotations

import time

import numpy as np
import pytest

pytest.importorskip("rclpy")  # collected only in the ROS environment (make test)

from action_msgs.msg import GoalStatus  # noqa: E402
from rclpy.action import ActionClient  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from trajectory_msgs.msg import JointTrajectory  # noqa: E402

from cdpr_interfaces.action import ComputePath  # noqa: E402
from cdpr_interfaces.srv import PlanPath  # noqa: E402

LATCHED = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
STAGES = {"check", "search", "simplify", "optimize", "recheck", "time", "stats"}


def _goal(**kw) -> ComputePath.Goal:
    g = ComputePath.Goal()
    for k, v in kw.items():
        setattr(g, k, v)
    return g


@pytest.fixture
def planner(launch, node_cmd, ros_node):
    launch(node_cmd("cdpr_planner", "planner_node"), "planner", ready_line="planner_node ready", timeout=90)
    client = ActionClient(ros_node.node, ComputePath, "/cdpr/compute_path")
    assert ros_node.spin_until(client.server_is_ready, 30)
    return client


def _send(ros_node, client, goal, feedback=None):
    fut = client.send_goal_async(goal, feedback_callback=(lambda m: feedback.append((time.monotonic(), m.feedback)))
                                 if feedback is not None else None)
    assert ros_node.spin_until(fut.done, 30)
    handle = fut.result()
    assert handle.accepted
    return handle


def _scenario_ends():
    from cdpr_model.robot_files import load_robot
    from cdpr_model.scene import Scene
    scene = Scene.load("icra2021", load_robot(""))
    return np.asarray(scene.start), np.asarray(scene.goal)


def _result(ros_node, handle, timeout=120.0):
    fut = handle.get_result_async()
    assert ros_node.spin_until(fut.done, timeout), "no result"
    return fut.result()


def test_compute_path_answers_as_the_service_with_feedback_and_no_execution_topic(planner, ros_node):
    trajs = ros_node.collect(JointTrajectory, "/cdpr/cable_trajectory", LATCHED)
    fb: list = []
    out = _result(ros_node, _send(ros_node, planner, _goal(seed=3), fb))
    r = out.result
    assert out.status == GoalStatus.STATUS_SUCCEEDED and r.error_code == ComputePath.Result.SUCCESS, r.message
    assert not r.canceled and len(r.trajectory.points) >= 2 and len(r.smoothed_path.poses) == len(r.margins)
    assert r.stats.seed == 3 and "canceled" not in r.message
    assert fb, "no feedback"
    for _, f in fb:
        assert f.stage in STAGES and f.elapsed >= 0.0 and f.iterations >= 0
    assert [f.elapsed for _, f in fb] == sorted(f.elapsed for _, f in fb)
    ros_node.spin_for(0.5)
    assert trajs == [], "the action must not start execution"
    # the service, same request: the same path (one implementation), and it does publish
    client = ros_node.create_client(PlanPath, "/cdpr/plan_path")
    res = ros_node.call_service(client, PlanPath.Request(seed=3), timeout=120)
    assert res.error_code == PlanPath.Response.SUCCESS
    assert [(p.pose.position.x, p.pose.position.y) for p in res.raw_path.poses] == \
        [(p.pose.position.x, p.pose.position.y) for p in r.raw_path.poses]
    assert len(res.trajectory.points) == len(r.trajectory.points)
    assert ros_node.spin_until(lambda: trajs, 10)


def test_cancel_of_an_anytime_goal_ends_it_with_the_best_path_so_far(planner, ros_node):
    fb: list = []
    handle = _send(ros_node, planner, _goal(seed=1, anytime=True, time_limit=30.0), fb)
    assert ros_node.spin_until(lambda: fb and fb[-1][1].elapsed >= 1.0 and fb[-1][1].solutions_found >= 1, 30), \
        "no solution reported within the first seconds"
    t_cancel = time.monotonic()
    handle.cancel_goal_async()
    out = _result(ros_node, handle, timeout=3.0)            # generous: a hang guard, not a speed test
    latency = time.monotonic() - t_cancel
    r = out.result
    print(f"\ncompute_path cancel answered {latency:.3f} s after the cancel ({r.message})")
    assert out.status == GoalStatus.STATUS_CANCELED and r.error_code == ComputePath.Result.CANCELED, r.message
    # the best tree path found before the cancel, start to goal; nothing post-processed or timed
    assert r.canceled and len(r.raw_path.poses) >= 2 and "in raw_path" in r.message
    assert not r.trajectory.points and not r.smoothed_path.poses and not r.margins
    ends = [r.raw_path.poses[k].pose.position for k in (0, -1)]
    start, goal = _scenario_ends()
    assert np.allclose([[p.x, p.y, p.z] for p in ends], [start[:3], goal[:3]], atol=1e-9)
    assert r.stats.planning_time < 10.0                      # the search stopped long before its 30 s
    # feedback at >= 2 Hz while it ran (the timer's 4 Hz; the executor is not starved)
    times = [t for t, _ in fb if t <= t_cancel]
    assert len(times) >= 2 * (times[-1] - times[0])


def test_cancel_before_a_path_is_canceled_and_a_queued_goal_ends_at_once(planner, ros_node):
    first = _send(ros_node, planner, _goal(seed=2, anytime=True, time_limit=30.0))
    queued = _send(ros_node, planner, _goal(seed=5))
    queued.cancel_goal_async()
    out = _result(ros_node, queued, timeout=10.0)
    assert out.status == GoalStatus.STATUS_CANCELED and out.result.error_code == ComputePath.Result.CANCELED
    assert "before planning started" in out.result.message
    first.cancel_goal_async()
    out = _result(ros_node, first, timeout=10.0)          # with or without a path by then
    assert out.status == GoalStatus.STATUS_CANCELED and out.result.error_code == ComputePath.Result.CANCELED
    assert out.result.canceled == (len(out.result.raw_path.poses) >= 2)     # with or without a path by then
    # a goal canceled right away, before the search found anything: CANCELED
    g = _send(ros_node, planner, _goal(seed=4, scenario="narrow_passage", time_limit=30.0))
    g.cancel_goal_async()
    out = _result(ros_node, g, timeout=10.0)
    assert out.status == GoalStatus.STATUS_CANCELED and out.result.error_code == ComputePath.Result.CANCELED, \
        out.result.message
    assert not out.result.canceled and not out.result.trajectory.points
