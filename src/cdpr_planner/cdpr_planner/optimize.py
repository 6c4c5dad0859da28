"""Local path optimizer: raise the margins along the smoothed path (issue 11, part 2).

The shortcut and the spline keep the path short; under a margin objective that throws away what
the search was asked for. This step moves the spline's interior waypoints to raise the margins
the objective rewards along the path, trading a bounded amount of length:

    maximize   (1/T) Σ_t mean_s(term_t) / mean_s⁰(term_t)  −  w · (L / L₀ − 1)
    subject to L ≤ (1 + κ) · L₀,   γC(s) ≥ threshold + γC_margin at every probe,
               proxy clearance ≥ ``clearance_target`` at every probe, waypoints in the frame,

with L₀ the length of the unoptimized smoothed path, κ = ``optimize_length_slack``,
w = ``optimize_length_weight`` (the margin/length weight) and the terms
:meth:`Objective.index_terms` — γC for ``capacity``, γD for ``dexterity``, and γC and γD
separately for ``combined`` — each relative to its mean on the unoptimized path (mean⁰), so
γC (≈ half of γD here) is not swamped by γD. Probes whose γC or proxy clearance is already
below its bound on the input keep their input value as the bound.

Variables: the positions of the interior waypoints — the input spline's own knots, plus
mid-points of the longest intervals up to ``n_waypoints`` (at most 2·``n_waypoints``; the
orientations stay those of the path there) — so a zero step is the already-checked path. The
curve is the chord-length cubic spline through start, waypoints and goal, as post-processing
builds it. Solver: scipy's SLSQP; the gradients of the objective and of every constraint come
from forward differences computed in ONE margin call per iteration (probes ≈ ``probe_step``
apart): by default through the chain rule — the margins and the clearance proxy differenced
along x, y, z and yaw at the curve's probes, combined with the probes' moves under each of the
3·M waypoint perturbations (``gradient="chain"``, 5 poses a probe) — or from the margins of
the 3·M perturbed curves themselves (``gradient="difference"``, the oracle; 3·M + 1 poses a probe).

Clearance is not differentiated exactly: :class:`ClearanceProxy` (closed-form distances to the
obstacles' boxes) stands in during the optimization, ``Scene.state_valid`` is called on the
result's probes, and the step is shortened towards the input until they pass
(:func:`optimize_path` returns these candidates best first). The caller then runs the exact
dense re-check (:func:`cdpr_planner.postprocess.smooth_path`) on a candidate and falls back to
the unoptimized path when none passes.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Callable, Iterator

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import CubicSpline
from scipy.optimize import minimize
from scipy.spatial.transform import Rotation, RotationSpline

from cdpr_model.path_means import path_means
from cdpr_model.rotations import rotation_matrices, yaw_of, yaw_quaternion

from .backend import current as current_backend
from .interfaces import Objective
from .kernels import proxy_kernel
from .validity import ValidityModel

__all__ = ["ClearanceProxy", "OptimizeResult", "optimize_path", "path_measures"]


@dataclass
class OptimizeResult:
    """Outcome of :func:`optimize_path`. ``candidates``: waypoint sets ``(M+2, 7)`` (start and
    goal included), best first; empty when nothing better than the input was found."""

    candidates: list[NDArray[np.float64]] = field(default_factory=list)
    iterations: int = 0
    mean_index_before: float = float("nan")
    mean_index_after: float = float("nan")
    length_before: float = float("nan")
    length_after: float = float("nan")
    time: float = 0.0
    message: str = ""
    rejected: list[str] = field(default_factory=list)    # why steps were not candidates
    #: what ended the iterations: "solver" (SLSQP returned), "evaluations" (the evaluation budget),
    #: "deadline" (the post-processing budget's share: ``deadline``/``should_stop``), "" (no run)
    stopped_by: str = ""
    evaluations: int = 0                                  # curves evaluated (margin probes of each)
    _more: Iterator[NDArray[np.float64]] | None = field(default=None, repr=False, compare=False)

    def iter_candidates(self) -> Iterator[NDArray[np.float64]]:
        """The candidates best first: those already in :attr:`candidates`, then (``lazy`` runs of
        :func:`optimize_path`) the further backtracking steps, evaluated only when asked for."""
        i = 0
        while True:
            if i < len(self.candidates):
                yield self.candidates[i]
                i += 1
            elif self._more is None or next(self._more, None) is None:
                self._more = None
                return


#: A candidate longer than the input must raise the objective's mean index by this (relative).
MIN_GAIN = 0.01
#: Probe spacing [m] of the curve on which that gain is measured.
DENSE_STEP = 0.01
#: Most interior waypoints ``n_waypoints`` may ask for (beyond it :func:`optimize_path` raises a
#: ``ValueError``: the variables are 3 per waypoint, SLSQP's work grows with their cube).
MAX_WAYPOINTS = 200
#: Most probes on the optimizer's curve (a smaller ``probe_step`` is widened to this count) …
MAX_PROBES = 400
#: … and on the dense curve of the gain test (:data:`DENSE_STEP` widened likewise).
MAX_DENSE_PROBES = 2000
#: Consecutive probes whose constraints (γC, proxy clearance) SLSQP sees as one, their minimum:
#: fewer rows for its QP (its cost grows with them); every probe is still checked on the result.
CONSTRAINT_GROUP = 2
#: How :func:`optimize_path` differences the margins for its gradients (its ``gradient``).
GRADIENTS = ("chain", "difference")
#: Most poses in one margin call of a gradient (more are split, the deadline checked between).
CHUNK_POSES = 8192


class _Budget(Exception):
    """The optimizer's evaluation budget is used up."""


