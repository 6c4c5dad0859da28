"""A planar robot (margins and workspace maps only) is refused by the planner with a clear code
(PLANAR_ROBOT) instead of an INTERNAL_ERROR from deep inside the check stage; planner_node and
controller_node call the same guard at start (``require_spatial``), so they exit with code 2."""
from __future__ import annotations

import pytest

from cdpr_model import ConfigError, Scene
from cdpr_model.robot_files import load_robot, require_spatial


def test_the_planner_refuses_a_planar_robot_with_its_code():
    from cdpr_planner import AfgRrtStar
    robot = load_robot("kntu_planar")
    assert robot.planar
    scene = Scene.from_dict({"name": "kntu_try", "robot": "kntu_planar", "floor": {"z": -1.0},
                             "start": {"position": [-0.3, 0.0, 0.0], "yaw": 0.0},
                             "goal": {"position": [0.3, 0.2, 0.0], "yaw": 0.0}, "obstacles": []}, robot)
    with pytest.raises(ConfigError) as err:
        AfgRrtStar(robot, scene)
    assert err.value.code == "PLANAR_ROBOT"
    assert "'kntu_planar' is planar (planar_xy, 3 DoF): the planner works on spatial robots only" in str(err.value)


def test_require_spatial_passes_spatial_robots_through():
    for name in ("", "nist_robocrane", "fast"):
        robot = load_robot(name)
        assert require_spatial(robot, "x") is robot
    with pytest.raises(ConfigError, match="controller_node works on spatial robots only") as err:
        require_spatial(load_robot("kntu_planar"), "controller_node")
    assert err.value.code == "PLANAR_ROBOT"
