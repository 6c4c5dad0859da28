"""Platform dynamics and the cable tensions that produce a motion (ROS-free; planner and simulator).

Conventions (those of :meth:`RobotModel.wrench_matrix` and of the paper, eq. 2): the raw
wrench matrix ``W = [u_i; (R b_i) × u_i]`` has u_i from the exit point A_i to the anchor B_i,
so the cables exert ``−W t`` on the platform. Twists are ``ν = (ṗ, ω)``: the velocity of the
platform's reference point P and the angular velocity, both in F_b; wrenches are taken about P
in F_b. With ``r = R c`` the centre of mass relative to P (F_b) and ``I = R I_c Rᵀ`` the inertia
about the centre of mass in F_b, Newton–Euler about P reads

    M(x) ν̇ + C(x, ν) ν = −W(x) t + w_g(x),

    M = [[m 1, −m [r]×], [m [r]×, I − m [r]×[r]×]]          (spatial inertia about P)
    C(x, ν) ν = [m ω × (ω × r); ω × I ω + m r × (ω × (ω × r))]
    w_g = [m g; r × m g],  g = (0, 0, −gravity)

so the cables must provide ``W t = w_g − M ν̇ − C ν`` (:func:`cable_wrench_demand`). (Written
with the pulling direction ``−u_i`` as the wrench matrix this is the textbook
``W t = M ẍ + C ẋ − w_g``.) A motion is dynamically feasible at an instant when that wrench
lies in the *available wrench set* ``{W t : lo ≤ t ≤ hi}``, a zonotope whose facets
:func:`available_wrench_facets` lists (hyperplane shifting, Gouttefarde & Krut / Bouchard et
al.), and :func:`distribute_tensions` picks one tension vector inside the bounds.
Units: m, kg, N, N m, s.
"""
from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import lsq_linear

from .errors import CdprError
from .poses import as_pose_batch
from .rotations import rotation_matrices

Array = NDArray[np.float64]


