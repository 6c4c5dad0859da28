"""Goals of the controller (ROS-free part of the ``FollowCableTrajectory`` action): result codes,
path and goal tolerances with ``control_msgs/FollowJointTrajectory``'s meaning, and the
:class:`Supervisor` that decides how an accepted trajectory ends (docs/controller.md "Goals").

Tolerances (JointTolerance / joint_trajectory_controller): per cable a position [m], velocity
[m/s] and acceleration [m/s²] bound on ``desired − actual``. In a goal, ``> 0`` is the bound,
``0`` the node's default for that quantity, ``< 0`` "not checked"; the node's parameters use
``0`` for "not checked" (as JTC's). ``path_tolerance`` applies while the trajectory runs
(a violation aborts with PATH_TOLERANCE_VIOLATED and a decelerating stop); ``goal_tolerance``
from the trajectory's end on: the goal succeeds once the error is inside it, and fails with
GOAL_TOLERANCE_VIOLATED if that has not happened ``goal_time_tolerance`` after the end.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from enum import IntEnum
from typing import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray


class ResultCode(IntEnum):
    """``FollowCableTrajectory.Result`` error codes (the .action's constants; a test checks them)."""

    SUCCESSFUL = 0
    INVALID_GOAL = -1
    INVALID_JOINTS = -2
    OLD_HEADER_TIMESTAMP = -3         # not produced: header.stamp does not delay or skip (docs)
    PATH_TOLERANCE_VIOLATED = -4
    GOAL_TOLERANCE_VIOLATED = -5
    CONTROLLER_FAULT = -10
    SCENE_CHANGED = -11
    CANCELED = -12


#: Trajectory refusal reasons (faults.TrajectoryError.reason) that are about the joint names.
JOINT_REASONS = ("missing joint_names", "wrong joint names", "wrong joint count")

#: Longest goal_time_tolerance a goal may ask for [s].
MAX_GOAL_TIME_TOLERANCE = 600.0


def refusal_code(reason: str) -> ResultCode:
    """The result code of a trajectory refused before motion with ``reason``: INVALID_JOINTS for
    the joint names, INVALID_GOAL for everything else (malformed, busy, too large, ...)."""
    return ResultCode.INVALID_JOINTS if reason.startswith(JOINT_REASONS) else ResultCode.INVALID_GOAL


class GoalRefused(Exception):
    """A goal refused before motion: ``code`` (:class:`ResultCode`) and the text for error_string."""

    def __init__(self, code: ResultCode, text: str) -> None:
        super().__init__(text)
        self.code = code
        self.text = text


@dataclass(frozen=True)
class JointTolerance:
    """One ``cdpr_interfaces/JointTolerance`` entry of a goal."""

    name: str
    position: float = 0.0
    velocity: float = 0.0
    acceleration: float = 0.0


def _as_bound(value: float) -> float:
    """Parameter semantics: ``0`` (or less) = not checked (inf)."""
    return float(value) if value > 0 else math.inf


@dataclass(frozen=True)
class Tolerances:
    """Bounds on ``|desired − actual|`` per cable (robot order); ``inf`` = not checked."""

    position: NDArray[np.float64]
    velocity: NDArray[np.float64]
    acceleration: NDArray[np.float64]

    @functools.cached_property
    def _checked(self) -> tuple[bool, bool, bool]:
        return tuple(bool(np.any(np.isfinite(b))) for b in (self.position, self.velocity, self.acceleration))  # type: ignore[return-value]

    @classmethod
    def uniform(cls, m: int, position: float = 0.0, velocity: float = 0.0, acceleration: float = 0.0) -> "Tolerances":
        """The same bounds for every cable, in the parameters' meaning (0 = not checked)."""
        return cls(np.full(m, _as_bound(position)), np.full(m, _as_bound(velocity)), np.full(m, _as_bound(acceleration)))

    def violation(self, names: Sequence[str], position_error: ArrayLike, velocity_error: ArrayLike,
                  acceleration_error: ArrayLike | None = None) -> str:
        """"" when every checked error is inside its bound, else the first violation in words."""
        quantities = (("position", self.position, position_error, "m"), ("velocity", self.velocity, velocity_error, "m/s"),
                      ("acceleration", self.acceleration, acceleration_error, "m/s²"))
        for (label, bound, err, unit), checked in zip(quantities, self._checked):
            if err is None or not checked:
                continue
            e = np.abs(np.asarray(err, dtype=np.float64))
            bad = ~(e <= bound) & np.isfinite(bound)     # a NaN error on a checked quantity violates
            if np.any(bad):
                i = int(np.argmax(np.where(bad, np.nan_to_num(e / bound, nan=np.inf, posinf=np.inf), -1.0)))
                return f"{names[i]} {label} error {e[i]:.3g} {unit} > tolerance {bound[i]:.3g} {unit}"
        return ""


@dataclass(frozen=True)
class GoalTolerances:
    """The tolerances of one goal: while running (``path``), at the end (``goal``) and the
    time allowed after the trajectory's end to get inside ``goal`` [s]."""

    path: Tolerances
    goal: Tolerances
    goal_time: float


def _resolve(default: float, value: float, what: str) -> float:
    if not math.isfinite(value):
        raise GoalRefused(ResultCode.INVALID_GOAL, f"{what} is {value}: a tolerance must be a finite number")
    if value > 0:
        return value
    return default if value == 0 else math.inf


def resolve_tolerances(defaults: GoalTolerances, names: Sequence[str], path: Sequence[JointTolerance],
                       goal: Sequence[JointTolerance], goal_time: float) -> GoalTolerances:
    """A goal's tolerances over the node's ``defaults`` (cables ``names`` in the robot's order).

    Per entry and quantity: ``> 0`` replaces the default, ``0`` keeps it, ``< 0`` = not checked.
    Raises :class:`GoalRefused`: INVALID_JOINTS for a name that is not a cable (or given twice
    in one list), INVALID_GOAL for a non-finite value or a ``goal_time_tolerance`` that is
    negative, not finite or above :data:`MAX_GOAL_TIME_TOLERANCE` (0 = the default)."""
    index = {n: i for i, n in enumerate(names)}
    out = []
    for label, entries, base in (("path_tolerance", path, defaults.path), ("goal_tolerance", goal, defaults.goal)):
        arrays = [base.position.copy(), base.velocity.copy(), base.acceleration.copy()]
        seen: set[str] = set()
        for entry in entries:
            if entry.name not in index:
                raise GoalRefused(ResultCode.INVALID_JOINTS, f"{label} names '{entry.name}', which is not a cable "
                                                             f"of this robot ({', '.join(names)})")
            if entry.name in seen:
                raise GoalRefused(ResultCode.INVALID_JOINTS, f"{label} names '{entry.name}' twice")
            seen.add(entry.name)
            i = index[entry.name]
            for arr, value, what in zip(arrays, (entry.position, entry.velocity, entry.acceleration),
                                        ("position", "velocity", "acceleration")):
                arr[i] = _resolve(arr[i], float(value), f"{label} {entry.name} {what}")
        out.append(Tolerances(*arrays))
    gt = float(goal_time)
    if not (math.isfinite(gt) and 0.0 <= gt <= MAX_GOAL_TIME_TOLERANCE):
        raise GoalRefused(ResultCode.INVALID_GOAL, f"goal_time_tolerance {gt:g} s: must be in [0, "
                                                   f"{MAX_GOAL_TIME_TOLERANCE:g}] s (0 = the node's default)")
    return GoalTolerances(path=out[0], goal=out[1], goal_time=gt if gt > 0 else defaults.goal_time)


@dataclass(frozen=True)
class Verdict:
    """How the supervised trajectory ends: ``code``, the text, and whether the platform must be
    stopped first (a path-tolerance abort; a goal-tolerance failure is at rest already)."""

    code: ResultCode
    text: str
    stop: bool


class Supervisor:
    """Checks one running trajectory of ``duration`` [s] against its :class:`GoalTolerances`
    from samples of desired and actual cable states (the node samples at ``joint_state_rate``).

    :meth:`sample` returns a :class:`Verdict` once the outcome is decided by the tolerances
    (PATH_TOLERANCE_VIOLATED, GOAL_TOLERANCE_VIOLATED); :attr:`goal_reached` tells whether the
    goal tolerance has been met at or after the end (the node then reports SUCCESSFUL when the
    controller's run has finished). Faults, cancels and scene changes are the node's business."""

    def __init__(self, tolerances: GoalTolerances, duration: float, names: Sequence[str]) -> None:
        self.tolerances = tolerances
        self.duration = float(duration)
        self.names = list(names)
        self.goal_reached = False
        self.goal_reached_at: float | None = None
        self.last_goal_violation = ""

    def sample(self, t: float, desired: tuple[ArrayLike, ArrayLike, ArrayLike],
               actual: tuple[ArrayLike, ArrayLike, ArrayLike | None]) -> Verdict | None:
        """``t`` [s] since the trajectory started; ``desired``/``actual`` = (positions, velocities,
        accelerations) per cable (actual accelerations may be None: not checked)."""
        dp, dv, da = (np.asarray(d, dtype=np.float64) for d in desired)
        ap, av, aa = actual
        ep, ev = dp - np.asarray(ap, dtype=np.float64), dv - np.asarray(av, dtype=np.float64)
        ea = None if aa is None else da - np.asarray(aa, dtype=np.float64)
        if t < self.duration:
            why = self.tolerances.path.violation(self.names, ep, ev, ea)
            if why:
                return Verdict(ResultCode.PATH_TOLERANCE_VIOLATED, f"path tolerance violated at t = {t:.3f} s: {why}",
                               stop=True)
            return None
        if self.goal_reached:
            return None
        why = self.tolerances.goal.violation(self.names, ep, ev, ea)
        if not why:
            self.goal_reached, self.goal_reached_at = True, t
            return None
        self.last_goal_violation = why
        if t - self.duration > self.tolerances.goal_time:
            return Verdict(ResultCode.GOAL_TOLERANCE_VIOLATED,
                           f"goal tolerance not reached {self.tolerances.goal_time:g} s after the trajectory's end "
                           f"(goal_time_tolerance): {why}", stop=False)
        return None
