"""Result types of a planning request."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from cdpr_model.trajectory import CableTrajectory

from .errors import PlanErrorCode
from .interfaces import MarginLike


@dataclass
class PlannerStats:
    """Statistics of one request; the fields of ``cdpr_interfaces/msg/PlannerStats``.

    Times in seconds (wall clock), lengths in metres, margins normalized.
    """

    seed: int = 0
    objective: str = "combined"
    iterations: int = 0
    tree_size: int = 0
    state_checks: int = 0
    motion_checks: int = 0
    margin_evaluations: int = 0
    planning_time: float = 0.0
    postprocess_time: float = 0.0
    timing_time: float = 0.0
    total_time: float = 0.0
    best_cost: float = float("nan")
    raw_path_nodes: int = 0
    smoothed_path_nodes: int = 0
    raw_path_length: float = float("nan")
    path_length: float = float("nan")
    trajectory_duration: float = float("nan")
    mean_capacity: float = float("nan")
    min_capacity: float = float("nan")
    mean_dexterity: float = float("nan")
    min_dexterity: float = float("nan")
    mean_global_index: float = float("nan")
    min_cable_obstacle_clearance: float = float("nan")
    min_platform_obstacle_clearance: float = float("nan")
    min_cable_cable_clearance: float = float("nan")
    # path optimizer (not in the ROS message): SLSQP iterations, and whether its path was kept
    optimizer_iterations: int = 0
    optimized: bool = False
    optimizer_stopped_by: str = ""     # OptimizeResult.stopped_by: "solver", "evaluations", "deadline" or ""


@dataclass
class TreeSnapshot:
    """The RRT* tree when planning stopped (for tests, plots and debugging)."""

    poses: NDArray[np.float64]        # (n, 7)
    parents: NDArray[np.int64]        # (n,) index of the parent, -1 for the root
    costs: NDArray[np.float64]        # (n,) cost-to-come under the objective
    goal_index: int                   # index of the goal node, -1 if not reached
    rewires: int = 0


@dataclass
class PlanResult:
    """Outcome of :meth:`cdpr_planner.AfgRrtStar.plan`; never raised, always returned.

    ``INTERNAL_ERROR`` (an exception in the planner or in user code it called: an objective,
    a validator, a replaced stage) carries the exception itself in ``exception`` (its
    ``__traceback__`` intact: ``raise result.exception`` re-raises it where it happened) and the
    formatted traceback in ``traceback``; ``message`` names the stage and the exception."""

    success: bool
    error_code: int
    message: str
    raw_path: NDArray[np.float64] = field(default_factory=lambda: np.empty((0, 7)))
    smoothed_path: NDArray[np.float64] = field(default_factory=lambda: np.empty((0, 7)))
    trajectory: CableTrajectory | None = None
    margins: MarginLike | None = None          # MarginSet along smoothed_path
    stats: PlannerStats = field(default_factory=PlannerStats)
    knots: NDArray[np.float64] = field(default_factory=lambda: np.empty((0, 7)))  # shortcut nodes
    tree: TreeSnapshot | None = None
    stage: str = ""                             # the stage that failed ("" on success)
    exception: BaseException | None = None      # INTERNAL_ERROR: what was raised
    traceback: str = ""                         # INTERNAL_ERROR: its formatted traceback

    @classmethod
    def failure(cls, code: PlanErrorCode, message: str, stats: PlannerStats | None = None,
                **kwargs: Any) -> "PlanResult":
        return cls(success=False, error_code=int(code), message=message,
                   stats=stats if stats is not None else PlannerStats(), **kwargs)
