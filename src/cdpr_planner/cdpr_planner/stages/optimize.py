"""Stage ``optimize``: raise the objective's margins along the simplified path (margin objectives
only: ``Objective.shapes_path``; ``length`` keeps the shortest path) → a :class:`~.base.PathState`.

:func:`cdpr_planner.optimize.optimize_path` (its module doc states the problem: SLSQP on the
spline's waypoints, a bounded length budget, a box-distance clearance proxy) proposes candidate
waypoint sets, best first; each is re-smoothed through the dense re-check
(:func:`~cdpr_planner.postprocess.smooth_path` without shortcut or refinement) and the first
whose spline passes everywhere replaces the path. None passing, or the optimizer off
(``optimize: false``), or the post-processing budget spent: the input path, unchanged. The
optimizer never fails a request. Its iterations stop at :data:`OPTIMIZER_SHARE` of the budget
left when it starts (``optimize_path``'s ``deadline``; ``OptimizeResult.stopped_by``), and the
re-check of its candidates goes through the budget like every other post-processing check.

Settings: :class:`~cdpr_planner.config.OptimizeConfig` (``optimize_path``'s keyword arguments
and ``enabled``) + ``space``; the re-check uses :class:`~cdpr_planner.config.SimplifyConfig`.
"""
from __future__ import annotations

import time
from dataclasses import asdict, replace

from ..config import OptimizeConfig
from ..optimize import ClearanceProxy, OptimizeResult, optimize_path
from ..postprocess import PostprocessError, smooth_path
from .base import PathState, PlanContext, PlanRequest
from .simplify import smooth_kwargs

__all__ = ["OPTIMIZER_SHARE", "Optimize", "OptimizeConfig"]

#: Share of the post-processing budget left at its start that the optimizer's iterations may use
#: (its ``deadline``); the exact re-check of its candidate, the timing and the statistics get the rest.
OPTIMIZER_SHARE = 0.5


class Optimize:
    """The ``optimize`` stage (module doc). Keeps the clearance proxy of the last robot and scene."""

    def __init__(self) -> None:
        self._proxy: tuple[object, object, ClearanceProxy | None] | None = None

    def clearance(self, ctx: PlanContext) -> ClearanceProxy | None:
        """The optimizer's clearance stand-in for ``ctx``'s robot and scene (built once per pair)."""
        if self._proxy is None or self._proxy[0] is not ctx.robot or self._proxy[1] is not ctx.scene:
            proxy = ClearanceProxy(ctx.robot, ctx.scene) if ClearanceProxy.available(ctx.robot, ctx.scene) else None
            self._proxy = (ctx.robot, ctx.scene, proxy)
        return self._proxy[2]

    def run(self, ctx: PlanContext, request: PlanRequest, path: PathState) -> PathState:
        cfg = ctx.config
        obj = request.objective
        if not (cfg.optimize.enabled and obj.shapes_path) or (ctx.budget is not None and ctx.budget.expired()):
            return path
        settings = {k: v for k, v in asdict(cfg.optimize).items() if k != "enabled"}
        deadline, stop = None, None
        if ctx.budget is not None:      # the optimizer gets a share of what is left, the re-check the rest
            now = time.perf_counter()
            deadline = now + OPTIMIZER_SHARE * max(0.0, ctx.budget.deadline - now)
            stop = ctx.budget.should_stop
        try:
            opt = optimize_path(path.poses, ctx.validity, obj, knots=path.knots, clearance=self.clearance(ctx),
                                rotation_mode=cfg.space.rotation_mode, angle_weight=cfg.space.angle_weight,
                                deadline=deadline, should_stop=stop, lazy=True, **settings)
        except ValueError as exc:       # a setting out of the optimizer's range: keep the path, say why
            return replace(path, optimizer=OptimizeResult(message=f"not run: {exc}"))
        recheck = smooth_kwargs(cfg, do_shortcut=False, max_refinements=0)
        vm = ctx.budget.wrap(ctx.validity) if ctx.budget is not None else ctx.validity
        for cand in opt.iter_candidates():      # further backtracking steps only if needed
            try:
                checked = smooth_path(cand, vm, **recheck)
            except PostprocessError:
                if ctx.budget is not None and ctx.budget.expired():
                    break               # the budget ran out: the input path (already checked)
                continue
            if checked.linear_segments:      # the spline failed somewhere: not the optimized curve
                continue
            return PathState(poses=checked.poses, knots=cand[checked.knot_indices], checked=True,
                             optimizer=opt, optimized=True)
        return replace(path, optimizer=opt)
