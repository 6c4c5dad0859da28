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

The timing's band (issue 22): with ``tension_margin`` δ > 0 [N] the validity margin is γC_δ,
the capacity margin of the narrowed tension band [t_min + δ, t_max − δ] (``MarginSet.
band_capacity_raw`` = min_k (s_k − δ Σ_j |y_j| / ‖n_k‖), from the same facets and the same
margin call), normalized like γC: a state is valid when γC_δ ≥ ``capacity_threshold``, so the
TOPP-RA timing, which must hold the platform at rest inside that band at every grid point, can
time every path the search, the post-processing and the re-check accept. γC_δ ≤ γC, so the
full-band test is implied. The *costs* (the stability objective) keep the full-band γC.
:func:`search_band` says when the planner uses it (the TOPP-RA timing with a margin; the
paper's pipeline, ``timing_method: kinematic``, keeps γC ≥ threshold and grows the same tree).
The gate of every check is :meth:`ValidityModel.validity_capacity` (or the third value of
:meth:`ValidityModel.margins_gate`); with δ = 0 it is γC itself.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np
from numpy.typing import NDArray

from cdpr_model.robot import RobotModel
from cdpr_model.scene import Scene

from .backend import Backend, StarLayout, current, layout_rows
from .interfaces import (MarginLike, MotionValidator, Objective, StateMargins, StateValidator,
                         as_motion_validator, as_state_validator)
from .transition import pose_distance

StateFn = Callable[[NDArray[np.float64]], NDArray[np.bool_]]
MotionFn = Callable[[NDArray[np.float64], NDArray[np.float64]], bool]
MotionBatchFn = Callable[[NDArray[np.float64], NDArray[np.float64]], NDArray[np.bool_]]


MarginFn = Callable[..., MarginLike]


def search_band(config: Any, robot: Any) -> float:
    """δ [N] of the validity band for a :class:`~cdpr_planner.config.PlannerConfig` and a robot:
    the timing's tension margin (``config.tension_margins(robot)[0]``) when the timing is
    TOPP-RA (it holds the platform inside [t_min + δ, t_max − δ]), else 0 (the kinematic timing
    of the paper's pipeline ignores the tensions: γC ≥ threshold, the full band)."""
    if config.timing.method != "toppra":
        return 0.0
    return max(0.0, float(config.tension_margins(robot)[0]))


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
    margins_ok: bool                   # the validity margin (γC, or γC_δ in the band) >= threshold at every sample
    cost: float = float("nan")
    collision_free: bool | None = None
    poses: NDArray[np.float64] | None = None   # (K, 7) the samples, when asked for
    band_ok: bool = True               # γC_δ >= threshold at the inner samples and the target (True without a band)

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

    ``tension_margin`` δ [N] > 0: the validity margin is γC_δ (module doc); ``margin_fn`` is then
    called as ``margin_fn(poses, tension_margin=δ)`` and must give ``band_capacity_raw`` (a
    ``MarginSet``), normalized by ``capacity_normalization`` (the robot's 2 r t_max:
    ``robot.wrench_model.capacity_normalization``).
    """

    def __init__(self, frame_min: NDArray[np.float64], frame_max: NDArray[np.float64],
                 state_valid: StateValidator | StateFn, motion_valid: MotionValidator | MotionFn,
                 margin_fn: MarginFn, *, capacity_threshold: float = 0.0, angle_weight: float = 0.25,
                 edge_resolution: float = 0.01, motion_valid_batch: MotionBatchFn | None = None,
                 backend: Backend | None = None, tension_margin: float = 0.0,
                 capacity_normalization: float = 1.0):
        self.lo = np.asarray(frame_min, dtype=np.float64)
        self.hi = np.asarray(frame_max, dtype=np.float64)
        self.state_validator = as_state_validator(state_valid)
        self.motion_validator = as_motion_validator(motion_valid, motion_valid_batch)
        self._margin_fn = margin_fn
        self.capacity_threshold = float(capacity_threshold)
        self.angle_weight = float(angle_weight)
        self.edge_resolution = float(edge_resolution)
        #: δ [N] of the validity band (0: the full band, γC itself is the validity margin)
        self.tension_margin = float(tension_margin)
        if not (self.tension_margin >= 0.0 and math.isfinite(self.tension_margin)):
            raise ValueError(f"tension_margin must be a finite number >= 0 [N], got {tension_margin!r}")
        self.capacity_normalization = float(capacity_normalization)
        if self.tension_margin and not self.capacity_normalization > 0.0:
            raise ValueError(f"capacity_normalization must be > 0, got {capacity_normalization!r}")
        self.counters = Counters()
        #: the numba/numpy implementation of :meth:`star_edges` (taken once, :mod:`cdpr_planner.backend`)
        self.backend: Backend = backend if backend is not None else current()

    @classmethod
    def from_model(cls, robot: RobotModel, scene: Scene, **kwargs: Any) -> "ValidityModel":
        """Defaults: ``scene.state_valid``, ``scene.motion_valid``, ``robot.margins`` (with
        ``tension_margin``: normalized by the robot's ``capacity_normalization``)."""
        if kwargs.get("tension_margin"):
            kwargs.setdefault("capacity_normalization", robot.wrench_model.capacity_normalization)
        return cls(robot.frame_min, robot.frame_max, scene.state_valid, scene.motion_valid,
                   robot.margins, motion_valid_batch=getattr(scene, "motion_valid_batch", None), **kwargs)

    @property
    def banded(self) -> bool:
        """Whether the validity margin is γC_δ of a narrowed band (δ = ``tension_margin`` > 0)."""
        return self.tension_margin > 0.0

    # ------------------------------------------------------------------ primitives
    def inside_frame(self, poses: NDArray[np.float64]) -> NDArray[np.bool_]:
        p = poses[:, :3]
        out: NDArray[np.bool_] = np.all((p >= self.lo) & (p <= self.hi), axis=1)
        return out

    def collision_free(self, poses: NDArray[np.float64]) -> NDArray[np.bool_]:
        self.counters.state_checks += poses.shape[0]
        out: NDArray[np.bool_] = np.asarray(self.state_validator.valid(poses), dtype=bool).reshape(poses.shape[0])
        return out

    def _call(self, poses: NDArray[np.float64]) -> MarginLike:
        if self.tension_margin:
            return self._margin_fn(poses, tension_margin=self.tension_margin)
        return self._margin_fn(poses)

    def margins(self, poses: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(γC normalized, γD) at ``poses (N, 7)`` (the full band: what the objectives take)."""
        if poses.shape[0] == 0:
            return np.empty(0), np.empty(0)
        self.counters.margin_evaluations += poses.shape[0]
        ms = self._call(poses)
        return (np.asarray(ms.capacity, dtype=np.float64).reshape(-1),
                np.asarray(ms.dexterity, dtype=np.float64).reshape(-1))

    def margins_gate(self, poses: NDArray[np.float64]
                     ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """(γC normalized, γD, the validity margin) at ``poses (N, 7)`` from ONE margin call; the
        validity margin is γC_δ normalized in the band (:attr:`banded`), else γC (the same array)."""
        if poses.shape[0] == 0:
            return np.empty(0), np.empty(0), np.empty(0)
        self.counters.margin_evaluations += poses.shape[0]
        ms = self._call(poses)
        cap = np.asarray(ms.capacity, dtype=np.float64).reshape(-1)
        dex = np.asarray(ms.dexterity, dtype=np.float64).reshape(-1)
        return cap, dex, self._gate(ms, cap)

    def _gate(self, ms: MarginLike, cap: NDArray[np.float64]) -> NDArray[np.float64]:
        if not self.tension_margin:
            return cap
        band = getattr(ms, "band_capacity_raw", None)
        if band is None:
            raise TypeError("a ValidityModel with tension_margin > 0 needs a margin function that gives "
                            "band_capacity_raw (a cdpr_model MarginSet: robot.margins)")
        out: NDArray[np.float64] = np.asarray(band, dtype=np.float64).reshape(-1) / self.capacity_normalization
        return out

    def validity_capacity(self, poses: NDArray[np.float64]) -> NDArray[np.float64]:
        """The validity margin at ``poses (N, 7)`` (γC_δ in the band, else γC), compared with
        ``capacity_threshold`` by every check."""
        return self.margins_gate(poses)[2]

    def margin_set(self, poses: NDArray[np.float64]) -> MarginLike:
        """The margin function's full result object (a ``MarginSet`` for the real model; in the
        band with ``band_capacity_raw``)."""
        self.counters.margin_evaluations += poses.shape[0]
        return self._call(poses)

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
            c, d, g = self.margins_gate(poses[idx])
            cap[idx], dex[idx] = c, d
            ok[idx[g < self.capacity_threshold]] = False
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
        gates: list[NDArray[np.float64]] = []

        def gated(p: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
            c, d, g = self.margins_gate(p)
            gates.append(g)                   # the validity margins of the star's one call
            return c, d
        margins = gated if self.tension_margin else self.margins
        lay = self.backend.star(sources, source_capacity, source_dexterity, target, lengths, self.edge_resolution,
                                margins, extra, self.capacity_threshold, cost)
        band_ok = self._band_ok(gates, lay, j_count) if gates else None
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
        okl = lay.ok.tolist() if band_ok is None else (lay.ok & band_ok).tolist()
        bandl = band_ok.tolist() if band_ok is not None else [True] * j_count
        costl = costs.tolist() if costs is not None else [float("nan")] * j_count
        out = [EdgeEval(length=float(lengths[j]), arc=lay.arc[a:b], capacity=lay.capacity[a:b],
                        dexterity=lay.dexterity[a:b], margins_ok=okl[j],
                        cost=costl[j] if okl[j] else float("nan"),
                        poses=flat_poses[a:b] if flat_poses is not None else None, band_ok=bandl[j])
               for j, (a, b) in enumerate(zip(bounds[:-1], bounds[1:]))]
        return lay.target_margins[0], lay.target_margins[1], out, lay.extra_margins

    def _band_ok(self, gates: list[NDArray[np.float64]], lay: StarLayout, j_count: int) -> NDArray[np.bool_]:
        """Per edge of the star: γC_δ ≥ threshold at the target and the edge's inner samples (the
        first ``1 + Σ inner`` values of the star's one margin call, in :meth:`Backend.star`'s
        order). The sources are states already valid (tree nodes, a checked start)."""
        g = gates[0]
        thr = self.capacity_threshold
        if not g[0] >= thr:                                   # the target: every edge fails
            return np.zeros(j_count, dtype=np.bool_)
        inner = lay.inner
        n_pts = int(inner.sum())
        bad = ~(g[1:1 + n_pts] >= thr)                        # NaN fails, as γC < thr does
        if not bad.any():
            return np.ones(j_count, dtype=np.bool_)
        owner = np.repeat(np.arange(j_count), inner)
        out = np.ones(j_count, dtype=np.bool_)
        out[owner[bad]] = False
        return out

    def edge_collision_free(self, edge: EdgeEval, a: NDArray[np.float64], b: NDArray[np.float64]) -> bool:
        if edge.collision_free is None:
            edge.collision_free = self.motion_valid(a, b)
        return edge.collision_free
