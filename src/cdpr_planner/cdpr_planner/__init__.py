"""cdpr_planner — ROS-free AFG-RRT* path planning for cable-driven parallel robots.

``from cdpr_planner import AfgRrtStar, PlannerConfig``;
``AfgRrtStar(robot, scene, PlannerConfig(...)).plan(start, goal, seed=...)`` → :class:`PlanResult`.
The seams (:mod:`cdpr_planner.interfaces`): ``StateValidator``, ``MotionValidator``,
``Objective`` (:mod:`~cdpr_planner.objectives`), ``Sampler`` (:mod:`~cdpr_planner.samplers`).
"""
from .config import OBJECTIVES, PlannerConfig
from .errors import PlanErrorCode
from .interfaces import MotionValidator, Objective, Sampler, StateValidator
from .objectives import (CapacityObjective, CombinedObjective, DexterityObjective, MarginDeficitObjective,
                         PathLengthObjective, make_objective)
from .postprocess import PostprocessError, SmoothedPath, shortcut, smooth_path
from .result import PlannerStats, PlanResult, TreeSnapshot
from .rrt_star import AfgRrtStar
from .samplers import AfgSampler, UniformSampler, make_sampler
from .search import RrtStarSearch
from .timing import CableTrajectory, time_parameterize
from .transition import interpolate, pose_distance, rotation_angle, slerp, transition
from .validity import ValidityModel

__all__ = [
    "AfgRrtStar", "AfgSampler", "CableTrajectory", "CapacityObjective", "CombinedObjective",
    "DexterityObjective", "MarginDeficitObjective", "MotionValidator", "OBJECTIVES", "Objective",
    "PathLengthObjective", "PlanErrorCode", "PlanResult", "PlannerConfig", "PlannerStats",
    "PostprocessError", "RrtStarSearch", "Sampler", "SmoothedPath", "StateValidator", "TreeSnapshot",
    "UniformSampler", "ValidityModel", "interpolate", "make_objective", "make_sampler", "pose_distance",
    "rotation_angle", "shortcut", "slerp", "smooth_path", "time_parameterize", "transition",
]
