"""Post-processing keeps validity (independent dense re-check); timing respects the limits."""
import math

import numpy as np
import pytest

from cdpr_model import yaw_quaternion
from cdpr_planner import PlannerConfig, ValidityModel, shortcut, smooth_path, time_parameterize
from cdpr_planner.transition import interpolate, pose_distance


def _dense_recheck(world, path, step=0.005):
    """Independent oracle: exact segment-sphere distance for every piece, γC at ≤ step spacing."""
    for a, b in zip(path[:-1], path[1:]):
        assert world.distance_to_segment(a, b) > world.limit
        n = max(1, int(math.ceil(np.linalg.norm(b[:3] - a[:3]) / step)))
        pts = interpolate(a, b, np.linspace(0, 1, n + 1))
        assert np.all(world.capacity(pts) >= 0)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_smoothed_path_passes_dense_independent_recheck(world, make_planner, endpoints, seed):
    start, goal = endpoints
    res = make_planner(world).plan(start, goal, seed=seed)
    assert res.success, res.message
    sp = res.smoothed_path
    assert np.array_equal(sp[0], start) and np.allclose(sp[-1], goal)
    gaps = pose_distance(sp[1:], sp[:-1], 0.25)
    assert gaps.max() <= 0.01 + 1e-9                      # sampled densely (≤ 1 cm)
    _dense_recheck(world, sp)
    # the shortcut never makes the path longer than the raw tree path
    assert res.stats.path_length <= res.stats.raw_path_length + 0.05
    assert len(res.margins.capacity) == sp.shape[0]


def test_shortcut_keeps_the_furthest_reachable_nodes(world, robot):
    # a path that zig-zags around the sphere: the line from the first to the last node is blocked
    pts = np.array([[1.8, 0.4, 0.1], [1.0, 1.0, 0.2], [0.9, 2.0, 0.3], [1.0, 3.0, 0.2],
                    [1.8, 3.6, 0.1]])
    path = np.concatenate([pts, np.tile([0, 0, 0, 1.0], (5, 1))], axis=1)
    vm = ValidityModel(robot.frame_min, robot.frame_max, world.state_valid, world.motion_valid,
                       world.margins)
    kept = shortcut(path, vm)
    # oracle by brute force: from the end, the smallest index visible from the current node
    expect, i = [4], 4
    while i > 0:
        i = min(j for j in range(i) if j == i - 1 or world.motion_valid(path[j], path[i]))
        expect.append(i)
    assert kept == expect[::-1]
    assert kept[0] == 0 and kept[-1] == 4 and len(kept) < 5


def test_spline_segment_that_cuts_the_obstacle_falls_back(world, robot):
    """Knots chosen so the cubic spline through them swings into the sphere: the dense check must
    catch it and the output must still be valid."""
    pts = np.array([[1.8, 0.4, 0.1], [1.05, 1.3, 0.1], [1.05, 2.0, 0.1], [1.05, 2.7, 0.1],
                    [1.8, 3.6, 0.1]])
    raw = np.concatenate([pts, np.tile([0, 0, 0, 1.0], (5, 1))], axis=1)
    vm = ValidityModel(robot.frame_min, robot.frame_max, world.state_valid, world.motion_valid,
                       world.margins)
    out = smooth_path(raw, vm, do_shortcut=False)
    _dense_recheck(world, out.poses)
    assert np.array_equal(out.poses[0], raw[0]) and np.array_equal(out.poses[-1], raw[-1])


def _line_path(robot, a, b, n=300):
    pa = np.array([*a, *yaw_quaternion(0.0)])
    pb = np.array([*b, *yaw_quaternion(0.3)])
    return interpolate(pa, pb, np.linspace(0, 1, n))


@pytest.mark.parametrize("seg", [((1.0, 1.0, 0.5), (2.5, 3.0, 1.5)), ((1.8, 0.4, 0.1), (1.8, 3.6, 0.1))])
def test_timing_respects_cable_limits_and_kinematics(robot, seg):
    path = _line_path(robot, *seg)
    traj = time_parameterize(robot, path, rate=100.0, speed_scale=0.95, acceleration_scale=0.95)
    vmax, amax = robot.cable_max_speed, robot.cable_max_acceleration
    assert traj.joint_names == [f"cable_{i + 1}" for i in range(robot.num_cables)]
    dt = np.diff(traj.times)
    assert np.allclose(dt[:-1], 0.01) and 0 < dt[-1] <= 0.01 + 1e-12
    # lengths are exactly the inverse kinematics of the reported poses
    assert np.allclose(traj.positions, robot.cable_lengths(traj.poses), atol=1e-12)
    # start and end exactly on the path, at rest
    assert np.allclose(traj.poses[0], path[0]) and np.allclose(traj.poses[-1], path[-1])
    assert np.all(traj.velocities[0] == 0) and np.all(traj.velocities[-1] == 0)
    # reported and finite-difference speeds/accelerations within 1 % of the limits
    assert np.all(np.abs(traj.velocities) <= 1.01 * vmax)
    assert np.all(np.abs(traj.accelerations) <= 1.01 * amax)
    v_fd = np.diff(traj.positions, axis=0) / dt[:, None]
    assert np.all(np.abs(v_fd) <= 1.01 * vmax)
    a_fd = np.diff(v_fd[:-1], axis=0) / 0.01
    assert np.all(np.abs(a_fd) <= 1.01 * amax)
    # reported velocities agree with the finite differences (consistent trajectory)
    mid = 0.5 * (traj.velocities[:-2] + traj.velocities[1:-1])
    assert np.max(np.abs(mid - v_fd[:-1])) < 0.01 * vmax.max()
    # and the profile is not trivially slow: some limit is nearly reached
    ratio = max(np.max(np.abs(traj.velocities) / vmax), np.max(np.abs(traj.accelerations) / amax))
    assert ratio > 0.9


def test_timing_of_a_single_pose_is_a_rest_trajectory(robot):
    p = np.tile([1.0, 1.0, 1.0, 0.0, 0.0, 0.0, 1.0], (3, 1))
    traj = time_parameterize(robot, p)
    assert traj.times.shape == (1,) and traj.duration == 0.0
    assert np.all(traj.velocities == 0)
    assert np.allclose(traj.positions, robot.cable_lengths(p[:1]))


def test_pure_rotation_is_timed_too(robot):
    p = _line_path(robot, (1.8, 2.1, 1.0), (1.8, 2.1, 1.0), n=50)     # yaw 0 -> 0.3 in place
    traj = time_parameterize(robot, p)
    assert traj.duration > 0
    assert np.all(np.abs(traj.velocities) <= 1.01 * robot.cable_max_speed)
    assert np.allclose(traj.poses[-1], p[-1])