class _Deadline(Exception):
    """The optimizer's deadline passed (or a stop was requested)."""


def _arc(positions: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(positions, axis=0), axis=1))])


def path_measures(poses: NDArray[np.float64], index: NDArray[np.float64]) -> tuple[float, float]:
    """(length [m], arc-length mean of ``index``) of a polyline of poses: the platform centre's
    path, trapezoid rule (:func:`cdpr_model.path_means.path_means` with ``angle_weight`` 0)."""
    m = path_means(poses, index, angle_weight=0.0)
    return m.length, float(m.by_length)


class ClearanceProxy:
    """A cheap, differentiable stand-in for the scene's clearance, for the optimizer only.

    For each pose, the smallest of (all in metres):

    * platform–obstacle: the signed distance from the platform centre to the obstacle's box
      inflated by the platform's extent along the obstacle's axes (|R_oᵀ R_p| h_p) — the
      Minkowski sum of the two boxes, exact for parallel boxes and conservative otherwise;
    * cable–obstacle: for every cable A_i → B_i and obstacle, the signed distance to the box of
      the cable point closest to the box centre;
    * platform–floor: the lowest platform corner's height above the floor.

    Obstacles are taken as their bounding boxes (``Obstacle.pose`` / ``half_extents``: exact for
    boxes, conservative for spheres and cylinders). Cable–cable contact is ignored, so the proxy
    is never the last word: the exact dense re-check is. Built from public attributes only
    (``scene.obstacles``, ``scene.floor_z``, ``robot.exit_points``, ``robot.anchor_positions``,
    ``robot.platform_size``).
    """

    def __init__(self, robot: Any, scene: Any, obstacles: list[Any] | None = None):
        self.robot, self.scene = robot, scene
        obs = list(getattr(scene, "obstacles", [])) if obstacles is None else list(obstacles)
        self.obstacles = obs
        self.n_obs = len(obs)
        self.centre = np.array([o.pose[:3] for o in obs]).reshape(-1, 3)               # (O, 3)
        self.rot = np.array([o.rotation for o in obs]).reshape(-1, 3, 3)               # obstacle -> base
        self.half = np.array([o.half_extents for o in obs]).reshape(-1, 3)             # (O, 3)
        self.floor_z = float(getattr(scene, "floor_z", -np.inf))
        self.exit = np.asarray(robot.exit_points, dtype=np.float64)                    # (m, 3)
        self.h_p = 0.5 * np.asarray(robot.platform_size, dtype=np.float64)
        self.corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * self.h_p

    @classmethod
    def available(cls, robot: Any, scene: Any) -> bool:
        return (scene is not None and hasattr(scene, "obstacles") and hasattr(robot, "exit_points")
                and hasattr(robot, "anchor_positions") and hasattr(robot, "platform_size"))

    def near(self, poses: NDArray[np.float64], radius: float) -> "ClearanceProxy":
        """The same proxy restricted to the obstacles within ``radius`` [m] of the robot at
        ``poses`` (what a local optimization can reach); the floor always stays."""
        if self.n_obs == 0:
            return self
        d = self.per_obstacle(poses).min(axis=0)
        return ClearanceProxy(self.robot, self.scene, [o for o, dk in zip(self.obstacles, d) if dk < radius])

    @staticmethod
    def _box_sd(local: NDArray[np.float64], half: NDArray[np.float64]) -> NDArray[np.float64]:
        q = np.abs(local) - half
        qx, qy, qz = q[..., 0], q[..., 1], q[..., 2]
        outside = np.sqrt(np.maximum(qx, 0.0) ** 2 + np.maximum(qy, 0.0) ** 2 + np.maximum(qz, 0.0) ** 2)
        out: NDArray[np.float64] = outside + np.minimum(np.maximum(np.maximum(qx, qy), qz), 0.0)
        return out

    def per_obstacle(self, poses: NDArray[np.float64]) -> NDArray[np.float64]:
        """Smallest signed distance of platform and cables to each obstacle: ``(N, O)`` (the
        compiled :func:`cdpr_planner.kernels.proxy_kernel` under the numba backend, else numpy)."""
        if current_backend().name == "numba":
            out = np.empty((poses.shape[0], self.n_obs))
            if self.n_obs:
                p = np.ascontiguousarray(poses[:, :3], dtype=np.float64)
                proxy_kernel()(p, rotation_matrices(poses[:, 3:]), self.robot.anchor_positions(poses),
                               self.exit, self.centre, self.rot, self.half, self.h_p, out)
            return out
        return self.per_obstacle_numpy(poses)

    def per_obstacle_numpy(self, poses: NDArray[np.float64]) -> NDArray[np.float64]:
        """:meth:`per_obstacle` in numpy (the oracle of the compiled kernel)."""
        p = poses[:, :3]
        rot_p = rotation_matrices(poses[:, 3:])                                        # (N, 3, 3)
        # platform: centre vs the obstacle inflated by the platform's extent in its frame
        # (matmuls over stacked 3-vectors: the einsums of :meth:`_per_obstacle_einsum`, faster)
        rel = np.matmul((p[:, None, :] - self.centre[None])[:, :, None, :], self.rot[None])[:, :, 0]   # (N, O, 3)
        m = np.abs(np.matmul(self.rot.transpose(0, 2, 1)[None], rot_p[:, None]))       # |R_oᵀ R_p| (N, O, 3, 3)
        infl = self.half[None] + m @ self.h_p
        plat = self._box_sd(rel, infl)
        # cables: the point of each cable closest to each obstacle's centre
        b = self.robot.anchor_positions(poses)                                         # (N, m, 3)
        d = b - self.exit[None]                                                        # (N, m, 3)
        ac = self.centre[None] - self.exit[:, None]                                    # (m, O, 3)
        num = np.matmul(d[:, :, None, :], ac.transpose(0, 2, 1)[None])[:, :, 0]        # (N, m, O)
        t = np.clip(num / np.maximum(np.sum(d * d, axis=2), 1e-12)[..., None], 0.0, 1.0)
        rel_c = (self.exit - self.centre[:, None])[None].transpose(0, 2, 1, 3) + t[..., None] * d[:, :, None]
        local = np.matmul(rel_c[..., None, :], self.rot[None, None])[..., 0, :]         # (N, m, O, 3)
        cab = self._box_sd(local, self.half[None, None]).min(axis=1)                   # (N, O)
        out: NDArray[np.float64] = np.minimum(plat, cab)
        return out

    def _per_obstacle_einsum(self, poses: NDArray[np.float64]) -> NDArray[np.float64]:
        """:meth:`per_obstacle` written with einsums (the reference of its twin test)."""
        p = poses[:, :3]
        rot_p = rotation_matrices(poses[:, 3:])
        rel = np.einsum("oji,noj->noi", self.rot, p[:, None, :] - self.centre[None])
        m = np.abs(np.einsum("oji,njk->noik", self.rot, rot_p))
        plat = self._box_sd(rel, self.half[None] + np.einsum("noik,k->noi", m, self.h_p))
        b = self.robot.anchor_positions(poses)
        d = b - self.exit[None]
        ac = self.centre[None, None] - self.exit[None, :, None]
        t = np.clip(np.einsum("nmk,nmok->nmo", d, np.broadcast_to(ac, d.shape[:2] + ac.shape[2:]))
                    / np.maximum(np.einsum("nmk,nmk->nm", d, d), 1e-12)[..., None], 0.0, 1.0)
        pts = self.exit[None, :, None] + t[..., None] * d[:, :, None]
        local = np.einsum("oji,nmoj->nmoi", self.rot, pts - self.centre[None, None])
        out: NDArray[np.float64] = np.minimum(plat, self._box_sd(local, self.half[None, None]).min(axis=1))
        return out

    def __call__(self, poses: NDArray[np.float64]) -> NDArray[np.float64]:
        """Proxy clearance [m] of each pose: ``(N,)``."""
        rot = rotation_matrices(poses[:, 3:])
        low = poses[:, 2] + np.einsum("nj,kj->nk", rot[:, 2], self.corners).min(axis=1)
        floor: NDArray[np.float64] = low - self.floor_z
        if self.n_obs == 0:
            return floor
        out: NDArray[np.float64] = np.minimum(self.per_obstacle(poses).min(axis=1), floor)
        return out


