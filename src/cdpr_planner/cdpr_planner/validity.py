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
from typing import Any, Callable

import numpy as np
from numpy.typing import NDArray

from cdpr_model.robot import RobotModel
from cdpr_model.scene import Scene

from .backend import Backend, current, layout_rows
from .interfaces import (MarginLike, MotionValidator, Objective, StateMargins, StateValidator,
                         as_motion_validator, as_state_validator)
from .transition import pose_distance

StateFn = Callable[[NDArray[np.float64]], NDArray[np.bool_]]
MotionFn = Callable[[NDArray[np.float64], NDArray[np.float64]], bool]
MotionBatchFn = Callable[[NDArray[np.float64], NDArray[np.float64]], NDArray[np.bool_]]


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
    poses: NDArray[np.float64] | None = None   # (K, 7) the samples, when asked for

    def margins(self) -> StateMargins:
        """γC and γD at the samples, as an objective takes them."""
        return StateMargins(self.capacity, self.dexterity)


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
                 edge_resolution: float = 0.01, motion_valid_batch: MotionBatchFn | None = None,
                 backend: Backend | None = None):
        self.lo = np.asarray(frame_min, dtype=np.float64)
        self.hi = np.asarray(frame_max, dtype=np.float64)
        self.state_validator = as_state_validator(state_valid)
        self.motion_validator = as_motion_validator(motion_valid, motion_valid_batch)
        self._margin_fn = margin_fn
        self.capacity_threshold = float(capacity_threshold)
        self.angle_weight = float(angle_weight)
        self.edge_resolution = float(edge_resolution)
        self.counters = Counters()
        #: the numba/numpy implementation of :meth:`star_edges` (taken once, :mod:`cdpr_planner.backend`)
        self.backend: Backend = backend if backend is not None else current()

    @classmethod
    def from_model(cls, robot: RobotModel, scene: Scene, **kwargs: Any) -> "ValidityModel":
        """Defaults: ``scene.state_valid``, ``scene.motion_valid``, ``robot.margins``."""
        return cls(robot.frame_min, robot.frame_max, scene.state_valid, scene.motion_valid,
                   robot.margins, motion_valid_batch=getattr(scene, "motion_valid_batch", None), **kwargs)

    # ------------------------------------------------------------------ primitives
    def inside_frame(self, poses: NDArray[np.float64]) -> NDArray[np.bool_]:
        p = poses[:, :3]
        out: NDArray[np.bool_] = np.all((p >= self.lo) & (p <= self.hi), axis=1)
        return out

    def collision_free(self, poses: NDArray[np.float64]) -> NDArray[np.bool_]:
        self.counters.state_checks += poses.shape[0]
        out: NDArray[np.bool_] = np.asarray(self.state_validator.valid(poses), dtype=bool).reshape(poses.shape[0])
        return out

    def margins(self, poses: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(γC normalized, γD) at ``poses (N, 7)``."""
        if poses.shape[0] == 0:
            return np.empty(0), np.empty(0)
        self.counters.margin_evaluations += poses.shape[0]
        ms = self._margin_fn(poses)
        return (np.asarray(ms.capacity, dtype=np.float64).reshape(-1),
                np.asarray(ms.dexterity, dtype=np.float64).reshape(-1))

    def margin_set(self, poses: NDArray[np.float64]) -> MarginLike:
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
        out: NDArray[np.bool_] = np.asarray(self.motion_validator.valid(starts, ends), dtype=bool).reshape(m)
        return out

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
                   extra: NDArray[np.float64] | None = None, objective: Objective | None = None,
                   lengths: NDArray[np.float64] | None = None, poses: bool = False
                   ) -> tuple[float, float, list[EdgeEval], tuple[NDArray[np.float64], NDArray[np.float64]]]:
        """Margins at ``target`` and along every edge ``sources[j] -> target``, in ONE margin call.

        ``sources (J, 7)`` with known margins ``source_capacity/dexterity (J,)``; edges are
        sampled ≤ ``edge_resolution`` apart (pose metric, the one motion model); ``lengths``
        (J,), when given, are their pose-metric lengths (``pose_distance(sources, target)``,
        saves recomputing them). With an ``objective``, the cost of every edge whose margins are
        ok is filled in: by the backend when the objective has a compiled form, else by one
        :meth:`~cdpr_planner.interfaces.Objective.motion_costs` call (which sees the poses).
        ``poses``: also give each :class:`EdgeEval` its sample poses.
        Returns ``(γC_target, γD_target, edges, (γC, γD) at extra)``. One call matters: the
        margin model's fixed cost per call is worth tens of poses.
        """
        j_count = sources.shape[0]
        if lengths is None:
            lengths = pose_distance(sources, target, self.angle_weight) if j_count else np.empty(0)
        cost = objective.compiled() if objective is not None else None
        lay = self.backend.star(sources, source_capacity, source_dexterity, target, lengths, self.edge_resolution,
                                self.margins, extra, self.capacity_threshold, cost)
        costs = lay.costs
        flat_poses = None
        if poses or (objective is not None and costs is None and lay.ok.any()):
            pick, _ = layout_rows(lay.inner)
            flat_poses = np.concatenate([target[None], lay.samples, sources])[pick]
        if objective is not None and costs is None and lay.ok.any():
            assert flat_poses is not None
            costs = np.asarray(objective.motion_costs(flat_poses, lay.arc, StateMargins(lay.capacity, lay.dexterity),
                                                      lay.offsets), dtype=np.float64)
        bounds = lay.offsets.tolist()
        okl = lay.ok.tolist()
        costl = costs.tolist() if costs is not None else [float("nan")] * j_count
        out = [EdgeEval(length=float(lengths[j]), arc=lay.arc[a:b], capacity=lay.capacity[a:b],
                        dexterity=lay.dexterity[a:b], margins_ok=okl[j],
                        cost=costl[j] if okl[j] else float("nan"),
                        poses=flat_poses[a:b] if flat_poses is not None else None)
               for j, (a, b) in enumerate(zip(bounds[:-1], bounds[1:]))]
        return lay.target_margins[0], lay.target_margins[1], out, lay.extra_margins

    def edge_collision_free(self, edge: EdgeEval, a: NDArray[np.float64], b: NDArray[np.float64]) -> bool:
        if edge.collision_free is None:
            edge.collision_free = self.motion_valid(a, b)
        return edge.collision_free
