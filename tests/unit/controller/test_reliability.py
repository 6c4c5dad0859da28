"""Issue 10, controller side: limits checked before motion, a safe stop that stays safe,
memory independent of the duration, and a way back out of a collision.

Each test reproduces an input that misbehaved before (numbers from issue 10) and checks the
answer against the robot's own limits or geometry.
"""
from __future__ import annotations

import tracemalloc
from dataclasses import replace

import numpy as np
import pytest

from cdpr_model import Scene, pose_from_xyz_yaw
from cdpr_model.errors import PoseError
from cdpr_controller_sim import (COLLISION, TRACKING_ERROR, ControllerConfig, ControllerSimulation, SimpleTrajectory,
                                 TrajectoryError, pose_trajectory, run_trajectory)
from cdpr_controller_sim import experiment, faults
from cdpr_controller_sim.experiment import STATE_FAULTED, STATE_SUCCEEDED


@pytest.fixture(scope="module")
def config() -> ControllerConfig:
    return ControllerConfig.default()


@pytest.fixture(scope="module")
def gentle(robot, free_waypoints):
    """Start pose -> up and across, well inside the limits (peak 0.47 m/s, 0.32 m/s²)."""
    return pose_trajectory(robot, free_waypoints, [3.5, 4.5], rate=100.0)


def _hold_trajectory(robot, pose, duration: float) -> SimpleTrajectory:
    lengths = robot.cable_lengths(pose)
    return SimpleTrajectory(times=np.array([0.0, duration]), positions=np.repeat(lengths, 2, axis=0),
                            velocities=np.zeros((2, 8)), accelerations=np.zeros((2, 8)),
                            poses=np.repeat(np.atleast_2d(pose), 2, axis=0), joint_names=list(robot.cable_names))


# ----------------------------------------------------------------------------- item 2: limits
def test_one_absurd_velocity_is_refused_before_motion(robot, start_pose, gentle, config):
    """Issue 10 item 2: one velocity of 1e300 m/s passed validation and faulted mid-run."""
    vel = gentle.velocities.copy()
    vel[300, 4] = 1e300
    sim = ControllerSimulation(robot, None, config)
    sim.hold(start_pose)
    x0 = sim.proto.x.copy()
    with pytest.raises(TrajectoryError) as info:
        sim.load(replace(gentle, velocities=vel))
    assert info.value.reason == "speed over the limit" and "cable_5" in str(info.value) and "point 300" in str(info.value)
    assert sim.state == 0 and np.array_equal(sim.proto.x, x0)


def test_ten_times_max_speed_is_refused(robot, start_pose, gentle, config):
    """Issue 10 item 2: a point at 5 m/s (10 x max_speed) ran to SUCCEEDED with 0 N tensions."""
    vel = gentle.velocities.copy()
    vel[200, 0] = 10 * robot.cable_max_speed[0]
    with pytest.raises(TrajectoryError, match="exceeds max_speed 0.5 m/s") as info:
        run_trajectory(robot, None, replace(gentle, velocities=vel), config)
    assert info.value.reason == "speed over the limit"
    # 10 % over is the tolerance: 1.09 x passes the check, 1.11 x does not
    for factor, ok in ((1.09, True), (1.11, False)):
        vel = gentle.velocities.copy()
        vel[200, 0] = factor * robot.cable_max_speed[0]
        sim = ControllerSimulation(robot, None, config)
        sim.hold(gentle.poses[0])
        if ok:
            sim.load(replace(gentle, velocities=vel))
        else:
            with pytest.raises(TrajectoryError):
                sim.load(replace(gentle, velocities=vel))


def test_position_jumps_accelerations_and_lengths_are_checked(robot, start_pose, gentle, config):
    sim = ControllerSimulation(robot, None, config)
    sim.hold(start_pose)
    acc = gentle.accelerations.copy()
    acc[100, 2] = -3.0 * robot.cable_max_acceleration[2]
    with pytest.raises(TrajectoryError) as info:
        sim.load(replace(gentle, accelerations=acc))
    assert info.value.reason == "acceleration over the limit"
    # velocities given as zero while the positions move 5 x too fast: the finite-difference rate is checked too
    slow = replace(gentle, times=gentle.times * 0.2, velocities=np.zeros((801, 8)), accelerations=np.zeros((801, 8)))
    with pytest.raises(TrajectoryError, match="length rate") as info:
        sim.load(slow)
    # lengths beyond anything the frame allows (the bound: farthest frame corner + |b_i|)
    _, hi = faults.cable_length_range(robot)
    corner_far = np.max(np.linalg.norm(np.array([[x, y, z] for x in (0, 3.67) for y in (0, 4.24) for z in (0, 2.76)])
                                       [None] - robot.exit_points[:, None], axis=2), axis=1)
    np.testing.assert_allclose(hi, corner_far + np.linalg.norm(robot.anchor_points, axis=1))
    pos = gentle.positions.copy()
    pos[50, 1] = 1e200
    with pytest.raises(TrajectoryError) as info:
        sim.load(replace(gentle, positions=pos))
    assert info.value.reason == "length out of range"


