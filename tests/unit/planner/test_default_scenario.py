"""The real model on the default scenario (icra2021): a few seeds plan, and every smoothed
path passes a dense re-check by the model itself (collision at ≤ 5 mm steps + γC ≥ 0) —
an oracle independent of the planner's own checks. The 20-seed version is in bench/."""
import numpy as np
import pytest

from cdpr_model import RobotModel
from cdpr_model.scene import Scene
from cdpr_planner import AfgRrtStar, PlannerConfig
from cdpr_planner.transition import interpolate


@pytest.fixture(scope="module")
def setup():
    robot = RobotModel.default()
    return robot, Scene.default(robot)


@pytest.mark.parametrize("seed", [1, 2])
def test_default_scenario_plans_and_rechecks(setup, seed):
    robot, scene = setup
    res = AfgRrtStar(robot, scene, PlannerConfig(time_limit=20.0)).plan(scene.start, scene.goal, seed=seed)
    assert res.success, res.message
    path = res.smoothed_path
    dense = [path[:1]]
    for a, b in zip(path[:-1], path[1:]):
        n = max(1, int(np.ceil(np.linalg.norm(b[:3] - a[:3]) / 0.005)))
        dense.append(interpolate(a, b, np.linspace(0, 1, n + 1))[1:])
    pts = np.concatenate(dense)
    assert np.all(scene.state_valid(pts))
    assert np.all(robot.margins(pts).capacity >= 0.0)
    assert np.all(robot.inside_frame(pts))
