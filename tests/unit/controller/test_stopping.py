"""Decelerating stops (issue 20): the braking law, the path and twist stop references, and the
simulated stops — at rest within stop_time with every tension inside [t_min, t_max] (the
simulator's own tensions, every control step), where the old stop (a jump to a hold) slackened
cables for 25–100 ms.

Oracles: the braking law's closed form; finite differences of the references; the robot's
cable lengths of the stop's poses; the trajectory's Hermite interpolation at the re-timed path
time; the prototype's measured rates and tensions.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from cdpr_model import Scene, pose_from_xyz_yaw
from cdpr_controller_sim import ControllerConfig, ControllerSimulation, pose_trajectory
from cdpr_controller_sim.experiment import STATE_FAULTED, STATE_RUNNING, STATE_STOPPED, STATE_STOPPING
from cdpr_controller_sim.stopping import (MIN_STOP_TIME, PATH_STOP, TWIST_STOP, braking_law, path_stop,
                                          reference_point_twist, sample_reference, stop_duration, twist_stop)

DT = 1e-3


@pytest.fixture(scope="module")
def config() -> ControllerConfig:
    return ControllerConfig.default()


@pytest.fixture(scope="module")
def gentle(robot, start_pose):
    """One rest-to-rest move up and across in 6 s (quintic: full speed around 40-60 %)."""
    return pose_trajectory(robot, np.vstack([start_pose, pose_from_xyz_yaw(np.array([1.8, 1.4, 1.0]), 0.2)]), 6.0,
                           rate=100.0)


def _running(robot, start_pose, trajectory, config, seconds):
    sim = ControllerSimulation(robot, None, config)
    sim.hold(start_pose)
    sim.load(trajectory)
    sim.advance(seconds, stop_when_finished=False)
    assert sim.state == STATE_RUNNING
    return sim


def test_braking_law_closed_form():
    law = braking_law(0.8, DT)
    assert law.tau[0] == 0.0 and law.duration == pytest.approx(0.8)
    assert law.r[0] == 1.0 and law.r[-1] == pytest.approx(0.0, abs=1e-15)
    assert law.r_dot[0] == 0.0 and law.r_dot[-1] == pytest.approx(0.0, abs=1e-12)
    assert law.s[-1] == pytest.approx(0.4)                         # distance = v T / 2
    np.testing.assert_allclose(np.gradient(law.s, law.tau), law.r, atol=2e-6)
    np.testing.assert_allclose(np.gradient(law.r, law.tau), law.r_dot, atol=2e-2)
    assert np.max(np.abs(law.r_dot)) * 0.8 == pytest.approx(1.5)   # peak deceleration 1.5 v / T
    assert np.all(np.diff(law.r) <= 0)
    with pytest.raises(ValueError):
        braking_law(0.0, DT)


def test_stop_duration_keeps_the_deceleration_within_the_acceleration_limit():
    a = np.full(8, 1.0)
    assert stop_duration(np.zeros(8), a, 1.0) == MIN_STOP_TIME               # at rest: the shortest
    assert stop_duration(np.full(8, 0.5), a, 1.0) == pytest.approx(0.75)     # full speed: 1.5 * 0.5 / 1
    assert stop_duration(np.full(8, 5.0), a, 1.0) == 1.0                     # capped by stop_time
    assert stop_duration(np.full(8, 0.5), a, 1.0, cap=0.1) == pytest.approx(0.1)
    assert stop_duration(np.array([np.inf] * 8), a, 0.7) == 0.7


def test_path_stop_retimes_the_remaining_reference(robot, gentle):
    tr = gentle
    t0 = 2.0
    _, v0, _ = sample_reference(tr.times, tr.positions, tr.velocities, tr.accelerations, t0)
    T = stop_duration(v0[0], robot.cable_max_acceleration, 1.0)
    ref = path_stop(robot, tr.times, tr.positions, tr.velocities, tr.accelerations, tr.poses, t0, T, DT)
    law = braking_law(T, DT)
    assert ref.kind == PATH_STOP and ref.duration == pytest.approx(law.duration)
    np.testing.assert_allclose(ref.path_times, t0 + law.s)
    p, v, _ = sample_reference(tr.times, tr.positions, tr.velocities, tr.accelerations, ref.path_times)
    np.testing.assert_allclose(ref.lengths, p, atol=1e-12)          # on the planned path
    np.testing.assert_allclose(ref.rates[0], v0[0], atol=1e-12)     # no jump in speed at the start
    assert np.all(ref.rates[-1] == 0.0)
    np.testing.assert_allclose(np.gradient(ref.lengths, law.tau, axis=0)[1:-1], ref.rates[1:-1], atol=2e-4)
    np.testing.assert_allclose(np.gradient(ref.rates, law.tau, axis=0)[2:-2], ref.accelerations[2:-2], atol=2e-2)
    np.testing.assert_allclose(ref.poses[:, :3], np.array([np.interp(ref.path_times, tr.times, tr.poses[:, i])
                                                           for i in range(3)]).T, atol=1e-4)
    # near the end the stop is shortened so that it ends exactly at the trajectory's end
    late = tr.times[-1] - 0.1
    end = path_stop(robot, tr.times, tr.positions, tr.velocities, tr.accelerations, tr.poses, late, 1.0, DT)
    assert end.duration == pytest.approx(0.2) and end.path_times[-1] == pytest.approx(tr.times[-1])


def test_twist_stop_brakes_along_the_current_motion(robot, start_pose):
    v0 = np.array([0.2, -0.1, 0.3])
    w0 = np.array([0.0, 0.0, 0.4])
    pose = pose_from_xyz_yaw(np.array([1.8, 1.5, 1.0]), 0.1)
    ref = twist_stop(robot, pose, v0, w0, 0.6, DT)
    assert ref.kind == TWIST_STOP and ref.path_times is None
    np.testing.assert_allclose(ref.poses[-1, :3], pose[:3] + v0 * 0.3, atol=1e-12)      # v T / 2
    yaw = 2 * np.arctan2(ref.poses[-1, 5], ref.poses[-1, 6])
    assert yaw == pytest.approx(0.1 + 0.4 * 0.3, abs=1e-9)
    np.testing.assert_allclose(ref.lengths, robot.cable_lengths(ref.poses), atol=1e-12)
    tau = np.arange(ref.lengths.shape[0]) * DT
    np.testing.assert_allclose(np.gradient(ref.lengths, tau, axis=0)[1:-1], ref.rates[1:-1], atol=1e-5)
    assert np.all(ref.rates[-1] == 0.0)
    # a pure translation: the centre of mass decelerates as v0 r'(tau)
    straight = twist_stop(robot, pose, v0, np.zeros(3), 0.6, DT)
    law = braking_law(0.6, DT)
    np.testing.assert_allclose(straight.com_accelerations[2:-2], (v0[None] * law.r_dot[:, None])[2:-2], atol=2e-5)


def test_cancel_at_40_percent_stops_within_stop_time_with_every_tension_in_bounds(robot, start_pose, gentle, config):
    sim = _running(robot, start_pose, gentle, config, 0.4 * gentle.times[-1])
    T = sim.stop()
    assert sim.state == STATE_STOPPING and 0 < T <= config.stop_time
    progress0 = sim.progress
    speeds = []
    while sim.state == STATE_STOPPING:
        sim.advance(0.01, stop_when_finished=False)
        speeds.append(np.max(np.abs(sim.proto.free_length_rates)))
    assert sim.state == STATE_STOPPED and sim.time <= 0.4 * gentle.times[-1] + T + 0.011
    sim.advance(0.2, stop_when_finished=False)
    assert np.max(np.abs(sim.proto.free_length_rates)) < 2e-3        # at rest
    st = sim.status()
    assert st.active_faults == ()                                   # no SLACK_CABLE, no fault at all
    assert robot.t_min <= st.min_tension and st.max_tension <= robot.t_max   # every step of run and stop
    assert sim.progress > progress0 and sim.progress < 1.0 and sim.finished
    assert max(speeds[:5]) > 0.1                                    # it was moving when the stop began
    # the platform rests on the planned path: its pose is the trajectory's at the reached path time
    t_end = sim.progress * gentle.times[-1]
    planned = np.array([np.interp(t_end, gentle.times, gentle.poses[:, i]) for i in range(3)])
    np.testing.assert_allclose(sim.proto.pose[:3], planned, atol=2e-3)
    # the next trajectory starts from where it stopped
    here = sim.proto.pose.copy()
    sim.load(pose_trajectory(robot, np.vstack([here, start_pose]), 3.0, rate=100.0))
    sim.advance(4.0, stop_when_finished=False)
    assert sim.status().state_name == "SUCCEEDED"


def test_a_fault_at_speed_brakes_from_the_measured_state_without_slack(robot, start_pose, gentle, config):
    sim = _running(robot, start_pose, gentle, config, 0.45 * gentle.times[-1])
    lin, _ = reference_point_twist(robot, sim.proto.x)
    assert np.linalg.norm(lin) > 0.2                               # at speed
    here = sim.proto.pose.copy()
    sim.internal_fault("test: an exception in the loop")
    assert sim.state == STATE_FAULTED and sim.braking
    T = sim.stop_duration
    assert MIN_STOP_TIME <= T <= config.stop_time
    sim.advance(T + 0.3, stop_when_finished=False)
    assert not sim.braking and np.max(np.abs(sim.proto.free_length_rates)) < 2e-3
    st = sim.status()
    assert [f for f in st.active_faults] == ["INTERNAL_ERROR"]       # no SLACK_CABLE during the stop
    assert robot.t_min <= st.min_tension and st.max_tension <= robot.t_max
    # it kept the direction of motion for v T / 2 (within the tracking of the braking reference)
    np.testing.assert_allclose(sim.proto.pose[:3] - here[:3], lin * T / 2, atol=5e-3)


def test_a_collision_stops_within_collision_stop_time(robot, start_pose, config):
    scene = Scene.load("icra2021", robot).with_obstacles(
        [{"id": "wall", "shape": "box", "dimensions": [0.2, 0.2, 0.2], "position": [2.3, 0.4, 0.1]}])
    into = pose_trajectory(robot, np.vstack([start_pose, pose_from_xyz_yaw(np.array([2.3, 0.4, 0.1]))]), 3.0,
                           rate=100.0)
    for stop_time in (0.1, 0.25):
        cfg = replace(config, collision_stop_time=stop_time)
        sim = ControllerSimulation(robot, scene, cfg)
        sim.hold(start_pose)
        sim.load(into)
        while not sim.faults:
            sim.advance(0.01, stop_when_finished=False)
        assert sim.faults[0].label == "COLLISION platform/wall" and sim.braking
        assert sim.stop_duration <= stop_time + 1e-9
        sim.advance(stop_time + 0.5, stop_when_finished=False)
        assert np.max(np.abs(sim.proto.free_length_rates)) < 5e-3
    # the softer collision stop (0.25 s) keeps the tensions in bounds; 0.1 s (the default) may not
    assert {f.code for f in sim.faults} == {"COLLISION"}


def test_sample_reference_one_instant_is_the_vector_path(gentle):
    tr = gentle
    rng = np.random.default_rng(7)
    for t in np.concatenate([rng.uniform(-1.0, tr.times[-1] + 1.0, 50), tr.times[[0, 1, -2, -1]]]):
        one = sample_reference(tr.times, tr.positions, tr.velocities, tr.accelerations, float(t))
        many = sample_reference(tr.times, tr.positions, tr.velocities, tr.accelerations, np.array([t, t]))
        for a, b in zip(one, many):
            np.testing.assert_allclose(a[0], b[0], rtol=0, atol=1e-13)
