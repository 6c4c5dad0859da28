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

        class _CablePath(tp.interpolator.AbstractGeometricPath):  # type: ignore[misc, name-defined]
            platform = outer

            _cache: tuple[bytes, tuple[Any, ...]] | None = None

            def __call__(self, path_positions: Any, order: int = 0) -> Any:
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


def _prune_rows(f: NDArray[np.float64], g: NDArray[np.float64], a: NDArray[np.float64], b: NDArray[np.float64], c: NDArray[np.float64], u_abs: NDArray[np.float64], x_hi: NDArray[np.float64]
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

    class TensionConstraint(tp.constraint.LinearConstraint):  # type: ignore[misc, name-defined]
        def __init__(self) -> None:
            super().__init__()
            self.set_discretization_type(tp.constraint.DiscretizationType.Interpolation)
            self.dof = 7
            self._format_string = (f"    Tension bounds: [{lo} + {speed_margin} sd^2, {hi} - {speed_margin} sd^2] N "
                                   "through the platform dynamics\n")

        def compute_constraint_params(self, path: Any, gridpoints: Any, *args: Any, **kwargs: Any) -> Any:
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


def _rest_excess(f: NDArray[np.float64], g: NDArray[np.float64], robot: Any, poses: NDArray[np.float64]) -> NDArray[np.float64]:
    out: NDArray[np.float64] = np.max(np.einsum("nkj,nj->nk", f, cable_wrench_demand(robot, poses)) - g, axis=1)
    return out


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
def _toppra_profile(robot: Any, plat: PlatformPath, vmax: NDArray[np.float64], amax: NDArray[np.float64], lo: float, hi: float, grid_step: float,
                    speed_margin: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Grid s and ṡ² at its points (rest to rest) from TOPP-RA, or TimingInfeasibleError."""
    tp = _toppra()
    length = plat.length
    n = int(min(4000, max(20, math.ceil(length / grid_step)))) + 1
    grid = np.linspace(0.0, length, n)
    poses = plat.pose(grid)
    w_mats = robot.wrench_matrix(poses, homogenized=False)
    f, g, shrink = available_wrench_facets(w_mats, lo, hi, return_shrink=True)
    rest = _rest_excess(f, g, robot, poses)
    if np.any(rest > 0):
        k = int(np.argmax(rest > 0))
        raise TimingInfeasibleError(
            f"no tension distribution in [{lo:g}, {hi:g}] N holds the platform at rest at s = {grid[k]:.3f} m "
            f"(pose {np.round(poses[k, :3], 4).tolist()}): lower the tension margin or change the path")
    path = plat.toppra_path()
    # (s̈, ṡ²) box per grid point implied by the cable limits: ṡ² ≤ min (v/|l'|)², and any one
    # cable bounds |s̈| by (a + |l''| ṡ²_max)/|l'| (the tightest over the cables is kept).
    dl = np.maximum(np.abs(path(grid, 1)), _MIN_DERIVATIVE)
    ddl = np.abs(path(grid, 2))
    x_hi = np.min((vmax[None, :] / dl) ** 2, axis=1)
    u_abs = np.min((amax[None, :] + ddl * x_hi[:, None]) / dl, axis=1)
    constraints = [
        tp.constraint.JointVelocityConstraint(np.column_stack([-vmax, vmax])),
        tp.constraint.JointAccelerationConstraint(np.column_stack([-amax, amax]),
                                                  discretization_scheme=tp.constraint.DiscretizationType.Interpolation),
        tension_constraint(robot, lo, hi, speed_margin, (f, g, shrink), (u_abs, x_hi)),
    ]
    algo = tp.algorithm.TOPPRA(constraints, path, gridpoints=grid, solver_wrapper="seidel")
    _, sd, _ = algo.compute_parameterization(0.0, 0.0)
    if sd is None or not np.all(np.isfinite(sd)):
        raise TimingInfeasibleError(
            f"TOPP-RA found no time law within the cable limits and the tension band [{lo:g}, {hi:g}] N "
            f"({algo.problem_data.return_code.value})")
    return grid, np.maximum(np.asarray(sd, dtype=np.float64), 0.0) ** 2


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
    out: NDArray[np.float64] = bound.reshape(bound.shape[0], -1).min(axis=1)
    return out


def _sdd_bounds(dl: NDArray[np.float64], ddl: NDArray[np.float64], amax: NDArray[np.float64],
                u: float) -> tuple[float, float]:
    """[s̈_min, s̈_max] at one grid point (rows dl, ddl of shape (m,)) for a given u."""
    a = (-amax - ddl * u) / dl
    b = (amax - ddl * u) / dl
    return float(np.max(np.minimum(a, b))), float(np.min(np.maximum(a, b)))


def _kinematic_profile(lengths: NDArray[np.float64], s: NDArray[np.float64], vmax: NDArray[np.float64], amax: NDArray[np.float64]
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

    def __call__(self, t: NDArray[np.float64]) -> tuple[Any, ...]:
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
        band: tuple[Any, Any] = (lo, hi) if method == "toppra" else (float(robot.t_min), float(robot.t_max))
        rest = distribute_tensions(robot.wrench_matrix(poses[:1], homogenized=False),
                                   cable_wrench_demand(robot, poses[:1]), *band)
        if method == "toppra" and not rest.feasible[0]:
            raise TimingInfeasibleError(f"no tension distribution in [{lo:g}, {hi:g}] N holds the platform at "
                                        f"{np.round(poses[0, :3], 4).tolist()}")
        return CableTrajectory(np.zeros(1), lengths, z, z.copy(), poses[:1].copy(), names, rest.tensions)

    s = np.concatenate([[0.0], np.cumsum(pose_distance(poses[1:], poses[:-1], angle_weight))])
    vmax = np.asarray(robot.cable_max_speed, dtype=np.float64) * speed_scale
    amax = np.asarray(robot.cable_max_acceleration, dtype=np.float64) * acceleration_scale
    plat = PlatformPath(robot, s, poses)
    if method == "toppra":
        grid, u = _toppra_profile(robot, plat, vmax, amax, lo, hi, grid_step, speed_margin)
    else:
        grid = s
        u, dl_k, ddl_k = _kinematic_profile(robot.cable_lengths(poses), s, vmax, amax)
    times, s_t, s_dot, s_ddot, k = _sample(grid, u, rate, smoothing_time if method == "toppra" else 0.0)
    # toppra: poses on the C² path the derivatives and tensions belong to (through every checked
    # sample, < h²κ/8 ≈ 20 µm off the straight pieces between them); kinematic: the polyline (as before)
    traj_poses = plat.pose(s_t) if method == "toppra" else _pose_at(poses, s, s_t)
    positions = robot.cable_lengths(traj_poses)
    if method == "toppra":
        _, dl_t, ddl_t = plat.cable_derivatives(s_t, traj_poses)
    else:
        f = np.clip((s_t - s[k]) / np.diff(s)[k], 0.0, 1.0)[:, None]
        dl_t = dl_k[k] + f * (dl_k[k + 1] - dl_k[k])
        ddl_t = ddl_k[k] + f * (ddl_k[k + 1] - ddl_k[k])
    velocities = dl_t * s_dot[:, None]
    accelerations = ddl_t * (s_dot ** 2)[:, None] + dl_t * s_ddot[:, None]
    velocities[0] = 0.0
    velocities[-1] = 0.0
    if method == "toppra":
        band = (lo + speed_margin * s_dot ** 2, hi - speed_margin * s_dot ** 2)
    else:
        band = (float(robot.t_min), float(robot.t_max))
    efforts = planned_tensions(robot, plat, traj_poses, s_t, s_dot, s_ddot, band, (lo, hi))
    return CableTrajectory(times, positions, velocities, accelerations, traj_poses, names, efforts)


def planned_tensions(robot: Any, plat: PlatformPath, poses: NDArray[np.float64], s: NDArray[np.float64],
                     s_dot: NDArray[np.float64], s_ddot: NDArray[np.float64], band: tuple[Any, Any],
                     *fallbacks: tuple[float, float]) -> NDArray[np.float64]:
    """Tensions ``(T, m)`` balancing the dynamics demand at each sample, inside ``band`` (scalars
    or per sample) where possible; the other samples get the next of ``fallbacks`` that works,
    and finally [t_min, t_max] (bounded least squares: the closest achievable)."""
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
    dist = distribute_tensions(w_mats, demand, lo, hi)
    tens = dist.tensions
    bad = ~dist.feasible
    for b_lo, b_hi in (*fallbacks, (float(robot.t_min), float(robot.t_max))):
        if not np.any(bad):
            break
        wide = distribute_tensions(w_mats[bad], demand[bad], b_lo, b_hi, t_ref=0.5 * (lo[bad] + hi[bad])[:, None])
        idx = np.flatnonzero(bad)
        tens[idx] = wide.tensions
        bad[idx[wide.feasible]] = False
    return tens
