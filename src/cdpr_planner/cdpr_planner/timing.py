"""Time parameterization of a platform path into a cable trajectory (lengths, speeds, tensions).

``method="toppra"`` (default): time-optimal path parameterization by reachability analysis
(TOPP-RA, PyPI ``toppra``) along the pose path x(s), s = pose-metric arc length [m]:

* **Geometric path** (:class:`PlatformPath`): a C² cubic spline of the positions and a
  ``scipy`` :class:`~scipy.spatial.transform.RotationSpline` of the orientations through the
  path samples; its "joints" for toppra are the cable lengths l(s) (inverse kinematics), with
  l'(s), l''(s) exact from the pose derivatives.
* **Constraints**: per-cable speed ``|l' ṡ| ≤ v`` and acceleration ``|l' s̈ + l'' ṡ²| ≤ a``
  (toppra's ``JointVelocityConstraint`` / ``JointAccelerationConstraint``, limits scaled by
  ``speed_scale`` / ``acceleration_scale``), and the **tension bounds** through the platform
  dynamics (:mod:`cdpr_model.dynamics`): with ν = ν' ṡ and ν̇ = ν' s̈ + ν'' ṡ² the cables must
  produce ``W t = a(s) s̈ + b(s) ṡ² + c(s)`` with ``t_min + margin ≤ t ≤ t_max − margin``. The
  tensions are eliminated exactly: the wrench must lie in the zonotope ``W [lo, hi]^m``,
  whose facets (hyperplane shifting, 2·C(m, 5) rows) give toppra's canonical linear form
  ``F (a s̈ + b ṡ² + c) ≤ g`` in the two variables (s̈, ṡ²) only (:class:`TensionConstraint`).
  All three use toppra's first-order-hold ("interpolation") discretization.
* A grid point where even rest (ṡ = s̈ = 0) has no tension distribution inside the band, or a
  path toppra cannot parameterize, raises :class:`TimingInfeasibleError` (the planner's
  ``TIMING_INFEASIBLE``).

``method="kinematic"``: the previous hand-written forward/backward passes on the per-cable
speed and acceleration limits only (finite-difference l', l''); kept as the baseline that shows
why the dynamics matter (its trajectories can make cables go slack on fast winches).

Both sample the result at ``rate`` Hz from the exact s(t), ṡ(t) of a law with s̈ constant per
grid interval; toppra's law is then smoothed by a moving average over ``smoothing_time``
(continuous acceleration: a bang-bang law's steps of acceleration, hence of tension, would
ring the elastic cables). Poses: on the C² path for toppra (it passes through every checked
sample and departs from the straight pieces between them by < h²κ/8, ≈ 20 µm at 1 cm
sampling), by lerp + slerp between the samples for ``kinematic``; cable lengths from the
inverse kinematics at those poses; the planned tensions (``CableTrajectory.efforts``) a
distribution of the dynamics demand at every sample, inside ``[t_min + margin + β ṡ²,
t_max − margin − β ṡ²]`` where possible (β = ``speed_margin``: a reserve for the tracking
error, which grows with speed).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import CubicSpline
from scipy.spatial.transform import Rotation, RotationSpline

from cdpr_model.dynamics import (available_wrench_facets, cable_wrench_demand, distribute_tensions,
                                 path_wrench_coefficients)
from cdpr_model.errors import CdprError
from cdpr_model.rotations import slerp
from cdpr_model.trajectory import CableTrajectory

from .transition import pose_distance

TIMING_METHODS = ("toppra", "kinematic")

#: |l'| below this is treated as this (keeps the bounds finite and the pairwise formula valid).
_MIN_DERIVATIVE = 1e-9
#: Longest trajectory the sampler accepts [s] (a stop inside the path would make it infinite).
_MAX_DURATION = 3600.0


class TimingInfeasibleError(CdprError):
    """No time law along the path keeps a tension distribution inside the (margin) bounds."""

    code = "TIMING_INFEASIBLE"


# ---------------------------------------------------------------------------------- geometric path
def _toppra() -> Any:
    import toppra  # deferred: toppra imports matplotlib.pyplot, which costs ≈ 0.5-1 s
    return toppra


def preload() -> None:
    """Import toppra now (a long-running node calls this at start so its first plan is not slower)."""
    _toppra()


class PlatformPath:
    """Pose path x(s) through ``poses (K, 7)`` at arc lengths ``s (K,)``, with its derivatives.

    Positions: cubic spline (not-a-knot); orientation: ``RotationSpline`` (C², angular rate
    continuous). ``twist_derivatives`` gives ν' = (p', ω') and ν'' = (p'', ω'') with ω' the
    angular velocity per unit s in F_b. As a toppra geometric path (``toppra_path``) its
    coordinates are the cable lengths.
    """

    def __init__(self, robot: Any, s: NDArray[np.float64], poses: NDArray[np.float64]):
        self.robot = robot
        self.s = s
        self.poses = poses
        self._pos = CubicSpline(s, poses[:, :3], axis=0)
        self._rot = RotationSpline(s, Rotation.from_quat(poses[:, 3:]))
        self._a = np.asarray(robot.exit_points, dtype=np.float64)
        self._b = np.asarray(robot.anchor_points, dtype=np.float64)

    @property
    def length(self) -> float:
        return float(self.s[-1])

    def pose(self, s: NDArray[np.float64]) -> NDArray[np.float64]:
        s = np.atleast_1d(np.asarray(s, dtype=np.float64))
        out = np.empty((s.shape[0], 7))
        out[:, :3] = self._pos(s)
        out[:, 3:] = self._rot(s).as_quat()
        return out

    def twist_derivatives(self, s: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``ν'(s)``, ``ν''(s)`` ``(N, 6)``, angular parts in F_b."""
        s = np.atleast_1d(np.asarray(s, dtype=np.float64))
        rot = self._rot(s).as_matrix()
        # RotationSpline's rates are those of the body (R = R_k exp(φ), φ's rate in the frame of R):
        # in F_b they are R ω_body, and d/ds (R ω_body) = R ω̇_body (ω × ω = 0).
        w1 = np.einsum("nij,nj->ni", rot, self._rot(s, 1))
        w2 = np.einsum("nij,nj->ni", rot, self._rot(s, 2))
        return np.hstack([self._pos(s, 1), w1]), np.hstack([self._pos(s, 2), w2])

    def cable_derivatives(self, s: NDArray[np.float64], poses: NDArray[np.float64] | None = None
                          ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Cable lengths l, l'(s), l''(s) ``(N, m)`` (exact for the spline; ``poses`` overrides x(s))."""
        s = np.atleast_1d(np.asarray(s, dtype=np.float64))
        x = self.pose(s) if poses is None else poses
        if getattr(self.robot, "pulleys", None) is not None:
            # exit pulleys: the leaving point moves with the pose; use the model's own lengths,
            # derivatives by central differences along the spline (h = 0.1 mm of path)
            h = 1e-4
            lo_s, hi_s = np.clip(s - h, 0.0, self.length), np.clip(s + h, 0.0, self.length)
            mid = self.robot.cable_lengths(x)
            a, b = self.robot.cable_lengths(self.pose(lo_s)), self.robot.cable_lengths(self.pose(hi_s))
            span = (hi_s - lo_s)[:, None]
            l1 = (b - a) / span
            l2 = (b - 2.0 * self.robot.cable_lengths(self.pose(0.5 * (lo_s + hi_s))) + a) / (0.5 * span) ** 2
            return mid, l1, l2
        d1, d2 = self.twist_derivatives(s)
        from cdpr_model.rotations import rotation_matrices
        rb = np.einsum("nij,mj->nmi", rotation_matrices(x[:, 3:]), self._b)          # R b_i
        vec = x[:, None, :3] + rb - self._a[None]
        length = np.linalg.norm(vec, axis=2)
        u = vec / length[..., None]
        w1, w2 = d1[:, None, 3:], d2[:, None, 3:]
        dv1 = d1[:, None, :3] + np.cross(w1, rb)
        dv2 = d2[:, None, :3] + np.cross(w2, rb) + np.cross(w1, np.cross(w1, rb))
        l1 = np.einsum("nmi,nmi->nm", u, dv1)
        l2 = (np.einsum("nmi,nmi->nm", dv1, dv1) - l1 ** 2) / length + np.einsum("nmi,nmi->nm", u, dv2)
        return length, l1, l2

    def toppra_path(self) -> Any:
        """This path as a ``toppra`` geometric path whose coordinates are the cable lengths."""
        tp = _toppra()
        outer = self

        class _CablePath(tp.interpolator.AbstractGeometricPath):  # type: ignore[misc,name-defined]
            platform = outer

            _cache: tuple[bytes, tuple[NDArray[np.float64], ...]] | None = None

            def __call__(self, path_positions: Any, order: int = 0) -> NDArray[np.float64]:
                s = np.atleast_1d(np.asarray(path_positions, dtype=np.float64))
                key = s.tobytes()
                if self._cache is None or self._cache[0] != key:     # toppra asks for the grid 3 times
                    self._cache = (key, outer.cable_derivatives(s))
                out = self._cache[1][order]
                return out[0] if np.ndim(path_positions) == 0 else out

            @property
            def dof(self) -> int:
                return int(outer._a.shape[0])

            @property
            def path_interval(self) -> NDArray[np.float64]:
                return np.array([0.0, outer.length])

        return _CablePath()


def _prune_rows(f: NDArray[np.float64], g: NDArray[np.float64], a: NDArray[np.float64], b: NDArray[np.float64],
                c: NDArray[np.float64], u_abs: NDArray[np.float64], x_hi: NDArray[np.float64]
                ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Drop the rows ``F_r v ≤ g_r`` that hold on the whole box |s̈| ≤ u_abs, 0 ≤ ṡ² ≤ x_hi of
    each grid point (the cable limits already confine (s̈, ṡ²) to it), then pack the rest into
    as few rows as the worst grid point needs (padding rows 0 ≤ 1): toppra's per-stage LPs get
    ≈ 10× fewer rows, with the same feasible set."""
    alpha = np.einsum("nkj,nj->nk", f, a)
    beta = np.einsum("nkj,nj->nk", f, b)
    gamma = np.einsum("nkj,nj->nk", f, c) - g
    worst = gamma + np.abs(alpha) * u_abs[:, None] + np.maximum(beta, 0.0) * x_hi[:, None]
    keep = worst > -1e-9 * (1.0 + np.abs(g))
    count = keep.sum(axis=1)
    k = max(1, int(count.max()))
    order = np.argsort(~keep, axis=1, kind="stable")[:, :k]                 # kept rows first
    f_out = np.take_along_axis(f, order[..., None], axis=1)
    g_out = np.take_along_axis(g, order, axis=1)
    pad = np.arange(k)[None, :] >= count[:, None]
    f_out[pad] = 0.0
    g_out[pad] = 1.0
    return f_out, g_out


def tension_constraint(robot: Any, lo: float, hi: float, speed_margin: float = 0.0,
                       facets: tuple[NDArray[np.float64], ...] | None = None,
                       box: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None) -> Any:
    """toppra canonical linear constraint: a tension distribution exists in
    ``[lo + β ṡ², hi − β ṡ²]`` (β = ``speed_margin`` [N s²/m²]).

    v = (a s̈ + b ṡ² + c, ṡ²) ∈ R⁷ and ``[F | β Σ|λ|] v ≤ g``: narrowing the tension box by
    β ṡ² lowers each facet offset by β ṡ² Σ_S |λ_i| (see ``available_wrench_facets``), so
    the speed-dependent margin stays linear in (s̈, ṡ²). ``facets`` = (F, g, shrink) already
    computed at the grid points; ``box`` = (|s̈| max, ṡ² max) per grid point from the cable
    limits, to drop rows that cannot be active."""
    tp = _toppra()
    from toppra.constraint.linear_constraint import canlinear_colloc_to_interpolate

    class TensionConstraint(tp.constraint.LinearConstraint):  # type: ignore[misc,name-defined]
        def __init__(self) -> None:
            super().__init__()
            self.set_discretization_type(tp.constraint.DiscretizationType.Interpolation)
            self.dof = 7
            self._format_string = (f"    Tension bounds: [{lo} + {speed_margin} sd^2, {hi} - {speed_margin} sd^2] N "
                                   "through the platform dynamics\n")

        def compute_constraint_params(self, path: Any, gridpoints: NDArray[np.float64], *args: Any, **kwargs: Any) -> Any:
            plat: PlatformPath = path.platform
            poses = plat.pose(gridpoints)
            d1, d2 = plat.twist_derivatives(gridpoints)
            a, b, c = path_wrench_coefficients(robot, poses, d1, d2)
            if facets is not None and facets[0].shape[0] == len(gridpoints):
                f, g, shrink = facets
            else:
                f, g, shrink = available_wrench_facets(robot.wrench_matrix(poses, homogenized=False), lo, hi,
                                                       return_shrink=True)
            n = len(gridpoints)
            zero, one = np.zeros((n, 1)), np.ones((n, 1))
            f7 = np.concatenate([f, (speed_margin * shrink)[..., None]], axis=2)
            a7, b7, c7 = np.hstack([a, zero]), np.hstack([b, one]), np.hstack([c, zero])
            if box is not None:
                f7, g = _prune_rows(f7, g, a7, b7, c7, *box)
            return canlinear_colloc_to_interpolate(a7, b7, c7, f7, g, None, None, gridpoints, identical=False)

    return TensionConstraint()


def _rest_excess(f: NDArray[np.float64], g: NDArray[np.float64], robot: Any, poses: NDArray[np.float64]
                 ) -> NDArray[np.float64]:
    return np.asarray(np.max(np.einsum("nkj,nj->nk", f, cable_wrench_demand(robot, poses)) - g, axis=1),
                      dtype=np.float64)


def rest_excess(robot: Any, poses: ArrayLike, tension_margin: float) -> NDArray[np.float64]:
    """The timing's rest check: how far each pose ``(N, 7)`` is (in the available-wrench facets'
    units; > 0 = not holdable) from being held at rest by tensions in
    [t_min + tension_margin, t_max − tension_margin]. The planner checks its end points with it
    before searching (a rest-to-rest trajectory must hold both), the TOPP-RA profile every grid point."""
    poses = np.asarray(poses, dtype=np.float64).reshape(-1, 7)
    lo, hi = float(robot.t_min) + tension_margin, float(robot.t_max) - tension_margin
    f, g = available_wrench_facets(robot.wrench_matrix(poses, homogenized=False), lo, hi)
    return _rest_excess(f, g, robot, poses)


# ---------------------------------------------------------------------------------- profiles
class _Profile:
    """TOPP-RA along one path: the grid, its wrench facets and the constraints, solved (rest to
    rest) with optional local tightening for re-timing: ``extra (K,)`` [N] narrows the tension
    band at each grid point (capped where the rest demand would no longer fit), ``acc_scale (K,)``
    ∈ (0, 1] scales the cable acceleration limits there."""

    def __init__(self, robot: Any, plat: PlatformPath, vmax: NDArray[np.float64], amax: NDArray[np.float64],
                 lo: float, hi: float, grid_step: float, speed_margin: float):
        self.robot, self.plat, self.vmax, self.amax = robot, plat, vmax, amax
        self.lo, self.hi, self.speed_margin = lo, hi, speed_margin
        length = plat.length
        n = int(min(4000, max(20, math.ceil(length / grid_step)))) + 1
        self.grid = grid = np.linspace(0.0, length, n)
        poses = plat.pose(grid)
        w_mats = robot.wrench_matrix(poses, homogenized=False)
        self.f, self.g, self.shrink = available_wrench_facets(w_mats, lo, hi, return_shrink=True)
        room = self.g - np.einsum("nkj,nj->nk", self.f, cable_wrench_demand(robot, poses))
        rest = -np.min(room, axis=1)
        if np.any(rest > 0):
            k = int(np.argmax(rest > 0))
            raise TimingInfeasibleError(
                f"no tension distribution in [{lo:g}, {hi:g}] N holds the platform at rest at s = {grid[k]:.3f} m "
                f"(pose {np.round(poses[k, :3], 4).tolist()}): lower the tension margin or change the path")
        with np.errstate(divide="ignore", invalid="ignore"):
            #: the most the band may narrow at each grid point before rest no longer fits [N]
            self.max_extra = np.min(np.where(self.shrink > 1e-12, room / self.shrink, np.inf), axis=1)
        self.path = plat.toppra_path()
        # (s̈, ṡ²) box per grid point implied by the cable limits: ṡ² ≤ min (v/|l'|)², and any one
        # cable bounds |s̈| by (a + |l''| ṡ²_max)/|l'| (the tightest over the cables is kept).
        dl = np.maximum(np.abs(self.path(grid, 1)), _MIN_DERIVATIVE)
        ddl = np.abs(self.path(grid, 2))
        x_hi = np.min((vmax[None, :] / dl) ** 2, axis=1)
        self.box = (np.min((amax[None, :] + ddl * x_hi[:, None]) / dl, axis=1), x_hi)

    def solve(self, extra: NDArray[np.float64] | None = None,
              acc_scale: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
        """ṡ² at the grid points, or TimingInfeasibleError."""
        tp = _toppra()
        g = self.g
        if extra is not None:
            g = g - np.minimum(extra, 0.9 * self.max_extra)[:, None] * self.shrink
        interp = tp.constraint.DiscretizationType.Interpolation
        acc = (tp.constraint.JointAccelerationConstraint(np.column_stack([-self.amax, self.amax]),
                                                         discretization_scheme=interp)
               if acc_scale is None else _varying_acceleration_constraint(self.amax, acc_scale))
        constraints = [
            tp.constraint.JointVelocityConstraint(np.column_stack([-self.vmax, self.vmax])),
            acc,
            tension_constraint(self.robot, self.lo, self.hi, self.speed_margin, (self.f, g, self.shrink), self.box),
        ]
        algo = tp.algorithm.TOPPRA(constraints, self.path, gridpoints=self.grid, solver_wrapper="seidel")
        _, sd, _ = algo.compute_parameterization(0.0, 0.0)
        if sd is None or not np.all(np.isfinite(sd)):
            raise TimingInfeasibleError(
                f"TOPP-RA found no time law within the cable limits and the tension band [{self.lo:g}, {self.hi:g}] N "
                f"({algo.problem_data.return_code.value})")
        return np.maximum(np.asarray(sd, dtype=np.float64), 0.0) ** 2


def _varying_acceleration_constraint(amax: NDArray[np.float64], scale: NDArray[np.float64]) -> Any:
    """toppra constraint ``|l' s̈ + l'' ṡ²| ≤ a · scale_k`` per grid point k (first-order hold)."""
    tp = _toppra()
    from toppra.constraint.linear_constraint import canlinear_colloc_to_interpolate

    class VaryingAcceleration(tp.constraint.LinearConstraint):  # type: ignore[misc,name-defined]
        def __init__(self) -> None:
            super().__init__()
            self.set_discretization_type(tp.constraint.DiscretizationType.Interpolation)
            self.dof = int(amax.shape[0])
            self._format_string = "    Cable acceleration limits, locally scaled\n"

        def compute_constraint_params(self, path: Any, gridpoints: NDArray[np.float64], *args: Any, **kwargs: Any) -> Any:
            n, m = len(gridpoints), self.dof
            ps, pss = path(gridpoints, 1).reshape(n, m), path(gridpoints, 2).reshape(n, m)
            f = np.broadcast_to(np.vstack([np.eye(m), -np.eye(m)]), (n, 2 * m, m)).copy()
            lim = amax[None, :] * scale[:, None]
            return canlinear_colloc_to_interpolate(ps, pss, np.zeros_like(ps), f, np.hstack([lim, lim]),
                                                   None, None, gridpoints, identical=False)

    return VaryingAcceleration()


def _acceleration_limited_u(dl: NDArray[np.float64], ddl: NDArray[np.float64],
                            amax: NDArray[np.float64]) -> NDArray[np.float64]:
    """Largest u = ṡ² at each grid point for which some s̈ satisfies every |l̈_i| ≤ a_i: (K,)."""
    # s̈ interval of cable i: [A_i + B u, C_i + B u] with slope B = -l''/l', half-width a/|l'|
    half = amax[None, :] / np.abs(dl)
    slope = -ddl / dl
    # pair (i, j): A_i + B_i u <= C_j + B_j u  <=>  (B_i - B_j) u <= half_i + half_j
    db = slope[:, :, None] - slope[:, None, :]
    rhs = half[:, :, None] + half[:, None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        bound = np.where(db > 0, rhs / db, np.inf)
    return np.asarray(bound.reshape(bound.shape[0], -1).min(axis=1), dtype=np.float64)


def _sdd_bounds(dl: NDArray[np.float64], ddl: NDArray[np.float64], amax: NDArray[np.float64],
                u: float) -> tuple[float, float]:
    """[s̈_min, s̈_max] at one grid point (rows dl, ddl of shape (m,)) for a given u."""
    a = (-amax - ddl * u) / dl
    b = (amax - ddl * u) / dl
    return float(np.max(np.minimum(a, b))), float(np.min(np.maximum(a, b)))


def _kinematic_profile(lengths: NDArray[np.float64], s: NDArray[np.float64], vmax: NDArray[np.float64],
                       amax: NDArray[np.float64]
                       ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """The former timing: u = ṡ² on the sample grid from forward/backward passes; also l', l''."""
    dl = np.gradient(lengths, s, axis=0, edge_order=2)
    ddl = np.gradient(dl, s, axis=0, edge_order=2)
    dl = np.where(np.abs(dl) < _MIN_DERIVATIVE, np.where(dl < 0, -_MIN_DERIVATIVE, _MIN_DERIVATIVE), dl)
    u_max = np.minimum(np.min((vmax[None, :] / np.abs(dl)) ** 2, axis=1), _acceleration_limited_u(dl, ddl, amax))
    k_count = s.shape[0]
    ds = np.diff(s)
    u = np.empty(k_count)
    u[0] = 0.0
    for k in range(k_count - 1):                                     # forward: accelerate
        _, acc = _sdd_bounds(dl[k], ddl[k], amax, u[k])
        u[k + 1] = min(u_max[k + 1], max(0.0, u[k] + 2.0 * ds[k] * acc))
    u[-1] = 0.0
    for k in range(k_count - 2, -1, -1):                              # backward: decelerate
        dec, _ = _sdd_bounds(dl[k + 1], ddl[k + 1], amax, u[k + 1])
        u[k] = min(u[k], max(0.0, u[k + 1] - 2.0 * ds[k] * dec))
    return u, dl, ddl


# ---------------------------------------------------------------------------------- sampling
def _pose_at(grid: NDArray[np.float64], s_grid: NDArray[np.float64], s: NDArray[np.float64]) -> NDArray[np.float64]:
    k = np.clip(np.searchsorted(s_grid, s, side="right") - 1, 0, len(s_grid) - 2)
    ds = s_grid[k + 1] - s_grid[k]
    f = np.clip((s - s_grid[k]) / np.where(ds > 0, ds, 1.0), 0.0, 1.0)
    out = np.empty((s.shape[0], 7))
    out[:, :3] = grid[k, :3] + f[:, None] * (grid[k + 1, :3] - grid[k, :3])
    out[:, 3:] = slerp(grid[k, 3:], grid[k + 1, 3:], f)
    return out


class _TimeLaw:
    """s(t), ṡ(t), s̈(t) and ∫s dt of a grid profile u = ṡ² with s̈ constant per interval (exact)."""

    def __init__(self, grid: NDArray[np.float64], u: NDArray[np.float64]):
        ds = np.diff(grid)
        self.grid = grid
        self.sd = np.sqrt(np.maximum(u, 0.0))
        dt = 2.0 * ds / np.maximum(self.sd[:-1] + self.sd[1:], 1e-12)
        self.t_grid = np.concatenate([[0.0], np.cumsum(dt)])
        self.duration = float(self.t_grid[-1])
        if not (math.isfinite(self.duration) and self.duration <= _MAX_DURATION):
            raise TimingInfeasibleError(f"the time law stops inside the path (duration {self.duration:.3g} s)")
        self.sdd = (u[1:] - u[:-1]) / (2.0 * ds)
        self.dt = dt
        # ∫ s dt at the grid times (s quadratic per interval)
        piece = grid[:-1] * dt + self.sd[:-1] * dt ** 2 / 2 + self.sdd * dt ** 3 / 6
        self.int_grid = np.concatenate([[0.0], np.cumsum(piece)])

    def __call__(self, t: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64],
                                                       NDArray[np.float64], NDArray[np.intp]]:
        """(s, ṡ, s̈, ∫s, interval index) at times ``t`` (rest before 0 and after the end)."""
        T, S = self.duration, float(self.grid[-1])
        tc = np.clip(t, 0.0, T)
        k = np.clip(np.searchsorted(self.t_grid, tc, side="right") - 1, 0, self.grid.shape[0] - 2)
        tau = tc - self.t_grid[k]
        sd0, sdd = self.sd[k], self.sdd[k]
        s = np.clip(self.grid[k] + sd0 * tau + 0.5 * sdd * tau ** 2, self.grid[k], self.grid[k + 1])
        s_dot = np.clip(sd0 + sdd * tau, 0.0, None)
        s_ddot = sdd.copy()
        integral = self.int_grid[k] + self.grid[k] * tau + sd0 * tau ** 2 / 2 + sdd * tau ** 3 / 6
        after = t > T
        s_dot[(t < 0) | after] = 0.0
        s_ddot[(t < 0) | after] = 0.0
        integral = np.where(t < 0, 0.0, integral) + np.where(after, S * (t - T), 0.0)
        return s, s_dot, s_ddot, integral, k


def _sample(grid: NDArray[np.float64], u: NDArray[np.float64], rate: float, smoothing: float = 0.0
            ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.intp]]:
    """Times, s(t), ṡ(t), s̈(t) at ``rate`` Hz for u = ṡ² on ``grid`` (s̈ constant per interval).

    ``smoothing`` T_f > 0 [s] replaces s(t) by its moving average over a window T_f (the law
    starts T_f/2 earlier and ends T_f/2 later, so the duration grows by T_f): ṡ and s̈ become
    differences of ṡ and s over the window, so s̈ is continuous and the jerk ≤ Δs̈ / T_f; the
    step changes of acceleration (and so of tension) of a bang-bang law are gone."""
    law = _TimeLaw(grid, u)
    duration = law.duration + smoothing
    n_samples = int(np.floor(duration * rate + 1e-9)) + 1
    times = np.arange(n_samples) / rate
    if duration - times[-1] > 1e-9:
        times = np.append(times, duration)
    if smoothing <= 0:
        s_t, s_dot, s_ddot, _, k = law(times)
    else:
        h = 0.5 * smoothing
        t0 = times - h
        s_hi, sd_hi, _, int_hi, _ = law(t0 + h)
        s_lo, sd_lo, _, int_lo, _ = law(t0 - h)
        s_t = np.clip((int_hi - int_lo) / smoothing, 0.0, float(grid[-1]))
        s_dot = np.maximum((s_hi - s_lo) / smoothing, 0.0)
        s_ddot = (sd_hi - sd_lo) / smoothing
        s_t[0], s_dot[0] = 0.0, 0.0
        k = np.clip(np.searchsorted(grid, s_t, side="right") - 1, 0, grid.shape[0] - 2)
    s_t[-1], s_dot[-1] = grid[-1], 0.0
    return times, s_t, s_dot, s_ddot, k


# ---------------------------------------------------------------------------------- dense verification
#: Rate [Hz] of the dense check of the cable speed and acceleration limits (the controller's 1 kHz).
DENSE_CHECK_RATE = 1000.0
#: Local re-timings (TOPP-RA again with the constraints tightened where the check failed), then
#: uniform ones (the whole law slower), before the trajectory is given up as TIMING_INFEASIBLE.
LOCAL_RETIMES = 3
#: The tension band is narrowed by this times the excess found (the smoothing mixes the change in)
LOCAL_GAIN = 1.0
MAX_RETIMES = 4
#: Each re-timing stretches this much more than the checked samples need (new samples fall
#: between the old ones).
RETIME_SLACK = 0.01


def hermite_rates(times: NDArray[np.float64], positions: NDArray[np.float64], velocities: NDArray[np.float64],
                  rate: float = DENSE_CHECK_RATE) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """First and second derivative ``(K, m)`` at ``rate`` Hz of the cubic Hermite interpolation of
    sampled positions and velocities: the cable-length reference the controller follows between
    the trajectory's points (``cdpr_controller_sim``: positions by cubic Hermite)."""
    t = np.arange(0.0, float(times[-1]), 1.0 / rate)
    k = np.clip(np.searchsorted(times, t, side="right") - 1, 0, times.size - 2)
    h = (times[k + 1] - times[k])[:, None]
    x = (t - times[k])[:, None] / h
    p0, p1, v0, v1 = positions[k], positions[k + 1], velocities[k] * h, velocities[k + 1] * h
    d1 = ((6 * x * x - 6 * x) * p0 + (3 * x * x - 4 * x + 1) * v0 + (-6 * x * x + 6 * x) * p1
          + (3 * x * x - 2 * x) * v1) / h
    d2 = ((12 * x - 6) * p0 + (6 * x - 4) * v0 + (-12 * x + 6) * p1 + (6 * x - 2) * v1) / h ** 2
    return d1, d2


def limit_ratios(robot: Any, times: NDArray[np.float64], positions: NDArray[np.float64],
                 velocities: NDArray[np.float64], accelerations: NDArray[np.float64]) -> tuple[float, float]:
    """Worst |l̇|/v_max and |l̈|/a_max of a sampled cable trajectory against the robot's limits (not
    the timing's scaled ones): at the samples and, between them, along the cubic Hermite
    interpolation at :data:`DENSE_CHECK_RATE` that the controller follows."""
    speed, acc, _, _ = _limit_violations(robot, times, positions, velocities, accelerations)
    return speed, acc


def _limit_violations(robot: Any, times: NDArray[np.float64], positions: NDArray[np.float64],
                      velocities: NDArray[np.float64], accelerations: NDArray[np.float64]
                      ) -> tuple[float, float, NDArray[np.float64], NDArray[np.float64]]:
    """:func:`limit_ratios` and the instants [s] where the acceleration ratio exceeds 1, with it."""
    vmax = np.asarray(robot.cable_max_speed, dtype=np.float64)
    amax = np.asarray(robot.cable_max_acceleration, dtype=np.float64)
    v_h, a_h = hermite_rates(times, positions, velocities)
    t_h = np.arange(v_h.shape[0]) / DENSE_CHECK_RATE
    speed = max(float(np.max(np.abs(v_h) / vmax, initial=0.0)), float(np.max(np.abs(velocities) / vmax)))
    ra = np.concatenate([np.max(np.abs(a_h) / amax, axis=1, initial=0.0), np.max(np.abs(accelerations) / amax, axis=1)])
    ta = np.concatenate([t_h, times])
    over = ra > 1.0
    return speed, float(ra.max()), ta[over], ra[over]


def _tension_terms(robot: Any, plat: PlatformPath, s: NDArray[np.float64], s_dot: NDArray[np.float64],
                   s_ddot: NDArray[np.float64], lo: float, hi: float, speed_margin: float
                   ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Per facet row at path points ``s``: the dynamic part ``p`` (what a time stretch k divides
    by k²: ``F_r (a s̈ + b ṡ²) + β ṡ² Σ_S|λ|``), the room ``g_r − F_r c`` the rest demand leaves
    in [lo, hi] and the row's ``Σ_S|λ|`` (how fast g_r falls as the band narrows)."""
    poses = plat.pose(s)
    d1, d2 = plat.twist_derivatives(s)
    a, b, c = path_wrench_coefficients(robot, poses, d1, d2)
    f, g, shrink = available_wrench_facets(robot.wrench_matrix(poses, homogenized=False), lo, hi, return_shrink=True)
    dyn = a * s_ddot[:, None] + b * (s_dot ** 2)[:, None]
    p = np.einsum("nkj,nj->nk", f, dyn) + speed_margin * (s_dot ** 2)[:, None] * shrink
    return p, g - np.einsum("nkj,nj->nk", f, c), shrink


def tension_stretch(robot: Any, plat: PlatformPath, s: NDArray[np.float64], s_dot: NDArray[np.float64],
                    s_ddot: NDArray[np.float64], lo: float, hi: float, speed_margin: float) -> float:
    """The uniform time stretch k ≥ 1 after which the dynamics demand at path points ``s`` (with
    ṡ, s̈ there) has a distribution in ``[lo + β ṡ², hi − β ṡ²]``; ∞ where rest itself fails.

    Run k times slower, the same law has the demand ``c + (a s̈ + b ṡ²)/k²`` and the band
    narrows by β ṡ²/k²: with θ = 1/k², each facet row r of the band's wrench set is the linear
    condition ``θ (F_r (a s̈ + b ṡ²) + β ṡ² Σ_S|λ|) ≤ g_r − F_r c`` (room ≥ 0 where the rest demand c
    holds inside the band), so the largest θ is exact at these points."""
    p, room, _ = _tension_terms(robot, plat, s, s_dot, s_ddot, lo, hi, speed_margin)
    if np.min(room) < -1e-9:
        return math.inf
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(p > 1e-12, room / p, np.inf)
    theta = float(np.min(ratio))
    return math.inf if theta <= 0 else max(1.0, 1.0 / math.sqrt(theta))


def _windows(law: _TimeLaw, smoothing: float, t: NDArray[np.float64], grid: NDArray[np.float64]
             ) -> list[NDArray[np.intp]]:
    """Grid indices whose path points the smoothed law mixes into its value at each instant of
    ``t``: the raw law over [t − T_f, t] (see :func:`_sample`), one grid step wider each side."""
    s_hi = law(t)[0]
    s_lo = law(t - smoothing)[0]
    i0 = np.clip(np.searchsorted(grid, s_lo, side="right") - 2, 0, grid.size - 1)
    i1 = np.clip(np.searchsorted(grid, s_hi, side="left") + 1, 0, grid.size - 1)
    return [np.arange(a, b + 1) for a, b in zip(i0, i1)]


_Samples = tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64],
                 NDArray[np.float64], NDArray[np.float64]]


