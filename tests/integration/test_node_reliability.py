"""Issue 10 over DDS, model_node and controller_node: hostile inputs get an answer with a
documented code, the node stays alive and serves the next good request; Ctrl-C exits 0.

Reproductions (issue 10): item 1 (a 1e308 pose killed model_node; EvaluatePose at 1e200 too;
at (1e308, 1e308, 1e308) it answered SUCCESS with infinite lengths), item 2 (a 1e300
velocity passed validation), item 3 (a 2^31 - 1 s hold left a zombie controller), item 5
(Ctrl-C under launch: RCLError traceback in model_node), item 8 (refusals only in the log; a
restarted controller executed the latched trajectory of an earlier session).
"""
from __future__ import annotations

import math
import threading
import time

import numpy as np
import pytest

pytest.importorskip("rclpy")  # collected only in the ROS environment (make test)

from builtin_interfaces.msg import Duration  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from geometry_msgs.msg import PoseStamped  # noqa: E402
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint  # noqa: E402

from cdpr_interfaces.msg import ControllerStatus  # noqa: E402
from cdpr_interfaces.srv import EvaluatePose  # noqa: E402
from cdpr_model import RobotModel, pose_from_xyz_yaw  # noqa: E402

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                     history=HistoryPolicy.KEEP_LAST)
START = np.array([1.8, 0.4, 0.1, 0.0, 0.0, 0.0, 1.0])      # icra2021 start = the controller's hold pose


# ----------------------------------------------------------------------------- helpers
def _pose_msg(p) -> PoseStamped:
    msg = PoseStamped()
    msg.header.frame_id = "cdpr_base"
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = (float(v) for v in p[:3])
    o = msg.pose.orientation
    o.x, o.y, o.z, o.w = (float(v) for v in p[3:])
    return msg


def _request(x: float, y: float, z: float) -> EvaluatePose.Request:
    req = EvaluatePose.Request()
    req.pose.position.x, req.pose.position.y, req.pose.position.z = x, y, z
    req.pose.orientation.w = 1.0
    return req


def _duration(t: float) -> Duration:
    sec = int(math.floor(t))
    return Duration(sec=sec, nanosec=min(int(round((t - sec) * 1e9)), 999_999_999))


def _traj_msg(robot: RobotModel, tr, *, times=None, velocities=None) -> JointTrajectory:
    msg = JointTrajectory()
    msg.header.frame_id = "cdpr_base"
    msg.joint_names = list(robot.cable_names)
    times = tr.times if times is None else times
    velocities = tr.velocities if velocities is None else velocities
    for k, t in enumerate(times):
        msg.points.append(JointTrajectoryPoint(positions=tr.positions[k].tolist(), velocities=velocities[k].tolist(),
                                               accelerations=tr.accelerations[k].tolist(), time_from_start=_duration(t)))
    return msg


def _short(robot: RobotModel, seconds: float = 2.5):
    from cdpr_controller_sim import pose_trajectory
    wps = np.vstack([START, pose_from_xyz_yaw(np.array([1.8, 0.7, 0.6]), 0.0)])
    return pose_trajectory(robot, wps, seconds, rate=50.0)


def _controller(launch, node_cmd, *params: str):
    args = ["--ros-args", "-p", "real_time_factor:=0.0"]
    for p in params:
        args += ["-p", p]
    return launch(node_cmd("cdpr_controller_sim", "controller_node") + args, "controller",
                  ready_line="controller_node ready", timeout=60)


def _final(statuses, after: int = 0):
    return next((s for s in statuses[after:] if s.comparison_valid), None)


# ----------------------------------------------------------------------------- model_node
@pytest.fixture
def model_node(launch, node_cmd):
    return launch(node_cmd("cdpr_model", "model_node") + ["--ros-args", "--params-file", "config/model.yaml"],
                  "model_node", ready_line="model_node ready", timeout=60)


