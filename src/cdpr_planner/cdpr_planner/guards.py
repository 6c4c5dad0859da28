"""Bounds and edge cases of one planning request, kept out of the search code.

* :class:`Budget` — a wall-clock deadline (and stop request) for post-processing: the validity
  model handed to :func:`cdpr_planner.postprocess.smooth_path` (stage ``simplify``) is wrapped
  so that every check it makes first looks at the clock and raises :class:`PostprocessError`
  once the budget is spent. The answer time of a request is then at most ``time_limit`` (search) +
  ``postprocess_time_limit`` + one validity call + time parameterization (docs/interfaces.md).
* :func:`timing_grid`, :func:`timing_poses`, :func:`hold_if_still` — tiny and zero moves. A move shorter than the
  output step is smoothed into two poses, too few for the timing's second-order derivatives;
  such a path gets its midpoints inserted. A move shorter than :data:`ZERO_MOVE` (start == goal)
  times into one sample; it becomes a two-sample hold at the start so every successful answer
  carries a trajectory a controller accepts (≥ 2 points, increasing times).
* :func:`path_clearances` — clearance statistics over every pose of the final path, in chunks,
  within the budget.
"""
from __future__ import annotations

import time
from typing import Any, Callable, TypeVar, cast

import numpy as np
from numpy.typing import NDArray

from cdpr_model.rotations import pose_motion
from cdpr_model.trajectory import CableTrajectory

from .postprocess import PostprocessError
from .transition import pose_distance

T = TypeVar("T")

#: Pose-metric length [m] below which a move is a zero move (a hold at the start).
ZERO_MOVE = 1e-6
#: Poses the timing grid needs at least (second-order finite differences).
MIN_GRID_POSES = 3


class Budget:
    """Deadline for post-processing: ``check()`` raises :class:`PostprocessError` when the
    budget is spent or ``should_stop()`` is True."""

    def __init__(self, seconds: float, should_stop: Callable[[], bool] | None = None) -> None:
        self.seconds = float(seconds)
        self.deadline = time.perf_counter() + self.seconds
        self.should_stop = should_stop

    def expired(self) -> bool:
        return time.perf_counter() >= self.deadline or bool(self.should_stop is not None and self.should_stop())

    def check(self) -> None:
        if self.should_stop is not None and self.should_stop():
            raise PostprocessError("stopped on request during post-processing")
        if time.perf_counter() >= self.deadline:
            raise PostprocessError(f"post-processing exceeded its time budget of {self.seconds:g} s "
                                   "(parameter postprocess_time_limit)")

    def wrap(self, checker: T) -> T:
        """``checker`` whose methods check the budget before each call (an attribute proxy that
        stands in for it)."""
        return cast(T, _Budgeted(checker, self))


class _Budgeted:
    """Attribute proxy: callables check the budget first; other attributes pass through."""

    def __init__(self, inner: Any, budget: Budget) -> None:
        self._inner = inner
        self._budget = budget

    def __getattr__(self, name: str) -> Any:
        attr = getattr(self._inner, name)
        if not callable(attr):
            return attr
        budget = self._budget

        def call(*args: Any, **kwargs: Any) -> Any:
            budget.check()
            return attr(*args, **kwargs)
        return call


def move_length(start: NDArray[np.float64], goal: NDArray[np.float64], angle_weight: float) -> float:
    """Pose-metric distance start → goal [m]."""
    return float(pose_distance(np.asarray(start)[None], np.asarray(goal)[None], angle_weight)[0])


def timing_grid(path: NDArray[np.float64], angle_weight: float) -> NDArray[np.float64]:
    """``path`` with at least :data:`MIN_GRID_POSES` poses when it moves at all (a tiny move is
    smoothed into start and goal only): the missing poses are inserted evenly along the
    straight start → goal motion (lerp + slerp), which post-processing has already checked."""
    if path.shape[0] >= MIN_GRID_POSES or path.shape[0] < 2:
        return path
    if move_length(path[0], path[-1], angle_weight) < ZERO_MOVE:
        return path
    grid = pose_motion(path[0], path[-1], np.linspace(0.0, 1.0, MIN_GRID_POSES))
    grid[0], grid[-1] = path[0], path[-1]
    return grid


def timing_poses(path: NDArray[np.float64], angle_weight: float) -> NDArray[np.float64]:
    """The poses to time: the start alone for a zero move (shorter than :data:`ZERO_MOVE`; the
    timing would divide by its length), else ``path``."""
    if path.shape[0] >= 2 and move_length(path[0], path[-1], angle_weight) < ZERO_MOVE and \
            float(np.max(pose_distance(path[1:], path[:-1], angle_weight))) < ZERO_MOVE:
        return path[:1]
    return path


def hold_if_still(trajectory: CableTrajectory, rate: float) -> CableTrajectory:
    """A trajectory of fewer than two samples (a zero move) as a two-sample hold of one period
    ``1 / rate`` [s] at its first sample; others unchanged."""
    if len(trajectory.times) >= 2:
        return trajectory
    pos = np.repeat(np.asarray(trajectory.positions, dtype=np.float64)[:1], 2, axis=0)
    zero = np.zeros_like(pos)
    poses = np.repeat(np.asarray(trajectory.poses, dtype=np.float64)[:1], 2, axis=0)
    return CableTrajectory(np.array([0.0, 1.0 / float(rate)]), pos, zero, zero.copy(), poses,
                           list(trajectory.joint_names))


def path_clearances(scene: Any, path: NDArray[np.float64], budget: Budget | None = None,
                    chunk: int = 256) -> tuple[dict[str, float], int]:
    """Minimum clearances [m] over every pose of ``path`` (cable–obstacle, platform–obstacle,
    cable–cable), computed ``chunk`` poses at a time; stops early when ``budget`` is spent.
    Returns ``(minima by PlannerStats field, poses evaluated)``; ``({}, 0)`` when the scene
    has no distance queries."""
    if scene is None or not hasattr(scene, "clearances") or path.shape[0] == 0:
        return {}, 0
    names = (("min_cable_obstacle_clearance", "cable_obstacle"),
             ("min_platform_obstacle_clearance", "platform_obstacle"),
             ("min_cable_cable_clearance", "cable_cable"))
    mins = {k: np.inf for k, _ in names}
    done = 0
    while done < path.shape[0]:
        if budget is not None and done and budget.expired():
            break
        part = path[done:done + chunk]
        if hasattr(scene, "min_clearances"):          # exact minima by branch and bound (few GJK calls)
            got = scene.min_clearances(part)
            for key, attr in names:
                mins[key] = min(mins[key], float(got.get(attr, np.inf)))
        else:
            cl = scene.clearances(part)
            for key, attr in names:
                vals = np.asarray(getattr(cl, attr, np.nan), dtype=np.float64)
                if vals.size:
                    mins[key] = min(mins[key], float(np.min(vals)))
        done = min(path.shape[0], done + chunk)
    return {k: v for k, v in mins.items() if np.isfinite(v)}, done
