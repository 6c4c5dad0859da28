"""Stage ``simplify`` (paper §IV-E): the raw path → a short, smooth, densely re-checked
:class:`~.base.PathState`, or POSTPROCESS_FAILED.

:func:`cdpr_planner.postprocess.smooth_path` does the work: the cost-aware shortcut (the
objective decides whether a straight motion may replace a sub-path), a chord-length spline
through the kept nodes, and the dense re-check of the output polyline with knot insertion and
straight fallbacks. Its checks go through the post-processing budget (``postprocess_time_limit``
or ``should_stop()`` → POSTPROCESS_FAILED). The output is certified (``checked``).

Settings: :class:`~cdpr_planner.config.SimplifyConfig` (exactly ``smooth_path``'s keyword
arguments) + ``space``.
"""
from __future__ import annotations

from dataclasses import asdict
from typing import Any

from ..config import PlannerConfig, SimplifyConfig
from ..errors import PlanErrorCode
from ..postprocess import PostprocessError, smooth_path
from .base import PathState, PlanContext, PlanRequest, SearchResult, StageFailure

__all__ = ["Simplify", "SimplifyConfig", "smooth_kwargs"]


def smooth_kwargs(cfg: PlannerConfig, **changes: Any) -> dict[str, Any]:
    """:func:`~cdpr_planner.postprocess.smooth_path`'s keyword arguments from the config (+ ``changes``)."""
    return {"rotation_mode": cfg.space.rotation_mode, "angle_weight": cfg.space.angle_weight,
            **asdict(cfg.simplify), **changes}


class Simplify:
    """The ``simplify`` stage (module doc)."""

    def run(self, ctx: PlanContext, request: PlanRequest, found: SearchResult) -> PathState:
        raw = found.raw_path
        vm = ctx.budget.wrap(ctx.validity) if ctx.budget is not None else ctx.validity
        try:
            smoothed = smooth_path(raw, vm, objective=request.objective, **smooth_kwargs(ctx.config))
        except PostprocessError as exc:
            raise StageFailure(PlanErrorCode.POSTPROCESS_FAILED, f"post-processing failed: {exc}") from exc
        return PathState(poses=smoothed.poses, knots=raw[smoothed.knot_indices], checked=True,
                         linear_segments=smoothed.linear_segments)
