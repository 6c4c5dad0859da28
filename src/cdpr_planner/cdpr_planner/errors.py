"""The ONE table of planner result codes: ``cdpr_interfaces/srv/PlanPath.srv``'s constants (and
``action/ComputePath.action``'s, which add CANCELED).

The core never imports ROS, so the values are written here once; every other copy is derived
from :class:`PlanErrorCode` (:data:`PLAN_ERROR_NAMES` for tools that print recorded codes, e.g.
``cdpr-review``). ``tests/unit/planner/test_error_table.py`` checks the table against both
interface files, so the three cannot drift apart. This module imports nothing heavy
(``import cdpr_planner.errors`` loads neither numpy nor cdpr_model).
"""
from __future__ import annotations

from enum import IntEnum

__all__ = ["ACTION_ONLY", "PLAN_ERROR_NAMES", "PlanErrorCode", "error_name"]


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
    INTERNAL_ERROR = 12            # an exception (in the planner or in user code: objective, validator, stage)
    TIMING_INFEASIBLE = 13         # no time law keeps a tension distribution within the margins
    CANCELED = 14                  # ComputePath.action only: canceled before a path was found


#: Codes of ComputePath.action that PlanPath.srv does not have (the library never returns them).
ACTION_ONLY = frozenset({PlanErrorCode.CANCELED})

#: ``{code: name}`` of every code (for printing recorded answers).
PLAN_ERROR_NAMES: dict[int, str] = {int(c): c.name for c in PlanErrorCode}


def error_name(code: int) -> str:
    """The name of ``code``, or ``CODE_<n>`` for a number the table does not know."""
    return PLAN_ERROR_NAMES.get(int(code), f"CODE_{int(code)}")