def _skew(v: Array) -> Array:
    """``[v]×`` for ``v (N, 3)``: ``(N, 3, 3)``."""
    out = np.zeros(v.shape[:-1] + (3, 3))
    out[..., 0, 1], out[..., 0, 2] = -v[..., 2], v[..., 1]
    out[..., 1, 0], out[..., 1, 2] = v[..., 2], -v[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -v[..., 1], v[..., 0]
    return out


def _com_and_inertia(robot: Any, poses: ArrayLike) -> tuple[Array, Array, Array]:
    p = as_pose_batch(poses)
    rot = rotation_matrices(p[:, 3:])
    r = rot @ np.asarray(robot.center_of_mass, dtype=np.float64)                 # (N, 3)
    inertia = rot @ np.asarray(robot.inertia, dtype=np.float64) @ rot.transpose(0, 2, 1)
    return p, r, inertia


def gravity_wrench(robot: Any, poses: ArrayLike) -> Array:
    """Weight of the platform as a wrench about P in F_b, ``(N, 6)`` [N, N m] (turns with the CoM)."""
    _, r, _ = _com_and_inertia(robot, poses)
    f = np.array([0.0, 0.0, -float(robot.mass) * float(robot.gravity)])
    out = np.empty((r.shape[0], 6))
    out[:, :3] = f
    out[:, 3:] = np.cross(r, f)
    return out


def spatial_inertia(robot: Any, poses: ArrayLike) -> Array:
    """Spatial inertia ``M(x)`` about P in F_b for twists ``(ṗ, ω)``: ``(N, 6, 6)``, symmetric."""
    _, r, inertia = _com_and_inertia(robot, poses)
    m = float(robot.mass)
    rx = _skew(r)
    out = np.zeros((r.shape[0], 6, 6))
    out[:, :3, :3] = m * np.eye(3)
    out[:, :3, 3:] = -m * rx
    out[:, 3:, :3] = m * rx
    out[:, 3:, 3:] = inertia - m * rx @ rx
    return out


def bias_wrench(robot: Any, poses: ArrayLike, twists: ArrayLike) -> Array:
    """Velocity-product term ``C(x, ν) ν`` (centripetal, Coriolis, gyroscopic): ``(N, 6)``."""
    _, r, inertia = _com_and_inertia(robot, poses)
    nu = np.asarray(twists, dtype=np.float64).reshape(-1, 6)
    w = nu[:, 3:]
    m = float(robot.mass)
    centripetal = m * np.cross(w, np.cross(w, r))
    out = np.empty((r.shape[0], 6))
    out[:, :3] = centripetal
    out[:, 3:] = np.cross(w, np.einsum("nij,nj->ni", inertia, w)) + np.cross(r, centripetal)
    return out


def cable_wrench_demand(robot: Any, poses: ArrayLike, twists: ArrayLike | None = None,
                        twist_rates: ArrayLike | None = None) -> Array:
    """The wrench ``W t`` the cables must produce: ``w_g − M ν̇ − C(ν) ν``, ``(N, 6)``.

    ``twists``/``twist_rates`` ``(N, 6)`` default to zero (static equilibrium)."""
    out = gravity_wrench(robot, poses)
    if twist_rates is not None:
        out -= np.einsum("nij,nj->ni", spatial_inertia(robot, poses),
                         np.asarray(twist_rates, dtype=np.float64).reshape(-1, 6))
    if twists is not None:
        out -= bias_wrench(robot, poses, twists)
    return out


def path_wrench_coefficients(robot: Any, poses: ArrayLike, twist_1: ArrayLike, twist_2: ArrayLike
                             ) -> tuple[Array, Array, Array]:
    """Demand along a path x(s) as ``a s̈ + b ṡ² + c`` (each ``(N, 6)``).

    ``twist_1 = ν'(s)`` (so ν = ν' ṡ) and ``twist_2 = ν''(s)`` (so ν̇ = ν' s̈ + ν'' ṡ²);
    C(ν)ν is quadratic in ν, hence ``C(ν' ṡ) ν' ṡ = ṡ² C(ν') ν'``."""
    mass = spatial_inertia(robot, poses)
    t1 = np.asarray(twist_1, dtype=np.float64).reshape(-1, 6)
    t2 = np.asarray(twist_2, dtype=np.float64).reshape(-1, 6)
    a = -np.einsum("nij,nj->ni", mass, t1)
    b = -np.einsum("nij,nj->ni", mass, t2) - bias_wrench(robot, poses, t1)
    return a, b, gravity_wrench(robot, poses)


# ---------------------------------------------------------------------------------- feasible set
def available_wrench_facets(w_mats: ArrayLike, lo: ArrayLike | float, hi: ArrayLike | float, *,
                            return_shrink: bool = False) -> tuple[Array, ...]:
    """H-representation ``F w ≤ g`` of ``{W t : lo ≤ t ≤ hi}`` for raw wrench matrices ``(N, 6, m)``.

    The set is a zonotope; each facet normal n is orthogonal to 5 columns of W (hyperplane
    shifting). Computed in tension space: ``λ = Wᵀ n`` vanishes on those 5 cables and is
    orthogonal to the null space ``N`` of W (``m × d``, d = m − 6), so on the other d + 1
    cables S it is the generalized cross product of the rows ``N_S`` (for m = 8 a 3-D cross
    product). The facet pair is ``± λ_Sᵀ (W⁺ w)_S ≤ ± λ_S·t_c + |λ_S|·ρ`` (t_c the box centre,
    ρ its half-widths), i.e. ``F = ± λᵀ W⁺``: 2·C(m, d + 1) rows, exact (a degenerate S gives a
    trivially true row). Rows are scaled to unit norm in wrench space. Returns
    ``F (N, k, 6)``, ``g (N, k)`` and, with ``return_shrink``, ``Σ_S |λ_i|`` ``(N, k)``: narrowing
    the box by δ on both sides lowers every g by ``δ Σ_S |λ_i|`` (used for a speed-dependent
    margin). W must have rank 6 (true wherever the pose is not singular).
    """
    w = np.asarray(w_mats, dtype=np.float64)
    if w.ndim != 3 or w.shape[1] != 6 or w.shape[2] < 6:          # m = 6: a parallelotope, d = 0
        raise CdprError(f"available_wrench_facets: need W (N, 6, m >= 6), got {w.shape}", code="BAD_WRENCH_MATRIX")
    _, _, m = w.shape
    d = m - 6
    lo_v = np.broadcast_to(np.asarray(lo, dtype=np.float64), (m,))
    hi_v = np.broadcast_to(np.asarray(hi, dtype=np.float64), (m,))
    centre, half = 0.5 * (lo_v + hi_v), 0.5 * (hi_v - lo_v)
    f, lam_s, subsets, good = _facet_normals(w)
    mid = np.sum(lam_s * centre[subsets], axis=2)
    spread = np.sum(np.abs(lam_s) * half[subsets], axis=2)
    big = np.where(good, 0.0, 1.0)
    f_all = np.concatenate([f, -f], axis=1)
    g_all = np.concatenate([mid + spread + big, -mid + spread + big], axis=1)
    if return_shrink:
        shrink = np.sum(np.abs(lam_s), axis=2)
        return f_all, g_all, np.concatenate([shrink, shrink], axis=1)
    return f_all, g_all


def _wrench_stack(w_mats: ArrayLike, who: str) -> Array:
    w = np.asarray(w_mats, dtype=np.float64)
    if w.ndim != 3 or w.shape[1] != 6 or w.shape[2] < 7:
        raise CdprError(f"{who}: need W (N, 6, m >= 7), got {w.shape}")
    return w


def _subset_weights(null: Array) -> tuple[Array, NDArray[np.intp]]:
    """``λ_S (N, S, d + 1)``: for each subset S of d + 1 cables (``subsets (S, d + 1)``) the
    generalized cross product of the null-space rows ``N_S`` (a vector orthogonal to the null
    space, zero outside S); for m = 8 a 3-D cross product."""
    _, m, d = null.shape
    subsets = np.array(list(combinations(range(m), d + 1)))                   # (S, d + 1)
    lam_s = np.empty((null.shape[0], subsets.shape[0], d + 1))               # (N, S, d + 1)
    if d == 2:                           # m = 8, the usual case: the 3-D cross product, explicitly
        na, nb, nc = (null[:, subsets[:, k], :] for k in range(3))            # (N, S, 2) each
        lam_s[..., 0] = nb[..., 0] * nc[..., 1] - nb[..., 1] * nc[..., 0]
        lam_s[..., 1] = -(na[..., 0] * nc[..., 1] - na[..., 1] * nc[..., 0])
        lam_s[..., 2] = na[..., 0] * nb[..., 1] - na[..., 1] * nb[..., 0]
    else:
        rows_s = null[:, subsets, :]                                          # (N, S, d + 1, d)
        idx = np.arange(d + 1)
        for k in range(d + 1):
            minor = rows_s[:, :, idx != k, :]
            det = minor[..., 0, 0] if d == 1 else np.linalg.det(minor)
            lam_s[..., k] = (-1.0) ** k * det
    return lam_s, subsets


def _facet_normals(w: Array) -> tuple[Array, Array, NDArray[np.intp], NDArray[np.bool_]]:
    """The zonotope's facet normals, independent of the tension box: ``f (N, S, 6)`` unit rows
    (zero where degenerate), the tension-space weights ``λ_S (N, S, d + 1)`` on the cables
    ``subsets (S, d + 1)`` scaled alike, and ``good (N, S)`` (non-degenerate). For the box
    [lo, hi] the facet pair is ``± f w ≤ ± λ_S·t_c + |λ_S|·ρ`` (see available_wrench_facets)."""
    d = w.shape[2] - 6
    null, pinv = _null_and_pinv(w)                                            # (N, m, d), W⁺ (N, m, 6)
    lam_s, subsets = _subset_weights(null)
    f = lam_s[..., 0, None] * pinv[:, subsets[:, 0], :]                      # λ_Sᵀ W⁺_S, (N, S, 6)
    for k in range(1, d + 1):
        f += lam_s[..., k, None] * pinv[:, subsets[:, k], :]
    norm = np.linalg.norm(f, axis=2)
    good = norm > 1e-12 * np.max(norm, axis=1, keepdims=True)
    scale = np.where(good, 1.0 / np.where(good, norm, 1.0), 0.0)
    f *= scale[..., None]
    lam_s *= scale[..., None]
    return f, lam_s, subsets, good


def max_min_tension(w_mats: ArrayLike, wrenches: ArrayLike, hi: ArrayLike | float) -> Array:
    """The largest τ such that some tensions ``τ ≤ t ≤ hi`` give ``W t = w``: ``(N,)`` [N]
    (−inf where even τ = −∞ fails, i.e. no t ≤ hi balances w).

    Exact and vectorized, from the facets of the available wrench set: for the box [τ, hi] on
    every cable, the facet pair of a cable subset S reads ``σ λ_S·t_p ≤ hi (σΛ + A)/2 +
    τ (σΛ − A)/2`` (t_p any solution of W t = w, Λ = Σ_S λ_i, A = Σ_S |λ_i|, σ = ±1), an upper
    bound on τ wherever A > σΛ; τ* is the smallest of them (and hi). This is the LP "maximize
    the minimum tension" (tested against scipy's linprog)."""
    w = _wrench_stack(w_mats, "max_min_tension")
    wr = np.asarray(wrenches, dtype=np.float64).reshape(-1, 6)
    null, pinv = _null_and_pinv(w)
    return _max_min_from_null(null, np.einsum("nij,nj->ni", pinv, wr), hi)


def _max_min_from_null(null: Array, t_p: Array, hi: ArrayLike | float) -> Array:
    """:func:`max_min_tension` from an orthonormal null basis ``(N, m, d)`` and a particular
    solution ``t_p (N, m)`` (the facet weights λ_S need no wrench-space normal)."""
    n, m, d = null.shape
    hi_v = np.broadcast_to(np.asarray(hi, dtype=np.float64), (n,))
    lam_s, subsets = _subset_weights(null)
    size = np.sum(np.abs(lam_s), axis=2)                                      # A = Σ_S |λ_i|  (N, S)
    good = size > 1e-12 * np.max(size, axis=1, keepdims=True)
    big_l = np.sum(lam_s, axis=2)                                             # Λ
    lt = np.sum(lam_s * t_p[:, subsets], axis=2)                              # λ_S · t_p
    tau = hi_v.copy()
    for sigma in (1.0, -1.0):
        slope = 0.5 * (size - sigma * big_l)                                  # ≥ 0: τ's coefficient, negated
        rhs = 0.5 * hi_v[:, None] * (sigma * big_l + size) - sigma * lt
        active = good & (slope > 1e-12 * size)
        with np.errstate(divide="ignore", invalid="ignore"):
            bound = np.where(active, rhs / np.where(active, slope, 1.0), np.inf)
        tau = np.minimum(tau, bound.min(axis=1))
        # rows that do not depend on τ (all λ_S of one sign): violated = no t ≤ hi balances w
        fixed = good & ~active & (rhs < -1e-9 * size * (1.0 + np.abs(hi_v))[:, None])
        tau = np.where(fixed.any(axis=1), -np.inf, tau)
    return np.asarray(tau, dtype=np.float64)


def _null_and_pinv(w: Array) -> tuple[Array, Array]:
    """An orthonormal null-space basis ``(N, m, d)`` and the pseudo-inverse ``W⁺ (N, m, 6)`` of
    raw wrench matrices ``(N, 6, m)``, by the complete QR of Wᵀ = [Q₁ Q₂] [R₁; 0]: null = Q₂,
    W⁺ = Q₁ R₁⁻ᵀ (3-4x cheaper than the SVD for the timing's hundreds of 6 × 8 matrices). Falls
    back to the SVD where R₁ is singular (a pose where W loses rank; the facets are then
    meaningless either way, as before)."""
    q, r = np.linalg.qr(w.transpose(0, 2, 1), mode="complete")               # q (N, m, m), r (N, m, 6)
    try:
        pinv = np.linalg.solve(r[:, :6, :], q[:, :, :6].transpose(0, 2, 1)).transpose(0, 2, 1)
    except np.linalg.LinAlgError:
        u, sv, vt = np.linalg.svd(w)                                          # vt (N, m, m)
        return (vt[:, 6:, :].transpose(0, 2, 1),
                np.einsum("nji,nj,nkj->nik", vt[:, :6, :], 1.0 / sv, u))
    return q[:, :, 6:], pinv


def wrench_feasibility(w_mats: ArrayLike, wrenches: ArrayLike, lo: ArrayLike | float,
                       hi: ArrayLike | float) -> Array:
    """Largest facet violation ``max(F w − g)`` per point, ``(N,)``: ≤ 0 iff some t in [lo, hi]
    gives ``W t = w`` (units: N along the unit facet normal)."""
    f, g = available_wrench_facets(w_mats, lo, hi)
    w = np.asarray(wrenches, dtype=np.float64).reshape(-1, 6)
    return np.asarray(np.max(np.einsum("nkj,nj->nk", f, w) - g, axis=1), dtype=np.float64)


# ---------------------------------------------------------------------------------- distribution
@dataclass(frozen=True)
class Tensions:
    """Tension distributions for N points: ``tensions (N, m)`` [N], always inside the bounds;
    ``feasible (N,)`` whether they balance the wrench (``residual (N,)`` = ‖W t − w‖)."""

    tensions: Array
    feasible: NDArray[np.bool_]
    residual: Array


#: The ``max_min`` distribution raises its lower bound to lo + min(share · (τ* − lo), zone ·
#: (hi − lo)), τ* the LP's largest minimum tension: ``MAX_MIN_SHARE`` of the possible raise (the
#: rest keeps the second stage strictly inside a set that varies continuously along a path), at
#: most ``MAX_MIN_ZONE`` of the band (beyond it no cable is near the edge: the distribution
#: closest to the reference is kept, and τ* is not even computed).
MAX_MIN_SHARE = 0.95
MAX_MIN_ZONE = 0.05


def distribute_tensions(w_mats: ArrayLike, wrenches: ArrayLike, lo: ArrayLike | float, hi: ArrayLike | float, *,
                        t_ref: ArrayLike | float | None = None, tolerance: float = 1e-6,
                        max_min: bool = False) -> Tensions:
    """Tensions in ``[lo, hi]`` with ``W t = w`` (raw W ``(N, 6, m)``, w ``(N, 6)``), closest to ``t_ref``.

    ``t = t_ref + W⁺ (w − W t_ref)`` where that is inside the box (the minimum-norm correction).
    Elsewhere, for m = 8 (a 2-D null space N: t = t_p + N z, and ‖t − t_ref‖² = ‖t_p − t_ref‖²
    + ‖z‖²) the exact closest point: the projection of z = 0 onto the polygon the box cuts in
    the null space (vectorized over the points: candidates on the 16 edges and at their
    pairwise vertices); for other m the improved closed form of Pott (2009) (the worst tension
    fixed at its bound, the rest re-solved). Points where those fail get a bounded
    least-squares solution (scipy ``lsq_linear``, equilibrium weighted 10⁴), which is exact
    whenever a solution exists. ``t_ref`` (scalar, ``(m,)`` or ``(N, m)``) defaults to the middle
    of the bounds; ``lo``/``hi`` are scalars or ``(N,)`` (bounds that vary along a trajectory).

    ``max_min=True`` (the planner's and the controller's distribution, issue 22): where a
    tension of that solution is within ``MAX_MIN_ZONE`` of the band from lo, the lower bound is
    raised towards the largest minimum tension the equilibrium allows (τ* =
    :func:`max_min_tension`), to ``lo + min(MAX_MIN_SHARE (τ* − lo), MAX_MIN_ZONE (hi − lo))``,
    and the distribution closest to ``t_ref`` is taken inside that: cables the plain solution
    leaves on lo (a platform on the floor: 1.5 N where 2.07 N is possible) keep a distance to
    the edge for the elastic cables' ripple. ``feasible`` refers to [lo, hi]."""
    w_mats = np.asarray(w_mats, dtype=np.float64)
    wrenches = np.asarray(wrenches, dtype=np.float64)
    if w_mats.ndim != 3 or w_mats.shape[1] != 6 or wrenches.shape != (w_mats.shape[0], 6):
        raise CdprError(f"distribute_tensions: need W (N, 6, m) and w (N, 6), got {w_mats.shape}, {wrenches.shape}")
    n, _, m = w_mats.shape
    lo_v = np.broadcast_to(np.asarray(lo, dtype=np.float64), (n,))
    hi_v = np.broadcast_to(np.asarray(hi, dtype=np.float64), (n,))
    if not np.all(lo_v < hi_v):
        raise CdprError(f"distribute_tensions: empty tension interval [{np.max(lo_v)}, {np.min(hi_v)}]")
    ref = np.broadcast_to(np.asarray(0.5 * (lo_v + hi_v)[:, None] if t_ref is None else t_ref,
                                     dtype=np.float64), (n, m)).copy()
    out = _closest_in_box(w_mats, wrenches, ref, lo_v, hi_v, tolerance)
    if not max_min or m < 7:
        return out
    zone = MAX_MIN_ZONE * (hi_v - lo_v)
    near = np.flatnonzero(out.feasible & (np.min(out.tensions, axis=1) < lo_v + zone))
    if near.size == 0:
        return out
    null, pinv = _null_and_pinv(w_mats[near])
    tau = _max_min_from_null(null, np.einsum("nij,nj->ni", pinv, wrenches[near]), hi_v[near])
    raise_by = np.where(np.isfinite(tau), np.minimum(MAX_MIN_SHARE * (tau - lo_v[near]), zone[near]), 0.0)
    up = raise_by > 1e-9 * np.maximum(1.0, np.abs(hi_v[near]))
    idx = near[up]
    if idx.size == 0:
        return out
    high = _closest_in_box(w_mats[idx], wrenches[idx], ref[idx], lo_v[idx] + raise_by[up], hi_v[idx], tolerance)
    keep = idx[high.feasible]
    tens, res = out.tensions.copy(), out.residual.copy()
    tens[keep], res[keep] = high.tensions[high.feasible], high.residual[high.feasible]
    return Tensions(tensions=tens, feasible=out.feasible, residual=res)


def _closest_in_box(w_mats: Array, wrenches: Array, ref: Array, lo_v: Array, hi_v: Array,
                    tolerance: float) -> Tensions:
    """:func:`distribute_tensions` without the ``max_min`` stage (arrays already checked)."""
    n, _, m = w_mats.shape
    null, pinv = _null_and_pinv(w_mats)
    tens = ref + np.einsum("nij,nj->ni", pinv, wrenches - np.einsum("nij,nj->ni", w_mats, ref))
    tol = 1e-9 * max(1.0, float(np.max(hi_v)))
    todo = np.flatnonzero(np.any((tens < lo_v[:, None] - tol) | (tens > hi_v[:, None] + tol), axis=1))
    if todo.size and m == 8:
        z, ok = _project_null_2d(tens[todo], null[todo], lo_v[todo], hi_v[todo], tol)
        tens[todo[ok]] = tens[todo[ok]] + np.einsum("nij,nj->ni", null[todo[ok]], z[ok])
        todo = todo[~ok]
    for k in todo:
        lk, hk = float(lo_v[k]), float(hi_v[k])
        t = _closed_form(w_mats[k], wrenches[k], ref[k], lk, hk, tol)
        if t is None:
            a = np.vstack([1e4 * w_mats[k], np.eye(m)])
            b = np.concatenate([1e4 * wrenches[k], ref[k]])
            t = lsq_linear(a, b, bounds=(np.full(m, lk), np.full(m, hk)), method="bvls", tol=1e-12).x
        tens[k] = t
    tens = np.clip(tens, lo_v[:, None], hi_v[:, None])
    residual = np.linalg.norm(np.einsum("nij,nj->ni", w_mats, tens) - wrenches, axis=1)
    feasible = residual <= tolerance * (1.0 + np.linalg.norm(wrenches, axis=1)) * 1e3
    return Tensions(tensions=tens, feasible=feasible, residual=residual)


#: Edge pairs of the 16 half-planes (8 cables × 2 bounds) of the 2-D null-space polygon.
_PAIRS_16 = np.array(list(combinations(range(16), 2)))
#: Candidates checked at a time, nearest first, by :func:`_project_null_2d`.
_CHUNK = 8


def _project_null_2d(t_p: Array, null: Array, lo: Array, hi: Array, tol: float
                     ) -> tuple[Array, NDArray[np.bool_]]:
    """The smallest z ``(K, 2)`` with ``lo ≤ t_p + N z ≤ hi`` (rows ``t_p (K, 8)``, ``N (K, 8, 2)``
    orthonormal), i.e. the projection of 0 onto the polygon ``A z ≤ b`` (16 half-planes): the
    nearest feasible point among the projections onto each edge line and the pairwise
    intersections (the optimum is one of them when 0 is outside). ``ok`` False where the
    polygon is empty (up to ``tol``)."""
    ax = np.concatenate([-null[..., 0], null[..., 0]], axis=1)                # (K, 16): a_j = (ax, ay)
    ay = np.concatenate([-null[..., 1], null[..., 1]], axis=1)
    b = np.concatenate([t_p - lo[:, None], hi[:, None] - t_p], axis=1)        # (K, 16)
    nrm2 = ax * ax + ay * ay
    i1, i2 = _PAIRS_16[:, 0], _PAIRS_16[:, 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = b / np.where(nrm2 > 1e-24, nrm2, np.inf)
        det = ax[:, i1] * ay[:, i2] - ay[:, i1] * ax[:, i2]                   # (K, 120)
        okd = np.abs(det) > 1e-12 * np.sqrt(nrm2[:, i1] * nrm2[:, i2])
        inv = np.where(okd, 1.0 / np.where(okd, det, 1.0), np.nan)
        cx = np.concatenate([ax * scale, (b[:, i1] * ay[:, i2] - b[:, i2] * ay[:, i1]) * inv], axis=1)   # (K, 136)
        cy = np.concatenate([ay * scale, (ax[:, i1] * b[:, i2] - ax[:, i2] * b[:, i1]) * inv], axis=1)
    dist = cx * cx + cy * cy
    dist[~(np.isfinite(dist))] = np.inf
    # nearest candidates first: the optimum is the nearest feasible one, usually among the first
    order = np.argsort(dist, axis=1)
    k_rows = np.arange(cx.shape[0])
    z = np.full((cx.shape[0], 2), np.nan)
    found = np.zeros(cx.shape[0], dtype=bool)
    for lo_c in range(0, order.shape[1], _CHUNK):
        rows = k_rows[~found]
        if rows.size == 0:
            break
        sel = order[rows, lo_c:lo_c + _CHUNK]                                 # (R, C)
        px, py = cx[rows[:, None], sel], cy[rows[:, None], sel]
        viol = px[:, :, None] * ax[rows, None, :] + py[:, :, None] * ay[rows, None, :] - b[rows, None, :]
        feas = (viol.max(axis=2) <= tol) & np.isfinite(dist[rows[:, None], sel])
        hit = feas.any(axis=1)
        first = np.argmax(feas, axis=1)
        r_hit = rows[hit]
        z[r_hit, 0] = px[hit, first[hit]]
        z[r_hit, 1] = py[hit, first[hit]]
        found[r_hit] = True
    return z, found


def _closed_form(w: Array, wrench: Array, ref: Array, lo: float, hi: float, tol: float) -> Array | None:
    m = w.shape[1]
    free = np.ones(m, dtype=bool)
    t: Array = np.array(ref, dtype=np.float64)
    for _ in range(m - 5):
        idx = np.flatnonzero(free)
        fixed = w[:, ~free] @ t[~free]
        a = w[:, idx]
        t_free = ref[idx] + np.linalg.pinv(a) @ (wrench - fixed - a @ ref[idx])
        if np.linalg.norm(a @ t_free + fixed - wrench) > 1e-6 * (1.0 + np.linalg.norm(wrench)):
            return None
        t[idx] = t_free
        viol = np.maximum(lo - t_free, t_free - hi)
        if np.all(viol <= tol):
            return t
        if idx.size <= 6:
            return None
        j = idx[int(np.argmax(viol))]
        t[j] = lo if t[j] < lo else hi
        free[j] = False
    return None
