"""The planner's validity model: frame box + collision validators + wrench feasibility.

OMPL keeps ``StateValidityChecker``, ``MotionValidator`` and the objective apart; so do we
(:mod:`cdpr_planner.interfaces`). :class:`ValidityModel` composes a
:class:`~cdpr_planner.interfaces.StateValidator` and a
:class:`~cdpr_planner.interfaces.MotionValidator` (collisions; defaults
:meth:`cdpr_model.Scene.state_valid` / :meth:`~cdpr_model.Scene.motion_valid_batch`) with the
frame box and a margin function (default :meth:`cdpr_model.RobotModel.margins`), batches the
margin calls and counts the work. The shortcut's search lives in :mod:`cdpr_planner.postprocess`.

A state is valid when the platform centre is inside the frame, it is collision-free and its
normalized capacity margin γC is at least ``capacity_threshold`` (wrench feasibility, γC ≥ 0).
An edge is valid when its end states are, γC stays above the threshold at samples spaced
``edge_resolution`` apart in the pose metric, and the motion validator accepts it.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Protocol

import numpy as np
from numpy.typing import NDArray

from . import kernels
from .interfaces import MotionValidator, StateValidator, as_motion_validator, as_state_validator
from .transition import interpolate_rows, pose_distance

StateFn = Callable[[NDArray[np.float64]], NDArray[np.bool_]]
MotionFn = Callable[[NDArray[np.float64], NDArray[np.float64]], bool]
MotionBatchFn = Callable[[NDArray[np.float64], NDArray[np.float64]], NDArray[np.bool_]]


class MarginLike(Protocol):
    capacity: NDArray[np.float64]
    dexterity: NDArray[np.float64]


MarginFn = Callable[[NDArray[np.float64]], MarginLike]


@dataclass
class Counters:
    """Work done, for :class:`cdpr_planner.result.PlannerStats`."""

    state_checks: int = 0
    motion_checks: int = 0
    margin_evaluations: int = 0


@dataclass
class EdgeEval:
    """Margins along one edge; ``collision_free`` is None until the motion validator ran."""

    length: float                      # pose-metric length [m]
    arc: NDArray[np.float64]           # (K,) sample positions along the edge [m]
    capacity: NDArray[np.float64]      # (K,) γC (normalized) at the samples
    dexterity: NDArray[np.float64]     # (K,) γD
    margins_ok: bool                   # γC >= threshold at every sample
    cost: float = float("nan")
    collision_free: bool | None = None


class ValidityModel:
    """Frame + collision + wrench-feasibility checks with work counters.

    ``frame_min``/``frame_max`` [m] bound the platform centre; ``state_valid`` (a
    :class:`StateValidator`, or ``fn(poses (N,7)) -> (N,) bool``) and ``motion_valid`` (a
    :class:`MotionValidator`, or ``fn(a (7,), b (7,)) -> bool``, batched by
    ``motion_valid_batch`` when given) check collisions only; ``margin_fn(poses) -> obj`` with
    ``.capacity`` (normalized γC) and ``.dexterity`` ``(N,)``.
    """

    def __init__(self, frame_min: NDArray[np.float64], frame_max: NDArray[np.float64],
                 state_valid: StateValidator | StateFn, motion_valid: MotionValidator | MotionFn,
                 margin_fn: MarginFn, *, capacity_threshold: float = 0.0, angle_weight: float = 0.25,
                 edge_resolution: float = 0.01, motion_valid_batch: MotionBatchFn | None = None):
        self.lo = np.asarray(frame_min, dtype=np.float64)
        self.hi = np.asarray(frame_max, dtype=np.float64)
        self.state_validator = as_state_validator(state_valid)
        self.motion_validator = as_motion_validator(motion_valid, motion_valid_batch)
        self._margin_fn = margin_fn
        self.capacity_threshold = float(capacity_threshold)
        self.angle_weight = float(angle_weight)
        self.edge_resolution = float(edge_resolution)
        self.counters = Counters()

    @classmethod
    def from_model(cls, robot: Any, scene: Any, **kwargs: Any) -> "ValidityModel":
        """Defaults: ``scene.state_valid``, ``scene.motion_valid``, ``robot.margins``."""
        return cls(robot.frame_min, robot.frame_max, scene.state_valid, scene.motion_valid,
                   robot.margins, motion_valid_batch=getattr(scene, "motion_valid_batch", None), **kwargs)

    # ------------------------------------------------------------------ primitives
    def inside_frame(self, poses: NDArray[np.float64]) -> NDArray[np.bool_]:
        p = poses[:, :3]
        return np.all((p >= self.lo) & (p <= self.hi), axis=1)

    def collision_free(self, poses: NDArray[np.float64]) -> NDArray[np.bool_]:
        self.counters.state_checks += poses.shape[0]
        return np.asarray(self.state_validator.valid(poses), dtype=bool).reshape(poses.shape[0])

    def margins(self, poses: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(γC normalized, γD) at ``poses (N, 7)``."""
        if poses.shape[0] == 0:
            return np.empty(0), np.empty(0)
        self.counters.margin_evaluations += poses.shape[0]
        ms = self._margin_fn(poses)
        return (np.asarray(ms.capacity, dtype=np.float64).reshape(-1),
                np.asarray(ms.dexterity, dtype=np.float64).reshape(-1))

    def margin_set(self, poses: NDArray[np.float64]) -> Any:
        """The margin function's full result object (a ``MarginSet`` for the real model)."""
        self.counters.margin_evaluations += poses.shape[0]
        return self._margin_fn(poses)

    def motion_valid(self, a: NDArray[np.float64], b: NDArray[np.float64]) -> bool:
        return bool(self.motions_valid(a[None], b[None])[0])

    def motions_valid(self, starts: NDArray[np.float64], ends: NDArray[np.float64]) -> NDArray[np.bool_]:
        """Motion validity of M motions ``starts[k] -> ends[k]`` (one vectorized call if available)."""
        m = starts.shape[0]
        if m == 0:
            return np.zeros(0, dtype=bool)
        self.counters.motion_checks += m
        return np.asarray(self.motion_validator.valid(starts, ends), dtype=bool).reshape(m)

    # ------------------------------------------------------------------ states
    def check_states(self, poses: NDArray[np.float64]
                     ) -> tuple[NDArray[np.bool_], NDArray[np.float64], NDArray[np.float64]]:
        """Validity ``(N,)`` and margins (NaN where not evaluated) of candidate states.

        Cheap tests first: the frame, then collisions, then margins of the survivors.
        """
        n = poses.shape[0]
        cap = np.full(n, np.nan)
        dex = np.full(n, np.nan)
        ok = self.inside_frame(poses)
        idx = np.flatnonzero(ok)
        if idx.size:
            free = self.collision_free(poses[idx])
            ok[idx[~free]] = False
            idx = idx[free]
        if idx.size:
            c, d = self.margins(poses[idx])
            cap[idx], dex[idx] = c, d
            ok[idx[c < self.capacity_threshold]] = False
        return ok, cap, dex

    # ------------------------------------------------------------------ edges
    def star_edges(self, sources: NDArray[np.float64], source_capacity: NDArray[np.float64],
                   source_dexterity: NDArray[np.float64], target: NDArray[np.float64],
                   extra: NDArray[np.float64] | None = None, objective: Any = None,
                   lengths: NDArray[np.float64] | None = None
                   ) -> tuple[float, float, list[EdgeEval], tuple[NDArray[np.float64], NDArray[np.float64]]]:
        """Margins at ``target`` and along every edge ``sources[j] -> target``, in ONE margin call.

        ``sources (J, 7)`` with known margins ``source_capacity/dexterity (J,)``; edges are
        sampled ≤ ``edge_resolution`` apart (pose metric); ``lengths`` (J,), when given, are
        their pose-metric lengths (``pose_distance(sources, target)``, saves recomputing them).
        With an ``objective``, the cost of every edge whose margins are ok is filled in (one
        vectorized :meth:`~cdpr_planner.interfaces.Objective.edge_costs` call).
        Returns ``(γC_target, γD_target, edges, (γC, γD) at extra)``. One call matters: the
        margin model's fixed cost per call is worth tens of poses.
        """
        j_count = sources.shape[0]
        if lengths is None:
            lengths = pose_distance(sources, target, self.angle_weight) if j_count else np.empty(0)
        if kernels.enabled() and j_count:
            got = self._star_edges_jit(sources, source_capacity, source_dexterity, target, extra, objective,
                                       np.ascontiguousarray(lengths, dtype=np.float64))
            if got is not None:
                return got
        nseg = np.maximum(1, np.ceil(lengths / self.edge_resolution - 1e-12)).astype(np.int64)
        inner = nseg - 1
        n_pts = int(inner.sum())
        owner = np.repeat(np.arange(j_count), inner)
        starts = np.cumsum(inner) - inner
        k = np.arange(n_pts) - np.repeat(starts, inner) + 1
        frac = k / np.repeat(nseg, inner)
        pts = interpolate_rows(sources[owner], np.broadcast_to(target, (n_pts, 7)), frac)
        n_extra = 0 if extra is None else extra.shape[0]
        parts = [target[None], pts] + ([extra] if extra is not None else [])
        c_all, d_all = self.margins(np.concatenate(parts))
        ct, dt = float(c_all[0]), float(d_all[0])
        # every edge's samples back to back: [source j, its inner samples, target]
        size = inner + 2
        offsets = np.zeros(j_count + 1, dtype=np.int64)
        np.cumsum(size, out=offsets[1:])
        total = int(offsets[-1])
        local = np.arange(total) - np.repeat(offsets[:-1], size)        # 0 .. inner_j + 1
        src = np.repeat(np.arange(j_count), size)
        # index into [target, inner samples..., sources...]
        pick = np.where(local == 0, 1 + n_pts + src,
                        np.where(local == np.repeat(size - 1, size), 0, 1 + np.repeat(starts, size) + local - 1))
        pool_c = np.concatenate([c_all[:1 + n_pts], source_capacity])
        pool_d = np.concatenate([d_all[:1 + n_pts], source_dexterity])
        cap, dex = pool_c[pick], pool_d[pick]
        arc = local * np.repeat(lengths / nseg, size)
        ok = np.minimum.reduceat(cap, offsets[:-1]) >= self.capacity_threshold if j_count else np.zeros(0, bool)
        costs = np.full(j_count, np.nan)
        if objective is not None and ok.any():
            costs = np.asarray(objective.edge_costs(arc, cap, dex, offsets), dtype=np.float64)
        out = [EdgeEval(length=float(lengths[j]), arc=arc[a:b], capacity=cap[a:b], dexterity=dex[a:b],
                        margins_ok=bool(ok[j]), cost=float(costs[j]) if ok[j] else float("nan"))
               for j, (a, b) in enumerate(zip(offsets[:-1].tolist(), offsets[1:].tolist()))]
        o = 1 + n_pts
        return ct, dt, out, (c_all[o:o + n_extra], d_all[o:o + n_extra])

    def _star_edges_jit(self, sources, source_capacity, source_dexterity, target, extra, objective, lengths):
        """:meth:`star_edges` through :mod:`.kernels` (the same samples, layout and costs)."""
        target = np.ascontiguousarray(target, dtype=np.float64)
        got = kernels.edge_samples(sources, target, lengths, self.edge_resolution)
        if got is None:
            return None                   # a length that is not finite: the numpy path decides
        pts, nseg, inner = got
        n_pts = pts.shape[0]
        n_extra = 0 if extra is None else extra.shape[0]
        parts = [target[None], pts] + ([extra] if extra is not None else [])
        c_all, d_all = self.margins(np.concatenate(parts))
        c_all = np.ascontiguousarray(c_all, dtype=np.float64)
        d_all = np.ascontiguousarray(d_all, dtype=np.float64)
        kind, gamma_max, eta = kernels.objective_kind(objective) if objective is not None else (kernels.KIND_NONE, 0.0, 0.0)
        cap, dex, arc, offsets, ok, costs = kernels.edge_layout(
            c_all, d_all, source_capacity, source_dexterity, inner, nseg, lengths, self.capacity_threshold,
            kind, gamma_max, eta)
        if objective is not None and kind == kernels.KIND_NONE and ok.any():
            costs = np.asarray(objective.edge_costs(arc, cap, dex, offsets), dtype=np.float64)
        bounds = offsets.tolist()
        okl = ok.tolist()
        costl = costs.tolist()
        out = [EdgeEval(length=float(lengths[j]), arc=arc[a:b], capacity=cap[a:b], dexterity=dex[a:b],
                        margins_ok=okl[j], cost=costl[j] if okl[j] else float("nan"))
               for j, (a, b) in enumerate(zip(bounds[:-1], bounds[1:]))]
        o = 1 + n_pts
        return float(c_all[0]), float(d_all[0]), out, (c_all[o:o + n_extra], d_all[o:o + n_extra])

    def edge_collision_free(self, edge: EdgeEval, a: NDArray[np.float64], b: NDArray[np.float64]) -> bool:
        if edge.collision_free is None:
            edge.collision_free = self.motion_valid(a, b)
        return edge.collision_free
