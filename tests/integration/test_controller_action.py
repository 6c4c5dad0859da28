"""controller_node's FollowCableTrajectory action over DDS (issue 20) and its intake, parameters
and refusals (issue 26 items 4, 5, 8, 10).

Independent oracles: the trajectories are built here from poses (pose_trajectory); the robot's
tension bounds; the published /cdpr/joint_states (encoder rates and tensions, stamped with sim
time) for the stop; the .action's constants for the codes; the documented refusal reasons.
"""
from __future__ import annotations

import math
import struct

import numpy as np
import pytest

pytest.importorskip("rclpy")  # collected only in the ROS environment (make test)

from builtin_interfaces.msg import Duration  # noqa: E402
from rclpy.action import ActionClient  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.parameter_client import AsyncParameterClient  # noqa: E402
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint  # noqa: E402

from action_msgs.msg import GoalStatus  # noqa: E402
from cdpr_interfaces.action import FollowCableTrajectory  # noqa: E402
from cdpr_interfaces.msg import ControllerStatus, JointTolerance  # noqa: E402
from cdpr_model import RobotModel, pose_from_xyz_yaw  # noqa: E402

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                     history=HistoryPolicy.KEEP_LAST)
#: A publisher that keeps a burst (transient-local: compatible with the controller's intake).
BURST = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                   history=HistoryPolicy.KEEP_LAST)
START = np.array([1.8, 0.4, 0.1, 0.0, 0.0, 0.0, 1.0])      # icra2021 start = the controller's hold pose
UP = pose_from_xyz_yaw(np.array([1.8, 0.9, 0.8]), 0.0)
R = FollowCableTrajectory.Result
ROBOT = RobotModel.default()
FEEDBACK_RATE = 25.0     # controller_node default [Hz, sim time]
STOP_TIME = 1.0          # controller_node default [s]


# ----------------------------------------------------------------------------- helpers
def _duration(t: float) -> Duration:
    sec = int(math.floor(t))
    return Duration(sec=sec, nanosec=min(int(round((t - sec) * 1e9)), 999_999_999))


def _msg(tr, names=None) -> JointTrajectory:
    msg = JointTrajectory()
    msg.header.frame_id = "cdpr_base"
    msg.joint_names = list(ROBOT.cable_names) if names is None else list(names)
    for k, t in enumerate(tr.times):
        msg.points.append(JointTrajectoryPoint(positions=tr.positions[k].tolist(), velocities=tr.velocities[k].tolist(),
                                               accelerations=tr.accelerations[k].tolist(), time_from_start=_duration(t)))
    return msg


def _move(a, b, seconds: float = 4.0):
    from cdpr_controller_sim import pose_trajectory
    return pose_trajectory(ROBOT, np.vstack([a, b]), seconds, rate=50.0)


def _pose(p) -> np.ndarray:
    return np.array([p.position.x, p.position.y, p.position.z, p.orientation.x, p.orientation.y, p.orientation.z,
                     p.orientation.w])


def _stamp(h) -> float:
    return h.stamp.sec + 1e-9 * h.stamp.nanosec


def _controller(launch, node_cmd, *params: str):
    args = ["--ros-args"]
    for p in params:
        args += ["-p", p]
    return launch(node_cmd("cdpr_controller_sim", "controller_node") + args, "controller",
                  ready_line="controller_node ready", timeout=60)


class Goals:
    """An action client on the test node: send a goal, collect its feedback, optionally cancel."""

    def __init__(self, ros_node) -> None:
        self.ros = ros_node
        self.client = ActionClient(ros_node.node, FollowCableTrajectory, "/cdpr/follow_cable_trajectory")
        assert ros_node.spin_until(self.client.server_is_ready, 30), "no /cdpr/follow_cable_trajectory server"

    def send(self, goal, feedback: list | None = None):
        future = self.client.send_goal_async(goal, feedback_callback=(lambda m: feedback.append(m.feedback))
                                             if feedback is not None else None)
        assert self.ros.spin_until(future.done, 30), "goal not answered"
        handle = future.result()
        assert handle.accepted
        return handle

    def result(self, handle, timeout: float = 90.0, cancel_when=None):
        res = handle.get_result_async()
        canceled = False

        def done():
            nonlocal canceled
            if cancel_when is not None and not canceled and cancel_when():
                handle.cancel_goal_async()
                canceled = True
            return res.done()
        assert self.ros.spin_until(done, timeout), "no result"
        return res.result()

    def run(self, goal, **kw):
        fb: list = []
        out = self.result(self.send(goal, fb), **kw)
        return out, fb


