"""Property-based (hypothesis) inputs thrown at live nodes (issue 10): model_node's
EvaluatePose and /cdpr/platform_pose, controller_node's /cdpr/cable_trajectory.

For every generated input: an answer with a documented code (a response code, or a
ControllerStatus that counts the refusal / shows the run), no crash (the process lives, no
INTERNAL_ERROR), no hang (answer within ``ANSWER_TIMEOUT``); at the end the next good request
is served. Each test prints ``inputs tried / crashes / hangs = N / 0 / 0``.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("rclpy")  # collected only in the ROS environment (make test)

from builtin_interfaces.msg import Duration  # noqa: E402
from geometry_msgs.msg import PoseStamped  # noqa: E402
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint  # noqa: E402

from cdpr_interfaces.msg import ControllerStatus  # noqa: E402
from cdpr_interfaces.srv import EvaluatePose  # noqa: E402
from cdpr_model import RobotModel  # noqa: E402

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                     history=HistoryPolicy.KEEP_LAST)
ANSWER_TIMEOUT = 10.0
START = np.array([1.8, 0.4, 0.1, 0.0, 0.0, 0.0, 1.0])
ROBOT = RobotModel.default()
START_LENGTHS = ROBOT.cable_lengths(START)[0]
EVALUATE_CODES = {EvaluatePose.Response.SUCCESS, EvaluatePose.Response.MALFORMED_REQUEST,
                  EvaluatePose.Response.UNKNOWN_SCENARIO, EvaluatePose.Response.SINGULAR_POSE}


def _settings(n: int):
    return settings(max_examples=n, deadline=None, derandomize=True, database=None,
                    suppress_health_check=list(HealthCheck))


wild = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                 st.sampled_from([0.0, 1e-300, 1e154, 1e200, 1e308, -1e308, 2.0 ** 31 - 1]))
coordinate = st.one_of(st.floats(-2.0, 6.0), wild)
quaternion = st.one_of(st.just((0.0, 0.0, 0.0, 1.0)), st.just((0.0, 0.0, 0.0, 0.0)),
                       st.tuples(*[st.floats(-1, 1)] * 4), st.tuples(*[wild] * 4))
scenario = st.sampled_from(["", "", "", "icra2021", "none", "no_such_scenario", "../etc/passwd", "\u00e9\u00e8" * 40])


def _report(capsys, what: str, tried: int, crashes: int, hangs: int) -> None:
    with capsys.disabled():
        print(f"\n[hypothesis] {what}: inputs tried / crashes / hangs = {tried} / {crashes} / {hangs}")


@pytest.fixture
def model_node(launch, node_cmd):
    return launch(node_cmd("cdpr_model", "model_node") + ["--ros-args", "--params-file", "config/model.yaml"],
                  "model_node", ready_line="model_node ready", timeout=60)


def _good_request() -> EvaluatePose.Request:
    req = EvaluatePose.Request()
    req.pose.position.x, req.pose.position.y, req.pose.position.z = 1.8, 0.4, 0.1
    req.pose.orientation.w = 1.0
    return req


def test_model_node_evaluate_pose_and_platform_pose_properties(model_node, ros_node, capsys):
    client = ros_node.create_client(EvaluatePose, "/cdpr/evaluate_pose")
    ros_node.wait_for_service(client, 30)
    pub = ros_node.create_publisher(PoseStamped, "/cdpr/platform_pose", 100)
    lengths = ros_node.collect(JointState, "/cdpr/cable_lengths")
    stats = {"tried": 0, "crashes": 0, "hangs": 0}

    @_settings(120)
    @given(xyz=st.tuples(coordinate, coordinate, coordinate), q=quaternion, scen=scenario)
    def evaluate(xyz, q, scen):
        req = EvaluatePose.Request()
        req.pose.position.x, req.pose.position.y, req.pose.position.z = xyz
        o = req.pose.orientation
        o.x, o.y, o.z, o.w = q
        req.scenario = scen
        stats["tried"] += 1
        future = client.call_async(req)
        if not ros_node.spin_until(future.done, ANSWER_TIMEOUT):
            stats["hangs"] += 1
            return
        res = future.result()
        if res.error_code not in EVALUATE_CODES or model_node.poll() is not None:
            stats["crashes"] += 1
            return
        assert res.message
        if res.error_code == EvaluatePose.Response.SUCCESS:
            assert all(math.isfinite(v) for v in res.cable_lengths) and len(res.cable_lengths) == 8
            assert all(math.isfinite(v) for v in (res.margins.capacity, res.margins.dexterity))

    @_settings(200)
    @given(xyz=st.tuples(coordinate, coordinate, coordinate), q=quaternion)
    def topic(xyz, q):
        msg = PoseStamped()
        msg.header.frame_id = "cdpr_base"
        msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = xyz
        o = msg.pose.orientation
        o.x, o.y, o.z, o.w = q
        pub.publish(msg)
        stats["tried"] += 1
        ros_node.spin_for(0.002)

    evaluate()
    topic()
    ros_node.spin_for(0.5)
    if model_node.poll() is not None:
        stats["crashes"] += 1
    # an exception the callback boundary had to catch is a crash avoided, still a bug: counted
    stats["crashes"] += sum(model_node.log_text().count(f"[model_node]: {cb}:") for cb in ("_on_pose", "_on_evaluate"))
    _report(capsys, "model_node EvaluatePose + /cdpr/platform_pose", **stats)
    assert stats["crashes"] == 0 and stats["hangs"] == 0, (stats, model_node.log_text()[-3000:])
    # the next good request / pose is served
    res = ros_node.call_service(client, _good_request(), timeout=30)
    assert res.error_code == EvaluatePose.Response.SUCCESS
    np.testing.assert_allclose(res.cable_lengths, START_LENGTHS, atol=1e-9)
    n = len(lengths)
    good = PoseStamped()
    good.pose.position.x, good.pose.position.y, good.pose.position.z = 1.8, 0.4, 0.1
    good.pose.orientation.w = 1.0

    def answered():
        pub.publish(good)
        ros_node.spin_for(0.05)
        return len(lengths) > n and np.allclose(lengths[-1].position, START_LENGTHS, atol=1e-9)
    assert ros_node.spin_until(answered, 20)


@st.composite
def trajectory_msgs(draw):
    n = draw(st.integers(0, 5))
    names = draw(st.sampled_from([list(ROBOT.cable_names), list(reversed(ROBOT.cable_names)),
                                  list(ROBOT.cable_names)[:7], [f"w{i}" for i in range(8)], []]))
    msg = JointTrajectory()
    msg.joint_names = names
    step = draw(st.one_of(st.integers(1, 3), st.sampled_from([0, 2 ** 31 - 1, 100_000])))
    for k in range(n):
        m = len(names) if draw(st.integers(0, 9)) else draw(st.integers(0, 9))
        pos = [float(START_LENGTHS[i % 8]) for i in range(m)]
        if m and draw(st.booleans()):
            pos[draw(st.integers(0, m - 1))] = draw(wild)
        vel = [] if draw(st.booleans()) else [draw(st.one_of(st.just(0.0), wild)) for _ in range(m)]
        sec = min(k * step, 2 ** 31 - 1) if draw(st.integers(0, 5)) else draw(st.integers(-(2 ** 31), 2 ** 31 - 1))
        msg.points.append(JointTrajectoryPoint(positions=pos, velocities=vel,
                                               time_from_start=Duration(sec=sec, nanosec=draw(st.integers(0, 999_999_999)))))
    return msg


def test_controller_node_cable_trajectory_properties(launch, node_cmd, ros_node, capsys):
    proc = launch(node_cmd("cdpr_controller_sim", "controller_node") + ["--ros-args", "-p", "real_time_factor:=0.0"],
                  "controller", ready_line="controller_node ready", timeout=60)
    statuses = ros_node.collect(ControllerStatus, "/cdpr/controller_status", LATCHED)
    pub = ros_node.create_publisher(JointTrajectory, "/cdpr/cable_trajectory", LATCHED)
    assert ros_node.spin_until(lambda: pub.get_subscription_count() > 0 and statuses, 20)
    stats = {"tried": 0, "crashes": 0, "hangs": 0}

    def answered_since(k: int, refused: int) -> bool:
        # an answer: the refusal counted, or a run that started and finished (status with the comparison)
        return any(s.trajectories_refused > refused or s.comparison_valid for s in statuses[k:])

    @_settings(60)
    @given(msg=trajectory_msgs())
    def publish(msg):
        k = len(statuses)
        refused = statuses[-1].trajectories_refused
        pub.publish(msg)
        stats["tried"] += 1
        if not ros_node.spin_until(lambda: answered_since(k, refused), ANSWER_TIMEOUT):
            stats["hangs"] += 1
            return
        if proc.poll() is not None or any("INTERNAL_ERROR" in f for s in statuses[k:] for f in s.active_faults):
            stats["crashes"] += 1

    publish()
    _report(capsys, "controller_node /cdpr/cable_trajectory", **stats)
    assert stats["crashes"] == 0 and stats["hangs"] == 0, (stats, proc.log_text()[-3000:])
    # the next good trajectory is served: a 2 s hold at the current pose
    from cdpr_controller_sim import pose_trajectory
    from cdpr_model import pose_from_xyz_yaw
    tr = pose_trajectory(ROBOT, np.vstack([START, pose_from_xyz_yaw(np.array([1.8, 0.6, 0.4]))]), 2.0, rate=50.0)
    msg = JointTrajectory(joint_names=list(ROBOT.cable_names))
    for k, t in enumerate(tr.times):
        sec = int(t)
        msg.points.append(JointTrajectoryPoint(positions=tr.positions[k].tolist(), velocities=tr.velocities[k].tolist(),
                                               time_from_start=Duration(sec=sec, nanosec=int(round((t - sec) * 1e9)))))
    k = len(statuses)
    pub.publish(msg)
    assert ros_node.spin_until(lambda: any(s.comparison_valid for s in statuses[k:]), 60)
    final = next(s for s in statuses[k:] if s.comparison_valid)
    assert final.state == ControllerStatus.STATE_SUCCEEDED, (final.active_faults, final.last_refusal)
