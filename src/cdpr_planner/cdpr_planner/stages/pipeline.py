"""The pipeline: the seven stages of a plan in order, each replaceable or skippable.

:meth:`Pipeline.run` calls ``check`` → ``search`` → (starts the post-processing budget) →
``simplify`` → ``optimize`` → ``recheck`` → ``time`` and hands what they produced to ``stats``,
which answers. A :class:`~.base.StageFailure` stops the chain with its code; any other exception
becomes INTERNAL_ERROR (the exception and its traceback on the result). Progress: a report at the
start of every stage after ``search``, the search's own reports every 0.5 s, and a last one
with ``done: True`` (a request refused by ``check`` reports nothing).

Skipping a stage (:meth:`Pipeline.skip`) puts its pass-through in its place:

| stage | skipped: |
|---|---|
| ``check`` | the end poses as given (7 numbers each; unit quaternions assumed), the objective resolved, their margins; no frame/collision/feasibility checks |
| ``search`` | the straight motion start → goal as the raw path (a two-node tree) |
| ``simplify`` | the raw path itself, not certified (``recheck`` re-checks it) |
| ``optimize`` | the path unchanged |
| ``recheck`` | no dense re-check of an uncertified path; the timing grid and margins still |
| ``time`` | no trajectory (``PlanResult.trajectory`` None) |
| ``stats`` | (cannot be skipped: it makes the answer) |
"""
from __future__ import annotations

import time
import traceback
from dataclasses import dataclass, field, replace
from typing import Any, Callable, TypeVar

import numpy as np

from ..errors import PlanErrorCode
from ..guards import Budget
from ..result import PlannerStats, PlanResult
from ..tree import Tree
from .base import (STAGES, CheckStage, OptimizeStage, PathState, PlanContext, PlanOutcome, PlanQuery, PlanRequest,
                   RecheckStage, SearchResult, SearchStage, SimplifyStage, StageFailure, StatsStage, TimeStage)
from .check import RequestCheck
from .optimize import Optimize
from .recheck import Recheck
from .search import Search
from .simplify import Simplify
from .stats import Statistics
from .timing import Time

__all__ = ["Pipeline"]

T = TypeVar("T")


@dataclass(frozen=True)
class Pipeline:
    """The stages of a plan (module doc). ``Pipeline()`` is the default; ``replace(simplify=...)``
    and ``skip("optimize")`` give modified copies (an :class:`~cdpr_planner.AfgRrtStar` takes one
    as ``pipeline=``, or ``planner.pipeline = ...``)."""

    check: CheckStage = field(default_factory=RequestCheck)
    search: SearchStage = field(default_factory=Search)
    simplify: SimplifyStage = field(default_factory=Simplify)
    optimize: OptimizeStage = field(default_factory=Optimize)
    recheck: RecheckStage = field(default_factory=Recheck)
    time: TimeStage = field(default_factory=Time)
    stats: StatsStage = field(default_factory=Statistics)
    skipped: frozenset[str] = frozenset()

    def __post_init__(self) -> None:
        unknown = set(self.skipped) - set(STAGES)
        if unknown:
            raise ValueError(f"unknown stage(s) {sorted(unknown)}; the stages are {STAGES}")
        if "stats" in self.skipped:
            raise ValueError("the 'stats' stage cannot be skipped (it makes the answer); replace it instead")

    def replace(self, **stages: Any) -> "Pipeline":
        """A copy with some stages replaced by name, e.g. ``replace(simplify=MySimplify())``."""
        unknown = set(stages) - set(STAGES)
        if unknown:
            raise ValueError(f"unknown stage(s) {sorted(unknown)}; the stages are {STAGES}")
        return replace(self, **stages)

    def skip(self, *names: str) -> "Pipeline":
        """A copy that skips the stages ``names`` (their pass-throughs, module doc)."""
        return replace(self, skipped=self.skipped | frozenset(names))

    def unskip(self, *names: str) -> "Pipeline":
        """A copy that runs the stages ``names`` again."""
        return replace(self, skipped=self.skipped - frozenset(names))

    # ------------------------------------------------------------------ running
    def run(self, ctx: PlanContext, query: PlanQuery) -> PlanResult:
        """One request through every stage; never raises (see the module doc)."""
        out = PlanOutcome(query=query, skipped=self.skipped)
        stage = "check"
        try:
            out.request = request = self._stage(ctx, out, "check", lambda: self.check.run(ctx, query),
                                                lambda: _trusted_request(ctx, query))
            stage = "search"
            out.search = found = self._stage(ctx, out, "search", lambda: self.search.run(ctx, request),
                                             lambda: _straight_search(ctx, request))
            ctx.budget = Budget(ctx.config.postprocess.time_limit, ctx.should_stop)
            stage = "simplify"
            out.path = path = self._stage(ctx, out, "simplify", lambda: self.simplify.run(ctx, request, found),
                                          lambda: PathState(poses=found.raw_path, knots=found.raw_path, checked=False))
            stage = "optimize"
            out.path = path = self._stage(ctx, out, "optimize", lambda: self.optimize.run(ctx, request, path),
                                          lambda: path)
            stage = "recheck"
            out.final = final = self._stage(ctx, out, "recheck", lambda: self.recheck.run(ctx, path),
                                            lambda: self.recheck.run(ctx, replace(path, checked=True)))
            stage = "time"
            out.trajectory = self._stage(ctx, out, "time", lambda: self.time.run(ctx, final), lambda: None)
        except StageFailure as failure:
            out.failure, out.failed_stage = failure, stage
            if stage == "search" and isinstance(failure.output, SearchResult):
                out.search = failure.output
        except Exception as exc:  # noqa: BLE001 - the API promises a result, never an exception
            out.error, out.failed_stage = exc, stage
        t0 = time.perf_counter()
        try:
            if ctx.active:
                ctx.report("stats")
            result = self.stats.run(ctx, out)
        except Exception as exc:  # noqa: BLE001 - a broken stats stage still answers
            result = _bare_failure(ctx, out, exc)
        out.times["stats"] = time.perf_counter() - t0
        if ctx.active:
            ctx.report("stats", done=True)
        return result

    def _stage(self, ctx: PlanContext, out: PlanOutcome, name: str, run: Callable[[], T],
               passthrough: Callable[[], T]) -> T:
        if name == "search":
            ctx.active = True            # the search reports itself (every 0.5 s, iterations > 0)
        elif name != "check":
            ctx.report(name)
        t0 = time.perf_counter()
        try:
            return passthrough() if name in self.skipped else run()
        finally:
            out.times[name] = time.perf_counter() - t0