def _toppra_samples(prof: _Profile, rate: float, smoothing: float) -> _Samples:
    """Sample the smoothed TOPP-RA law, verify it densely and re-time until it holds.

    The moving-average smoothing mixes (s̈, ṡ²) of different path points, and TOPP-RA holds its
    constraints at its grid points only: between them, and after smoothing, a cable can exceed
    its limit (issue 22: 1.42 m/s² against 1 m/s², refused by the controller) or the demand can
    leave the tension band (the fast robot's plans fell back to [t_min, t_max] at a few samples).
    So every sampled law is checked: cable speeds and accelerations against the robot's limits
    (:func:`limit_ratios`: at the samples and along the Hermite interpolation the controller
    follows, at 1 kHz) and the planned tensions' band at every sample. Where it fails:

    1. locally (``LOCAL_RETIMES`` times): at the grid points whose path the smoothing window of
       a failing sample covers, the tension band is narrowed by the excess (× 1.5) and the
       acceleration limits scaled down by the ratio (× 1.02), and TOPP-RA solved again — the law
       elsewhere stays time-optimal;
    2. then uniformly: the whole law k times slower (u/k², smoothing window k T_f: the same
       smoothed law, k times slower; :func:`tension_stretch` is exact for the tensions), k ×
       (1 + RETIME_SLACK), until it holds (TimingInfeasibleError after MAX_RETIMES).

    Returns ``(times, poses, positions, velocities, accelerations, efforts)``."""
    robot, plat, grid = prof.robot, prof.plat, prof.grid
    lo, hi, beta = prof.lo, prof.hi, prof.speed_margin
    extra = np.zeros(grid.size)
    acc_scale = np.ones(grid.size)
    u = prof.solve()
    total = 1.0
    local = 0
    for _ in range(LOCAL_RETIMES + MAX_RETIMES + 1):
        uk, tf = u / total ** 2, smoothing * total
        times, s_t, s_dot, s_ddot, _ = _sample(grid, uk, rate, tf)
        poses = plat.pose(s_t)
        positions = robot.cable_lengths(poses)
        _, dl_t, ddl_t = plat.cable_derivatives(s_t, poses)
        velocities = dl_t * s_dot[:, None]
        accelerations = ddl_t * (s_dot ** 2)[:, None] + dl_t * s_ddot[:, None]
        velocities[0] = 0.0
        velocities[-1] = 0.0
        band = (lo + beta * s_dot ** 2, hi - beta * s_dot ** 2)
        efforts, in_band = _planned(robot, plat, poses, s_t, s_dot, s_ddot, band, (lo, hi))
        speed, acc, t_acc, r_acc = _limit_violations(robot, times, positions, velocities, accelerations)
        if speed <= 1.0 and acc <= 1.0 and np.all(in_band):
            return times, poses, positions, velocities, accelerations, efforts
        out = np.flatnonzero(~in_band)
        if local < LOCAL_RETIMES and total == 1.0 and speed <= 1.0:
            local += 1
            law = _TimeLaw(grid, u)
            if out.size:
                p, room, shrink = _tension_terms(robot, plat, s_t[out], s_dot[out], s_ddot[out], lo, hi, beta)
                with np.errstate(divide="ignore", invalid="ignore"):
                    need = np.max(np.where(shrink > 1e-12, (p - room) / shrink, 0.0), axis=1)
                more = np.zeros(grid.size)
                for idx, d in zip(_windows(law, tf, times[out], grid), need):
                    more[idx] = np.maximum(more[idx], LOCAL_GAIN * max(float(d), 0.0) + 1e-3)
                extra += more
            if t_acc.size:
                worst = np.ones(grid.size)
                for idx, r in zip(_windows(law, tf, t_acc, grid), r_acc):
                    worst[idx] = np.maximum(worst[idx], 1.02 * r)
                acc_scale /= worst
            u = prof.solve(extra, acc_scale if np.any(acc_scale < 1.0) else None)
            continue
        k = max(1.0, speed, math.sqrt(acc))
        if out.size:
            k = max(k, tension_stretch(robot, plat, s_t[out], s_dot[out], s_ddot[out], lo, hi, beta))
        if not math.isfinite(k):
            raise TimingInfeasibleError(
                f"no tension distribution in [{lo:g}, {hi:g}] N holds the platform at rest at a sampled pose "
                "between the timing grid's points: lower the tension margin or change the path")
        total *= k * (1.0 + RETIME_SLACK)
    raise TimingInfeasibleError(f"the time law still leaves a cable limit or the tension band after "
                                f"{LOCAL_RETIMES} local and {MAX_RETIMES} uniform re-timings (stretched {total:.3g}x)")


