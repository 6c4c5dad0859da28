"""Results of a simulated run: executed-vs-planned path comparison, status and run records.

Split from :mod:`.experiment` (the engine); these types carry no simulation state.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cdpr_model import RobotModel, as_pose_batch
from cdpr_model.path_means import path_means

from cdpr_model.errors import CdprError

from .faults import Fault


def clearance_metric(scene: Any, poses: ArrayLike) -> NDArray[np.float64]:
    """Smallest clearance [m] of the body pairs and of the platform to floor/frame at
    ``poses (N, 7)`` (``-1`` = overlap); the quantity a collision recovery must not decrease."""
    c = scene.clearances(as_pose_batch(poses))
    vals = [np.asarray(getattr(c, name), dtype=np.float64) for name in
            ("cable_obstacle", "platform_obstacle", "cable_cable", "cable_platform", "platform_frame")
            if getattr(c, name, None) is not None]
    return np.minimum.reduce([np.atleast_1d(v) for v in vals])


# ---------------------------------------------------------------------------------- comparison
@dataclass(frozen=True)
class PathComparison:
    """Executed vs planned path (paper §V-B). Margins are means over the motion, clearances
    minima [m]; NaN when the margin or collision library could not provide them.

    ``*_mean_capacity`` / ``*_mean_dexterity``: **time**-weighted means (trapezoid over the
    instants both paths are sampled at; the plain mean of the samples when no times are given);
    ``*_by_length``: **arc-length**-weighted means along each path (the platform centre's,
    :func:`cdpr_model.path_means.path_means`), what the planner's statistics report."""

    planned_mean_capacity: float
    executed_mean_capacity: float
    planned_mean_dexterity: float
    executed_mean_dexterity: float
    planned_min_cable_obstacle_clearance: float
    executed_min_cable_obstacle_clearance: float
    planned_min_platform_obstacle_clearance: float
    executed_min_platform_obstacle_clearance: float
    num_samples: int
    max_position_deviation: float        # max ‖p_executed − p_planned‖ at the same instants [m]
    notes: tuple[str, ...] = ()
    planned_mean_capacity_by_length: float = math.nan
    executed_mean_capacity_by_length: float = math.nan
    planned_mean_dexterity_by_length: float = math.nan
    executed_mean_dexterity_by_length: float = math.nan

    @property
    def valid(self) -> bool:
        return self.num_samples > 0

    def as_dict(self) -> dict[str, Any]:
        return {k: getattr(self, k) for k in self.__dataclass_fields__} | {"valid": self.valid}


def _subsample(n: int, max_samples: int) -> NDArray[np.intp]:
    if n <= max_samples:
        return np.arange(n)
    return np.unique(np.linspace(0, n - 1, max_samples).round().astype(np.intp))


def _margin_means(robot: RobotModel, poses: NDArray[np.float64], times: NDArray[np.float64] | None,
                  notes: list[str]) -> tuple[float, float, float, float]:
    """(γC, γD) means in time (plain sample means without ``times``), then by arc length."""
    try:
        ms = robot.margins(poses)
    except (ImportError, AttributeError, NotImplementedError) as exc:
        notes.append(f"margins unavailable: {exc}")
        return math.nan, math.nan, math.nan, math.nan
    values = np.column_stack([np.asarray(ms.capacity, dtype=np.float64), np.asarray(ms.dexterity, dtype=np.float64)])
    m = path_means(poses, values, times=times)
    by_t = m.by_time if m.by_time is not None else np.asarray(np.mean(values, axis=0))
    return float(by_t[0]), float(by_t[1]), float(m.by_length[0]), float(m.by_length[1])


def _min_clearances(scene: Any, poses: NDArray[np.float64], notes: list[str]) -> tuple[float, float]:
    if scene is None:
        notes.append("no scene: clearances not computed")
        return math.nan, math.nan
    try:
        c = scene.clearances(poses)
        return float(np.min(c.cable_obstacle)), float(np.min(c.platform_obstacle))
    except (AttributeError, NotImplementedError) as exc:
        notes.append(f"clearances unavailable: {exc}")
        return math.nan, math.nan


