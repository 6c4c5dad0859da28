"""Post-processing of the raw RRT* path (paper §IV-E): shortcut, spline, dense re-check.

1. Shortcut: from the goal back, connect each kept node to the furthest earlier node reachable
   by a valid straight motion (the paper's "rewinding"); under a margin objective only when the
   straight motion does not cost more than the raw sub-path it replaces (cost-aware).
2. Spline: a chord-length cubic spline through the kept nodes (positions; yaw unwrapped in yaw
   mode, ``scipy`` ``RotationSpline`` in full mode), end points kept.
3. Dense re-check of the output polyline (spline samples ≤ ``output_step`` apart, moved along
   by lerp + slerp): every sample inside the frame and collision-free, γC ≥ threshold at points
   ≤ ``check_step`` apart (pose metric; γC of the timing's band when the validity model has
   one, :meth:`~cdpr_planner.validity.ValidityModel.validity_capacity`, as in every validity
   check here), and the motion validator must accept each piece. A failing knot
   interval first gets the raw nodes the shortcut dropped there back as knots; when there are
   none left (or after ``max_refinements`` rounds) it falls back to the straight segment.
   Straight segments are re-checked at the same density; a failure there is reported.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import CubicSpline
from scipy.spatial.transform import Rotation, RotationSpline

from cdpr_model.rotations import pose_motion, yaw_of, yaw_quaternion

from .interfaces import Objective, StateMargins
from .transition import edge_fractions, pose_distance
from .validity import ValidityModel


class PostprocessError(RuntimeError):
    """The smoothed path could not be made valid (maps to POSTPROCESS_FAILED)."""


@dataclass
class SmoothedPath:
    """Output of :func:`smooth_path`."""

    poses: NDArray[np.float64]          # (K, 7) samples ≤ output_step apart, start and goal exact
    knot_indices: NDArray[np.int64]     # indices into the raw path of the final knots
    linear_segments: int                # knot intervals that fell back to a straight line
    refinements: int                    # knot-insertion rounds used


def furthest_valid(checker: ValidityModel, sources: NDArray[np.float64], target: NDArray[np.float64],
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
    inside = checker.inside_frame(sources) & bool(checker.inside_frame(target[None])[0])
    pieces, owners = [], []
    for j in np.flatnonzero(inside):
        fr, _ = edge_fractions(sources[j], target, coarse_step, checker.angle_weight)
        if fr.shape[0] > 2:
            pieces.append(pose_motion(sources[j], target, fr[1:-1]))
            owners.append(np.full(fr.shape[0] - 2, j))
    ok = inside.copy()
    if pieces:
        c = checker.validity_capacity(np.concatenate(pieces))
        bad = np.concatenate(owners)[c < checker.capacity_threshold]
        ok[bad] = False
    idx = np.flatnonzero(ok)
    if idx.size == 0:
        return -1
    lengths = pose_distance(sources[idx], target, checker.angle_weight)
    level = 1
    while idx.size and np.any(lengths / 2 ** level >= coarse_step):
        # fractions (2k+1)/2^level: the points not sampled at the coarser levels
        fr = (2.0 * np.arange(2 ** (level - 1)) + 1.0) / 2 ** level
        rows = np.repeat(np.arange(idx.size), fr.size)
        pts = pose_motion(sources[idx[rows]], np.broadcast_to(target, (rows.size, 7)),
                               np.tile(fr, idx.size))
        free = checker.collision_free(pts).reshape(idx.size, fr.size).all(axis=1)
        idx, lengths = idx[free], lengths[free]
        level += 1
    g, group = 0, 1
    while g < idx.size:
        chunk = idx[g:g + group]
        g += group
        group *= 2
        free = checker.motions_valid(sources[chunk], np.repeat(target[None], chunk.size, axis=0))
        for j in chunk[free]:
            fr, _ = edge_fractions(sources[j], target, checker.edge_resolution, checker.angle_weight)
            c = checker.validity_capacity(pose_motion(sources[j], target, fr))
            if np.all(c >= checker.capacity_threshold):
                return int(j)
    return -1


def path_edge_costs(path: NDArray[np.float64], checker: ValidityModel, objective: Objective) -> NDArray[np.float64]:
    """Cost of every edge ``path[k] -> path[k+1]`` under ``objective`` (margins at
    ``edge_resolution``, one margin call): ``(N-1,)``."""
    n = path.shape[0]
    parts, meta = [], []
    for a, b in zip(path[:-1], path[1:]):
        fr, length = edge_fractions(a, b, checker.edge_resolution, checker.angle_weight)
        parts.append(pose_motion(a, b, fr))
        meta.append((fr.shape[0], fr * length))
    if n < 2:
        return np.empty(0)
    poses = np.concatenate(parts)
    cap, dex = checker.margins(poses)
    out = np.empty(n - 1)
    o = 0
    for k, (m, arc) in enumerate(meta):
        out[k] = objective.motion_cost(poses[o:o + m], arc, StateMargins(cap[o:o + m], dex[o:o + m]))
        o += m
    return out


def straight_cost(a: NDArray[np.float64], b: NDArray[np.float64], checker: ValidityModel,
                  objective: Objective) -> float:
    """Cost of the straight edge a → b under ``objective`` (margins at ``edge_resolution``)."""
    fr, length = edge_fractions(a, b, checker.edge_resolution, checker.angle_weight)
    poses = pose_motion(a, b, fr)
    cap, dex = checker.margins(poses)
    return float(objective.motion_cost(poses, fr * length, StateMargins(cap, dex)))


def shortcut(path: NDArray[np.float64], checker: ValidityModel, objective: Objective | None = None) -> list[int]:
    """Indices of the kept raw nodes, start and goal included (ascending).

    From the goal back, each kept node i is joined to the furthest earlier node j (lowest index)
    whose straight motion to it is valid (:func:`furthest_valid`). With an ``objective`` that
    is not the metric itself (:attr:`~cdpr_planner.interfaces.Objective.is_metric` False: the
    margin objectives, a user's pose-aware one) the shortcut is *cost-aware*: j → i is taken
    only when its cost under the objective is not above the cost of the raw sub-path j … i it
    replaces; otherwise the next valid candidate closer to i is tried. ``None`` or the
    ``length`` objective keep visibility only (under a metric cost a straight segment is never
    dearer than the sub-path it replaces). Consecutive raw nodes are joined by tree edges that
    are valid already, so they are never re-checked.
    """
    n = path.shape[0]
    costed = objective if objective is not None and not objective.is_metric else None
    cum = None
    if costed is not None and n > 2:
        cum = np.concatenate([[0.0], np.cumsum(path_edge_costs(path, checker, costed))])
    kept = [n - 1]
    i = n - 1
    while i > 0:
        nxt = i - 1
        lo = 0
        while i >= 2 and lo < i - 1:
            j = furthest_valid(checker, path[lo: i - 1], path[i])
            if j < 0:
                break
            j += lo
            if cum is None or costed is None or \
                    straight_cost(path[j], path[i], checker, costed) <= (cum[i] - cum[j]) * (1 + 1e-12):
                nxt = j
                break
            lo = j + 1
        kept.append(nxt)
        i = nxt
    return kept[::-1]


def _chord(poses: NDArray[np.float64], angle_weight: float) -> NDArray[np.float64]:
    d = pose_distance(poses[1:], poses[:-1], angle_weight)
    return np.concatenate([[0.0], np.cumsum(np.maximum(d, 1e-9))])


class _Curve:
    """Pieces over knot intervals: cubic splines over runs of 'spline' intervals, lines elsewhere."""

    def __init__(self, knots: NDArray[np.float64], linear: NDArray[np.bool_], rotation_mode: str,
                 angle_weight: float):
        self.knots = knots
        self.u = _chord(knots, angle_weight)
        self.linear = linear
        self.rotation_mode = rotation_mode
        # (first interval, last interval + 1, fit)
        self.runs: list[tuple[int, int, tuple[CubicSpline, CubicSpline | RotationSpline] | None]] = []
        j = 0
        m = len(knots) - 1
        while j < m:
            if linear[j]:
                j += 1
                continue
            k = j
            while k < m and not linear[k]:
                k += 1
            self.runs.append((j, k, self._fit(j, k)))
            j = k

    def _fit(self, j: int, k: int) -> tuple[CubicSpline, CubicSpline | RotationSpline] | None:
        u = self.u[j:k + 1]
        kn = self.knots[j:k + 1]
        if k - j == 1:
            return None                                  # a 2-knot run is the straight segment
        pos = CubicSpline(u, kn[:, :3], bc_type="not-a-knot")
        if self.rotation_mode == "yaw":
            rot = CubicSpline(u, np.unwrap(yaw_of(kn)), bc_type="not-a-knot")
        else:
            rot = RotationSpline(u, Rotation.from_quat(kn[:, 3:]))
        return pos, rot

    def run_of(self, interval: int) -> tuple[CubicSpline, CubicSpline | RotationSpline] | None:
        for j, k, fit in self.runs:
            if j <= interval < k:
                return fit
        return None

    def evaluate(self, interval: int, fractions: NDArray[np.float64]) -> NDArray[np.float64]:
        """Poses on knot interval ``interval`` at fractions in [0, 1]."""
        a, b = self.knots[interval], self.knots[interval + 1]
        fit = None if self.linear[interval] else self.run_of(interval)
        if fit is None:
            return pose_motion(a, b, fractions)
        pos, rot = fit
        uu = self.u[interval] + fractions * (self.u[interval + 1] - self.u[interval])
        out = np.empty((fractions.shape[0], 7))
        out[:, :3] = pos(uu)
        if self.rotation_mode == "yaw":
            out[:, 3:] = yaw_quaternion(rot(uu))
        else:
            out[:, 3:] = rot(uu).as_quat()
        out[0], out[-1] = a, b                          # keep the knots exact
        return out


def _sample_interval(curve: _Curve, interval: int, step: float, angle_weight: float) -> NDArray[np.float64]:
    """Samples of one interval, consecutive ones ≤ ``step`` apart in the pose metric."""
    span = curve.u[interval + 1] - curve.u[interval]
    n = max(1, int(np.ceil(span / step)))
    for _ in range(6):
        fr = np.linspace(0.0, 1.0, n + 1)
        pts = curve.evaluate(interval, fr)
        gap = float(np.max(pose_distance(pts[1:], pts[:-1], angle_weight)))
        if gap <= step * (1 + 1e-9):
            return pts
        n = int(np.ceil(n * gap / step)) + 1
    return pts


def _intervals_valid(checker: ValidityModel, pieces: list[NDArray[np.float64]], substeps: int) -> NDArray[np.bool_]:
    """Dense check of every interval's polyline at once (one state, one margin, one motion call).

    ``pieces[i]``: the output samples of knot interval i (consecutive ones ≤ ``output_step``
    apart). The output path is the polyline through them, moved along by lerp + slerp — the
    motion model the validator certifies — so: collision states at the samples (a cheap
    filter), γC at the samples and at ``substeps - 1`` points inside every piece (spacing ≤
    ``check_step``), and the motion validator on every piece.
    """
    counts = np.array([p.shape[0] for p in pieces])
    owner = np.repeat(np.arange(len(pieces)), counts)
    pts = np.concatenate(pieces)
    good = np.ones(len(pieces), dtype=bool)
    free = checker.inside_frame(pts)
    free[free] = checker.collision_free(pts[free])
    good[np.unique(owner[~free])] = False
    # pieces of the still-good intervals: rows (k, k+1) within one interval
    first = np.concatenate([[0], np.cumsum(counts)[:-1]])
    last = first + counts - 1
    is_start = np.ones(pts.shape[0], dtype=bool)
    is_start[last] = False
    starts = np.flatnonzero(is_start & good[owner])
    if starts.size == 0:
        return good
    fr = np.arange(1, substeps) / substeps
    rows = np.repeat(starts, fr.size)
    mids = pose_motion(pts[rows], pts[rows + 1], np.tile(fr, starts.size))
    probe = np.concatenate([pts[good[owner]], mids])
    probe_owner = np.concatenate([owner[good[owner]], owner[rows]])
    cap = checker.validity_capacity(probe)
    good[np.unique(probe_owner[cap < checker.capacity_threshold])] = False
    starts = starts[good[owner[starts]]]
    if starts.size:
        ok = checker.motions_valid(pts[starts], pts[starts + 1])
        good[np.unique(owner[starts[~ok]])] = False
    return good


def smooth_path(raw: NDArray[np.float64], checker: ValidityModel, *, rotation_mode: str = "yaw",
                angle_weight: float = 0.25, check_step: float = 0.005, output_step: float = 0.01,
                max_refinements: int = 6, do_shortcut: bool = True, do_spline: bool = True,
                objective: Objective | None = None) -> SmoothedPath:
    """Shortcut + spline + dense re-check of ``raw (N, 7)`` (N ≥ 2) → :class:`SmoothedPath`.

    ``objective``: the planning objective, for the cost-aware shortcut (:func:`shortcut`).

    Raises :class:`PostprocessError` when even the straight fallback fails the dense check.
    """
    if raw.shape[0] < 2:
        raise PostprocessError("a raw path needs at least two poses")
    kept = shortcut(raw, checker, objective) if do_shortcut else list(range(raw.shape[0]))
    substeps = max(1, int(np.ceil(output_step / check_step - 1e-9)))
    linear_of: dict[tuple[int, int], bool] = {}          # knot pair -> forced straight
    refinements = 0
    while True:
        knots = raw[kept]
        linear = np.array([(not do_spline) or linear_of.get((kept[i], kept[i + 1]), False)
                           for i in range(len(kept) - 1)])
        curve = _Curve(knots, linear, rotation_mode, angle_weight)
        pieces = [_sample_interval(curve, i, output_step, angle_weight) for i in range(len(kept) - 1)]
        failed = list(np.flatnonzero(~_intervals_valid(checker, pieces, substeps)))
        if not failed:
            break
        new_kept = set(kept)
        for i in failed:
            a, b = kept[i], kept[i + 1]
            if linear[i]:
                if b - a > 1:
                    new_kept.update(range(a + 1, b))     # the dropped tree nodes, as straight pieces
                    for x in range(a, b):
                        linear_of[(x, x + 1)] = True
                else:
                    raise PostprocessError(
                        f"the straight segment between raw nodes {a} and {b} fails the dense re-check "
                        f"(collision, or γC at {output_step / substeps:.3g} m steps)")
            elif b - a > 1 and refinements < max_refinements:
                new_kept.update(range(a + 1, b))
            else:
                linear_of[(a, b)] = True
        kept = sorted(new_kept)
        refinements += 1
        if refinements > max_refinements + len(raw) + 2:
            raise PostprocessError("post-processing did not converge")
    # output: exactly the checked polyline (each knot once)
    out_rows = [p[:-1] for p in pieces]
    out_rows.append(pieces[-1][-1:])
    poses = np.concatenate(out_rows)
    poses[0], poses[-1] = raw[0], raw[-1]
    return SmoothedPath(poses=poses, knot_indices=np.asarray(kept, dtype=np.int64),
                        linear_segments=int(np.sum(linear)), refinements=refinements)


def polyline_problem(checker: ValidityModel, poses: NDArray[np.float64], check_step: float) -> str:
    """Why the polyline ``poses (K, 7)`` (moved along by lerp + slerp) is not a valid path, or "".

    The dense re-check of :func:`smooth_path` for a path that did not come from it (a replaced
    stage's): every pose inside the frame and collision-free, γC ≥ the threshold at every pose
    and at points ≤ ``check_step`` apart (pose metric) inside every piece (one margin call),
    and the motion validator on every piece (one batch)."""
    if poses.shape[0] < 2:
        return f"a path needs at least two poses, got {poses.shape[0]}"
    inside = checker.inside_frame(poses)
    if not inside.all():
        k = int(np.flatnonzero(~inside)[0])
        return f"pose {k} {poses[k, :3].round(4).tolist()} is outside the frame"
    free = checker.collision_free(poses)
    if not free.all():
        k = int(np.flatnonzero(~free)[0])
        return f"pose {k} {poses[k, :3].round(4).tolist()} is in collision"
    lengths = pose_distance(poses[1:], poses[:-1], checker.angle_weight)
    sub = np.maximum(1, np.ceil(lengths / check_step - 1e-9)).astype(np.int64)
    piece = np.repeat(np.arange(sub.size), sub - 1)
    frac = (np.arange(piece.size) - np.repeat(np.cumsum(sub - 1) - (sub - 1), sub - 1) + 1) / np.repeat(sub, sub - 1)
    mids = pose_motion(poses[piece], poses[piece + 1], frac)
    cap = checker.validity_capacity(np.concatenate([poses, mids]))
    low = cap < checker.capacity_threshold
    if low.any():
        k = int(np.flatnonzero(low)[0])
        where = f"pose {k}" if k < poses.shape[0] else f"inside piece {int(piece[k - poses.shape[0]])}"
        name = f"γC of the band (tension_margin {checker.tension_margin:g} N)" if checker.banded else "γC"
        return f"{name} = {cap[k]:.4g} < {checker.capacity_threshold:g} at {where}"
    ok = checker.motions_valid(poses[:-1], poses[1:])
    if not ok.all():
        return f"the motion of piece {int(np.flatnonzero(~ok)[0])} is in collision"
    return ""