# ----------------------------------------------------------------------------- the action
def test_action_feedback_cancel_invalid_joints_path_tolerance_then_the_next_goal(launch, node_cmd, ros_node):
    joints = ros_node.collect(JointState, "/cdpr/joint_states", 1000)
    statuses = ros_node.collect(ControllerStatus, "/cdpr/controller_status", LATCHED)
    _controller(launch, node_cmd, "real_time_factor:=2.0")
    goals = Goals(ros_node)

    # 1. a good goal: SUCCESSFUL, feedback at feedback_rate of sim time
    up = _move(START, UP)
    out, fb = goals.run(FollowCableTrajectory.Goal(trajectory=_msg(up)))
    assert out.status == GoalStatus.STATUS_SUCCEEDED and out.result.error_code == R.SUCCESSFUL, out.result.error_string
    stamps = np.array([_stamp(f.header) for f in fb])
    assert np.all(np.diff(stamps) > 0)
    span = stamps[-1] - stamps[0]
    assert span >= up.times[-1] - 0.1                           # the whole run (plus the settle) is covered
    assert (len(fb) - 1) / span == pytest.approx(FEEDBACK_RATE, rel=0.05)
    for f in fb:
        assert list(f.joint_names) == ROBOT.cable_names and f.state in ("RUNNING", "STOPPING")
        np.testing.assert_allclose(np.subtract(f.desired.positions, f.actual.positions), f.error.positions, atol=1e-12)
        assert ROBOT.t_min <= f.min_tension <= f.max_tension <= ROBOT.t_max
    assert [f.progress for f in fb] == sorted(f.progress for f in fb) and fb[-1].progress == pytest.approx(1.0)
    # desired = the trajectory's lengths at the feedback's instant (time_from_start)
    k = len(fb) // 2
    t = fb[k].desired.time_from_start.sec + 1e-9 * fb[k].desired.time_from_start.nanosec
    np.testing.assert_allclose(fb[k].desired.positions, [np.interp(t, up.times, up.positions[:, i]) for i in range(8)],
                               atol=2e-4)
    assert np.max(np.abs(fb[k].error.positions)) < 1e-3
    here = _pose(out.result.final_pose)
    np.testing.assert_allclose(here[:3], UP[:3], atol=3e-3)

    # 2. cancel at ~40 %: CANCELED, at rest within stop_time, every tension >= t_min meanwhile, no fault
    back = _move(here, START)
    fb = []
    handle = goals.send(FollowCableTrajectory.Goal(trajectory=_msg(back)), fb)
    out = goals.result(handle, cancel_when=lambda: bool(fb) and fb[-1].progress >= 0.4)
    r = out.result
    assert out.status == GoalStatus.STATUS_CANCELED and r.error_code == R.CANCELED, r.error_string
    assert 0.0 < r.stop_duration <= STOP_TIME
    assert 0.4 <= r.progress < 0.9
    stopping = [_stamp(f.header) for f in fb if f.state == "STOPPING"]
    assert stopping, "no STOPPING feedback"
    t_stop = min(stopping) - 1.0 / FEEDBACK_RATE               # the stop began after the last RUNNING sample
    assert ros_node.spin_until(lambda: joints and _stamp(joints[-1].header) > t_stop + STOP_TIME + 0.5, 30)
    window = [j for j in joints if t_stop - 0.05 <= _stamp(j.header) <= t_stop + STOP_TIME + 0.5]
    assert len(window) > 100
    assert min(min(j.effort) for j in window) >= ROBOT.t_min          # no slack during the stop
    rest = [j for j in window if _stamp(j.header) >= t_stop + STOP_TIME]
    assert rest and max(max(abs(v) for v in j.velocity) for j in rest) < 2e-3   # at rest within stop_time
    assert r.min_tension >= ROBOT.t_min and r.max_tension <= ROBOT.t_max
    assert ros_node.spin_until(lambda: statuses and statuses[-1].state == ControllerStatus.STATE_STOPPED, 10)
    assert list(statuses[-1].active_faults) == []
    here = _pose(r.final_pose)

    # 3. wrong joint names: INVALID_JOINTS
    back = _move(here, START)
    out, _ = goals.run(FollowCableTrajectory.Goal(trajectory=_msg(back, [f"winch_{i}" for i in range(8)])))
    assert out.status == GoalStatus.STATUS_ABORTED and out.result.error_code == R.INVALID_JOINTS
    assert "wrong joint names" in out.result.error_string
    # a tolerance for a joint that is not a cable: INVALID_JOINTS too
    goal = FollowCableTrajectory.Goal(trajectory=_msg(back), goal_tolerance=[JointTolerance(name="cable_9", position=0.1)])
    out, _ = goals.run(goal)
    assert out.result.error_code == R.INVALID_JOINTS and "cable_9" in out.result.error_string

    # 4. a path tolerance below the tracking error: PATH_TOLERANCE_VIOLATED, with a stop
    goal = FollowCableTrajectory.Goal(trajectory=_msg(back), path_tolerance=[JointTolerance(name="cable_1", position=1e-7)])
    out, _ = goals.run(goal)
    assert out.status == GoalStatus.STATUS_ABORTED and out.result.error_code == R.PATH_TOLERANCE_VIOLATED
    assert "cable_1 position error" in out.result.error_string
    here = _pose(out.result.final_pose)

    # 5. the next good goal executes
    out, _ = goals.run(FollowCableTrajectory.Goal(trajectory=_msg(_move(here, START))))
    assert out.result.error_code == R.SUCCESSFUL, out.result.error_string
    np.testing.assert_allclose(_pose(out.result.final_pose)[:3], START[:3], atol=3e-3)