def compare_paths(robot: RobotModel, scene: Any, planned_poses: ArrayLike, executed_poses: ArrayLike, *,
                  max_samples: int = 300, times: ArrayLike | None = None) -> PathComparison:
    """Mean γC, γD and minimum cable/obstacle and platform/obstacle clearances along two
    paths sampled at the **same instants** ``times (N,)`` [s] (``(N, 7)`` poses each),
    subsampled to ``max_samples``: means in time (trapezoid over ``times``; without them the
    plain mean of the samples) and by arc length (see :class:`PathComparison`)."""
    planned = as_pose_batch(planned_poses)
    executed = as_pose_batch(executed_poses)
    if planned.shape != executed.shape:
        raise CdprError(f"compare_paths: planned {planned.shape} and executed {executed.shape} must match")
    t = None if times is None else np.asarray(times, dtype=np.float64).reshape(-1)
    if t is not None and t.shape[0] != planned.shape[0]:
        raise CdprError(f"compare_paths: {t.shape[0]} times for {planned.shape[0]} poses")
    idx = _subsample(planned.shape[0], max_samples)
    planned, executed = planned[idx], executed[idx]
    t = None if t is None else t[idx]
    notes: list[str] = []
    pc, pd, pcl, pdl = _margin_means(robot, planned, t, notes)
    ec, ed, ecl, edl = _margin_means(robot, executed, t, notes)
    pco, ppo = _min_clearances(scene, planned, notes)
    eco, epo = _min_clearances(scene, executed, notes)
    dev = float(np.max(np.linalg.norm(planned[:, :3] - executed[:, :3], axis=1)))
    return PathComparison(pc, ec, pd, ed, pco, eco, ppo, epo, int(idx.size), dev, tuple(dict.fromkeys(notes)),
                          pcl, ecl, pdl, edl)


# ---------------------------------------------------------------------------------- results
@dataclass(frozen=True)
class ControllerStatusData:
    """What ``cdpr_interfaces/ControllerStatus`` carries (without the header)."""

    state: int
    state_name: str
    progress: float
    sim_time: float
    tracking_error_rms: float
    tracking_error_max: float
    min_tension: float
    max_tension: float
    active_faults: tuple[str, ...]
    comparison: PathComparison | None


@dataclass
class ExperimentResult:
    """Outcome of one executed trajectory. Logs are sampled at ``config.log_rate``."""

    success: bool
    state_name: str
    faults: list[Fault]
    duration: float                    # planned duration [s]
    sim_time: float                    # simulated time from start to stop [s]
    tracking_error_rms: float          # λ_ref − λ (encoder), RMS over cables and steps [m]
    tracking_error_max: float          # [m]
    length_error_rms: float            # l_ref − l (geometric, at the executed pose) [m]
    length_error_max: float
    min_tension: float                 # [N] over every control step since load(): the run, a fault, the stop
    max_tension: float
    wall_time: float                   # [s]
    steps: int
    log_times: NDArray[np.float64]     # (L,) [s] since the trajectory start
    log_poses: NDArray[np.float64]     # (L, 7)
    log_lengths: NDArray[np.float64]   # (L, m) encoder free lengths λ [m]
    log_speeds: NDArray[np.float64]    # (L, m) [m/s]
    log_tensions: NDArray[np.float64]  # (L, m) [N]
    log_torques: NDArray[np.float64]   # (L, m) [N m]
    comparison: PathComparison | None = None
    feedforward_infeasible_points: int = 0
    extra: dict[str, Any] = field(default_factory=dict)
    cpu_time: float = 0.0              # CPU seconds of this process (time.process_time) in the steps [s]
    step_backend: str = "numpy"        # "numba" (the compiled step, stepjit.py) or "numpy"
    collision_checks: int = 0          # executed-pose collision checks made by the monitor
    collision_cpu_time: float = 0.0    # CPU seconds of those checks [s] (part of cpu_time)

    @property
    def real_time_factor(self) -> float:
        """Simulated seconds per wall-clock second (depends on the machine's load)."""
        return self.sim_time / self.wall_time if self.wall_time > 0 else math.inf

    @property
    def real_time_factor_cpu(self) -> float:
        """Simulated seconds per CPU second of this process (less sensitive to other processes)."""
        return self.sim_time / self.cpu_time if self.cpu_time > 0 else math.inf

    @property
    def fault_codes(self) -> list[str]:
        return [f.code for f in self.faults]
