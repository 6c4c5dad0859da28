"""cdpr_planner — ROS-free AFG-RRT* path planning for cable-driven parallel robots.

``from cdpr_planner import AfgRrtStar, PlannerConfig``;
``AfgRrtStar(robot, scene, PlannerConfig(...)).plan(start, goal, seed=...)`` → :class:`PlanResult`.
"""
from .afg import AfgSampler
from .config import OBJECTIVES, PlannerConfig
from .cost import Objective
from .errors import PlanErrorCode
from .postprocess import PostprocessError, SmoothedPath, shortcut, smooth_path
from .result import PlannerStats, PlanResult, TreeSnapshot
from .rrt_star import AfgRrtStar
from .timing import CableTrajectory, time_parameterize
from .transition import interpolate, pose_distance, rotation_angle, slerp, transition
from .validity import ValidityModel

__all__ = [
    "AfgRrtStar", "AfgSampler", "CableTrajectory", "OBJECTIVES", "Objective", "PlanErrorCode",
    "PlanResult", "PlannerConfig", "PlannerStats", "PostprocessError", "SmoothedPath", "TreeSnapshot",
    "ValidityModel", "interpolate", "pose_distance", "rotation_angle", "shortcut", "slerp",
    "smooth_path", "time_parameterize", "transition",
]