def test_one_intake_for_topic_and_action_first_runs_the_rest_is_busy(launch, node_cmd, ros_node):
    """Issue 26 item 4: two trajectories back to back while idle: in 7 of 25 trials A vanished and
    B ran. Now a burst of five from the topic: the first runs, four are refused BUSY (counted);
    an action goal during the run is refused BUSY too; two goals back to back: the first runs."""
    statuses = ros_node.collect(ControllerStatus, "/cdpr/controller_status", LATCHED)
    _controller(launch, node_cmd, "real_time_factor:=1.0")
    pub = ros_node.create_publisher(JointTrajectory, "/cdpr/cable_trajectory", BURST)
    assert ros_node.spin_until(lambda: pub.get_subscription_count() > 0, 15)
    up = _msg(_move(START, UP, 3.0))
    for _ in range(5):
        pub.publish(up)
    assert ros_node.spin_until(lambda: any(s.trajectories_refused == 4 for s in statuses), 30), \
        [(s.state_name, s.trajectories_refused, s.last_refusal) for s in statuses[-3:]]
    busy = next(s for s in statuses if s.trajectories_refused == 4)
    assert busy.state == ControllerStatus.STATE_RUNNING and busy.last_refusal.startswith("BUSY:")
    goals = Goals(ros_node)
    out, _ = goals.run(FollowCableTrajectory.Goal(trajectory=up))
    assert out.status == GoalStatus.STATUS_ABORTED and out.result.error_code == R.INVALID_GOAL
    assert out.result.error_string.startswith("BUSY:")
    assert ros_node.spin_until(lambda: statuses[-1].state == ControllerStatus.STATE_SUCCEEDED, 60)
    assert statuses[-1].trajectories_refused == 5
    ros_node.spin_for(0.3)
    down = FollowCableTrajectory.Goal(trajectory=_msg(_move(UP, START, 3.0)))
    first, second = goals.send(down), goals.send(down)
    a, b = goals.result(first), goals.result(second)
    assert a.result.error_code == R.SUCCESSFUL, a.result.error_string
    assert b.result.error_code == R.INVALID_GOAL and b.result.error_string.startswith("BUSY:")
    assert statuses[-1].trajectories_refused == 6


# ----------------------------------------------------------------------------- parameters, refusals
def _set(ros_node, client, name: str, value) -> tuple[bool, str]:
    future = client.set_parameters([Parameter(name, value=value)])
    assert ros_node.spin_until(future.done, 15)
    res = future.result().results[0]
    return res.successful, res.reason


def _refusal(ros_node, pub, statuses, msg) -> str:
    n = statuses[-1].trajectories_refused if statuses else 0
    pub.publish(msg)
    assert ros_node.spin_until(lambda: statuses and statuses[-1].trajectories_refused > n, 30)
    return statuses[-1].last_refusal