class _CurveModel:
    """Waypoint positions ``x (3M,)`` → probe poses along the spline (start and goal fixed)."""

    def __init__(self, start: NDArray[np.float64], goal: NDArray[np.float64], quats: NDArray[np.float64],
                 n_probes: int, rotation_mode: str, angle_weight: float):
        self.start, self.goal = start, goal
        self.quats = quats                     # (M+2, 4) orientations of start, waypoints, goal
        self.rotation_mode = rotation_mode
        self.w = angle_weight
        self.t = np.linspace(0.0, 1.0, n_probes)
        if rotation_mode == "yaw":
            self.yaw = np.unwrap(yaw_of(np.concatenate([np.zeros((quats.shape[0], 3)), quats], axis=1)))

    def knots(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        pos = np.concatenate([self.start[None, :3], x.reshape(-1, 3), self.goal[None, :3]])
        return np.concatenate([pos, self.quats], axis=1)

    def probes(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        kn = self.knots(x)
        dp = np.linalg.norm(np.diff(kn[:, :3], axis=0), axis=1)
        if self.rotation_mode == "yaw":
            dth = np.abs(np.diff(self.yaw))
        else:
            r = Rotation.from_quat(kn[:, 3:])
            dth = (r[1:] * r[:-1].inv()).magnitude()
        u = np.concatenate([[0.0], np.cumsum(np.maximum(dp + self.w * dth, 1e-9))])
        uu = self.t * u[-1]
        out = np.empty((uu.shape[0], 7))
        out[:, :3] = CubicSpline(u, kn[:, :3], bc_type="not-a-knot")(uu)
        if self.rotation_mode == "yaw":
            out[:, 3:] = yaw_quaternion(CubicSpline(u, self.yaw, bc_type="not-a-knot")(uu))
        else:
            out[:, 3:] = RotationSpline(u, Rotation.from_quat(kn[:, 3:]))(uu).as_quat()
        out[0], out[-1] = kn[0], kn[-1]
        return out

    def probes_batch(self, xs: NDArray[np.float64]) -> NDArray[np.float64]:
        """:meth:`probes` of every row of ``xs (B, 3M)``: ``(B, P, 7)``. In yaw mode with ≥ 3
        knots, all curves at once (:func:`_not_a_knot_batch`: scipy's not-a-knot spline, its
        equations solved batched; the same values to rounding, a twin test); else row by row."""
        b = xs.shape[0]
        n = self.quats.shape[0]
        if self.rotation_mode != "yaw" or n < 3 or b == 0:
            return np.stack([self.probes(xi) for xi in xs])
        pos = np.empty((b, n, 3))
        pos[:, 0], pos[:, -1] = self.start[:3], self.goal[:3]
        pos[:, 1:-1] = xs.reshape(b, n - 2, 3)
        dp = np.sqrt(np.sum(np.diff(pos, axis=1) ** 2, axis=2))                         # (B, n-1)
        dth = np.abs(np.diff(self.yaw))
        u = np.zeros((b, n))
        u[:, 1:] = np.cumsum(np.maximum(dp + self.w * dth, 1e-9), axis=1)
        y = np.concatenate([pos, np.broadcast_to(self.yaw[None, :, None], (b, n, 1))], axis=2)   # (B, n, 4)
        uu = self.t[None] * u[:, -1:]                                                   # (B, P)
        val = _not_a_knot_batch(u, y, uu)                                               # (B, P, 4)
        out = np.empty((b, self.t.shape[0], 7))
        out[:, :, :3] = val[:, :, :3]
        out[:, :, 3:] = yaw_quaternion(val[:, :, 3].reshape(-1)).reshape(b, -1, 4)
        out[:, 0, :3], out[:, -1, :3] = self.start[:3], self.goal[:3]
        out[:, 0, 3:], out[:, -1, 3:] = self.quats[0], self.quats[-1]
        return out


def _not_a_knot_batch(u: NDArray[np.float64], y: NDArray[np.float64], uu: NDArray[np.float64]) -> NDArray[np.float64]:
    """``CubicSpline(u[b], y[b], bc_type="not-a-knot")(uu[b])`` for every b, batched: knots
    ``u (B, n)`` increasing, n ≥ 3, values ``y (B, n, C)``, points ``uu (B, P)`` in ``[u₀, u₋₁]``.
    scipy's equations for the knot slopes (``scipy.interpolate.CubicSpline``: the tridiagonal
    system with the not-a-knot end rows; its 3×3 system for n = 3) solved densely, then its
    Hermite coefficients and the piecewise polynomial's interval rule (x_i ≤ x < x_{i+1})."""
    bsz, n = u.shape
    dx = np.diff(u, axis=1)                                                             # (B, n-1)
    slope = np.diff(y, axis=1) / dx[..., None]                                          # (B, n-1, C)
    a = np.zeros((bsz, n, n))
    rhs = np.empty(y.shape)
    if n == 3:
        a[:, 0, 0] = a[:, 0, 1] = 1.0
        a[:, 1, 0], a[:, 1, 1], a[:, 1, 2] = dx[:, 1], 2.0 * (dx[:, 0] + dx[:, 1]), dx[:, 0]
        a[:, 2, 1] = a[:, 2, 2] = 1.0
        rhs[:, 0] = 2.0 * slope[:, 0]
        rhs[:, 1] = 3.0 * (dx[:, 0, None] * slope[:, 1] + dx[:, 1, None] * slope[:, 0])
        rhs[:, 2] = 2.0 * slope[:, 1]
    else:
        i = np.arange(1, n - 1)
        a[:, i, i] = 2.0 * (dx[:, :-1] + dx[:, 1:])
        a[:, i, i + 1] = dx[:, :-1]
        a[:, i, i - 1] = dx[:, 1:]
        rhs[:, 1:-1] = 3.0 * (dx[:, 1:, None] * slope[:, :-1] + dx[:, :-1, None] * slope[:, 1:])
        d0 = u[:, 2] - u[:, 0]
        a[:, 0, 0], a[:, 0, 1] = dx[:, 1], d0
        rhs[:, 0] = ((dx[:, 0, None] + 2.0 * d0[:, None]) * dx[:, 1, None] * slope[:, 0]
                     + dx[:, 0, None] ** 2 * slope[:, 1]) / d0[:, None]
        d1 = u[:, -1] - u[:, -3]
        a[:, -1, -1], a[:, -1, -2] = dx[:, -2], d1
        rhs[:, -1] = ((dx[:, -1, None] ** 2 * slope[:, -2]
                       + (2.0 * d1[:, None] + dx[:, -1, None]) * dx[:, -2, None] * slope[:, -1]) / d1[:, None])
    s = np.linalg.solve(a, rhs)                                                         # (B, n, C) slopes
    t = (s[:, :-1] + s[:, 1:] - 2.0 * slope) / dx[..., None]
    c0 = t / dx[..., None]
    c1 = (slope - s[:, :-1]) / dx[..., None] - t
    k = np.sum(u[:, None, 1:-1] <= uu[:, :, None], axis=2)                              # (B, P) interval
    rows = np.arange(bsz)[:, None]
    h = (uu - u[rows, k])[..., None]
    out: NDArray[np.float64] = ((c0[rows, k] * h + c1[rows, k]) * h + s[rows, k]) * h + y[rows, k]
    return out


def _resample(path: NDArray[np.float64], fractions: NDArray[np.float64], rotation_mode: str) -> NDArray[np.float64]:
    """Poses of the polyline ``path`` at arc-length ``fractions`` (positions lerp, orientation
    of the nearest sample in full mode, interpolated yaw in yaw mode)."""
    s = _arc(path[:, :3])
    target = fractions * s[-1]
    out = np.empty((fractions.shape[0], 7))
    for k in range(3):
        out[:, k] = np.interp(target, s, path[:, k])
    if rotation_mode == "yaw":
        out[:, 3:] = yaw_quaternion(np.interp(target, s, np.unwrap(yaw_of(path))))
    else:
        idx = np.clip(np.searchsorted(s, target), 0, path.shape[0] - 1)
        out[:, 3:] = path[idx, 3:]
    return out


def _probe_count(length: float, step: float, at_least: int, at_most: int) -> int:
    """Probes ≈ ``step`` apart over ``length`` [m], within ``[at_least, max(at_least, at_most)]``
    (finite for any positive or even zero/NaN step: a bounded count either way)."""
    want = length / step if step > 0 and np.isfinite(step) else np.inf
    n = int(min(float(at_most), np.ceil(want) + 1.0)) if np.isfinite(want) else at_most
    return max(at_least, n)


def _short_gain(measured: tuple[float, float], len_in: float, mean_in: float, min_gain: float) -> bool:
    """A longer curve whose arc-length mean index gains less than ``min_gain`` (relative)."""
    len_k, mean = measured
    return len_k > len_in * (1.0 + 1e-6) and mean - mean_in < min_gain * abs(mean_in)


def _initial_waypoints(path: NDArray[np.float64], knots: NDArray[np.float64] | None, n: int,
                       rotation_mode: str) -> NDArray[np.float64]:
    """Interior waypoints to start from: the path's own interior knots (so the initial curve is
    the input spline itself: a step of zero is the already-checked path), plus points in the
    middle of the longest knot intervals until there are ``n``; at most ``2n`` and
    :data:`MAX_WAYPOINTS` (or ``n`` if more). ``n`` must be in
    ``[1, MAX_WAYPOINTS]`` (``ValueError`` otherwise: the insertion loop is bounded by it)."""
    if not 1 <= n <= MAX_WAYPOINTS:
        raise ValueError(f"optimize_waypoints must be in [1, {MAX_WAYPOINTS}], got {n}")
    if knots is None or knots.shape[0] < 2:
        knots = path[[0, -1]]
    s = _arc(path[:, :3])
    # arc position of every knot on the path (nearest sample)
    at = [float(s[int(np.argmin(np.linalg.norm(path[:, :3] - k[:3], axis=1)))]) for k in knots]
    at = sorted(set([0.0, s[-1]] + at))
    most = max(n, min(2 * n, MAX_WAYPOINTS))
    if len(at) - 2 > most:
        # many knots (a winding path): 2n of them (MAX_WAYPOINTS at most), evenly picked, keep
        # the cost per iteration bounded
        inner = at[1:-1]
        at = [0.0] + [inner[int(k)] for k in np.linspace(0, len(inner) - 1, most).round()] + [s[-1]]
    for _ in range(max(0, n - (len(at) - 2))):     # one point per pass: at most n passes
        gaps = np.diff(at)
        g = int(np.argmax(gaps))
        at.insert(g + 1, at[g] + 0.5 * gaps[g])
    inner = np.asarray(at[1:-1]) / s[-1]
    return _resample(path, inner, rotation_mode)


def optimize_path(path: NDArray[np.float64], checker: ValidityModel, objective: Objective, *,
                  knots: NDArray[np.float64] | None = None, clearance: ClearanceProxy | None = None,
                  clearance_target: float = 0.02, clearance_radius: float = 0.4,
                  length_slack: float = 0.2, length_weight: float = 0.1, n_waypoints: int = 3,
                  probe_step: float = 0.1, max_iterations: int = 10, capacity_margin: float = 0.02,
                  fd_step: float = 2e-3, rotation_mode: str = "yaw", angle_weight: float = 0.25,
                  backtrack: int = 3, min_gain: float = MIN_GAIN, deadline: float | None = None,
                  should_stop: Callable[[], bool] | None = None, lazy: bool = False,
                  gradient: str = "chain") -> OptimizeResult:
    """Waypoint sets that raise the objective's margins along the smoothed ``path (K, 7)``.

    See the module docstring for the problem. ``knots``: the input spline's knots (start the
    waypoints there); ``clearance``: a :class:`ClearanceProxy` (None: no clearance constraint).
    Returns candidates best first (the optimum, then the step shortened to ¾, ½, ¼ for
    ``backtrack`` = 3), keeping only those that satisfy the constraints, improve the measure and
    whose probes are inside the frame and collision-free (``checker.collision_free``); the
    caller re-checks them exactly. Never raises for a degenerate input: an empty candidate list means "keep the path".

    A candidate longer than the input must also raise the arc-length mean of the objective's
    index, measured on the curve at :data:`DENSE_STEP` (not on the optimizer's coarse probes),
    by at least ``min_gain`` (relative): a short move the optimizer cannot really improve keeps
    its straight path (issue 22: a 1.5 mm sideways wiggle on a 5 cm move for +0.1 %).

    Bounded work (issue 26): ``deadline`` (a ``time.perf_counter()`` instant) and ``should_stop()``
    are looked at before every curve evaluation (gradient batches are split into margin calls of
    at most :data:`CHUNK_POSES` poses, the clock read between them); once either says stop, the
    iterations end (``stopped_by == "deadline"``) and the best feasible iterate seen so far is
    the only step tried (no backtracking). The probe counts are capped (:data:`MAX_PROBES`,
    :data:`MAX_DENSE_PROBES`: a tiny ``probe_step`` is widened) and ``n_waypoints`` must be in
    ``[1, MAX_WAYPOINTS]`` (``ValueError``), so what follows the deadline is a few bounded calls.

    ``lazy``: only the first candidate is evaluated now; the backtracking steps after it only
    when :meth:`OptimizeResult.iter_candidates` is asked for more (the planner's exact re-check
    usually keeps the first).
    ``gradient``: how the margins' forward differences are computed (the length and the
    clearance proxy are always evaluated on the perturbed curves themselves):

    * ``"chain"`` (default; yaw mode, else ``"difference"``): by the chain rule through the
      probes — γC, γD, the validity margin and the clearance proxy differenced once per pose
      coordinate (x, y, z, yaw: 5 poses a probe, ONE margin call) and combined with each
      waypoint perturbation's move of the probes (the spline, no margins): first-order equal
      to ``"difference"`` at a fraction of its evaluations (5 P poses instead of (3 M + 1) P a
      gradient; issue 24);
    * ``"difference"``: the margins and proxy of every perturbed curve (the oracle of the twin test).
    """
    t0 = time.perf_counter()
    res = OptimizeResult()

    def late() -> bool:
        return (deadline is not None and time.perf_counter() >= deadline) or \
            bool(should_stop is not None and should_stop())

    if n_waypoints > MAX_WAYPOINTS:
        raise ValueError(f"optimize_waypoints must be in [1, {MAX_WAYPOINTS}], got {n_waypoints}")
    if gradient not in GRADIENTS:
        raise ValueError(f"gradient must be one of {GRADIENTS}, got {gradient!r}")
    chain = gradient == "chain" and rotation_mode == "yaw"
    if path.shape[0] < 3 or not objective.shapes_path or n_waypoints < 1:
        res.message = "nothing to optimize"
        return res
    start, goal = path[0], path[-1]
    length0 = float(_arc(path[:, :3])[-1])
    if length0 <= 1e-6:                  # e.g. a rotation in place: no waypoints to move
        res.message = "degenerate path"
        return res
    init = _initial_waypoints(path, knots, int(n_waypoints), rotation_mode)
    m = init.shape[0]
    quats = np.concatenate([start[None, 3:], init[:, 3:], goal[None, 3:]])
    n_probes = _probe_count(length0 * (1 + length_slack), probe_step, 2 * (m + 2), MAX_PROBES)
    model = _CurveModel(start, goal, quats, n_probes, rotation_mode, angle_weight)
    if clearance is not None:
        clearance = clearance.near(path[:: max(1, path.shape[0] // 40)], clearance_radius)
    x0 = init[:, :3].reshape(-1)
    nx = x0.size
    thr = checker.capacity_threshold + capacity_margin
    lo = np.tile(checker.lo + 1e-3, m)
    hi = np.tile(checker.hi - 1e-3, m)

    # the input's own measure (the reference the optimum must beat); the optimizer maximizes the
    # mean relative gain of the objective's index terms (combined: γC and γD, each relative to
    # its own mean on the input, so the smaller γC is not swamped by γD)
    c_in, d_in = checker.margins(path)
    ref = np.array([max(path_measures(path, t)[1], 0.05) for t in objective.index_terms(c_in, d_in)])
    res.length_before, res.mean_index_before = path_measures(path, objective.index(c_in, d_in))

    def measure(probes: NDArray[np.float64], cap: NDArray[np.float64], dex: NDArray[np.float64],
                gate: NDArray[np.float64], clear: NDArray[np.float64] | None = None
                ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """J (to minimize), constraints g (≥ 0 wanted), mean index, length — batched over the
        leading axis of ``probes (B, P, 7)`` (``clear``: the proxy clearance at the interior
        probes ``(B, P-2)`` when already known, else evaluated here)."""
        terms = np.stack(objective.index_terms(cap, dex))                       # (T, B, P)
        ds = np.linalg.norm(np.diff(probes[:, :, :3], axis=1), axis=2)          # (B, P-1)
        length = ds.sum(axis=1)
        means = np.sum(0.5 * (terms[..., 1:] + terms[..., :-1]) * ds, axis=-1) / length   # (T, B)
        j = -np.mean(means / ref[:, None], axis=0) + length_weight * (length / length0 - 1.0)
        # the constraint on the validity margin (γC of the timing's band, if any: validity.py)
        parts = [((1.0 + length_slack) * length0 - length)[:, None], gate[:, 1:-1] - thr]
        if clearance is not None:
            b = probes.shape[0]
            if clear is None:
                clear = clearance(probes[:, 1:-1].reshape(-1, 7)).reshape(b, -1)
            parts.append(clear - clearance_target)
        return j, np.concatenate(parts, axis=1), length

    def batch(xs: NDArray[np.float64], timed: bool = True) -> tuple[NDArray[np.float64], ...]:
        """(J, g, length, probes) of every row of ``xs``: one margin call for up to
        :data:`CHUNK_POSES` poses; more rows are done in chunks, the deadline checked between."""
        rows = max(1, CHUNK_POSES // n_probes)
        out: list[tuple[NDArray[np.float64], ...]] = []
        for i in range(0, xs.shape[0], rows):
            if timed and late():
                raise _Deadline
            part = xs[i:i + rows]
            res.evaluations += part.shape[0]
            probes = model.probes_batch(part)                                    # (B, P, 7)
            cap, dex, gate = checker.margins_gate(probes.reshape(-1, 7))         # ONE margin call
            b = part.shape[0]
            out.append((*measure(probes, cap.reshape(b, -1), dex.reshape(b, -1), gate.reshape(b, -1)), probes))
        if len(out) == 1:
            return out[0]
        return tuple(np.concatenate([o[k] for o in out]) for k in range(4))

    def chain_batch(xs: NDArray[np.float64]) -> tuple[NDArray[np.float64], ...]:
        """:func:`batch` of ``xs = [x, x + h e_1, …]`` with the margins of the perturbed curves
        by the chain rule (``gradient="chain"``): the margins' differences along x, y, z and yaw
        at the probes of ``x`` (one margin call, 5 P poses), times each curve's probe moves."""
        if late():
            raise _Deadline
        res.evaluations += 5                                                     # the probes of 5 curves
        probes = model.probes_batch(xs)                                          # (B, P, 7), no margins
        base = probes[0]
        n_p = base.shape[0]
        yaw0 = yaw_of(base)
        pert = np.repeat(base[None], 5, axis=0)                                  # base, +x, +y, +z, +yaw
        for k in range(3):
            pert[k + 1, :, k] += fd_step
        pert[4, :, 3:] = yaw_quaternion(yaw0 + fd_step)
        cap, dex, gate = (v.reshape(5, n_p) for v in checker.margins_gate(pert.reshape(-1, 7)))
        move = np.empty((xs.shape[0], n_p, 4))                                   # each curve's probe moves
        move[:, :, :3] = probes[:, :, :3] - base[None, :, :3]
        move[:, :, 3] = np.angle(np.exp(1j * (yaw_of(probes.reshape(-1, 7)).reshape(xs.shape[0], n_p) - yaw0)))
        move[0] = 0.0

        def along(v: NDArray[np.float64], mv: NDArray[np.float64] = move) -> NDArray[np.float64]:
            slope = (v[1:] - v[0]) / fd_step                                     # (4, P)
            out: NDArray[np.float64] = v[0][None] + np.einsum("bpk,kp->bp", mv, slope)
            return out

        clear = None
        if clearance is not None:          # the proxy likewise, at the interior probes
            clear = along(clearance(pert[:, 1:-1].reshape(-1, 7)).reshape(5, n_p - 2), move[:, 1:-1])
        return (*measure(probes, along(cap), along(dex), along(gate), clear), probes)

    calls = [0]
    max_calls = 3 * int(max_iterations) + 5           # SLSQP's line searches add evaluations
    vcache: dict[bytes, tuple[float, NDArray[np.float64]]] = {}
    gcache: dict[bytes, tuple[NDArray[np.float64], NDArray[np.float64]]] = {}
    best: list[Any] = [np.inf, x0.copy()]              # best feasible (J, x) seen
    relax = np.zeros(0)
    starts = np.zeros(1, dtype=np.intp)

    def grouped(g: NDArray[np.float64]) -> NDArray[np.float64]:
        """The constraints SLSQP sees: the length row, then the minimum over each run of
        :data:`CONSTRAINT_GROUP` consecutive probes of each per-probe block (γC, clearance)."""
        out: NDArray[np.float64] = np.minimum.reduceat(g, starts, axis=-1)
        return out

    def value(x: NDArray[np.float64]) -> tuple[float, NDArray[np.float64]]:
        key = x.tobytes()
        if key not in vcache:
            calls[0] += 1
            if calls[0] > max_calls:
                raise _Budget
            j, g, _, _ = batch(x[None])
            g = g[0].copy()
            if relax.size:
                g[1:] -= relax
                if j[0] < best[0] and np.all(g >= -1e-9):
                    best[0], best[1] = float(j[0]), x.copy()
            vcache.clear()
            vcache[key] = (float(j[0]), grouped(g))
        return vcache[key]

    def grad(x: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """∇J and the constraints' Jacobian by forward differences, in one margin call."""
        key = x.tobytes()
        if key not in gcache:
            calls[0] += 1
            if calls[0] > max_calls:
                raise _Budget
            j, g, _, _ = (chain_batch if chain else batch)(np.vstack([x, x + fd_step * np.eye(nx)]))
            g = grouped(g - np.concatenate([[0.0], relax]))
            gcache.clear()
            gcache[key] = ((j[1:] - j[0]) / fd_step, ((g[1:] - g[0]) / fd_step).T)
        return gcache[key]

    # interior probes whose γC (or proxy clearance) is already below its bound keep that value
    # as their bound: the input was valid; the optimum must not make them worse
    j0, g0, _, _ = batch(x0[None], timed=False)
    relax = np.minimum(g0[0, 1:], 0.0)
    n_cap = n_probes - 2
    blocks = [1 + b * n_cap for b in range((g0.shape[1] - 1) // n_cap)]      # first column of each block
    starts = np.array([0] + [b0 + k for b0 in blocks for k in range(0, n_cap, CONSTRAINT_GROUP)], dtype=np.intp)
    best[0] = float(j0[0])
    calls[0] += 1                        # the input's evaluation counts (as value(x0) did)
    vcache[x0.tobytes()] = (float(j0[0]), grouped(np.concatenate([g0[0, :1], g0[0, 1:] - relax])))

    try:
        sol = minimize(lambda x: value(x)[0], x0, jac=lambda x: grad(x)[0], method="SLSQP",
                       bounds=list(zip(lo, hi)),
                       constraints=[{"type": "ineq", "fun": lambda x: value(x)[1], "jac": lambda x: grad(x)[1]}],
                       options={"maxiter": int(max_iterations), "ftol": 1e-5})
        x_opt = np.clip(np.asarray(sol.x, dtype=np.float64), lo, hi)
        res.iterations = int(sol.nit)
        res.message = str(sol.message)
        res.stopped_by = "solver"
    except _Budget:
        x_opt = best[1]
        res.iterations = int(max_iterations)
        res.message = f"evaluation budget ({max_calls} calls) used up; best feasible point kept"
        res.stopped_by = "evaluations"
    except _Deadline:
        x_opt = best[1]
        res.message = "deadline (post-processing budget) reached; best feasible point kept"
        res.stopped_by = "deadline"
        backtrack = 0                    # one step to try: the best feasible iterate
    except (ValueError, np.linalg.LinAlgError) as exc:      # a degenerate curve: keep the path
        res.message = f"SLSQP failed: {exc}"
        res.time = time.perf_counter() - t0
        return res
    j_in = float(j0[0])
    if res.stopped_by == "deadline" and np.array_equal(x_opt, x0):
        res.message += " (the input: nothing better seen in time)"
        res.time = time.perf_counter() - t0
        return res
    # the gain a longer candidate must show: the objective's arc-length mean on the dense curve
    dense = _CurveModel(start, goal, quats,
                        max(n_probes, _probe_count(length0 * (1 + length_slack), DENSE_STEP, 2, MAX_DENSE_PROBES)),
                        rotation_mode, angle_weight)

    dense_memo: dict[bytes, tuple[float, float]] = {}

    def dense_measure(x: NDArray[np.float64]) -> tuple[float, float]:
        key = x.tobytes()           # the optimum's is asked twice (its report, then the gain test)
        if key not in dense_memo:
            pr = dense.probes(x)
            dense_memo[key] = path_measures(pr, objective.index(*checker.margins(pr)))
        return dense_memo[key]

    len_in, mean_in = dense_measure(x0)

    def steps() -> Iterator[NDArray[np.float64]]:
        """The optimum, then steps shortened towards the input: yield (and record) those that
        satisfy the constraints, improve the measure and whose probes are inside the frame and
        collision-free; the cheap tests first, the dense measure only when needed."""
        for k in range(backtrack + 1):
            x = x0 + (x_opt - x0) * (1.0 - k / (backtrack + 1))
            j, g, length, probes = batch(x[None], timed=False)
            if k == 0:
                res.mean_index_after, res.length_after = dense_measure(x)[1], float(length[0])
            if g[0, 0] < -1e-9:
                res.rejected.append("length")
            elif np.any(g[0, 1:1 + n_cap] - relax[:n_cap] < -1e-9):
                res.rejected.append("capacity")
            elif j[0] >= j_in - 1e-4:
                res.rejected.append("no gain")
            elif _short_gain(dense_measure(x), len_in, mean_in, min_gain):
                res.rejected.append("gain below min_gain")
            elif not (np.all(checker.inside_frame(probes[0])) and np.all(checker.collision_free(probes[0]))):
                res.rejected.append("collision")
            else:
                res.candidates.append(model.knots(x))
                yield res.candidates[-1]

    if lazy:
        res._more = steps()
        next(res.iter_candidates(), None)       # the first candidate now (usually the one kept)
    else:
        for _ in steps():
            pass
    if not res.candidates:
        res.message += " (no feasible improvement)"
    res.time = time.perf_counter() - t0
    return res
