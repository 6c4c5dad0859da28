"""The controller's scene watch (issue 23 part 2): the remaining trajectory against a changed
scene, and the stop it picks when contact would come before the decelerating stop ends.

Oracles: the scene's own per-pose collision list (``Scene.collisions``) at the reported contact,
the full ``check_path`` of the whole remaining path, the braking law's stop distance (a path stop
of duration T ends T/2 of trajectory time later), the tension band checked number by number on the
stop's feed-forward tensions, and the simulator's own tensions during the stop.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from cdpr_model import Scene, pose_from_xyz_yaw
from cdpr_model.path_validity import check_path
from cdpr_model.rotations import interpolate_poses
from cdpr_model.scene_ops import SceneOperation as Op, VersionedScene
from cdpr_controller_sim import ControllerConfig, ControllerSimulation, pose_trajectory
from cdpr_controller_sim.experiment import STATE_RUNNING, STATE_STOPPED, STATE_STOPPING
from cdpr_controller_sim.scene_watch import (CONTACT_GUARD, check_remaining, choose_stop, start_index)
from cdpr_controller_sim.stopping import MIN_STOP_TIME, path_stop, stop_feedforward

OVER_THE_WALL = [[1.8, 0.4, 0.1], [1.8, 0.4, 0.85], [1.3, 1.6, 0.85], [1.3, 2.6, 0.85], [1.8, 3.6, 0.85],
                 [1.8, 3.6, 0.1]]
DT = 1e-3


def dense(points, n=40):
    wps = pose_from_xyz_yaw(np.array(points, dtype=float), 0.0)
    return np.concatenate([interpolate_poses(a, b, np.linspace(0, 1, n))[:-1] for a, b in zip(wps[:-1], wps[1:])]
                          + [wps[-1:]])


@pytest.fixture(scope="module")
def live(robot):
    return VersionedScene(Scene.load("icra2021", robot))


def test_start_index_is_the_knot_at_or_before_now():
    t = np.array([0.0, 0.1, 0.2, 0.3])
    assert [start_index(t, x) for x in (-1.0, 0.0, 0.05, 0.1, 0.29, 0.3, 9.0)] == [0, 0, 0, 1, 2, 3, 3]


def test_a_box_on_the_remaining_path_is_found_with_where_and_when(live):
    path = dense(OVER_THE_WALL)
    times = np.arange(len(path)) * 0.05
    k = 120
    r = live.apply([Op.add({"id": "intruder", "shape": "box", "dimensions": [0.3, 0.3, 0.3],
                            "position": path[k, :3].tolist()})], platform_pose=path[10])
    assert r.applied
    try:
        v = check_remaining(live.scene, path, times, r.changed, t_now=10 * 0.05 + 0.01)
        assert not v.valid and v.start_index == 10 and v.obstacle == "intruder" and "intruder" in v.pair
        assert 10 * 0.05 < v.contact_time <= k * 0.05
        # the full check of the remaining path (every obstacle) finds the same first invalid place
        full = check_path(live.scene, path, start_index=10, times=times, capacity_threshold=None)
        assert v.contact_index == full.first_invalid_index and v.contact_time == pytest.approx(full.first_invalid_time)
        # independently: the platform, moved to the reported contact position, is within reach of the box
        c = np.array(v.contact_position)
        assert np.all(np.abs(c - path[k, :3]) < 0.15 + 0.3 + 0.2)     # half the box + platform size + step
        j = v.contact_index
        probe = interpolate_poses(path[j], path[min(j + 1, len(path) - 1)], np.linspace(0, 1, 65))
        assert any("intruder" in h.label for p in probe for h in live.scene.collisions(p))
        if "along the motion" in v.reason:          # the path's own pose numbers
            assert f"along the motion {v.contact_index} -> {v.contact_index + 1}" in v.reason, v.reason
        text = v.describe(live.version)
        assert "obstacle 'intruder'" in text and f"scene v{live.version}" in text and "platform centre" in text
        # from later instants on, the answer is the full check's from there (the platform past the
        # box, a cable may still reach it near the goal); with nothing changed the rest is valid
        for s0 in (k + 30, len(path) - 3):
            later = check_remaining(live.scene, path, times, r.changed, t_now=times[s0])
            oracle = check_path(live.scene, path, start_index=s0, times=times, capacity_threshold=None)
            assert later.valid == oracle.valid
            assert later.valid or later.contact_index == oracle.first_invalid_index
        assert check_remaining(live.scene, path, times, (), t_now=0.0).valid
    finally:
        live.apply([Op.remove("intruder")])


def test_a_box_away_from_the_remaining_path_does_not_invalidate_it(live):
    path = dense(OVER_THE_WALL)
    times = np.arange(len(path)) * 0.05
    r = live.apply([Op.add({"id": "far", "shape": "box", "dimensions": [0.2, 0.2, 0.2],
                            "position": [3.2, 3.6, 0.15]})], platform_pose=path[10])
    assert r.applied
    try:
        v = check_remaining(live.scene, path, times, r.changed, t_now=0.5)
        assert v.valid and v.seconds >= 0.0
        assert check_path(live.scene, path, capacity_threshold=None).valid     # the oracle agrees
    finally:
        live.apply([Op.remove("far")])


@pytest.fixture(scope="module")
def gentle(robot, start_pose):
    return pose_trajectory(robot, np.vstack([start_pose, pose_from_xyz_yaw(np.array([1.8, 1.4, 1.0]), 0.2)]), 6.0,
                           rate=100.0)


def _choose(robot, tr, t_now, t_contact, config):
    tff = np.full(robot.num_cables, 0.5 * (robot.t_min + robot.t_max))
    return choose_stop(robot, tr.times, tr.positions, tr.velocities, tr.accelerations, tr.poses, t_now, t_contact,
                       stop_time=config.stop_time, dt=DT, tension_ref=tff,
                       margin=config.pid.feedforward_tension_margin), tff


def test_far_contact_keeps_the_decelerating_stop(robot, gentle):
    config = ControllerConfig.default()
    choice, _ = _choose(robot, gentle, 3.0, 5.5, config)
    assert choice.cap is None and choice.kind == "decelerating" and choice.avoids_contact
    assert choice.duration == choice.default_duration and 3.0 + choice.duration / 2 < 5.5


def test_near_contact_picks_a_shorter_stop_that_ends_before_it_with_tensions_in_the_band(robot, gentle):
    config = ControllerConfig.default()
    t_now = 3.0                                              # full speed (quintic: peak at 50 %)
    default, _ = _choose(robot, gentle, t_now, math.inf, config)
    t_contact = t_now + 0.3 * default.duration               # before the decelerating stop's end (T/2)
    choice, tff = _choose(robot, gentle, t_now, t_contact, config)
    assert choice.kind == "hard" and choice.cap is not None and choice.duration < default.duration
    ref = path_stop(robot, gentle.times, gentle.positions, gentle.velocities, gentle.accelerations, gentle.poses,
                    t_now, choice.cap, DT)
    if choice.avoids_contact:
        # the stop ends (in trajectory time) before contact, with the guard kept free
        assert ref.path_times[-1] <= t_now + (1 - CONTACT_GUARD) * (t_contact - t_now) + 1e-9
    assert choice.tensions_in_bounds
    t = stop_feedforward(robot, ref, tff, config.pid.feedforward_tension_margin).tensions
    assert np.all(t >= robot.t_min - 1e-6) and np.all(t <= robot.t_max + 1e-6)      # number by number


def test_contact_now_gives_the_shortest_stop(robot, gentle):
    config = ControllerConfig.default()
    choice, _ = _choose(robot, gentle, 3.0, 3.0, config)
    assert choice.kind == "hard" and choice.duration >= MIN_STOP_TIME
    assert choice.duration <= choice.default_duration


def test_the_simulator_runs_the_capped_stop_to_rest_within_its_duration(robot, start_pose, gentle):
    config = ControllerConfig.default()
    sim = ControllerSimulation(robot, None, config)
    sim.hold(start_pose)
    sim.load(gentle)
    sim.advance(3.0, stop_when_finished=False)
    assert sim.state == STATE_RUNNING
    cap = 0.3
    T = sim.stop(cap=cap)
    assert T == pytest.approx(cap) and sim.state == STATE_STOPPING
    lo, hi = math.inf, -math.inf
    for _ in range(int((cap + 0.2) / DT)):
        sim.advance(DT, stop_when_finished=False)
        lo, hi = min(lo, float(np.min(sim.last_tensions))), max(hi, float(np.max(sim.last_tensions)))
    assert sim.state == STATE_STOPPED
    assert robot.t_min <= lo and hi <= robot.t_max


def test_the_stop_prediction_is_where_and_when_the_platform_comes_to_rest(robot, start_pose, gentle):
    """What the controller announces in its STOPPING feedback (cdpr-go --replan plans from it):
    the path stop's rest pose is the trajectory's pose at σ₀ + T/2 (the braking law's distance),
    the time left counts down to 0, and the platform measured at rest is within cdpr-go's
    tolerance of it (2 mm, 5 mrad: go.REST_POSITION_TOLERANCE / REST_YAW_TOLERANCE)."""
    config = ControllerConfig.default()
    sim = ControllerSimulation(robot, None, config)
    sim.hold(start_pose)
    sim.load(gentle)
    assert sim.stop_prediction() is None                       # running: no stop
    sim.advance(3.0, stop_when_finished=False)
    t0 = sim.time
    T = sim.stop()
    assert sim.state == STATE_STOPPING and T > 0.1
    pose, left = sim.stop_prediction()
    assert left == pytest.approx(T, abs=2 * DT)
    # oracle: the trajectory's own knots, interpolated at σ₀ + T/2
    sigma = t0 + T / 2
    expect = np.array([np.interp(sigma, gentle.times, gentle.poses[:, i]) for i in range(3)])
    np.testing.assert_allclose(pose[:3], expect, atol=2e-4)
    yaw = lambda q: math.atan2(2 * (q[3] * q[2] + q[0] * q[1]), 1 - 2 * (q[1] ** 2 + q[2] ** 2))  # noqa: E731
    i = int(np.searchsorted(gentle.times, sigma))
    assert yaw(pose[3:]) == pytest.approx(yaw(gentle.poses[i, 3:]), abs=2e-3)
    sim.advance(T / 2, stop_when_finished=False)
    half = sim.stop_prediction()
    assert half is not None and half[1] == pytest.approx(T / 2, abs=2 * DT)
    np.testing.assert_array_equal(half[0], pose)                # the same rest pose all along
    sim.advance(T / 2 + 0.1, stop_when_finished=False)
    assert sim.state == STATE_STOPPED and sim.stop_prediction() is None
    measured = sim.proto.pose
    assert np.linalg.norm(measured[:3] - pose[:3]) < 2e-3
    assert abs(math.remainder(yaw(measured[3:]) - yaw(pose[3:]), math.tau)) < 5e-3