def time_parameterize(robot: Any, poses: NDArray[np.float64], *, rate: float = 100.0,
                      speed_scale: float = 0.95, acceleration_scale: float = 0.95,
                      angle_weight: float = 0.25, method: str = "toppra", tension_margin: float = 0.5,
                      grid_step: float = 0.01, smoothing_time: float = 0.1,
                      speed_margin: float = 1.0) -> CableTrajectory:
    """Rest-to-rest cable trajectory along the pose path ``poses (K, 7)`` (K ≥ 1).

    ``robot`` is a :class:`cdpr_model.RobotModel` (geometry, limits, mass properties). The
    path should be sampled densely (≤ 1 cm). ``tension_margin`` [N] narrows the tension
    bounds to ``[t_min + margin, t_max − margin]`` for the toppra constraint and the planned
    efforts; ``grid_step`` [m] is toppra's grid spacing. ``method="kinematic"`` ignores the
    tensions when timing (its efforts are then a best-effort distribution in [t_min, t_max]).
    Raises :class:`TimingInfeasibleError` when the toppra timing is infeasible.
    """
    if method not in TIMING_METHODS:
        raise CdprError(f"time_parameterize: method must be one of {TIMING_METHODS}, got {method!r}")
    lo, hi = float(robot.t_min) + tension_margin, float(robot.t_max) - tension_margin
    if not (tension_margin >= 0 and lo < hi):
        raise CdprError(f"time_parameterize: tension margin {tension_margin} N leaves no band in "
                        f"[{robot.t_min}, {robot.t_max}] N")
    poses = np.asarray(poses, dtype=np.float64)
    names = list(robot.cable_names)
    if poses.shape[0] >= 2:
        steps = pose_distance(poses[1:], poses[:-1], angle_weight)
        poses = poses[np.concatenate([[True], steps > 1e-9])]
    if poses.shape[0] < 2:
        lengths = robot.cable_lengths(poses[:1])
        z = np.zeros_like(lengths)
        band = (lo, hi) if method == "toppra" else (float(robot.t_min), float(robot.t_max))
        rest = distribute_tensions(robot.wrench_matrix(poses[:1], homogenized=False),
                                   cable_wrench_demand(robot, poses[:1]), *band, max_min=True)
        if method == "toppra" and not rest.feasible[0]:
            raise TimingInfeasibleError(f"no tension distribution in [{lo:g}, {hi:g}] N holds the platform at "
                                        f"{np.round(poses[0, :3], 4).tolist()}")
        return CableTrajectory(np.zeros(1), lengths, z, z.copy(), poses[:1].copy(), names, rest.tensions)

    s = np.concatenate([[0.0], np.cumsum(pose_distance(poses[1:], poses[:-1], angle_weight))])
    vmax = np.asarray(robot.cable_max_speed, dtype=np.float64) * speed_scale
    amax = np.asarray(robot.cable_max_acceleration, dtype=np.float64) * acceleration_scale
    plat = PlatformPath(robot, s, poses)
    if method == "toppra":
        # poses on the C² path the derivatives and tensions belong to (through every checked
        # sample, < h²κ/8 ≈ 20 µm off the straight pieces between them), verified densely
        prof = _Profile(robot, plat, vmax, amax, lo, hi, grid_step, speed_margin)
        times, traj_poses, positions, velocities, accelerations, efforts = _toppra_samples(prof, rate, smoothing_time)
        return CableTrajectory(times, positions, velocities, accelerations, traj_poses, names, efforts)
    # kinematic: the polyline (as before)
    u, dl_k, ddl_k = _kinematic_profile(robot.cable_lengths(poses), s, vmax, amax)
    times, s_t, s_dot, s_ddot, k = _sample(s, u, rate, 0.0)
    traj_poses = _pose_at(poses, s, s_t)
    positions = robot.cable_lengths(traj_poses)
    f = np.clip((s_t - s[k]) / np.diff(s)[k], 0.0, 1.0)[:, None]
    dl_t = dl_k[k] + f * (dl_k[k + 1] - dl_k[k])
    ddl_t = ddl_k[k] + f * (ddl_k[k + 1] - ddl_k[k])
    velocities = dl_t * s_dot[:, None]
    accelerations = ddl_t * (s_dot ** 2)[:, None] + dl_t * s_ddot[:, None]
    velocities[0] = 0.0
    velocities[-1] = 0.0
    efforts = planned_tensions(robot, plat, traj_poses, s_t, s_dot, s_ddot, (float(robot.t_min), float(robot.t_max)))
    return CableTrajectory(times, positions, velocities, accelerations, traj_poses, names, efforts)


