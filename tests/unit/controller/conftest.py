"""Shared fixtures of the controller tests: the default robot, its start pose, short trajectories."""
from __future__ import annotations

import numpy as np
import pytest

from cdpr_model import RobotModel, pose_from_xyz_yaw

START_XYZ = (1.8, 0.4, 0.1)


@pytest.fixture(scope="session")
def robot() -> RobotModel:
    return RobotModel.default()


@pytest.fixture(scope="session")
def start_pose() -> np.ndarray:
    return pose_from_xyz_yaw(np.array(START_XYZ), 0.0)


@pytest.fixture(scope="session")
def free_waypoints() -> np.ndarray:
    """Lift from the start pose, then up and across the empty frame with a yaw change."""
    xyz = np.array([START_XYZ, [1.8, 0.7, 0.6], [1.4, 1.6, 1.1]])
    return pose_from_xyz_yaw(xyz, np.array([0.0, 0.05, 0.2]))
