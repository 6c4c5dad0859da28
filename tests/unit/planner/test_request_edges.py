"""Edge cases of one request at the core entry (issue 10, items 6 and 9): tiny and zero moves
answer SUCCESS with a trajectory a controller accepts, post-processing stops at its budget,
clearance statistics cover every pose of the final path.

Oracles: the robot's inverse kinematics at the start and goal poses (cable lengths the
trajectory must begin and end with), the scene's own clearance query over every pose of the
returned path, and the wall clock.
"""
from __future__ import annotations

import time

import numpy as np
import pytest

from cdpr_model import RobotModel
from cdpr_model.poses import yaw_quaternion
from cdpr_model.scene import Scene
from cdpr_planner import AfgRrtStar, PlannerConfig
from cdpr_planner.errors import PlanErrorCode


@pytest.fixture(scope="module")
def world():
    robot = RobotModel.default()
    return robot, Scene.load("icra2021", robot)


def _moved(start, dx=0.0, yaw=None):
    g = np.asarray(start, dtype=float).copy()
    g[0] += dx
    if yaw is not None:
        g[3:] = yaw_quaternion(yaw)
    return g


def _assert_valid_trajectory(robot, res, start, goal):
    traj = res.trajectory
    assert traj is not None and len(traj.times) >= 2, res.message
    t = np.asarray(traj.times)
    assert t[0] == 0.0 and np.all(np.diff(t) > 0), t
    pos = np.asarray(traj.positions)
    assert pos.shape == (len(t), len(robot.cable_names)) and np.all(np.isfinite(pos))
    np.testing.assert_allclose(pos[0], robot.cable_lengths(start[None])[0], atol=1e-9)
    # the last sample is the goal (a zero move holds at the start, < 1 µm away)
    np.testing.assert_allclose(pos[-1], robot.cable_lengths(goal[None])[0], atol=2e-6)
    vmax = np.asarray(robot.cable_max_speed, dtype=float)
    assert np.all(np.abs(np.asarray(traj.velocities)) <= vmax + 1e-9)
    assert np.all(np.asarray(traj.velocities)[[0, -1]] == 0.0)
    assert res.smoothed_path.shape[0] >= 2
    np.testing.assert_allclose(res.smoothed_path[0], start, atol=1e-12)
    np.testing.assert_allclose(res.smoothed_path[-1], goal, atol=1e-12)
    assert len(res.margins.capacity) == res.smoothed_path.shape[0]


@pytest.mark.parametrize("dx", [0.0, 1e-9, 1e-6, 1e-4, 1e-3, 3e-3, 5e-3])
def test_tiny_and_zero_moves_succeed_with_a_valid_trajectory(world, dx):
    """On main a 1-5 mm move was INTERNAL_ERROR (numpy.gradient of a 2-pose path) and
    start == goal a 1-point trajectory the controller rejects."""
    robot, scene = world
    start = np.asarray(scene.start, dtype=float)
    goal = _moved(start, dx)
    res = AfgRrtStar(robot, scene, PlannerConfig()).plan(start, goal, seed=1, time_limit=5.0)
    assert res.error_code == PlanErrorCode.SUCCESS, res.message
    _assert_valid_trajectory(robot, res, start, goal)


@pytest.mark.parametrize("yaw", [1e-7, 1e-4, 0.01, -0.1, -0.25])
def test_rotation_only_tiny_moves(world, yaw):
    """A turn in place of -0.1 or -0.25 rad was INTERNAL_ERROR (the path optimizer placed waypoints on
    an arc length of 0; found by test_plan_properties' generated requests)."""
    robot, scene = world
    start = np.asarray(scene.start, dtype=float)
    goal = _moved(start, yaw=yaw)
    res = AfgRrtStar(robot, scene, PlannerConfig()).plan(start, goal, seed=1, time_limit=5.0)
    assert res.error_code == PlanErrorCode.SUCCESS, res.message
    _assert_valid_trajectory(robot, res, start, goal)


