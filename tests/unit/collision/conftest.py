"""Fixtures of the collision tests; makes ``collision_oracle`` importable under --import-mode=importlib."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from cdpr_model import Obstacle, RobotModel, Scene  # noqa: E402


@pytest.fixture(scope="session")
def robot() -> RobotModel:
    return RobotModel.default()


@pytest.fixture(scope="session")
def icra(robot) -> Scene:
    return Scene.default(robot)


@pytest.fixture(scope="session")
def mixed_scene(robot) -> Scene:
    """Every supported shape, axis-aligned, yawed and tilted, in the middle of the workspace."""
    tilt = np.array([np.sin(0.25), 0.0, 0.0, np.cos(0.25)])             # 0.5 rad about x
    yaw = np.array([0.0, 0.0, np.sin(0.3), np.cos(0.3)])                # 0.6 rad about z
    obs = [
        Obstacle("box_a", "box", [0.445, 0.445, 0.445], [1.3, 1.6, 0.2225, 0, 0, 0, 1]),
        Obstacle("box_b", "box", [0.6, 0.3, 0.4], [2.4, 2.6, 0.9, *yaw]),
        Obstacle("box_c", "box", [0.3, 0.5, 0.2], [1.0, 2.9, 1.1, *tilt]),
        Obstacle("ball_a", "sphere", [0.2], [2.2, 1.4, 0.7, 0, 0, 0, 1]),
        Obstacle("ball_b", "sphere", [0.12], [1.7, 2.3, 1.5, 0, 0, 0, 1]),
        Obstacle("cyl_a", "cylinder", [0.8, 0.15], [2.9, 1.2, 0.4, 0, 0, 0, 1]),
        Obstacle("cyl_b", "cylinder", [0.6, 0.1], [0.9, 1.0, 1.0, *tilt]),
    ]
    return Scene(robot, obs, name="mixed")
