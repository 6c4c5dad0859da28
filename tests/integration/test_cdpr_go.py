"""cdpr-go end to end over DDS (issue 20): plan through /cdpr/compute_path, execute through
/cdpr/follow_cable_trajectory with progress bars; Ctrl-C cancels with a decelerating stop (exit
130); an unreachable goal is a planning failure (exit 1); bad arguments exit 2; no server exit 4.
The oracles: the scenario's poses, the controller's own status topic and the documented codes."""
from __future__ import annotations

import signal
import subprocess

import numpy as np
import pytest

pytest.importorskip("rclpy")  # collected only in the ROS environment (make test)

from geometry_msgs.msg import PoseStamped  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.parameter_client import AsyncParameterClient  # noqa: E402
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402

from cdpr_interfaces.msg import ControllerStatus  # noqa: E402

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                     history=HistoryPolicy.KEEP_LAST)
GOAL = (1.8, 3.6, 0.1)          # icra2021's goal
START = (1.8, 0.4, 0.1)         # icra2021's start


def _go(node_cmd, ros_env, *args: str, timeout: float = 240.0) -> subprocess.CompletedProcess:
    return subprocess.run(node_cmd("cdpr_bringup", "cdpr-go") + list(args), env=ros_env, capture_output=True,
                          text=True, timeout=timeout)


def test_cdpr_go_success_ctrl_c_and_unreachable_goal(launch, node_cmd, ros_node, ros_env):
    statuses = ros_node.collect(ControllerStatus, "/cdpr/controller_status", LATCHED)
    poses = ros_node.collect(PoseStamped, "/cdpr/platform_pose")
    launch(node_cmd("cdpr_planner", "planner_node"), "planner", ready_line="planner_node ready", timeout=90)
    launch(node_cmd("cdpr_controller_sim", "controller_node") + ["--ros-args", "-p", "real_time_factor:=0.0"],
           "controller", ready_line="controller_node ready", timeout=60)

    # 1. success: planning and execution bars, the platform at the goal, exit 0
    proc = _go(node_cmd, ros_env, *map(str, GOAL), "--seed", "1")
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0, out[-4000:]
    assert "planning  [" in out and "planning: path of" in out, out[-4000:]
    assert "executing [" in out and "100 %" in out and "executing: done, platform at [1.800, 3.600, 0.100]" in out
    ros_node.spin_for(0.3)
    p = poses[-1].pose.position
    np.testing.assert_allclose([p.x, p.y, p.z], GOAL, atol=3e-3)

    # 2. Ctrl-C while executing (real time now): CANCELED with a stop, exit 130, no fault
    params = AsyncParameterClient(ros_node.node, "controller_node")
    assert ros_node.spin_until(params.services_are_ready, 30)
    fut = params.set_parameters([Parameter("real_time_factor", value=1.0)])
    assert ros_node.spin_until(fut.done, 15) and fut.result().results[0].successful
    go = launch(node_cmd("cdpr_bringup", "cdpr-go") + ["--goal", "start", "--seed", "2"], "go_back")
    launch.wait_for_line(go, "executing [", timeout=180)
    launch.wait_for_line(go, " 20 %", timeout=60)
    go.send_signal(signal.SIGINT)
    assert go.wait(timeout=30) == 130, go.log_text()[-4000:]
    log = go.log_text()
    assert "executing: canceled at" in log and "platform at rest" in log, log[-4000:]
    assert ros_node.spin_until(lambda: statuses and statuses[-1].state == ControllerStatus.STATE_STOPPED, 10)
    assert list(statuses[-1].active_faults) == []
    ros_node.spin_for(1.0)                     # drain the poses queued while the test was not spinning
    p = poses[-1].pose.position
    assert 0.5 < p.y < 3.5                      # stopped on the way back, not at either end

    # 3. an unreachable goal (above the frame): planning fails, exit 1, nothing moves
    n = len(statuses)
    proc = _go(node_cmd, ros_env, "1.8", "3.6", "3.5")
    out = proc.stdout + proc.stderr
    assert proc.returncode == 1, out[-4000:]
    assert "GOAL_OUTSIDE_FRAME" in out
    assert all(s.state != ControllerStatus.STATE_RUNNING for s in statuses[n:])


def test_cdpr_go_bad_arguments_and_no_server(node_cmd, ros_env):
    for args in (["1.8"], ["1", "2", "3", "4", "5"], ["--goal", "nowhere"], ["1", "2", "3", "--goal", "start"],
                 ["x", "y", "z"], ["1", "2", "nan"]):
        proc = _go(node_cmd, ros_env, *args, "--server-timeout", "1", timeout=60)
        assert proc.returncode == 2, (args, proc.stdout + proc.stderr)
        assert "Traceback" not in proc.stderr
    proc = _go(node_cmd, ros_env, "1.8", "3.6", "0.1", "--server-timeout", "1", timeout=60)
    assert proc.returncode == 4, proc.stdout + proc.stderr
    assert "/cdpr/compute_path" in proc.stderr and "Traceback" not in proc.stderr
