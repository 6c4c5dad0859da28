"""planner_node over real DDS: the one-line request plans the default scenario; each error code
comes back from a crafted bad request and the node keeps serving afterwards."""
import math

import pytest

from cdpr_interfaces.msg import Obstacle
from cdpr_interfaces.srv import PlanPath
from shape_msgs.msg import SolidPrimitive


def _req(x=1.8, y=3.6, z=0.1, q=(0.0, 0.0, 0.0, 1.0), **kw):
    r = PlanPath.Request()
    r.goal.position.x, r.goal.position.y, r.goal.position.z = x, y, z
    r.goal.orientation.x, r.goal.orientation.y, r.goal.orientation.z, r.goal.orientation.w = q
    for k, v in kw.items():
        setattr(r, k, v)
    return r


@pytest.fixture
def planner(launch, node_cmd, ros_node):
    launch(node_cmd("cdpr_planner", "planner_node"), "planner", ready_line="planner_node ready", timeout=60)
    client = ros_node.create_client(PlanPath, "/cdpr/plan_path")
    return lambda req, timeout=90: ros_node.call_service(client, req, timeout=timeout)


def test_one_line_request_plans_the_default_scenario(planner):
    res = planner(_req(seed=1))
    assert res.error_code == PlanPath.Response.SUCCESS, res.message
    assert len(res.smoothed_path.poses) > 10 and res.smoothed_path.header.frame_id == "cdpr_base"
    assert res.trajectory.joint_names[0] == "cable_1" and len(res.trajectory.points) > 10
    assert len(res.margins) == len(res.smoothed_path.poses)
    assert res.stats.seed == 1 and res.stats.iterations > 0


def test_each_error_code_and_still_serving(planner):
    box = Obstacle(id="blocker", shape=SolidPrimitive(type=SolidPrimitive.BOX, dimensions=[0.6, 0.6, 0.6]))
    box.pose.position.x, box.pose.position.y, box.pose.position.z = 1.8, 3.6, 0.3
    box.pose.orientation.w = 1.0
    cases = [
        (_req(y=float("nan")), PlanPath.Response.MALFORMED_REQUEST),
        (_req(q=(0.0, 0.0, 0.0, 0.9)), PlanPath.Response.MALFORMED_REQUEST),
        (_req(q=(math.sin(0.05), 0.0, 0.0, math.cos(0.05))), PlanPath.Response.MALFORMED_REQUEST),
        (_req(scenario="no_such_scene"), PlanPath.Response.UNKNOWN_SCENARIO),
        (_req(objective="fastest"), PlanPath.Response.UNKNOWN_OBJECTIVE),
        (_req(extra_obstacles=[box]), PlanPath.Response.GOAL_IN_COLLISION),
        (_req(z=3.5), PlanPath.Response.GOAL_OUTSIDE_FRAME),
        (_req(x=0.2, y=0.2, z=2.6), PlanPath.Response.GOAL_NOT_WRENCH_FEASIBLE),
        (_req(time_limit=0.001, seed=3), PlanPath.Response.NO_PATH_FOUND),
    ]
    for req, code in cases:
        res = planner(req)
        assert res.error_code == code, (code, res.error_code, res.message)
        assert res.message
    assert planner(_req(seed=2)).error_code == PlanPath.Response.SUCCESS
