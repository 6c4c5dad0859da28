"""Fixtures of the timing tests: the default and the fast-winch robot, their scenes, and the
default scenario planned once per (robot, seed, timing method) for the whole session."""
from __future__ import annotations

import pytest

from cdpr_model import RobotModel, Scene
from cdpr_model.paths import config_path

_PLANS: dict = {}


@pytest.fixture(scope="session")
def robot() -> RobotModel:
    return RobotModel.default()


@pytest.fixture(scope="session")
def fast_robot() -> RobotModel:
    return RobotModel.from_yaml(config_path("robot", "icra2021_8cable_fast.yaml"))


@pytest.fixture(scope="session")
def plan_default():
    """``plan_default(robot, seed, **config)`` -> PlanResult of the default scenario (cached)."""
    from cdpr_planner import AfgRrtStar, PlannerConfig

    def plan(robot: RobotModel, seed: int, **changes):
        key = (robot.name, seed, tuple(sorted(changes.items())))
        if key not in _PLANS:
            scene = Scene.default(robot)
            res = AfgRrtStar(robot, scene, PlannerConfig(**changes)).plan(scene.start, scene.goal, seed=seed)
            assert res.success, f"{robot.name} seed {seed}: {res.message}"
            _PLANS[key] = res
        return _PLANS[key]
    return plan