def test_model_node_absurd_poses_are_malformed_and_the_node_keeps_serving(model_node, ros_node):
    robot = RobotModel.default()
    codes = EvaluatePose.Response
    lengths = ros_node.collect(JointState, "/cdpr/cable_lengths")
    diags = ros_node.collect(DiagnosticArray, "/diagnostics")
    pub = ros_node.create_publisher(PoseStamped, "/cdpr/platform_pose", 10)
    assert ros_node.spin_until(lambda: pub.get_subscription_count() > 0, 15)
    bad = START.copy()
    bad[0] = 1e308                                           # killed model_node (ZeroDivisionError)
    for _ in range(3):
        pub.publish(_pose_msg(bad))
        ros_node.spin_for(0.1)
    client = ros_node.create_client(EvaluatePose, "/cdpr/evaluate_pose")
    for xyz in ((1e200, 0.4, 0.1), (1e308, 1e308, 1e308), (-1e155, 2.0, 1.0), (3.67 + 1e4, 2.0, 1.0)):
        res = ros_node.call_service(client, _request(*xyz), timeout=30)
        assert res.error_code == codes.MALFORMED_REQUEST, (xyz, res.error_code, res.message)
        assert "outside the frame" in res.message and not res.cable_lengths
    # merely outside the frame (by 1 m) is a pose: answered, inside_frame false
    res = ros_node.call_service(client, _request(4.67, 2.0, 1.0), timeout=30)
    assert res.error_code == codes.SUCCESS and not res.inside_frame
    np.testing.assert_allclose(res.cable_lengths, robot.cable_lengths(np.array([4.67, 2.0, 1.0, 0, 0, 0, 1]))[0],
                               atol=1e-9)
    # the ignored topic poses were diagnosed, and a good pose is still answered
    assert ros_node.spin_until(lambda: any(s.level == DiagnosticStatus.WARN and "outside the frame" in s.message
                                           for d in diags for s in d.status), 10)
    good = START.copy()

    def answered():
        pub.publish(_pose_msg(good))
        ros_node.spin_for(0.1)
        return lengths
    assert ros_node.spin_until(answered, 20)
    np.testing.assert_allclose(lengths[-1].position, robot.cable_lengths(good)[0], atol=1e-9)
    assert model_node.poll() is None


def test_model_node_ctrl_c_while_callbacks_fire_exits_0(launch, node_cmd, ros_node):
    """Issue 10 item 5: under ros2 launch, Ctrl-C gave 'RCLError: publisher's context is invalid'
    in _on_pose (3 runs of 3). Here poses flood the node while it gets SIGINT."""
    pub = ros_node.create_publisher(PoseStamped, "/cdpr/platform_pose", 100)
    msg = _pose_msg(START)
    for run in range(3):
        proc = launch(node_cmd("cdpr_model", "model_node"), f"model_node_{run}", ready_line="model_node ready",
                      timeout=60)
        assert ros_node.spin_until(lambda: pub.get_subscription_count() > 0, 15)
        stop = threading.Event()

        def flood():
            while not stop.is_set():
                pub.publish(msg)
                time.sleep(0.001)
        t = threading.Thread(target=flood, daemon=True)
        t.start()
        ros_node.spin_for(0.5 + 0.3 * run)
        code = launch.stop(proc)
        stop.set()
        t.join()
        log = proc.log_text()
        assert code == 0, log[-3000:]
        assert "Traceback" not in log and "RCLError" not in log, log[-3000:]


# ----------------------------------------------------------------------------- controller_node
def test_controller_refuses_a_2_pow_31_s_hold_and_serves_the_next_trajectory(launch, node_cmd, ros_node):
    """Issue 10 item 3: the sim thread died of MemoryError; nothing was published any more."""
    robot = RobotModel.default()
    statuses = ros_node.collect(ControllerStatus, "/cdpr/controller_status", LATCHED)
    poses = ros_node.collect(PoseStamped, "/cdpr/platform_pose")
    proc = _controller(launch, node_cmd)
    pub = ros_node.create_publisher(JointTrajectory, "/cdpr/cable_trajectory", LATCHED)
    tr = _short(robot)
    hold = _traj_msg(robot, tr, times=np.array([0.0, 2.0 ** 31 - 1]))
    hold.points = hold.points[:1] + [JointTrajectoryPoint(positions=tr.positions[0].tolist(),
                                                          time_from_start=Duration(sec=2 ** 31 - 1))]
    hold.points[0].velocities, hold.points[0].accelerations = [], []
    pub.publish(hold)
    assert ros_node.spin_until(lambda: any(s.trajectories_refused for s in statuses), 30)
    st = next(s for s in statuses if s.trajectories_refused)
    assert st.state == ControllerStatus.STATE_FAULTED
    assert any(f.startswith("MALFORMED_TRAJECTORY: duration over the cap") for f in st.active_faults), st.active_faults
    assert "max_trajectory_duration" in st.last_refusal
    n = len(poses)
    assert ros_node.spin_until(lambda: len(poses) > n + 10, 10), "the controller stopped publishing"
    after = len(statuses)
    pub.publish(_traj_msg(robot, tr))
    assert ros_node.spin_until(lambda: _final(statuses, after) is not None, 60)
    final = _final(statuses, after)
    assert final.state == ControllerStatus.STATE_SUCCEEDED and list(final.active_faults) == []
    p = poses[-1].pose.position
    np.testing.assert_allclose([p.x, p.y, p.z], tr.poses[-1, :3], atol=3e-3)
    assert proc.poll() is None


