"""Every robot of the library (config/robot/) plans on its own empty scenario, and the smoothed
path passes the dense independent re-check (path_recheck: 5 mm, production collision model,
γC >= 0, frame box; the brute-force oracle on a stride of the samples)."""
from __future__ import annotations

import numpy as np
import pytest

from cdpr_model import Scene
from cdpr_model.robot_files import load_robot

import path_recheck as pr

LIBRARY = {"cogiro": "cogiro_empty", "ipanema1": "ipanema1_empty", "caroca": "caroca_empty"}


@pytest.mark.parametrize("name", sorted(LIBRARY))
def test_library_robot_plans_on_its_empty_scenario(name):
    from cdpr_planner import AfgRrtStar, PlannerConfig
    robot = load_robot(name)
    scene = Scene.load(LIBRARY[name], robot)
    res = AfgRrtStar(robot, scene, PlannerConfig()).plan(scene.start, scene.goal, seed=1, time_limit=60.0)
    assert res.success, res.message
    path = res.smoothed_path
    np.testing.assert_allclose(path[0], scene.start, atol=1e-9)
    np.testing.assert_allclose(path[-1], scene.goal, atol=1e-9)
    dense = pr.dense_samples(path, 0.005)
    check = pr.recheck_path(robot, scene, dense, step=1.0, use_oracle=False)
    assert check.passed, check
    oracle = pr.recheck_path(robot, scene, dense[::25], step=1.0)
    assert oracle.oracle_invalid == 0, oracle
    # the trajectory reproduces the path's cable lengths (loop closure of the same robot)
    traj = res.trajectory
    np.testing.assert_allclose(traj.positions, robot.cable_lengths(traj.poses), atol=1e-9)


def test_a_library_scenario_refuses_another_robot():
    from cdpr_model import ConfigError
    with pytest.raises(ConfigError) as err:
        Scene.load("cogiro_empty", load_robot(""))
    assert err.value.code == "SCENARIO_ROBOT_MISMATCH" and "robot_file: cogiro" in str(err.value)
