"""The real model on the default scenario (icra2021): acceptance on a few seeds.

Each smoothed path is resampled at ≤ 5 mm by `path_recheck` (its own interpolation) and must
pass `Scene.state_valid`, the frame box and γC ≥ 0 at every sample, and the brute-force
collision oracle of the collision tests (no FCL, no cdpr_model.geometry) on every 3rd sample
(≤ 1.5 cm; the oracle costs ~5 ms per pose — the 20-seed, every-sample version runs in
bench/bench_table2.py). The tree may only hold valid states, and lazily checked edges must
have been motion-checked once they are on the returned path.
"""
import numpy as np
import pytest

import path_recheck as pr
from cdpr_model import RobotModel
from cdpr_model.poses import pose_from_xyz_yaw, yaw_of
from cdpr_model.scene import Scene
from cdpr_planner import AfgRrtStar, PlannerConfig


@pytest.fixture(scope="module")
def setup():
    robot = RobotModel.default()
    return robot, Scene.default(robot)


def _assert_passes(robot, scene, path, oracle_stride=3):
    dense = pr.dense_samples(path, 0.005)
    steps = np.linalg.norm(np.diff(dense[:, :3], axis=0), axis=1)
    assert steps.max() <= 0.005 + 1e-12
    assert np.all(scene.state_valid(dense))
    assert np.all(robot.capacity_margin(dense) >= 0.0)
    assert np.all((dense[:, :3] >= robot.frame_min) & (dense[:, :3] <= robot.frame_max))
    check = pr.recheck_path(robot, scene, dense[::oracle_stride], step=1.0)   # already dense: no resampling
    assert check.oracle_invalid == 0, check
    return check


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_default_scenario_plans_and_passes_dense_recheck(setup, seed):
    robot, scene = setup
    res = AfgRrtStar(robot, scene, PlannerConfig(time_limit=20.0)).plan(scene.start, scene.goal, seed=seed)
    assert res.success, res.message
    path = res.smoothed_path
    assert np.array_equal(path[0], scene.start) and np.allclose(path[-1], scene.goal)
    _assert_passes(robot, scene, path)
    # every tree node is a valid state (collision, γC), pruned nodes are not reported
    assert np.all(scene.state_valid(res.tree.poses))
    assert np.all(robot.capacity_margin(res.tree.poses) >= 0.0)
    # the raw path's edges (lazily checked during the search) are valid motions
    assert all(scene.motion_valid(a, b) for a, b in zip(res.raw_path[:-1], res.raw_path[1:]))
    # statistics agree with an independent evaluation of the returned path
    m = robot.margins(path)
    # the means are by the platform centre's arc length (trapezoid), not sample means (issue 22)
    ds = np.linalg.norm(np.diff(path[:, :3], axis=0), axis=1)
    cap = np.asarray(m.capacity, dtype=float)
    assert res.stats.mean_capacity == pytest.approx(float(np.sum(0.5 * (cap[1:] + cap[:-1]) * ds) / ds.sum()), rel=1e-9)
    assert res.stats.path_length == pytest.approx(
        float(np.sum(np.linalg.norm(np.diff(path[:, :3], axis=0), axis=1))), rel=1e-9)


def test_yaw_near_the_start_is_handled_as_invalid_states(setup):
    """At the start a yaw of +0.1 rad drives cable 1 into the platform (and cables 1 and 4
    within 4 mm): such nodes must simply never enter the tree or the path. A goal turned by
    −0.4 rad makes the planner rotate right next to that boundary."""
    robot, scene = setup
    start = scene.start
    assert not scene.state_valid(pose_from_xyz_yaw(start[:3], 0.1)[None])[0]
    assert not scene.motion_valid(start, pose_from_xyz_yaw(start[:3], 0.1))
    goal = pose_from_xyz_yaw(scene.goal[:3], -0.4)
    res = AfgRrtStar(robot, scene, PlannerConfig(time_limit=20.0)).plan(start, goal, seed=4)
    assert res.success, res.message
    assert abs(float(yaw_of(res.smoothed_path[-1:])[0]) + 0.4) < 1e-9
    assert np.all(scene.state_valid(res.tree.poses))
    _assert_passes(robot, scene, res.smoothed_path, oracle_stride=4)


def test_eager_and_lazy_motion_checks_both_pass(setup):
    """Eager mode (each edge motion-checked at insertion, Algorithm 1 literally) plans too."""
    robot, scene = setup
    res = AfgRrtStar(robot, scene, PlannerConfig(time_limit=20.0, lazy_motion_checks=False)).plan(
        scene.start, scene.goal, seed=5)
    assert res.success, res.message
    _assert_passes(robot, scene, res.smoothed_path, oracle_stride=6)