def planned_tensions(robot: Any, plat: PlatformPath, poses: NDArray[np.float64], s: NDArray[np.float64],
                     s_dot: NDArray[np.float64], s_ddot: NDArray[np.float64], band: tuple[Any, Any],
                     *fallbacks: tuple[float, float]) -> NDArray[np.float64]:
    """Tensions ``(T, m)`` balancing the dynamics demand at each sample, inside ``band`` (scalars
    or per sample) where possible; the other samples get the next of ``fallbacks`` that works,
    and finally [t_min, t_max] (bounded least squares: the closest achievable). The
    distribution is :func:`cdpr_model.dynamics.distribute_tensions` with ``max_min`` (the lowest
    cables raised off the band's edge where the equilibrium allows, then closest to the middle),
    the one the controller uses for its own."""
    return _planned(robot, plat, poses, s, s_dot, s_ddot, band, *fallbacks)[0]


def _planned(robot: Any, plat: PlatformPath, poses: NDArray[np.float64], s: NDArray[np.float64],
             s_dot: NDArray[np.float64], s_ddot: NDArray[np.float64], band: tuple[Any, Any],
             *fallbacks: tuple[float, float]) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """:func:`planned_tensions` and whether each sample is inside ``band`` (the first one)."""
    d1, d2 = plat.twist_derivatives(s)
    twists = d1 * s_dot[:, None]
    rates = d1 * s_ddot[:, None] + d2 * (s_dot ** 2)[:, None]
    rates[-1] = 0.0
    demand = cable_wrench_demand(robot, poses, twists, rates)
    w_mats = robot.wrench_matrix(poses, homogenized=False)
    n = poses.shape[0]
    lo = np.broadcast_to(np.asarray(band[0], dtype=np.float64), (n,))
    hi = np.broadcast_to(np.asarray(band[1], dtype=np.float64), (n,))
    hi = np.maximum(hi, lo + 1e-6)
    dist = distribute_tensions(w_mats, demand, lo, hi, max_min=True)
    tens = dist.tensions
    in_band = dist.feasible.copy()
    bad = ~dist.feasible
    for b_lo, b_hi in (*fallbacks, (float(robot.t_min), float(robot.t_max))):
        if not np.any(bad):
            break
        wide = distribute_tensions(w_mats[bad], demand[bad], b_lo, b_hi, t_ref=0.5 * (lo[bad] + hi[bad])[:, None],
                                   max_min=True)
        idx = np.flatnonzero(bad)
        tens[idx] = wide.tensions
        bad[idx[wide.feasible]] = False
    return tens, in_band
