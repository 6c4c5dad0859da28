"""cdpr_model — ROS-free robot model, margins and collision checking for CDPRs."""
from .errors import CdprError, ConfigError, PoseError
from .poses import as_pose_batch, pose_from_xyz_yaw, rotation_matrices, yaw_of, yaw_quaternion
from .robot import RobotModel, SingularPoseError
from .collision import Clearance, Collision
from .scenario import Obstacle
from .scene import Scene
from .margins import MarginSet, capacity_margin, dexterity_margin  # module cdpr_model.margins stays importable

__all__ = [
    "CdprError", "ConfigError", "PoseError", "RobotModel", "SingularPoseError",
    "as_pose_batch", "pose_from_xyz_yaw", "rotation_matrices", "yaw_of", "yaw_quaternion",
]
__all__ += ["Clearance", "Collision", "Obstacle", "Scene"]
__all__ += ["MarginSet", "capacity_margin", "dexterity_margin"]
from .trajectory import CableTrajectory
__all__ += ["CableTrajectory"]
