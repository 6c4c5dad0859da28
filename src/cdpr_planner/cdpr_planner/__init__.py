"""cdpr_planner — ROS-free AFG-RRT* path planning for cable-driven parallel robots.

``from cdpr_planner import AfgRrtStar, PlannerConfig``;
``AfgRrtStar(robot, scene, PlannerConfig(...)).plan(start, goal, seed=...)`` → :class:`PlanResult`.

A plan is a pipeline of stages (:mod:`cdpr_planner.stages`: check → search → simplify →
optimize → recheck → time → stats), each replaceable or skippable. The seams
(:mod:`cdpr_planner.interfaces`): ``StateValidator``, ``MotionValidator``, ``Objective``
(:mod:`~cdpr_planner.objectives`, one registry of names), ``Sampler``
(:mod:`~cdpr_planner.samplers`). numba or numpy: :mod:`cdpr_planner.backend`.

The names below are loaded on first use, so ``import cdpr_planner.errors`` (the error-code table)
stays cheap for tools that only read recorded answers. (``cdpr_planner.transition`` is the module;
the transition law is ``cdpr_planner.transition.transition``.)
"""
from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

#: public name -> defining module
_EXPORTS = {
    "AfgRrtStar": "rrt_star", "PlanResult": "result", "PlannerStats": "result", "TreeSnapshot": "result",
    "PlannerConfig": "config", "PlanErrorCode": "errors",
    "MotionValidator": "interfaces", "Objective": "interfaces", "Sampler": "interfaces",
    "StateMargins": "interfaces", "StateValidator": "interfaces",
    "OBJECTIVES": "objectives", "CapacityObjective": "objectives", "CombinedObjective": "objectives",
    "DexterityObjective": "objectives", "MarginDeficitObjective": "objectives", "PathLengthObjective": "objectives",
    "make_objective": "objectives", "register_objective": "objectives",
    "Pipeline": "stages", "PlanContext": "stages", "PlanQuery": "stages", "StageFailure": "stages",
    "PostprocessError": "postprocess", "SmoothedPath": "postprocess", "shortcut": "postprocess",
    "smooth_path": "postprocess",
    "AfgSampler": "samplers", "UniformSampler": "samplers", "make_sampler": "samplers",
    "RrtStarSearch": "search",
    "CableTrajectory": "timing", "time_parameterize": "timing",
    "interpolate": "transition", "pose_distance": "transition", "rotation_angle": "transition",
    "slerp": "transition",
    "ValidityModel": "validity",
    "warm_up": "warmup",
}
__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'cdpr_planner' has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))


if TYPE_CHECKING:
    from .config import PlannerConfig
    from .errors import PlanErrorCode
    from .interfaces import MotionValidator, Objective, Sampler, StateMargins, StateValidator
    from .objectives import (OBJECTIVES, CapacityObjective, CombinedObjective, DexterityObjective,
                             MarginDeficitObjective, PathLengthObjective, make_objective, register_objective)
    from .postprocess import PostprocessError, SmoothedPath, shortcut, smooth_path
    from .result import PlannerStats, PlanResult, TreeSnapshot
    from .rrt_star import AfgRrtStar
    from .samplers import AfgSampler, UniformSampler, make_sampler
    from .search import RrtStarSearch
    from .stages import Pipeline, PlanContext, PlanQuery, StageFailure
    from cdpr_model.rotations import slerp
    from cdpr_model.trajectory import CableTrajectory

    from .timing import time_parameterize
    from .transition import interpolate, pose_distance, rotation_angle
    from .validity import ValidityModel
    from .warmup import warm_up
