"""The stages of a plan (:class:`Pipeline`), OMPL-style: the search only searches, the rest is
post-processing, each stage a class in its own module with its own settings group.

| stage | module | class | in → out | settings |
|---|---|---|---|---|
| ``check`` | :mod:`.check` | :class:`RequestCheck` | :class:`PlanQuery` → :class:`PlanRequest` | ``request`` |
| ``search`` | :mod:`.search` | :class:`Search` | :class:`PlanRequest` → :class:`SearchResult` | ``search``, ``sampling`` |
| ``simplify`` | :mod:`.simplify` | :class:`Simplify` | :class:`SearchResult` → :class:`PathState` | ``simplify`` |
| ``optimize`` | :mod:`.optimize` | :class:`Optimize` | :class:`PathState` → :class:`PathState` | ``optimize`` |
| ``recheck`` | :mod:`.recheck` | :class:`Recheck` | :class:`PathState` → :class:`CheckedPath` | (``simplify.check_step``) |
| ``time`` | :mod:`.timing` | :class:`Time` | :class:`CheckedPath` → ``CableTrajectory`` | ``timing`` |
| ``stats`` | :mod:`.stats` | :class:`Statistics` | :class:`PlanOutcome` → ``PlanResult`` | — |

Every stage's ``run(ctx, ...)`` takes the :class:`PlanContext` (config, robot, scene, validity
model, post-processing budget, progress) and the records it needs; :mod:`.base` has the
records and one protocol per stage, :mod:`.pipeline` the order, the failures and the
pass-through of a skipped stage. Run one stage alone from a notebook::

    planner = AfgRrtStar(robot, scene, PlannerConfig())
    ctx = planner.context()
    request = planner.pipeline.check.run(ctx, planner.query(scene.start, scene.goal, seed=1))
    found = planner.pipeline.search.run(ctx, request)
    path = planner.pipeline.simplify.run(ctx, request, found)
"""
from .base import (STAGES, CheckedPath, CheckStage, OptimizeStage, PathState, PlanContext, PlanOutcome, PlanQuery,
                   PlanRequest, RecheckStage, SearchResult, SearchStage, SimplifyStage, StageFailure, StatsStage,
                   TimeStage)
from .check import RequestCheck
from .optimize import Optimize
from .pipeline import Pipeline
from .recheck import Recheck
from .search import Search
from .simplify import Simplify
from .stats import Statistics
from .timing import Time

__all__ = ["STAGES", "CheckStage", "CheckedPath", "Optimize", "OptimizeStage", "PathState", "Pipeline", "PlanContext",
           "PlanOutcome", "PlanQuery", "PlanRequest", "Recheck", "RecheckStage", "RequestCheck", "Search",
           "SearchResult", "SearchStage", "Simplify", "SimplifyStage", "StageFailure", "Statistics", "StatsStage",
           "Time", "TimeStage"]
