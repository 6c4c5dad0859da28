"""controller_node over DDS: publish the planner's cable-length trajectory for the default
scenario, receive joint states, the simulated pose, /clock and a final ControllerStatus with
SUCCEEDED and the comparison, with the node's 50 Hz collision check of the scene on.

The trajectory is planned in this process by the planner library (AFG-RRT*, fixed seed), as
planner_node would. Expected values are checked against independent facts: the trajectory's
final point and poses, the robot's tension bounds, the scene's clearances of the planned
poses, and the published stream itself.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from builtin_interfaces.msg import Duration
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from geometry_msgs.msg import PoseStamped
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from cdpr_interfaces.msg import ControllerStatus
from cdpr_model import RobotModel, pose_from_xyz_yaw

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                     history=HistoryPolicy.KEEP_LAST)
#: Reader queue for the streams: deeper than the controller's stream history (stream_depth 2000), so
#: a test process starved of CPU loses no sample of a run at real_time_factor 0 (a depth of 10 lost
#: ~25 % of the platform poses with two CPU hogs).
STREAM = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)


SEED = 1


@pytest.fixture(scope="module")
def planned():
    """(robot, scene, trajectory) of the default scenario, planned once for the module."""
    from cdpr_model import Scene
    from cdpr_planner import AfgRrtStar, PlannerConfig
    robot = RobotModel.default()
    scene = Scene.default(robot)
    result = AfgRrtStar(robot, scene, PlannerConfig()).plan(scene.start, scene.goal, seed=SEED)
    assert result.success, f"the planner did not solve the default scenario (seed {SEED}): {result.message}"
    return robot, scene, result.trajectory


def _short_trajectory(robot: RobotModel):
    """A short rest-to-rest run from the start pose (for the malformed-message test)."""
    from cdpr_controller_sim import pose_trajectory
    wps = pose_from_xyz_yaw(np.array([[1.8, 0.4, 0.1], [1.8, 0.7, 0.6], [1.6, 1.2, 0.9]]), np.array([0.0, 0.0, 0.1]))
    return pose_trajectory(robot, wps, [2.5, 2.5], rate=50.0)


def _msg(robot: RobotModel, tr) -> JointTrajectory:
    msg = JointTrajectory()
    msg.header.frame_id = "cdpr_base"
    msg.joint_names = list(robot.cable_names)
    for k, t in enumerate(tr.times):
        sec = int(math.floor(t))
        pt = JointTrajectoryPoint(positions=tr.positions[k].tolist(), velocities=tr.velocities[k].tolist(),
                                  accelerations=tr.accelerations[k].tolist(),
                                  time_from_start=Duration(sec=sec, nanosec=int(round((t - sec) * 1e9)) % 1_000_000_000))
        msg.points.append(pt)
    return msg


def test_controller_node_executes_the_planned_trajectory(launch, node_cmd, ros_node, planned):
    robot, scene, tr = planned
    duration = float(tr.times[-1] - tr.times[0])
    joints = ros_node.collect(JointState, "/cdpr/joint_states", STREAM)
    poses = ros_node.collect(PoseStamped, "/cdpr/platform_pose", STREAM)
    clocks = ros_node.collect(Clock, "/clock")
    statuses = ros_node.collect(ControllerStatus, "/cdpr/controller_status", LATCHED)
    pub = ros_node.create_publisher(JointTrajectory, "/cdpr/cable_trajectory", LATCHED)
    # Published before the node starts: transient-local delivers it once the node subscribes.
    pub.publish(_msg(robot, tr))
    # Default parameters but as fast as possible: the 50 Hz collision check of the scene is on;
    # the trajectory was latched before the node started, so it must be asked to run it.
    launch(node_cmd("cdpr_controller_sim", "controller_node")
           + ["--ros-args", "-p", "real_time_factor:=0.0", "-p", "collision_check_rate:=50.0",
              "-p", "execute_latched_trajectory:=true"],
           "controller", ready_line="controller_node ready", timeout=60)
    done = ros_node.spin_until(lambda: any(s.comparison_valid for s in statuses), timeout=120)
    assert done, f"no final status; last: {statuses[-1] if statuses else None}"
    final = next(s for s in statuses if s.comparison_valid)
    assert final.state == ControllerStatus.STATE_SUCCEEDED and final.state_name == "SUCCEEDED", final.active_faults
    assert list(final.active_faults) == []
    assert final.progress == pytest.approx(1.0)
    assert 0 < final.tracking_error_rms <= 2e-3 and final.tracking_error_max <= 5e-3
    assert robot.t_min <= final.min_tension <= final.max_tension <= robot.t_max
    # The run ends after the trajectory and the 0.5 s settle hold. The status stream is keep-last 1
    # at "as fast as possible": on a loaded machine the test may first see a status a few steps
    # later than the one published at the end (seen: +0.03..0.04 s with two CPU hogs), so the
    # exact end is checked from below and only bounded generously from above (the deterministic
    # end time is pinned in tests/unit/controller, which steps the simulation without a clock).
    assert duration + 0.5 - 0.02 <= final.sim_time <= duration + 0.5 + 30.0, (final.sim_time, duration)
    # comparison: margins in range, executed ≈ planned; clearances ≈ the scene's along the plan
    for p_mean, e_mean in ((final.planned_mean_capacity, final.executed_mean_capacity),
                           (final.planned_mean_dexterity, final.executed_mean_dexterity)):
        assert 0.0 < p_mean < 1.0 and e_mean == pytest.approx(p_mean, abs=0.01)
    cl = scene.clearances(tr.poses)
    assert final.planned_min_cable_obstacle_clearance == pytest.approx(float(np.min(cl.cable_obstacle)), abs=2e-3)
    assert final.planned_min_platform_obstacle_clearance == pytest.approx(float(np.min(cl.platform_obstacle)),
                                                                          abs=2e-3)
    assert 0.0 < final.executed_min_cable_obstacle_clearance
    assert 0.0 < final.executed_min_platform_obstacle_clearance
    # the streams (100 Hz of simulated time, reliable) arrive after the final status on a loaded
    # machine: the test process takes them as fast as it gets CPU; wait for them, a hang guard only
    # (in order: the run's last samples, at its final pose, come last)
    expected = 100 * duration * 0.9

    def _at_end(m) -> bool:
        q = m.pose.position
        return bool(np.linalg.norm(np.array([q.x, q.y, q.z]) - tr.poses[-1, :3]) <= 3e-3)

    def _lengths_at_end(m) -> bool:
        return bool(np.max(np.abs(np.asarray(m.position) - tr.positions[-1])) <= 3e-3)

    assert ros_node.spin_until(lambda: len(poses) > expected and len(joints) > expected and _at_end(poses[-1])
                               and _lengths_at_end(joints[-1]), timeout=90), (len(poses), len(joints), expected)
    assert joints and poses and clocks
    js = joints[-1]
    assert list(js.name) == robot.cable_names and len(js.position) == len(js.effort) == 8
    # the platform ended at the trajectory's final pose (within 3 mm) and the lengths agree
    p = poses[-1].pose.position
    assert poses[-1].header.frame_id == "cdpr_base"
    np.testing.assert_allclose([p.x, p.y, p.z], tr.poses[-1, :3], atol=3e-3)
    np.testing.assert_allclose(js.position, tr.positions[-1], atol=3e-3)
    assert all(robot.t_min <= t <= robot.t_max for t in js.effort)
    # every published executed pose is collision-free in the scene (independent of the node's check)
    executed = np.array([[m.pose.position.x, m.pose.position.y, m.pose.position.z, m.pose.orientation.x,
                          m.pose.orientation.y, m.pose.orientation.z, m.pose.orientation.w] for m in poses])
    assert executed.shape[0] > expected
    assert np.all(scene.state_valid(executed))
    # /clock is simulated time and increases
    stamps = [c.clock.sec + 1e-9 * c.clock.nanosec for c in clocks]
    assert stamps == sorted(stamps) and stamps[-1] >= duration


def test_controller_node_rejects_a_malformed_trajectory(launch, node_cmd, ros_node):
    robot = RobotModel.default()
    tr = _short_trajectory(robot)
    msg = _msg(robot, tr)
    msg.joint_names = [f"winch_{i}" for i in range(8)]
    statuses = ros_node.collect(ControllerStatus, "/cdpr/controller_status", LATCHED)
    launch(node_cmd("cdpr_controller_sim", "controller_node") + ["--ros-args", "-p", "real_time_factor:=0.0"],
           "controller", ready_line="controller_node ready", timeout=60)
    pub = ros_node.create_publisher(JointTrajectory, "/cdpr/cable_trajectory", LATCHED)
    pub.publish(msg)
    ok = ros_node.spin_until(lambda: any(s.state == ControllerStatus.STATE_FAULTED for s in statuses), timeout=30)
    assert ok
    st = next(s for s in statuses if s.state == ControllerStatus.STATE_FAULTED)
    assert any(f.startswith("MALFORMED_TRAJECTORY") and "joint names" in f for f in st.active_faults), st.active_faults
    assert not st.comparison_valid


def test_unknown_scenario_stops_the_node_with_a_clear_error(ros_env, node_cmd):
    """A typo in the scenario must not start a controller whose collision monitor is off."""
    import subprocess

    proc = subprocess.run(node_cmd("cdpr_controller_sim", "controller_node")
                          + ["--ros-args", "-p", "scenario:=no_such_scene"],
                          env=ros_env, capture_output=True, text=True, timeout=60)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 2, out
    assert "unknown scenario 'no_such_scene'" in out and "icra2021" in out, out
    assert "Traceback" not in out and "controller_node ready" not in out, out


@pytest.mark.parametrize("value, says", [("-1", "out of range"), ("2000.5", "expecting type 'INTEGER'")])
def test_bad_stream_depth_stops_the_node_with_a_clear_error(ros_env, node_cmd, value, says):
    """A parameter of the wrong type or out of its range: exit 2 with BAD_PARAMETER, no traceback
    (rclpy's parameter exceptions are caught at the node boundary, for every node)."""
    import subprocess

    proc = subprocess.run(node_cmd("cdpr_controller_sim", "controller_node")
                          + ["--ros-args", "-p", f"stream_depth:={value}"],
                          env=ros_env, capture_output=True, text=True, timeout=60)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 2, out
    assert "error [BAD_PARAMETER]" in out and "stream_depth" in out and says in out, out
    assert "Traceback" not in out and "controller_node ready" not in out, out
