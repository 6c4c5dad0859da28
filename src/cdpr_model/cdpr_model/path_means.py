"""Means of quantities sampled along a path: by arc length and by time (ROS-free).

A path's samples are not evenly spaced (the planner's smoothed path is denser where it turns,
an executed path is sampled evenly in time, so densely where the platform is slow), so a plain
mean of the samples is neither the mean along the path nor over the motion's duration (issue
22: the planner's mean γC on seed 3 of the default scene was 0.523 by sample, 0.416 by arc
length). :func:`path_means` gives both, each by the trapezoid rule over the samples (the exact
mean of the piecewise-linear interpolation of the values):

    mean_s = Σ_k ½ (v_k + v_{k+1}) Δs_k / Σ_k Δs_k,      mean_t = Σ_k ½ (v_k + v_{k+1}) Δt_k / Σ_k Δt_k,

with Δs the arc length of the platform centre ‖Δp‖ by default (the planner's ``path_length``;
``angle_weight`` w > 0 [m/rad] adds w·Δθ, the planner's pose metric, so that a rotation in
place has weight too) and Δt the samples' time steps. A path of zero length (duration) has
the plain mean of its samples as both. Units: those of the values.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import CdprError

Array = NDArray[np.float64]

__all__ = ["PathMeans", "arc_lengths", "path_means", "trapezoid_mean"]

#: by default the arc length of the platform centre (PlannerStats.path_length's), no rotation term
DEFAULT_ANGLE_WEIGHT = 0.0


@dataclass(frozen=True)
class PathMeans:
    """``by_length`` / ``by_time``: the means, arrays of the values' trailing shape (``(k,)`` for
    values ``(N, k)``, 0-d for ``(N,)``: ``float(m.by_length)``); ``by_time`` is None without
    times. ``length`` [m] (the arc length used) and ``duration`` [s]."""

    by_length: Array
    by_time: Array | None
    length: float
    duration: float | None


def arc_lengths(poses: ArrayLike, angle_weight: float = DEFAULT_ANGLE_WEIGHT) -> Array:
    """Cumulative pose-metric arc length ``(N,)`` [m] of poses ``(N, 7)`` (0 at the first)."""
    p = np.asarray(poses, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 7:
        raise CdprError(f"arc_lengths: need poses (N, 7), got {p.shape}")
    if p.shape[0] == 0:
        return np.zeros(0)
    ds = np.linalg.norm(np.diff(p[:, :3], axis=0), axis=1)
    if angle_weight:
        dot = np.abs(np.sum(p[1:, 3:] * p[:-1, 3:], axis=1))
        ds = ds + float(angle_weight) * 2.0 * np.arccos(np.clip(dot, 0.0, 1.0))
    return np.concatenate([[0.0], np.cumsum(ds)])


def _trapezoid_mean(values: Array, steps: Array) -> Array:
    total = float(np.sum(steps))
    if not total > 0:
        return np.asarray(np.mean(values, axis=0), dtype=np.float64)
    return np.asarray(np.sum(0.5 * (values[1:] + values[:-1]) * steps[:, None], axis=0) / total, dtype=np.float64)


def trapezoid_mean(values: ArrayLike, abscissa: ArrayLike) -> float:
    """Mean of ``values (N,)`` over a non-decreasing ``abscissa (N,)`` (arc length or time) by the
    trapezoid rule; the plain mean when the abscissa does not advance (N ≥ 1)."""
    v = np.asarray(values, dtype=np.float64).reshape(-1)
    x = np.asarray(abscissa, dtype=np.float64).reshape(-1)
    if v.shape != x.shape or v.size == 0:
        raise CdprError(f"trapezoid_mean: need values and abscissa of one length >= 1, got {v.shape}, {x.shape}")
    dx = np.diff(x)
    if np.any(dx < 0):
        raise CdprError("trapezoid_mean: the abscissa must not decrease")
    return float(_trapezoid_mean(v[:, None], dx)[0])


def path_means(poses: ArrayLike, values: ArrayLike, *, times: ArrayLike | None = None,
               angle_weight: float = DEFAULT_ANGLE_WEIGHT) -> PathMeans:
    """Arc-length- and time-weighted means of ``values`` (``(N,)`` or ``(N, k)``) sampled at
    ``poses (N, 7)`` (and at ``times (N,)`` [s], increasing), by the trapezoid rule (arc length: of
    the platform centre, plus ``angle_weight`` × the rotation angle).

    NaN values propagate (a mean over a path with a NaN sample is NaN). Raises
    :class:`~cdpr_model.errors.CdprError` on mismatched shapes or no samples."""
    v = np.asarray(values, dtype=np.float64)
    one_d = v.ndim == 1
    v2 = v[:, None] if one_d else v
    p = np.asarray(poses, dtype=np.float64)
    if v2.ndim != 2 or p.ndim != 2 or p.shape[0] != v2.shape[0] or v2.shape[0] == 0:
        raise CdprError(f"path_means: need poses (N, 7) and values (N,) or (N, k), N >= 1; "
                        f"got {p.shape} and {v.shape}")
    s = arc_lengths(p, angle_weight)
    by_s = _trapezoid_mean(v2, np.diff(s))
    by_t = None
    duration = None
    if times is not None:
        t = np.asarray(times, dtype=np.float64).reshape(-1)
        if t.shape[0] != v2.shape[0]:
            raise CdprError(f"path_means: {t.shape[0]} times for {v2.shape[0]} samples")
        dt = np.diff(t)
        if np.any(dt < 0):
            raise CdprError("path_means: times must not decrease")
        by_t = _trapezoid_mean(v2, dt)
        duration = float(t[-1] - t[0])
    if one_d:
        return PathMeans(by_s.reshape(()), None if by_t is None else by_t.reshape(()), float(s[-1]), duration)
    return PathMeans(by_s, by_t, float(s[-1]), duration)
