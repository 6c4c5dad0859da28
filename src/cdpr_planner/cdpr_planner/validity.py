"""State validity, motion validity and margin evaluation as separate, swappable pieces.

OMPL keeps ``StateValidityChecker``, ``MotionValidator`` and the objective apart; so do we. The
defaults come from the real model: :meth:`cdpr_model.Scene.state_valid` /
:meth:`~cdpr_model.Scene.motion_valid` for collisions and :meth:`cdpr_model.RobotModel.margins`
for γC and γD. Tests and other planners inject their own callables.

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

from .transition import edge_fractions, interpolate, interpolate_rows, pose_distance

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

    ``frame_min``/``frame_max`` [m] bound the platform centre; ``state_valid(poses (N,7)) ->
    (N,) bool`` and ``motion_valid(a (7,), b (7,)) -> bool`` check collisions only;
    ``margin_fn(poses) -> obj`` with ``.capacity`` (normalized γC) and ``.dexterity`` ``(N,)``.
    """

    def __init__(self, frame_min: NDArray[np.float64], frame_max: NDArray[np.float64],
                 state_valid: StateFn, motion_valid: MotionFn, margin_fn: MarginFn, *,
                 capacity_threshold: float = 0.0, angle_weight: float = 0.25,
                 edge_resolution: float = 0.01, motion_valid_batch: MotionBatchFn | None = None):
        self.lo = np.asarray(frame_min, dtype=np.float64)
        self.hi = np.asarray(frame_max, dtype=np.float64)
        self._state_valid = state_valid
        self._motion_valid = motion_valid
        self._motion_batch = motion_valid_batch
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
        return np.asarray(self._state_valid(poses), dtype=bool).reshape(poses.shape[0])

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
        self.counters.motion_checks += 1
        return bool(self._motion_valid(a, b))

    def motions_valid(self, starts: NDArray[np.float64], ends: NDArray[np.float64]) -> NDArray[np.bool_]:
        """Motion validity of M motions ``starts[k] -> ends[k]`` (one vectorized call if available)."""
        m = starts.shape[0]
        if m == 0:
            return np.zeros(0, dtype=bool)
        self.counters.motion_checks += m
        if self._motion_batch is not None:
            return np.asarray(self._motion_batch(starts, ends), dtype=bool).reshape(m)
        return np.array([bool(self._motion_valid(a, b)) for a, b in zip(starts, ends)], dtype=bool)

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
    def edge_margins(self, a: NDArray[np.float64], b: NDArray[np.float64],
                     end_margins: tuple[float, float, float, float] | None = None) -> EdgeEval:
        """Margins along a → b. ``end_margins`` = (γC_a, γD_a, γC_b, γD_b) if already known.

        The end points must already be inside the frame; the frame is a box, hence convex, and
        positions are interpolated linearly, so the whole edge is inside too.
        """
        fr, length = edge_fractions(a, b, self.edge_resolution, self.angle_weight)
        if end_margins is None:
            c, d = self.margins(interpolate(a, b, fr))
        else:
            ci, di = self.margins(interpolate(a, b, fr[1:-1]))
            c = np.concatenate([[end_margins[0]], ci, [end_margins[2]]])
            d = np.concatenate([[end_margins[1]], di, [end_margins[3]]])
        ok = bool(np.all(c >= self.capacity_threshold))
        return EdgeEval(length=length, arc=fr * length, capacity=c, dexterity=d, margins_ok=ok)

    def edges_margins(self, edges: list[tuple[NDArray[np.float64], NDArray[np.float64],
                                              tuple[float, float, float, float]]],
                      extra: NDArray[np.float64] | None = None
                      ) -> tuple[list[EdgeEval], tuple[NDArray[np.float64], NDArray[np.float64]]]:
        """Margins along several edges (and at ``extra`` poses) with a single margin call.

        Each edge is ``(a, b, (γC_a, γD_a, γC_b, γD_b))`` with known end margins. Returns the
        edge evaluations and ``(γC, γD)`` at ``extra`` (empty arrays when None). One call
        matters: the model's per-call overhead dominates for the few poses of a short edge.
        """
        parts = []
        meta = []
        for a, b, _ in edges:
            fr, length = edge_fractions(a, b, self.edge_resolution, self.angle_weight)
            parts.append(interpolate(a, b, fr[1:-1]))
            meta.append((fr, length))
        n_extra = 0 if extra is None else extra.shape[0]
        if extra is not None:
            parts.append(extra)
        allp = np.concatenate(parts) if parts else np.empty((0, 7))
        c_all, d_all = self.margins(allp)
        out = []
        o = 0
        for (a, b, em), (fr, length) in zip(edges, meta):
            k = fr.shape[0] - 2
            c = np.concatenate([[em[0]], c_all[o:o + k], [em[2]]])
            d = np.concatenate([[em[1]], d_all[o:o + k], [em[3]]])
            o += k
            out.append(EdgeEval(length=length, arc=fr * length, capacity=c, dexterity=d,
                                margins_ok=bool(np.all(c >= self.capacity_threshold))))
        return out, (c_all[o:o + n_extra], d_all[o:o + n_extra])

    def star_edges(self, sources: NDArray[np.float64], source_capacity: NDArray[np.float64],
                   source_dexterity: NDArray[np.float64], target: NDArray[np.float64],
                   extra: NDArray[np.float64] | None = None
                   ) -> tuple[float, float, list[EdgeEval], tuple[NDArray[np.float64], NDArray[np.float64]]]:
        """Margins at ``target`` and along every edge ``sources[j] -> target``, in ONE margin call.

        ``sources (J, 7)`` with known margins ``source_capacity/dexterity (J,)``; edges are
        sampled ≤ ``edge_resolution`` apart (pose metric), as :meth:`edge_margins` does.
        Returns ``(γC_target, γD_target, edges, (γC, γD) at extra)``. One call matters: the
        margin model's fixed cost per call is worth tens of poses.
        """
        j_count = sources.shape[0]
        lengths = pose_distance(sources, target, self.angle_weight) if j_count else np.empty(0)
        nseg = np.maximum(1, np.ceil(lengths / self.edge_resolution - 1e-12)).astype(np.int64)
        inner = nseg - 1
        owner = np.repeat(np.arange(j_count), inner)
        starts = np.concatenate([[0], np.cumsum(inner)[:-1]]) if j_count else np.empty(0, dtype=np.int64)
        k = np.arange(owner.shape[0]) - np.repeat(starts, inner) + 1
        frac = k / np.repeat(nseg, inner)
        pts = interpolate_rows(sources[owner], np.broadcast_to(target, (owner.shape[0], 7)), frac)
        n_extra = 0 if extra is None else extra.shape[0]
        parts = [target[None], pts] + ([extra] if extra is not None else [])
        c_all, d_all = self.margins(np.concatenate(parts))
        ct, dt = float(c_all[0]), float(d_all[0])
        out = []
        o = 1
        for j in range(j_count):
            m = int(inner[j])
            c = np.concatenate([[source_capacity[j]], c_all[o:o + m], [ct]])
            d = np.concatenate([[source_dexterity[j]], d_all[o:o + m], [dt]])
            o += m
            arc = np.arange(m + 2) * (lengths[j] / nseg[j])
            out.append(EdgeEval(length=float(lengths[j]), arc=arc, capacity=c, dexterity=d,
                                margins_ok=bool(np.all(c >= self.capacity_threshold))))
        return ct, dt, out, (c_all[o:o + n_extra], d_all[o:o + n_extra])

    def edge_collision_free(self, edge: EdgeEval, a: NDArray[np.float64], b: NDArray[np.float64]) -> bool:
        if edge.collision_free is None:
            edge.collision_free = self.motion_valid(a, b)
        return edge.collision_free

    def furthest_valid(self, sources: NDArray[np.float64], target: NDArray[np.float64],
                       coarse_step: float = 0.1) -> int:
        """Index of the first row of ``sources (J, 7)`` whose straight motion to ``target`` is
        fully valid, or -1. Used by the shortcut: sources ordered furthest first.

        Stages, each vectorized over the remaining candidates and cheapest first: γC on a
        coarse scan (one margin call); collision states at the midpoint, then the quarter
        points, ... down to ``coarse_step`` (one state call per level: most blocked long
        motions die at the first levels); the motion validator on the survivors in order, in
        batches of 1, 2, 4, ... (the first survivor usually passes, and long motions are
        expensive to check), stopping at the first batch with a valid motion; γC at
        ``edge_resolution`` on that one. The answer is the same as checking
        every candidate in order; the filters only skip motion checks that must fail.
        """
        j_all = sources.shape[0]
        if j_all == 0:
            return -1
        inside = self.inside_frame(sources) & bool(self.inside_frame(target[None])[0])
        pieces, owners = [], []
        for j in np.flatnonzero(inside):
            fr, _ = edge_fractions(sources[j], target, coarse_step, self.angle_weight)
            if fr.shape[0] > 2:
                pieces.append(interpolate(sources[j], target, fr[1:-1]))
                owners.append(np.full(fr.shape[0] - 2, j))
        ok = inside.copy()
        if pieces:
            c, _ = self.margins(np.concatenate(pieces))
            bad = np.concatenate(owners)[c < self.capacity_threshold]
            ok[bad] = False
        idx = np.flatnonzero(ok)
        if idx.size == 0:
            return -1
        lengths = pose_distance(sources[idx], target, self.angle_weight)
        level = 1
        while idx.size and np.any(lengths / 2 ** level >= coarse_step):
            # fractions (2k+1)/2^level: the points not sampled at the coarser levels
            fr = (2.0 * np.arange(2 ** (level - 1)) + 1.0) / 2 ** level
            rows = np.repeat(np.arange(idx.size), fr.size)
            pts = interpolate_rows(sources[idx[rows]], np.broadcast_to(target, (rows.size, 7)),
                                   np.tile(fr, idx.size))
            free = self.collision_free(pts).reshape(idx.size, fr.size).all(axis=1)
            idx, lengths = idx[free], lengths[free]
            level += 1
        g, group = 0, 1
        while g < idx.size:
            chunk = idx[g:g + group]
            g += group
            group *= 2
            free = self.motions_valid(sources[chunk], np.repeat(target[None], chunk.size, axis=0))
            for j in chunk[free]:
                fr, _ = edge_fractions(sources[j], target, self.edge_resolution, self.angle_weight)
                c, _ = self.margins(interpolate(sources[j], target, fr))
                if np.all(c >= self.capacity_threshold):
                    return int(j)
        return -1

    def segment_valid(self, a: NDArray[np.float64], b: NDArray[np.float64], coarse_step: float = 0.1) -> bool:
        """Full validity of a long straight segment (shortcuts), failing fast.

        Stages: a coarse γC scan, the collision motion check, then γC at ``edge_resolution``.
        """
        fr, length = edge_fractions(a, b, coarse_step, self.angle_weight)
        poses = interpolate(a, b, fr)
        if not np.all(self.inside_frame(poses[[0, -1]])):
            return False
        c, _ = self.margins(poses[1:-1])
        if np.any(c < self.capacity_threshold):
            return False
        if not self.motion_valid(a, b):
            return False
        fr_f, _ = edge_fractions(a, b, self.edge_resolution, self.angle_weight)
        c, _ = self.margins(interpolate(a, b, fr_f))
        return bool(np.all(c >= self.capacity_threshold))
