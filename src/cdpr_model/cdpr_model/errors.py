"""Exceptions of the cdpr core. Each carries a stable ``code`` string.

Nodes map these codes onto the integer error codes of ``cdpr_interfaces`` (see
``docs/interfaces.md``); the core never imports ROS.
"""
from __future__ import annotations


class CdprError(ValueError):
    """Base class: a clear, user-facing error with a machine-readable code."""

    code = "CDPR_ERROR"

    def __init__(self, message: str, *, code: str | None = None) -> None:
        super().__init__(message)
        if code is not None:
            self.code = code


class ConfigError(CdprError):
    """A robot, scenario or parameter file is malformed (message names file and field)."""

    code = "BAD_CONFIG"


class PoseError(CdprError):
    """A pose is malformed: wrong shape, NaN/inf, zero or non-unit quaternion."""

    code = "BAD_POSE"


class PoseOutOfRangeError(PoseError):
    """A finite pose far outside the robot's frame (orders of magnitude): malformed input."""


class SingularPoseError(CdprError):
    """A pose where the kinematics is undefined (an anchor on its exit point)."""

    code = "SINGULAR_POSE"
class NumericalError(CdprError):
    """A computation gave NaN: never reported as a result (EvaluatePose answers INTERNAL_ERROR,
    not SUCCESS with a NaN margin; a pose on the topic is ignored with a warning)."""

    code = "NUMERICAL_ERROR"


def reject_nan(what: str, values: object) -> None:
    """Raise :class:`NumericalError` naming ``what`` if any entry of ``values`` is NaN."""
    import numpy as np

    arr = np.asarray(values, dtype=np.float64)
    if np.any(np.isnan(arr)):
        raise NumericalError(f"{what} is NaN at {int(np.count_nonzero(np.isnan(arr)))} of {arr.size} "
                             "entries: a numerical failure, not a result")