def test_parameters_are_validated_and_take_effect_and_refusals_say_why(launch, node_cmd, ros_node):
    """Issue 26 item 5 (max_trajectory_duration 0.5 accepted and ignored, limit_tolerance nan and
    scenario no_such_scene accepted) and item 8 (no joint names -> 'ragged points', length -1 ->
    'speed over the limit', time_from_start -100 s run as a 101 s hold)."""
    statuses = ros_node.collect(ControllerStatus, "/cdpr/controller_status", LATCHED)
    _controller(launch, node_cmd, "real_time_factor:=0.0")
    params = AsyncParameterClient(ros_node.node, "controller_node")
    assert ros_node.spin_until(lambda: params.services_are_ready(), 30)
    pub = ros_node.create_publisher(JointTrajectory, "/cdpr/cable_trajectory", BURST)
    assert ros_node.spin_until(lambda: pub.get_subscription_count() > 0 and statuses, 15)
    # refused sets, each with its reason; the node is unchanged
    for name, value, says in (("limit_tolerance", float("nan"), "NaN"), ("scenario", "no_such_scene", "read-only"),
                              ("real_time_factor", -1.0, "out of range"), ("stop_time", 0.01, "out of range"),
                              ("collision_stop_time", 0.02, "out of range"), ("max_trajectory_points", 1, "out of range"),
                              ("kp", 1.0, "read-only"), ("frame_id", "", "must not be empty"),
                              ("settle_time", float("inf"), "out of range")):
        ok, reason = _set(ros_node, params, name, value)
        assert not ok and says in reason, (name, value, reason)
    ok, _ = _set(ros_node, params, "collision_stop_time", 0.0)
    assert ok
    # an accepted set takes effect: a 4 s trajectory is now over the duration cap
    ok, reason = _set(ros_node, params, "max_trajectory_duration", 0.5)
    assert ok, reason
    two = _msg(_move(START, UP, 4.0))
    assert _refusal(ros_node, pub, statuses, two).startswith("MALFORMED_TRAJECTORY: duration over the cap")
    ok, _ = _set(ros_node, params, "max_trajectory_duration", 600.0)
    assert ok
    # refusal reasons as documented (docs/controller.md "Trajectory refusals")
    no_names = _msg(_move(START, UP, 4.0))
    no_names.joint_names = []
    assert _refusal(ros_node, pub, statuses, no_names).startswith("MALFORMED_TRAJECTORY: missing joint_names")
    negative = _msg(_move(START, UP, 4.0))
    negative.points[0].positions = [-1.0] + list(negative.points[0].positions[1:])
    assert _refusal(ros_node, pub, statuses, negative).startswith("MALFORMED_TRAJECTORY: non-positive length")
    early = _msg(_move(START, UP, 4.0))
    early.points[0].time_from_start = Duration(sec=-100)
    assert _refusal(ros_node, pub, statuses, early).startswith("MALFORMED_TRAJECTORY: negative time")
    # the path tolerance default is live: a goal without tolerances now aborts on it
    ok, _ = _set(ros_node, params, "path_position_tolerance", 1e-7)
    assert ok
    out, _ = Goals(ros_node).run(FollowCableTrajectory.Goal(trajectory=two))
    assert out.result.error_code == R.PATH_TOLERANCE_VIOLATED, out.result.error_string


