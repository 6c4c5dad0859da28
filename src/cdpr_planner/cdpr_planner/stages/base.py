"""What the stages share: the per-request context, the typed records passed from stage to stage,
the failure a stage raises, and one protocol per stage.

    PlanQuery ─check─► PlanRequest ─search─► SearchResult ─simplify─► PathState ─optimize─► PathState
        ─recheck─► CheckedPath ─time─► CableTrajectory ─stats─► PlanResult

A stage is any object with the stage's ``run`` method (the protocols below); it reads the shared
services (config, robot, scene, validity model, budget, progress) from the :class:`PlanContext`
and gets the records it needs as arguments. It reports a planning failure by raising
:class:`StageFailure` (a PlanPath code, a message and, optionally, its partial output); any other
exception becomes ``INTERNAL_ERROR`` with the exception and its traceback on the result.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Protocol, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cdpr_model.robot import RobotModel
from cdpr_model.scene import Scene
from cdpr_model.trajectory import CableTrajectory

from ..config import PlannerConfig
from ..errors import PlanErrorCode
from ..guards import Budget
from ..interfaces import MarginLike, Objective, SamplerFactory
from ..optimize import OptimizeResult
from ..result import PlanResult, TreeSnapshot
from ..search import ProgressFn
from ..tree import Tree
from ..validity import ValidityModel

__all__ = ["STAGES", "CheckStage", "CheckedPath", "OptimizeStage", "PathState", "PlanContext", "PlanOutcome",
           "PlanQuery", "PlanRequest", "RecheckStage", "SearchResult", "SearchStage", "SimplifyStage",
           "StageFailure", "StatsStage", "TimeStage"]

Poses = NDArray[np.float64]

#: The stages of a plan, in order (the names of ComputePath's feedback ``stage``).
STAGES = ("check", "search", "simplify", "optimize", "recheck", "time", "stats")


# ---------------------------------------------------------------------------------- context
@dataclass
class PlanContext:
    """The services every stage of one request uses (built by :meth:`cdpr_planner.AfgRrtStar.context`).

    ``validity`` is the frame + collision + γC model (with ``goal_tree``, the search stage puts
    its :class:`~cdpr_planner.bidirectional.EndpointSplitValidity` here for the rest of the
    plan); ``budget`` the post-processing budget, started by the pipeline after the search
    (None: unlimited, e.g. a stage run alone from a notebook)."""

    config: PlannerConfig
    robot: RobotModel
    scene: Scene | None
    validity: ValidityModel
    sampler_factory: SamplerFactory
    progress: ProgressFn | None = None
    should_stop: Callable[[], bool] | None = None
    budget: Budget | None = None
    t_start: float = field(default_factory=time.perf_counter)
    #: the search's last progress (iterations, tree_size, solutions_found, best_cost), repeated
    #: in the reports of the later stages
    search_info: dict[str, Any] = field(default_factory=lambda: {"iterations": 0, "tree_size": 0,
                                                                  "solutions_found": 0, "best_cost": math.inf})
    #: the search has started: progress reports go out from here on (a refused request sends none)
    active: bool = False

    def elapsed(self) -> float:
        """Seconds since the request started."""
        return time.perf_counter() - self.t_start

    def report(self, stage: str, **info: Any) -> None:
        """Send ``progress`` a message: ``stage``, the search's figures, ``elapsed`` (+ ``info``)."""
        if self.progress is None:
            return
        self.progress({"stage": stage, **self.search_info, "elapsed": self.elapsed(), **info})

    def search_progress(self, info: dict[str, Any]) -> None:
        """The search's own progress callback: remembered, and reported as stage ``search``
        (its ``done`` is the pipeline's to send, at the very end)."""
        self.search_info = {k: info[k] for k in ("iterations", "tree_size", "solutions_found", "best_cost")
                            if k in info}
        if not info.get("done"):
            self.report("search")

    def stopped(self) -> bool:
        return bool(self.should_stop is not None and self.should_stop())


