"""planner_node over real DDS: the one-line request plans the default scenario and publishes the
path and the trajectory; each error code comes back from a crafted bad request and the node keeps
serving afterwards; /cdpr/plan_events carries the request and the full PlannerStats."""
import json
import math

import pytest
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from cdpr_interfaces.msg import Obstacle, PlannerStats
from cdpr_interfaces.srv import PlanPath
from nav_msgs.msg import Path
from shape_msgs.msg import SolidPrimitive
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory

LATCHED = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)


def _req(x=1.8, y=3.6, z=0.1, q=(0.0, 0.0, 0.0, 1.0), start=None, **kw):
    r = PlanPath.Request()
    r.goal.position.x, r.goal.position.y, r.goal.position.z = x, y, z
    r.goal.orientation.x, r.goal.orientation.y, r.goal.orientation.z, r.goal.orientation.w = q
    if start is not None:
        r.start.position.x, r.start.position.y, r.start.position.z = start
        r.start.orientation.w = 1.0
    for k, v in kw.items():
        setattr(r, k, v)
    return r


def _box(id_, xyz, dims=(0.6, 0.6, 0.6)):
    box = Obstacle(id=id_, shape=SolidPrimitive(type=SolidPrimitive.BOX, dimensions=list(dims)))
    box.pose.position.x, box.pose.position.y, box.pose.position.z = xyz
    box.pose.orientation.w = 1.0
    return box


@pytest.fixture
def planner(launch, node_cmd, ros_node):
    launch(node_cmd("cdpr_planner", "planner_node"), "planner", ready_line="planner_node ready", timeout=60)
    client = ros_node.create_client(PlanPath, "/cdpr/plan_path")
    return lambda req, timeout=90: ros_node.call_service(client, req, timeout=timeout)


def test_one_line_request_plans_and_publishes(planner, ros_node):
    paths = ros_node.collect(Path, "/cdpr/planned_path", LATCHED)
    trajs = ros_node.collect(JointTrajectory, "/cdpr/cable_trajectory", LATCHED)
    events = ros_node.collect(String, "/cdpr/plan_events", LATCHED)
    # exactly the one-liner: only a goal (no seed, no scenario, no time limit)
    req = PlanPath.Request()
    req.goal.position.x, req.goal.position.y, req.goal.position.z = 1.8, 3.6, 0.1
    req.goal.orientation.w = 1.0
    res = planner(req)
    assert res.error_code == PlanPath.Response.SUCCESS, res.message
    assert len(res.smoothed_path.poses) > 10 and res.smoothed_path.header.frame_id == "cdpr_base"
    first, last = res.smoothed_path.poses[0].pose.position, res.smoothed_path.poses[-1].pose.position
    assert (first.x, first.y, first.z) == pytest.approx((1.8, 0.4, 0.1), abs=1e-9)    # the scenario's start
    assert (last.x, last.y, last.z) == pytest.approx((1.8, 3.6, 0.1), abs=1e-9)
    assert res.trajectory.joint_names == [f"cable_{i}" for i in range(1, 9)] and len(res.trajectory.points) > 10
    assert len(res.margins) == len(res.smoothed_path.poses)
    assert min(m.capacity for m in res.margins) >= 0.0
    assert res.stats.seed != 0 and res.stats.iterations > 0 and res.stats.total_time > 0
    # latched topics carry the same path and trajectory
    assert ros_node.spin_until(lambda: paths and trajs, timeout=10)
    assert len(paths[-1].poses) == len(res.smoothed_path.poses)
    assert len(trajs[-1].points) == len(res.trajectory.points)
    # the events: the request, then its response with the request echoed and every PlannerStats field
    assert ros_node.spin_until(lambda: len(events) >= 2, timeout=10)
    docs = [json.loads(m.data) for m in events]
    request = next(d for d in docs if d["event"] == "request")
    response = next(d for d in docs if d["event"] == "response")
    assert request["request"] == response["request"] == 1
    assert response["query"]["goal"] == pytest.approx([1.8, 3.6, 0.1, 0.0, 0.0, 0.0, 1.0])
    assert response["query"]["start_used"] == pytest.approx([1.8, 0.4, 0.1, 0.0, 0.0, 0.0, 1.0])
    assert response["error_code"] == 0
    stats = response["stats"]
    assert set(stats) == set(PlannerStats.get_fields_and_field_types())
    assert stats["seed"] == res.stats.seed and stats["iterations"] == res.stats.iterations
    assert stats["mean_capacity"] == pytest.approx(res.stats.mean_capacity)
    assert stats["path_length"] == pytest.approx(res.stats.path_length)


def test_each_error_code_and_still_serving(planner, ros_node):
    events = ros_node.collect(String, "/cdpr/plan_events", LATCHED)
    bad_shape = Obstacle(id="bad", shape=SolidPrimitive(type=SolidPrimitive.BOX, dimensions=[0.3, -0.3, 0.3]))
    bad_shape.pose.position.x, bad_shape.pose.position.y, bad_shape.pose.position.z = 1.0, 1.0, 1.0
    bad_shape.pose.orientation.w = 1.0
    R = PlanPath.Response
    cases = [
        (_req(y=float("nan")), R.MALFORMED_REQUEST),
        (_req(q=(0.0, 0.0, 0.0, 0.9)), R.MALFORMED_REQUEST),                              # non-unit quaternion
        (_req(q=(math.sin(0.05), 0.0, 0.0, math.cos(0.05))), R.MALFORMED_REQUEST),       # tilt about x
        (_req(extra_obstacles=[bad_shape]), R.MALFORMED_REQUEST),                        # negative box size
        (_req(scenario="no_such_scene"), R.UNKNOWN_SCENARIO),
        (_req(objective="fastest"), R.UNKNOWN_OBJECTIVE),
        (_req(start=(-0.5, 0.4, 0.1)), R.START_OUTSIDE_FRAME),
        (_req(z=3.5), R.GOAL_OUTSIDE_FRAME),
        (_req(extra_obstacles=[_box("on_start", (1.8, 0.4, 0.3))]), R.START_IN_COLLISION),
        (_req(extra_obstacles=[_box("on_goal", (1.8, 3.6, 0.3))]), R.GOAL_IN_COLLISION),
        (_req(start=(0.4, 2.2, 2.5)), R.START_NOT_WRENCH_FEASIBLE),          # free, γC ≈ -0.18
        (_req(x=0.4, y=2.2, z=2.5), R.GOAL_NOT_WRENCH_FEASIBLE),
        (_req(time_limit=0.001, seed=3), R.NO_PATH_FOUND),
    ]
    for req, code in cases:
        res = planner(req)
        assert res.error_code == code, (code, res.error_code, res.message)
        assert res.message
        assert len(res.smoothed_path.poses) == 0 and len(res.trajectory.points) == 0
    ok = planner(_req(seed=2))
    assert ok.error_code == R.SUCCESS and ok.stats.seed == 2, ok.message
    # every request got a request and a response event, with the error code and the stats
    assert ros_node.spin_until(lambda: len(events) >= 2 * (len(cases) + 1), timeout=10)
    responses = [d for d in map(lambda m: json.loads(m.data), events) if d["event"] == "response"]
    assert [d["error_code"] for d in responses] == [c for _, c in cases] + [R.SUCCESS]
    assert all(set(d["stats"]) == set(PlannerStats.get_fields_and_field_types()) for d in responses)