def _serialized_trajectory(points: int, lengths: np.ndarray) -> bytes:
    """A JointTrajectory of ``points`` points (positions only, 1 ms apart) serialized as plain
    CDR (little endian, doubles 8-aligned from the end of the 4-byte encapsulation header),
    built with numpy: the message object itself would take a minute to build."""
    head = serialize_message(JointTrajectory(joint_names=list(ROBOT.cable_names)))   # ..., points count 0
    start = len(head) - 4                     # where the point count is (head ends with it)
    assert head[:2] == b"\x00\x01" and struct.unpack_from("<I", head, start)[0] == 0
    pos = np.asarray(lengths, dtype="<f8").tobytes()

    def point(offset: int, t_ns: int) -> tuple[bytes, int]:
        out = struct.pack("<I", len(lengths))
        offset += 4
        pad = (-offset) % 8
        out += b"\x00" * pad + pos + struct.pack("<III", 0, 0, 0) + struct.pack("<iI", t_ns // 10 ** 9, t_ns % 10 ** 9)
        return out, offset + pad + len(pos) + 20

    offset = start                            # body offset (after the encapsulation header) of point 0
    first, offset = point(offset, 0)
    second, after = point(offset, 1_000_000)
    assert (after - offset) % 8 == 0          # every later point has the second one's layout
    tile = np.tile(np.frombuffer(second, dtype=np.uint8), (points - 1, 1))
    t_ns = np.arange(1, points, dtype=np.int64) * 1_000_000
    tile[:, -8:-4] = (t_ns // 10 ** 9).astype("<i4").view(np.uint8).reshape(-1, 4)
    tile[:, -4:] = (t_ns % 10 ** 9).astype("<u4").view(np.uint8).reshape(-1, 4)
    data = head[:start] + struct.pack("<I", points) + first + tile.tobytes()
    if points <= 10:       # the generator's own check against rclpy
        back = deserialize_message(data, JointTrajectory)
        assert len(back.points) == points and back.points[-1].time_from_start.nanosec == (points - 1) * 1_000_000
        np.testing.assert_array_equal(back.points[-1].positions, lengths)
    return data


def test_a_million_point_trajectory_is_refused_at_once_and_the_topics_go_on(launch, node_cmd, ros_node):
    """Issue 26 item 10: a 10^6-point trajectory was accepted and the controller's topics went
    silent for 20.5 s. Now it is refused from its header (max_trajectory_points, before
    deserialization) and /cdpr/joint_states keeps coming."""
    import time

    _serialized_trajectory(5, ROBOT.cable_lengths(START)[0])          # the generator round-trips
    arrivals: list[float] = []
    ros_node.create_subscription(JointState, "/cdpr/joint_states", lambda m: arrivals.append(time.monotonic()), 1000)
    statuses = ros_node.collect(ControllerStatus, "/cdpr/controller_status", LATCHED)
    _controller(launch, node_cmd, "real_time_factor:=1.0")
    pub = ros_node.create_publisher(JointTrajectory, "/cdpr/cable_trajectory", BURST)
    assert ros_node.spin_until(lambda: pub.get_subscription_count() > 0 and arrivals, 15)
    data = _serialized_trajectory(1_000_000, ROBOT.cable_lengths(START)[0])
    t0 = time.monotonic()
    pub.publish(data)
    assert ros_node.spin_until(lambda: statuses and statuses[-1].trajectories_refused == 1, 60)
    assert "too many points" in statuses[-1].last_refusal and "1000000 points" in statuses[-1].last_refusal
    ros_node.spin_for(1.0)
    during = [t for t in arrivals if t >= t0 - 0.5]
    gaps = np.diff(during)
    assert len(during) > 50 and gaps.max() < 5.0, f"joint_states silent for {gaps.max():.1f} s"  # a hang guard
    # and a good trajectory still runs
    out, _ = Goals(ros_node).run(FollowCableTrajectory.Goal(trajectory=_msg(_move(START, UP, 4.0))))
    assert out.result.error_code == R.SUCCESSFUL, out.result.error_string


def test_a_scene_change_ends_the_goal_with_scene_changed_after_a_stop(launch, helper_cmd, ros_node):
    """The executor's SCENE_CHANGED path (the scene helper's monitor will call it next wave)."""
    from std_msgs.msg import String
    launch(helper_cmd("scene_change_controller.py", "--ros-args", "-p", "real_time_factor:=1.0"), "controller",
           ready_line="controller_node ready", timeout=60)
    trigger = ros_node.create_publisher(String, "/test/scene_changed", 10)
    goals = Goals(ros_node)
    assert ros_node.spin_until(lambda: trigger.get_subscription_count() > 0, 15)
    fb: list = []
    handle = goals.send(FollowCableTrajectory.Goal(trajectory=_msg(_move(START, UP, 4.0))), fb)
    sent = []

    def trigger_once() -> bool:
        if fb and fb[-1].progress >= 0.3 and not sent:
            trigger.publish(String(data="box_99 added on the path"))
            sent.append(True)
        return False
    out = goals.result(handle, cancel_when=trigger_once)
    r = out.result
    assert out.status == GoalStatus.STATUS_ABORTED and r.error_code == R.SCENE_CHANGED, r.error_string
    assert "box_99 added on the path" in r.error_string and 0 < r.stop_duration <= STOP_TIME
    assert 0.3 <= r.progress < 1.0 and r.min_tension >= ROBOT.t_min
