"""Stage ``search``: AFG-RRT* (:class:`cdpr_planner.search.RrtStarSearch`, whose module doc walks
through one iteration of Algorithm 1) → a :class:`~.base.SearchResult`, or NO_PATH_FOUND.

Per request: one ``numpy.random.Generator`` seeded by the request feeds the sampler
(``ctx.sampler_factory``: AFG or uniform, ``config.sampling``); with ``goal_tree`` (not in the
paper, :mod:`cdpr_planner.bidirectional`) the validity model becomes an
:class:`~cdpr_planner.bidirectional.EndpointSplitValidity` for the rest of the plan, and a
second tree grows from the goal (its sampler seeded from the same generator). The search
stops at the first solution (``anytime``: at the limit), ``time_limit``, ``max_iterations`` or
``should_stop()``; its progress is reported as stage ``search``.

Settings: :class:`~cdpr_planner.config.SearchConfig` and :class:`~cdpr_planner.config.SamplingConfig`.
"""
from __future__ import annotations

import numpy as np

from ..bidirectional import EndpointSplitValidity, GoalTreeConnect
from ..config import SamplingConfig, SearchConfig
from ..errors import PlanErrorCode
from ..search import RrtStarSearch
from .base import PlanContext, PlanRequest, SearchResult, StageFailure

__all__ = ["Search", "SearchConfig", "SamplingConfig"]


class Search:
    """The ``search`` stage (module doc)."""

    def run(self, ctx: PlanContext, request: PlanRequest) -> SearchResult:
        cfg = ctx.config
        rng = np.random.default_rng(request.seed)
        vm = ctx.validity
        sampler = ctx.sampler_factory(vm.lo, vm.hi, request.goal, cfg, rng)
        if cfg.search.goal_tree:   # end points at a contact: see cdpr_planner.bidirectional
            vm = EndpointSplitValidity.wrap(vm, np.stack([request.start, request.goal]), cfg.validity.edge_resolution,
                                            cfg.search.max_step or 0.3)
            ctx.validity = vm
        search = RrtStarSearch(cfg, vm, request.objective, sampler, request.start, request.goal,
                               request.start_margins, request.goal_margins)
        if cfg.search.goal_tree:   # bidirectional growth (not in the paper): cdpr_planner.bidirectional
            rev_sampler = ctx.sampler_factory(vm.lo, vm.hi, request.start, cfg,
                                              np.random.default_rng(rng.integers(2**63)))
            search.after_step = GoalTreeConnect(search, cfg, vm, request.objective, rev_sampler,
                                                request.start_margins, request.goal_margins)
        progress = ctx.search_progress if ctx.progress is not None else None
        out = search.run(request.time_limit, request.anytime, progress, ctx.should_stop)
        tree = out.tree
        raw = tree.poses[tree.path_to(out.goal_index)].copy() if out.goal_index >= 0 else np.empty((0, 7))
        result = SearchResult(raw_path=raw, tree=tree, goal_index=out.goal_index, iterations=out.iterations,
                              rewires=out.rewires, elapsed=out.elapsed, solutions=out.solutions)
        if not result.found:
            why = "time limit" if out.elapsed >= request.time_limit else "iteration limit or stop request"
            raise StageFailure(PlanErrorCode.NO_PATH_FOUND,
                               f"no path found within the {why} ({out.iterations} iterations, {out.elapsed:.3g} s, "
                               f"tree of {tree.size} nodes)", result)
        return result
