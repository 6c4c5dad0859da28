"""Stage ``time``: the final path → a rest-to-rest cable trajectory (:class:`CableTrajectory`),
or TIMING_INFEASIBLE.

:func:`cdpr_planner.timing.time_parameterize` (TOPP-RA under the cable limits and the tension
band through the platform dynamics; docs/planner.md "Timing") with the band's margins scaled
to the robot (:meth:`~cdpr_planner.config.TimingConfig.margins_for`). A zero move (start ==
goal) times into one sample and becomes a two-sample hold (:func:`cdpr_planner.guards.hold_if_still`),
so every answer carries a trajectory a controller accepts.

Settings: :class:`~cdpr_planner.config.TimingConfig` (``time_parameterize``'s keyword arguments)
+ ``space.angle_weight``.
"""
from __future__ import annotations

from dataclasses import asdict
from typing import Any

from cdpr_model.trajectory import CableTrajectory

from ..config import PlannerConfig, TimingConfig
from ..errors import PlanErrorCode
from ..guards import hold_if_still, timing_poses
from ..timing import TimingInfeasibleError, time_parameterize
from .base import CheckedPath, PlanContext, StageFailure

__all__ = ["Time", "TimingConfig", "timing_kwargs"]


def timing_kwargs(cfg: PlannerConfig, t_max: float) -> dict[str, Any]:
    """:func:`~cdpr_planner.timing.time_parameterize`'s keyword arguments for a robot of ``t_max``."""
    kw = asdict(cfg.timing)
    del kw["tension_margin_reference"]
    kw["tension_margin"], kw["speed_margin"] = cfg.timing.margins_for(t_max)
    kw["angle_weight"] = cfg.space.angle_weight
    return kw


class Time:
    """The ``time`` stage (module doc)."""

    def run(self, ctx: PlanContext, path: CheckedPath) -> CableTrajectory:
        cfg = ctx.config
        try:
            trajectory = time_parameterize(ctx.robot, timing_poses(path.poses, cfg.space.angle_weight),
                                           **timing_kwargs(cfg, float(ctx.robot.t_max)))
        except TimingInfeasibleError as exc:
            raise StageFailure(PlanErrorCode.TIMING_INFEASIBLE, f"timing failed: {exc}") from exc
        return hold_if_still(trajectory, cfg.timing.rate)   # a zero move: a 2-sample hold
