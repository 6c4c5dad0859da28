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


def _com_and_inertia(robot, poses: ArrayLike) -> tuple[Array, Array, Array]:
    p = as_pose_batch(poses)
    rot = rotation_matrices(p[:, 3:])
    r = rot @ np.asarray(robot.center_of_mass, dtype=np.float64)                 # (N, 3)
    inertia = rot @ np.asarray(robot.inertia, dtype=np.float64) @ rot.transpose(0, 2, 1)
    return p, r, inertia


def gravity_wrench(robot, poses: ArrayLike) -> Array:
    """Weight of the platform as a wrench about P in F_b, ``(N, 6)`` [N, N m] (turns with the CoM)."""
    _, r, _ = _com_and_inertia(robot, poses)
    f = np.array([0.0, 0.0, -float(robot.mass) * float(robot.gravity)])
    out = np.empty((r.shape[0], 6))
    out[:, :3] = f
    out[:, 3:] = np.cross(r, f)
    return out


def spatial_inertia(robot, poses: ArrayLike) -> Array:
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


def bias_wrench(robot, poses: ArrayLike, twists: ArrayLike) -> Array:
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


def cable_wrench_demand(robot, poses: ArrayLike, twists: ArrayLike | None = None,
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


def path_wrench_coefficients(robot, poses: ArrayLike, twist_1: ArrayLike, twist_2: ArrayLike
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
                            return_shrink: bool = False):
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
    null, pinv = _null_and_pinv(w)                                            # (N, m, d), W⁺ (N, m, 6)
    subsets = np.array(list(combinations(range(m), d + 1)))                   # (S, d + 1)
    lam_s = np.empty((w.shape[0], subsets.shape[0], d + 1))                  # (N, S, d + 1)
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
    f = lam_s[..., 0, None] * pinv[:, subsets[:, 0], :]                      # λ_Sᵀ W⁺_S, (N, S, 6)
    for k in range(1, d + 1):
        f += lam_s[..., k, None] * pinv[:, subsets[:, k], :]
    norm = np.linalg.norm(f, axis=2)
    good = norm > 1e-12 * np.max(norm, axis=1, keepdims=True)
    scale = np.where(good, 1.0 / np.where(good, norm, 1.0), 0.0)
    f *= scale[..., None]
    lam_s *= scale[..., None]
    mid = np.sum(lam_s * centre[subsets], axis=2)
    spread = np.sum(np.abs(lam_s) * half[subsets], axis=2)
    big = np.where(good, 0.0, 1.0)
    f_all = np.concatenate([f, -f], axis=1)
    g_all = np.concatenate([mid + spread + big, -mid + spread + big], axis=1)
    if return_shrink:
        shrink = np.sum(np.abs(lam_s), axis=2)
        return f_all, g_all, np.concatenate([shrink, shrink], axis=1)
    return f_all, g_all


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
    return np.max(np.einsum("nkj,nj->nk", f, w) - g, axis=1)


# ---------------------------------------------------------------------------------- distribution
@dataclass(frozen=True)
class Tensions:
    """Tension distributions for N points: ``tensions (N, m)`` [N], always inside the bounds;
    ``feasible (N,)`` whether they balance the wrench (``residual (N,)`` = ‖W t − w‖)."""

    tensions: Array
    feasible: NDArray[np.bool_]
    residual: Array


def distribute_tensions(w_mats: ArrayLike, wrenches: ArrayLike, lo: ArrayLike | float, hi: ArrayLike | float, *,
                        t_ref: ArrayLike | float | None = None, tolerance: float = 1e-6) -> Tensions:
    """Tensions in ``[lo, hi]`` with ``W t = w`` (raw W ``(N, 6, m)``, w ``(N, 6)``), closest to ``t_ref``.

    The improved closed form of Pott (2009): ``t = t_ref + W⁺ (w − W t_ref)``; while some
    tension leaves the box the worst is fixed at its bound and the rest re-solved (≥ 6 free
    cables). Points where that fails get a bounded least-squares solution (scipy
    ``lsq_linear``, equilibrium weighted 10⁴), which is exact whenever a solution exists.
    ``t_ref`` (scalar, ``(m,)`` or ``(N, m)``) defaults to the middle of the bounds; ``lo``/``hi``
    are scalars or ``(N,)`` (bounds that vary along a trajectory)."""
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
    pinv = np.linalg.pinv(w_mats)
    tens = ref + np.einsum("nij,nj->ni", pinv, wrenches - np.einsum("nij,nj->ni", w_mats, ref))
    tol = 1e-9 * max(1.0, float(np.max(hi_v)))
    for k in np.flatnonzero(np.any((tens < lo_v[:, None] - tol) | (tens > hi_v[:, None] + tol), axis=1)):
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


def _closed_form(w: Array, wrench: Array, ref: Array, lo: float, hi: float, tol: float) -> Array | None:
    m = w.shape[1]
    free = np.ones(m, dtype=bool)
    t = ref.copy()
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
