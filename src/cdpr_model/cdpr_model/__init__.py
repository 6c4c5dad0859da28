"""cdpr_model — ROS-free robot model, margins and collision checking for CDPRs."""
from .errors import CdprError, ConfigError, PoseError, PoseOutOfRangeError, SingularPoseError
from .poses import as_pose_batch, pose_from_xyz_yaw, rotation_matrices, yaw_of, yaw_quaternion
from .robot import RobotModel
from .collision import Clearance, Collision
from .scenario import Obstacle
from .scene import Scene
from .margins import MarginSet, capacity_margin, dexterity_margin  # package cdpr_model.margins

__all__ = [
    "CdprError", "ConfigError", "PoseError", "PoseOutOfRangeError", "RobotModel", "SingularPoseError",
    "as_pose_batch", "pose_from_xyz_yaw", "rotation_matrices", "yaw_of", "yaw_quaternion",
]
__all__ += ["Clearance", "Collision", "Obstacle", "Scene"]
__all__ += ["MarginSet", "capacity_margin", "dexterity_margin"]
from .trajectory import CableTrajectory
__all__ += ["CableTrajectory"]