# ---------------------------------------------------------------------------------- records
@dataclass(frozen=True)
class PlanQuery:
    """The request as the caller gave it, defaults applied (input of ``check``)."""

    start: ArrayLike
    goal: ArrayLike
    seed: int
    time_limit: float
    anytime: bool
    objective: str | Objective

    @classmethod
    def from_call(cls, config: PlannerConfig, start: ArrayLike, goal: ArrayLike, *, seed: int | None = None,
                  time_limit: float | None = None, objective: str | Objective | None = None,
                  anytime: bool | None = None) -> "PlanQuery":
        """:meth:`~cdpr_planner.AfgRrtStar.plan`'s arguments with the config's defaults: a seed of
        None or 0 is drawn, ``objective`` None or "" is the config's. TypeError for an
        ``objective`` that is neither a name nor an :class:`~cdpr_planner.interfaces.Objective`."""
        if seed is None or int(seed) == 0:
            seed = int(cast(int, np.random.SeedSequence().entropy) % (2 ** 32 - 1)) + 1
        if objective is None or objective == "":
            objective = config.request.objective
        elif not isinstance(objective, (str, Objective)):
            raise TypeError(f"objective must be a name (str) or an instance of cdpr_planner.Objective, "
                            f"got {type(objective).__module__}.{type(objective).__qualname__}: subclass "
                            "cdpr_planner.Objective (state_cost, motion_cost) to plan with your own")
        return cls(start=start, goal=goal, seed=int(seed),
                   time_limit=config.search.time_limit if not time_limit else float(time_limit),
                   anytime=config.search.anytime if anytime is None else bool(anytime), objective=objective)

    @property
    def objective_name(self) -> str:
        return self.objective.name if isinstance(self.objective, Objective) else self.objective


@dataclass(frozen=True)
class PlanRequest:
    """A checked request (output of ``check``): unit-quaternion end poses inside the frame,
    collision-free and wrench feasible, the objective, the end points' margins (γC, γD)."""

    start: Poses
    goal: Poses
    objective: Objective
    start_margins: tuple[float, float]
    goal_margins: tuple[float, float]
    seed: int
    time_limit: float
    anytime: bool


@dataclass(frozen=True)
class SearchResult:
    """Output of ``search``: the raw path (tree nodes start → goal, every edge motion-checked;
    ``(0, 7)`` when no path was found), the tree and the search's counts."""

    raw_path: Poses
    tree: Tree
    goal_index: int
    iterations: int
    rewires: int
    elapsed: float
    solutions: int = 0

    @property
    def found(self) -> bool:
        return self.goal_index >= 0

    @property
    def best_cost(self) -> float:
        return float(self.tree.cost[self.goal_index]) if self.found else math.inf

    def snapshot(self) -> TreeSnapshot:
        return self.tree.snapshot(self.goal_index, self.rewires)


@dataclass(frozen=True)
class PathState:
    """A path between the post-processing stages: ``poses (K, 7)`` (the polyline moved along by
    lerp + slerp), ``knots`` the nodes its curve passes through, and whether it was ``checked``
    (the dense re-check: states, γC every ``check_step``, the motion validator on every piece)
    by the stage that made it — ``recheck`` checks it otherwise."""

    poses: Poses
    knots: Poses
    checked: bool
    linear_segments: int = 0
    optimizer: OptimizeResult | None = None    # the optimizer's report (optimize stage)
    optimized: bool = False                     # the optimizer's path was kept


@dataclass(frozen=True)
class CheckedPath:
    """Output of ``recheck``: the final path (≥ 3 poses for a move, the timing grid) and the
    margins along it."""

    poses: Poses
    margins: MarginLike


class StageFailure(Exception):
    """A stage could not do its job: the request's answer is ``code`` + ``message``.
    ``output``: what the stage produced anyway (e.g. the tree of a search without a path)."""

    def __init__(self, code: PlanErrorCode, message: str, output: object | None = None) -> None:
        super().__init__(message)
        self.code = code
        self.message = message
        self.output = output


@dataclass
class PlanOutcome:
    """Everything the stages produced (input of ``stats``), the failure if one happened, and the
    wall time of each stage that ran [s]."""

    query: PlanQuery
    request: PlanRequest | None = None
    search: SearchResult | None = None
    path: PathState | None = None
    final: CheckedPath | None = None
    trajectory: CableTrajectory | None = None
    failure: StageFailure | None = None
    error: BaseException | None = None
    failed_stage: str = ""
    times: dict[str, float] = field(default_factory=dict)
    skipped: frozenset[str] = frozenset()


# ---------------------------------------------------------------------------------- protocols
class CheckStage(Protocol):
    def run(self, ctx: PlanContext, query: PlanQuery) -> PlanRequest: ...


class SearchStage(Protocol):
    def run(self, ctx: PlanContext, request: PlanRequest) -> SearchResult: ...


class SimplifyStage(Protocol):
    def run(self, ctx: PlanContext, request: PlanRequest, found: SearchResult) -> PathState: ...


class OptimizeStage(Protocol):
    def run(self, ctx: PlanContext, request: PlanRequest, path: PathState) -> PathState: ...


class RecheckStage(Protocol):
    def run(self, ctx: PlanContext, path: PathState) -> CheckedPath: ...


class TimeStage(Protocol):
    def run(self, ctx: PlanContext, path: CheckedPath) -> CableTrajectory: ...


class StatsStage(Protocol):
    def run(self, ctx: PlanContext, outcome: PlanOutcome) -> PlanResult: ...
