"""Stage ``recheck``: the final path and its margins → a :class:`~.base.CheckedPath`, or
POSTPROCESS_FAILED.

Whatever the stages before it did, the path answered is valid: a path its stage did not
certify (``PathState.checked`` False: a replaced or skipped ``simplify``) gets the dense
re-check here (:func:`cdpr_planner.postprocess.polyline_problem`: states, γC every
``check_step``, the motion validator on every piece; through the post-processing budget). The
built-in stages certify their paths, so this costs nothing for them. Then the timing grid (a
move shorter than ``output_step`` smoothed into two poses gets its midpoint on the checked
straight motion: the timing needs three, :func:`cdpr_planner.guards.timing_grid`) and ONE
margin call along the final path (the answer's ``margins``).

Settings: ``simplify.check_step``, ``space.angle_weight``.
"""
from __future__ import annotations

from ..errors import PlanErrorCode
from ..guards import timing_grid
from ..postprocess import PostprocessError, polyline_problem
from .base import CheckedPath, PathState, PlanContext, StageFailure

__all__ = ["Recheck"]


class Recheck:
    """The ``recheck`` stage (module doc)."""

    def run(self, ctx: PlanContext, path: PathState) -> CheckedPath:
        cfg = ctx.config
        if not path.checked:
            vm = ctx.budget.wrap(ctx.validity) if ctx.budget is not None else ctx.validity
            try:
                why = polyline_problem(vm, path.poses, cfg.simplify.check_step)
            except PostprocessError as exc:          # the budget ran out
                raise StageFailure(PlanErrorCode.POSTPROCESS_FAILED, f"post-processing failed: {exc}") from exc
            if why:
                raise StageFailure(PlanErrorCode.POSTPROCESS_FAILED, f"the path fails the dense re-check: {why}")
        poses = timing_grid(path.poses, cfg.space.angle_weight)   # a tiny move: >= 3 timing poses
        return CheckedPath(poses=poses, margins=ctx.validity.margin_set(poses))