def test_fault_holds_the_measured_pose_not_a_corrupted_reference(robot, start_pose, gentle, config):
    """Issue 10 item 2: with the limit check off, the 1e300 velocity faults TRACKING_ERROR; the
    safe stop then held the corrupted reference and the platform rose from z = 1.25 to 4.15 m
    (frame top 2.76 m). Now the measured pose is held: the platform stays where it stopped."""
    unlimited = replace(config, faults=replace(config.faults, limit_tolerance=float("inf")))
    vel = gentle.velocities.copy()
    k = int(np.searchsorted(gentle.times, 4.0))
    vel[k, :] = 1e300
    sim = ControllerSimulation(robot, None, unlimited)
    sim.hold(start_pose)
    sim.load(replace(gentle, velocities=vel))
    sim.advance(gentle.times[-1] + 1.0, stop_when_finished=False)
    assert sim.state == STATE_FAULTED and sim.faults[0].code == TRACKING_ERROR
    stop = sim.proto.pose.copy()
    sim.advance(5.0, stop_when_finished=False)
    after = sim.proto.pose
    assert np.all(np.isfinite(after))
    assert np.linalg.norm(after[:3] - stop[:3]) < 5e-3
    assert robot.frame_min[2] < after[2] < robot.frame_max[2]
    assert np.all(sim.proto.tensions >= robot.t_min) and np.all(sim.proto.tensions <= robot.t_max)


class _SwitchScene:
    """A stand-in scene that collides once ``hit`` is set."""

    def __init__(self):
        self.hit = False

    def state_valid(self, poses):
        return np.full(np.asarray(poses).reshape(-1, 7).shape[0], not self.hit)

    def collisions(self, pose):
        return [_Label("platform/box_09")] if self.hit else []


class _Label:
    def __init__(self, label):
        self.label = label


def test_monitoring_goes_on_after_a_fault(robot, start_pose, gentle, config):
    """Before, monitoring ran only while RUNNING: a fault during the safe stop went unseen."""
    # the feed-forward tracks this gentle move within 1 µm (issue 22): a 0.1 µm limit trips
    tight = replace(config, faults=replace(config.faults, tracking_error_limit=1e-7))
    scene = _SwitchScene()
    sim = ControllerSimulation(robot, scene, tight)
    sim.hold(start_pose)
    sim.load(gentle)
    sim.advance(0.5, stop_when_finished=False)
    assert sim.state == STATE_FAULTED and sim.faults[0].code == TRACKING_ERROR
    n = len(sim.faults)
    scene.hit = True
    sim.advance(0.1, stop_when_finished=False)
    assert sim.state == STATE_FAULTED
    assert [f.label for f in sim.faults[n:]] == ["COLLISION platform/box_09"]
    sim.advance(0.5, stop_when_finished=False)                  # reported once, not every check
    assert sum(f.code == COLLISION for f in sim.faults) == 1


# ----------------------------------------------------------------------------- item 3: duration
def test_a_2_pow_31_s_hold_is_refused_and_memory_does_not_grow_with_duration(robot, start_pose, config):
    """Issue 10 item 3: time_from_start 2^31 - 1 s -> MemoryError (15.6 TiB) in the sim thread."""
    sim = ControllerSimulation(robot, None, config)
    sim.hold(start_pose)
    with pytest.raises(TrajectoryError) as info:
        sim.load(_hold_trajectory(robot, start_pose, 2.0 ** 31 - 1))
    assert info.value.reason == "duration over the cap" and "600 s" in str(info.value)
    # With the cap raised the same trajectory loads and runs in bounded memory.
    uncapped = replace(config, faults=replace(config.faults, max_trajectory_duration=1e10))
    peaks = []
    for duration in (500.0, 2.0 ** 31 - 1):
        sim = ControllerSimulation(robot, None, uncapped)
        sim.hold(start_pose)
        tracemalloc.start()
        sim.load(_hold_trajectory(robot, start_pose, duration))
        sim.advance(0.1, stop_when_finished=False)
        peaks.append(tracemalloc.get_traced_memory()[1])
        tracemalloc.stop()
        sim.advance(2.5, stop_when_finished=False)          # past the first reference window
        assert sim.state == 1 and 0.0 < sim.progress < 1.0
        np.testing.assert_allclose(sim.proto.pose[:3], start_pose[:3], atol=1e-3)
    assert max(peaks) < 20e6, peaks                     # bytes; a 500 s run used to take ~0.6 GB
    assert peaks[1] < 2 * peaks[0] + 1e6


