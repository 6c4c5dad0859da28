"""Issue 15 over real DDS: a robot of the library by name. planner_node and controller_node
with ``robot_file:=cogiro`` and ``scenario:=cogiro_empty``: the plan's tensions lie in CoGiRo's
scaled margin band (PlannerConfig.tension_margins: 29 N, not the default robot's 0.5 N), and the
controller, its winch/cable/PID constants scaled to CoGiRo's 5000 N, executes the latched
trajectory to SUCCEEDED with the tensions inside [t_min, t_max] and near the plan's."""
from __future__ import annotations

import numpy as np
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from cdpr_interfaces.msg import ControllerStatus
from cdpr_interfaces.srv import PlanPath
from cdpr_model.robot_files import load_robot
from cdpr_planner import PlannerConfig

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                     history=HistoryPolicy.KEEP_LAST)
ROBOT = ["-p", "robot_file:=cogiro", "-p", "scenario:=cogiro_empty"]


def test_cogiro_plans_and_executes_through_the_nodes(launch, node_cmd, ros_node):
    robot = load_robot("cogiro")
    margin, _ = PlannerConfig().tension_margins(robot)
    launch(node_cmd("cdpr_planner", "planner_node") + ["--ros-args", *ROBOT],
           "planner", ready_line="planner_node ready", timeout=90)
    client = ros_node.create_client(PlanPath, "/cdpr/plan_path")
    req = PlanPath.Request()
    req.seed = 1
    res = ros_node.call_service(client, req, timeout=120)
    assert res.error_code == PlanPath.Response.SUCCESS, res.message
    pts = res.trajectory.points
    eff = np.array([list(p.effort) for p in pts])
    assert eff.shape == (len(pts), 8)
    assert margin > 25.0 and eff.min() >= robot.t_min + margin - 1e-6 and eff.max() <= robot.t_max - margin + 1e-6
    statuses = ros_node.collect(ControllerStatus, "/cdpr/controller_status", LATCHED)
    launch(node_cmd("cdpr_controller_sim", "controller_node")
           + ["--ros-args", *ROBOT, "-p", "real_time_factor:=0.0", "-p", "execute_latched_trajectory:=true"],
           "controller", ready_line="controller_node ready", timeout=90)
    done = ros_node.spin_until(lambda: any(s.comparison_valid for s in statuses), timeout=180)
    assert done, f"no final status; last: {statuses[-1] if statuses else None}"
    final = next(s for s in statuses if s.comparison_valid)
    assert final.state == ControllerStatus.STATE_SUCCEEDED, list(final.active_faults)
    assert robot.t_min <= final.min_tension <= final.max_tension <= robot.t_max
    assert final.min_tension >= eff.min() - 0.01 * robot.t_max and final.max_tension <= eff.max() + 0.01 * robot.t_max
    assert final.tracking_error_max < 2e-4          # the unscaled controller saturates at 160 N: 21 mm, faulted
