"""Planner error codes, mirroring the constants of ``cdpr_interfaces/srv/PlanPath.srv``.

The core never imports ROS, so the values are repeated here; ``tests/unit/planner`` checks
them against the ``.srv`` file so the two cannot drift apart.
"""
from __future__ import annotations

from enum import IntEnum


class PlanErrorCode(IntEnum):
    """Result codes of a planning request (``PlanResult.error_code``)."""

    SUCCESS = 0
    MALFORMED_REQUEST = 1          # NaN/inf, non-unit quaternion, tilt about x/y, bad obstacle
    UNKNOWN_SCENARIO = 2
    UNKNOWN_OBJECTIVE = 3
    START_OUTSIDE_FRAME = 4
    GOAL_OUTSIDE_FRAME = 5
    START_IN_COLLISION = 6
    GOAL_IN_COLLISION = 7
    START_NOT_WRENCH_FEASIBLE = 8
    GOAL_NOT_WRENCH_FEASIBLE = 9
    NO_PATH_FOUND = 10             # time or iteration limit reached without a solution
    POSTPROCESS_FAILED = 11
    INTERNAL_ERROR = 12
    TIMING_INFEASIBLE = 13         # no time law keeps a tension distribution within the margins