# ---------------------------------------------------------------------------------- pass-throughs
def _trusted_request(ctx: PlanContext, query: PlanQuery) -> PlanRequest:
    """``check`` skipped: the poses as given, the objective resolved, their margins."""
    ends = []
    for which, pose in (("start", query.start), ("goal", query.goal)):
        arr = np.asarray(pose, dtype=np.float64)
        if arr.shape != (7,):
            raise StageFailure(PlanErrorCode.MALFORMED_REQUEST,
                               f"{which} pose must have 7 values [x y z qx qy qz qw], got shape {arr.shape}")
        ends.append(arr.copy())
    objective = RequestCheck.objective(ctx, query.objective)
    cap, dex = ctx.validity.margins(np.stack(ends))
    return PlanRequest(start=ends[0], goal=ends[1], objective=objective,
                       start_margins=(float(cap[0]), float(dex[0])), goal_margins=(float(cap[1]), float(dex[1])),
                       seed=query.seed, time_limit=float(query.time_limit), anytime=query.anytime)


def _straight_search(ctx: PlanContext, request: PlanRequest) -> SearchResult:
    """``search`` skipped: the straight motion start → goal as a two-node tree."""
    vm = ctx.validity
    tree = Tree(capacity=2, backend=vm.backend)
    tree.add(request.start, -1, 0.0, *request.start_margins, True)
    _, _, (e,), _ = vm.star_edges(request.start[None], np.array([request.start_margins[0]]),
                                  np.array([request.start_margins[1]]), request.goal, poses=True)
    assert e.poses is not None
    cost = request.objective.motion_cost(e.poses, e.arc, e.margins())
    goal = tree.add(request.goal, 0, cost, *request.goal_margins, True)
    return SearchResult(raw_path=np.stack([request.start, request.goal]), tree=tree, goal_index=goal,
                        iterations=0, rewires=0, elapsed=0.0, solutions=1)


def _bare_failure(ctx: PlanContext, out: PlanOutcome, exc: BaseException) -> PlanResult:
    stats = PlannerStats(seed=out.query.seed, objective=out.query.objective_name,
                         total_time=time.perf_counter() - ctx.t_start)
    return PlanResult.failure(PlanErrorCode.INTERNAL_ERROR,
                              f"internal error in the stats stage: {type(exc).__name__}: {exc}", stats,
                              stage="stats", exception=exc,
                              traceback="".join(traceback.format_exception(type(exc), exc, exc.__traceback__)))

