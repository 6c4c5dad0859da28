"""Issue 13 over real DDS: planner_node with the fast-winch robot picked by name
(``robot_file:=icra2021_8cable_fast``) answers with a trajectory whose points carry the planned
tensions (``effort``, inside [t_min + margin, t_max − margin]); controller_node, on the same
robot, executes the latched trajectory with those tensions as feed-forward to SUCCEEDED without
a slack cable, its tension range that of the plan."""
from __future__ import annotations

import numpy as np
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from cdpr_interfaces.msg import ControllerStatus
from cdpr_interfaces.srv import PlanPath
from cdpr_model import RobotModel
from cdpr_model.paths import config_path
from cdpr_planner import PlannerConfig

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                     history=HistoryPolicy.KEEP_LAST)


def test_fast_robot_plan_carries_tensions_and_executes_without_slack(launch, node_cmd, ros_node):
    robot = RobotModel.from_yaml(config_path("robot", "icra2021_8cable_fast.yaml"))
    margin = PlannerConfig().tension_margin
    launch(node_cmd("cdpr_planner", "planner_node") + ["--ros-args", "-p", "robot_file:=icra2021_8cable_fast"],
           "planner", ready_line="planner_node ready", timeout=90)
    client = ros_node.create_client(PlanPath, "/cdpr/plan_path")
    req = PlanPath.Request()
    req.seed = 1
    res = ros_node.call_service(client, req, timeout=120)
    assert res.error_code == PlanPath.Response.SUCCESS, res.message
    pts = res.trajectory.points
    eff = np.array([list(p.effort) for p in pts])
    assert eff.shape == (len(pts), robot.num_cables)
    assert eff.min() >= robot.t_min + margin - 1e-9 and eff.max() <= robot.t_max - margin + 1e-9
    times = np.array([p.time_from_start.sec + 1e-9 * p.time_from_start.nanosec for p in pts])
    # fast winches: a few seconds, not the ≈ 9 s of the paper's slow ones
    assert 1.5 < times[-1] < 5.0
    joints = ros_node.collect(JointState, "/cdpr/joint_states")
    statuses = ros_node.collect(ControllerStatus, "/cdpr/controller_status", LATCHED)
    launch(node_cmd("cdpr_controller_sim", "controller_node")
           + ["--ros-args", "-p", "robot_file:=icra2021_8cable_fast", "-p", "real_time_factor:=0.0",
              "-p", "execute_latched_trajectory:=true"],
           "controller", ready_line="controller_node ready", timeout=90)
    done = ros_node.spin_until(lambda: any(s.comparison_valid for s in statuses), timeout=120)
    assert done, f"no final status; last: {statuses[-1] if statuses else None}"
    final = next(s for s in statuses if s.comparison_valid)
    assert final.state == ControllerStatus.STATE_SUCCEEDED, list(final.active_faults)
    assert robot.t_min <= final.min_tension <= final.max_tension <= robot.t_max
    # the executed tension range is the planned one up to 10 % of t_max (the time-resolved
    # comparison is tests/unit/timing/test_tension_execution.py: joint states here come at a
    # wall-clock rate, so how many fall inside a 2.8 s run at full speed depends on the load)
    assert final.min_tension >= eff.min() - 0.1 * robot.t_max
    assert final.max_tension <= eff.max() + 0.1 * robot.t_max
    ros_node.spin_for(0.3)
    assert joints and len(joints[-1].effort) == robot.num_cables