def test_controller_refuses_an_absurd_velocity_and_reports_a_busy_refusal(launch, node_cmd, ros_node):
    """Issue 10 items 2 and 8: a 1e300 velocity ran (and faulted mid-way); a trajectory arriving
    mid-run was refused only in the log."""
    robot = RobotModel.default()
    statuses = ros_node.collect(ControllerStatus, "/cdpr/controller_status", LATCHED)
    poses = ros_node.collect(PoseStamped, "/cdpr/platform_pose")
    _controller(launch, node_cmd, "real_time_factor:=1.0")
    pub = ros_node.create_publisher(JointTrajectory, "/cdpr/cable_trajectory", LATCHED)
    tr = _short(robot, 4.0)
    vel = tr.velocities.copy()
    vel[50, 3] = 1e300
    pub.publish(_traj_msg(robot, tr, velocities=vel))
    assert ros_node.spin_until(lambda: any(s.trajectories_refused == 1 for s in statuses), 30)
    st = next(s for s in statuses if s.trajectories_refused == 1)
    assert st.last_refusal.startswith("MALFORMED_TRAJECTORY: speed over the limit") and "cable_4" in st.last_refusal
    ros_node.spin_for(0.5)
    p = poses[-1].pose.position
    np.testing.assert_allclose([p.x, p.y, p.z], START[:3], atol=2e-3)          # nothing moved
    # a good one runs; another one published mid-run is refused as BUSY, on the status topic
    after = len(statuses)
    pub.publish(_traj_msg(robot, tr))
    assert ros_node.spin_until(lambda: any(s.state == ControllerStatus.STATE_RUNNING for s in statuses[after:]), 30)
    pub.publish(_traj_msg(robot, tr))
    assert ros_node.spin_until(lambda: any(s.trajectories_refused == 2 for s in statuses), 30)
    busy = next(s for s in statuses if s.trajectories_refused == 2)
    assert busy.state == ControllerStatus.STATE_RUNNING and busy.last_refusal.startswith("BUSY:")
    assert ros_node.spin_until(lambda: _final(statuses, after) is not None, 60)
    assert _final(statuses, after).state == ControllerStatus.STATE_SUCCEEDED


def test_a_restarted_controller_does_not_run_the_latched_trajectory_of_an_earlier_session(
        launch, node_cmd, ros_node):
    robot = RobotModel.default()
    statuses = ros_node.collect(ControllerStatus, "/cdpr/controller_status", LATCHED)
    poses = ros_node.collect(PoseStamped, "/cdpr/platform_pose")
    pub = ros_node.create_publisher(JointTrajectory, "/cdpr/cable_trajectory", LATCHED)
    pub.publish(_traj_msg(robot, _short(robot)))              # latched before the controller starts
    ros_node.spin_for(0.5)
    proc = _controller(launch, node_cmd)
    assert ros_node.spin_until(lambda: any(s.trajectories_refused for s in statuses), 30)
    st = next(s for s in statuses if s.trajectories_refused)
    assert st.state == ControllerStatus.STATE_IDLE and st.last_refusal.startswith("STALE_TRAJECTORY:")
    assert "execute_latched_trajectory" in st.last_refusal
    ros_node.spin_for(1.0)
    p = poses[-1].pose.position
    np.testing.assert_allclose([p.x, p.y, p.z], START[:3], atol=2e-3)
    assert all(s.state == ControllerStatus.STATE_IDLE for s in statuses)
    assert launch.stop(proc) == 0


def test_controller_ctrl_c_while_running_exits_0(launch, node_cmd, ros_node):
    robot = RobotModel.default()
    statuses = ros_node.collect(ControllerStatus, "/cdpr/controller_status", LATCHED)
    proc = _controller(launch, node_cmd, "real_time_factor:=1.0")
    pub = ros_node.create_publisher(JointTrajectory, "/cdpr/cable_trajectory", LATCHED)
    pub.publish(_traj_msg(robot, _short(robot, 4.0)))
    assert ros_node.spin_until(lambda: any(s.state == ControllerStatus.STATE_RUNNING for s in statuses), 30)
    code = launch.stop(proc)
    log = proc.log_text()
    assert code == 0 and "Traceback" not in log, log[-3000:]