def test_long_runs_keep_a_bounded_recording(robot, start_pose, config, monkeypatch):
    monkeypatch.setattr(experiment, "MAX_LOG_SAMPLES", 500)      # instead of running for hours
    sim = ControllerSimulation(robot, None, replace(config, log_rate=1000.0))
    sim.hold(start_pose)
    sim.load(_hold_trajectory(robot, start_pose, 200.0))
    sim.advance(6.0, stop_when_finished=False)                  # 6000 samples at 1 kHz
    assert 250 <= len(sim._log) < 500
    res = sim.result(compare=False)
    assert res.log_times[-1] == pytest.approx(6.0, abs=0.05) and np.all(np.diff(res.log_times) > 0)


# ----------------------------------------------------------------------------- item 8: zero quaternion
def test_an_all_zero_quaternion_is_refused_not_read_as_identity(robot, start_pose, gentle, config):
    sim = ControllerSimulation(robot, None, config)
    with pytest.raises(PoseError, match="quaternion"):
        sim.hold(np.array([1.8, 0.4, 0.1, 0.0, 0.0, 0.0, 0.0]))
    sim.hold(start_pose)
    poses = gentle.poses.copy()
    poses[10, 3:] = 0.0
    with pytest.raises(TrajectoryError) as info:
        sim.load(replace(gentle, poses=poses))
    assert info.value.reason == "bad pose"


# ----------------------------------------------------------------------------- item 11: recovery
@pytest.fixture(scope="module")
def boxed(robot):
    """The ICRA scene plus a 20 cm box 0.5 m in +x of the start pose, in the platform's way."""
    scene = Scene.load("icra2021", robot)
    boxed = scene.with_obstacles([{"id": "wall", "shape": "box", "dimensions": [0.2, 0.2, 0.2],
                                   "position": [2.3, 0.4, 0.1]}])
    assert boxed.state_valid(scene.start[None])[0]
    return boxed


def _collide(robot, scene, start_pose, config):
    """Into the wall; with collision_stop_time 0 (the measured pose held at once) the platform stops
    where the collision was detected, not overlapping the wall (the recovery cases below need that)."""
    into = pose_trajectory(robot, np.vstack([start_pose, pose_from_xyz_yaw(np.array([2.3, 0.4, 0.1]))]), 3.0,
                           rate=100.0)
    sim = ControllerSimulation(robot, scene, replace(config, collision_stop_time=0.0))
    sim.hold(start_pose)
    sim.load(into)
    sim.advance(4.0, stop_when_finished=False)
    # the abrupt stop at ~0.25 m/s slackens some cables for a moment: still reported (monitoring goes on)
    assert sim.state == STATE_FAULTED and sim.faults[0].label == "COLLISION platform/wall"
    assert {f.code for f in sim.faults[1:]} <= {"SLACK_CABLE"}
    assert not scene.state_valid(sim.proto.pose[None])[0]
    return sim


def test_after_a_collision_a_back_out_trajectory_runs(robot, boxed, start_pose, config):
    """Issue 10 item 11: the back-out faulted at once (its start is inside the clearance)."""
    sim = _collide(robot, boxed, start_pose, config)
    here = sim.proto.pose.copy()
    c0 = float(experiment.clearance_metric(boxed, here[None])[0])
    back = pose_trajectory(robot, np.vstack([here, start_pose]), 3.0, rate=100.0)
    sim.load(back)
    sim.advance(back.times[-1] + 1.0, stop_when_finished=False)
    assert sim.state == STATE_SUCCEEDED, [f.label for f in sim.faults]
    assert boxed.state_valid(sim.proto.pose[None])[0]
    np.testing.assert_allclose(sim.proto.pose[:3], start_pose[:3], atol=3e-3)
    assert float(experiment.clearance_metric(boxed, sim.proto.pose[None])[0]) > c0


def test_a_recovery_that_gets_closer_is_refused_and_recovery_can_be_switched_off(robot, boxed, start_pose, config):
    sim = _collide(robot, boxed, start_pose, config)
    here = sim.proto.pose.copy()
    deeper = here.copy()
    deeper[0] += 0.03
    with pytest.raises(TrajectoryError) as info:        # closer, and still in collision at the end
        sim.load(pose_trajectory(robot, np.vstack([here, deeper]), 1.0, rate=100.0))
    assert info.value.reason == "recovery ends in collision"
    via = here.copy()
    via[0] += 0.02
    with pytest.raises(TrajectoryError) as info:        # closer first, then back out
        sim.load(pose_trajectory(robot, np.vstack([here, via, start_pose]), [0.5, 3.0], rate=100.0))
    assert info.value.reason == "recovery reduces clearance"
    off = replace(config, faults=replace(config.faults, collision_recovery=False))
    sim = _collide(robot, boxed, start_pose, off)
    with pytest.raises(TrajectoryError) as info:
        sim.load(pose_trajectory(robot, np.vstack([sim.proto.pose, start_pose]), 3.0, rate=100.0))
    assert info.value.reason == "in collision, recovery off"