def test_zero_move_is_a_two_sample_hold(world):
    robot, scene = world
    start = np.asarray(scene.start, dtype=float)
    cfg = PlannerConfig()
    res = AfgRrtStar(robot, scene, cfg).plan(start, start, seed=1)
    assert res.error_code == PlanErrorCode.SUCCESS
    np.testing.assert_allclose(res.trajectory.times, [0.0, 1.0 / cfg.trajectory_rate])
    np.testing.assert_array_equal(res.trajectory.positions[0], res.trajectory.positions[1])
    assert not np.any(res.trajectory.velocities) and not np.any(res.trajectory.accelerations)


def test_postprocessing_stops_at_its_budget(world):
    """The default query post-processes in ~0.4 s (shortcut + dense re-check); a 20 ms budget
    ends it with POSTPROCESS_FAILED right after the search, whatever the obstacle count."""
    robot, scene = world
    cfg = PlannerConfig(postprocess_time_limit=0.02)
    res = AfgRrtStar(robot, scene, cfg).plan(scene.start, scene.goal, seed=1)
    assert res.error_code == PlanErrorCode.POSTPROCESS_FAILED, res.message
    assert "time budget" in res.message and "postprocess_time_limit" in res.message
    st = res.stats
    # the code and the message say the budget stopped it; the times only bound a hang (a loaded
    # machine may stretch them, but not by the ~minute an ignored budget costs)
    assert st.planning_time > 0 and st.postprocess_time < 0.02 + 30.0, st.postprocess_time
    assert st.total_time < st.planning_time + 0.02 + 30.0
    assert res.raw_path.shape[0] >= 2          # the raw path is still handed back


def test_postprocessing_stops_on_request(world):
    robot, scene = world
    flag = {"stop": False}
    planner = AfgRrtStar(robot, scene, PlannerConfig())
    real_margins = planner.margin_function

    def margins_then_stop(poses):       # the first post-processing margin call raises the flag
        if flag.get("searching_done"):
            flag["stop"] = True
        return real_margins(poses)
    planner.margin_function = margins_then_stop

    def progress(info):             # post-processing starts with the simplify stage's report
        if info.get("stage") == "simplify":
            flag["searching_done"] = True
    res = planner.plan(scene.start, scene.goal, seed=1, progress=progress, should_stop=lambda: flag["stop"])
    assert res.error_code == PlanErrorCode.POSTPROCESS_FAILED, res.message
    assert "stopped on request" in res.message


def test_answer_time_is_bounded_by_limit_plus_postprocess_budget(world):
    robot, scene = world
    cfg = PlannerConfig(postprocess_time_limit=0.5)
    t0 = time.perf_counter()
    res = AfgRrtStar(robot, scene, cfg).plan(scene.start, scene.goal, seed=1, time_limit=3.0, anytime=True)
    took = time.perf_counter() - t0
    assert res.error_code in (PlanErrorCode.SUCCESS, PlanErrorCode.POSTPROCESS_FAILED,
                              PlanErrorCode.NO_PATH_FOUND), res.message
    # anytime searches its whole budget and then stops; the upper bounds only tell "stopped at the
    # budget" from "ignored it" (no speed is asserted: a loaded machine stretches every phase)
    assert 3.0 - 0.3 <= res.stats.planning_time <= 3.0 + 30.0, res.stats.planning_time
    assert took < 3.0 + 0.5 + 60.0, took


def test_clearance_statistics_cover_every_pose(world):
    """On main the minima came from 40 of ~680 poses (0.0324 m vs 0.0233 m cable-obstacle)."""
    robot, scene = world
    res = AfgRrtStar(robot, scene, PlannerConfig()).plan(scene.start, scene.goal, seed=1)
    assert res.error_code == PlanErrorCode.SUCCESS, res.message
    assert res.smoothed_path.shape[0] > 100
    cl = scene.clearances(res.smoothed_path)
    st = res.stats
    assert st.min_cable_obstacle_clearance == pytest.approx(float(np.min(cl.cable_obstacle)), abs=1e-12)
    assert st.min_platform_obstacle_clearance == pytest.approx(float(np.min(cl.platform_obstacle)), abs=1e-12)
    assert st.min_cable_cable_clearance == pytest.approx(float(np.min(cl.cable_cable)), abs=1e-12)
