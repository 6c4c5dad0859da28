"""cdpr_model — ROS-free robot model, margins and collision checking for CDPRs."""
from .errors import CdprError, ConfigError, PoseError
from .poses import as_pose_batch, pose_from_xyz_yaw, rotation_matrices, yaw_of, yaw_quaternion
from .robot import RobotModel, SingularPoseError

__all__ = [
    "CdprError", "ConfigError", "PoseError", "RobotModel", "SingularPoseError",
    "as_pose_batch", "pose_from_xyz_yaw", "rotation_matrices", "yaw_of", "yaw_quaternion",
]
