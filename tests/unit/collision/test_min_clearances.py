"""Scene.min_clearances (path-level branch and bound) equals the minima of the per-pose exact
clearances, on a dense path through the paper's scene and on poses near contact."""
from __future__ import annotations

import numpy as np
import pytest

from cdpr_model import RobotModel, Scene
from cdpr_model.geometry import interpolate_poses


@pytest.fixture(scope="module")
def icra():
    robot = RobotModel.default()
    return Scene.default(robot)


def _path(scene, rng, n):
    knots = np.array([scene.start, [1.2, 1.2, 0.6, 0, 0, 0, 1.0], [2.2, 2.4, 0.9, 0, 0, np.sin(0.1), np.cos(0.1)],
                      scene.goal])
    ts = np.linspace(0.0, 1.0, n // 3)
    return np.concatenate([interpolate_poses(a, b, ts) for a, b in zip(knots[:-1], knots[1:])])


@pytest.mark.parametrize("seed", [0, 1])
def test_min_clearances_equal_the_minima_of_per_pose_clearances(icra, seed):
    rng = np.random.default_rng(seed)
    poses = _path(icra, rng, 150)
    poses[:, :3] += rng.normal(0, 0.05, poses[:, :3].shape) * (seed > 0)
    poses[:, 2] = np.maximum(poses[:, 2], 0.1)
    per_pose = icra.clearances(poses)
    fast = icra.min_clearances(poses)
    for key in ("cable_obstacle", "platform_obstacle", "cable_cable"):
        assert fast[key] == pytest.approx(float(np.min(getattr(per_pose, key))), abs=1e-12), key
    calls0 = icra.fcl_calls
    icra.min_clearances(poses)
    few = icra.fcl_calls - calls0
    calls0 = icra.fcl_calls
    icra.clearances(poses)
    assert few < (icra.fcl_calls - calls0) / 5          # the point of it: far fewer GJK calls


def test_empty_and_obstacle_free(icra):
    empty = Scene.load("empty", icra.robot)
    got = empty.min_clearances(np.array([empty.start]))
    assert got["cable_obstacle"] == np.inf and got["platform_obstacle"] == np.inf
    assert got["cable_cable"] == pytest.approx(float(empty.clearances(np.array([empty.start])).cable_cable[0]))
