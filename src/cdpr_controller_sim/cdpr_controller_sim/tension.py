"""Feasible cable-tension distributions for the controller's gravity feed-forward.

Problem: find ``t`` with ``W t = w`` and ``t_min <= t <= t_max`` where ``W`` is the *raw*
(non-homogenized) wrench matrix ``[u_i; (R b_i) x u_i]`` (u_i from exit point A_i to anchor
B_i) and ``w`` the external wrench that the cables must balance: for a platform at rest,
its weight ``[m g; (R c) x m g]`` about the platform's reference point (paper eq. 2,
``-W t + w_e = 0``).

Method: the *improved closed form* of Pott (2009): the minimum-norm correction around a
reference tension ``t_ref`` (``t = t_ref + W⁺ (w - W t_ref)``), and while some tension
leaves the box, the worst one is fixed at its bound and the rest re-solved with one cable
fewer (needs >= 6 free cables). When that fails we fall back to a bounded least-squares
problem (scipy ``lsq_linear``) with the equilibrium heavily weighted, which finds a
feasible point whenever one exists up to the residual tolerance. Units: N, N m.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import lsq_linear

from cdpr_model import RobotModel, as_pose_batch, rotation_matrices
from cdpr_model.errors import CdprError

#: Equilibrium residual [N, N m] below which a distribution is accepted as exact.
RESIDUAL_TOLERANCE = 1e-6


class InfeasibleTensionError(CdprError):
    """No tension vector inside [t_min, t_max] balances the wrench at some pose."""

    code = "NOT_WRENCH_FEASIBLE"


@dataclass(frozen=True)
class TensionDistribution:
    """Result of :func:`feasible_tensions` for ``N`` poses.

    ``tensions (N, m)`` [N]; ``feasible (N,)`` whether the equilibrium holds within the
    bounds; ``residual (N,)`` the equilibrium error ‖W t - w‖ [N, N m] of the returned
    (always bound-respecting) tensions.
    """

    tensions: NDArray[np.float64]
    feasible: NDArray[np.bool_]
    residual: NDArray[np.float64]


def raw_wrench_matrices(robot: RobotModel, poses: ArrayLike) -> NDArray[np.float64]:
    """Non-homogenized wrench matrices ``(N, 6, m)`` (moments in N m per N of tension)."""
    return robot.wrench_matrix(poses, homogenized=False)


def gravity_wrenches(robot: RobotModel, poses: ArrayLike) -> NDArray[np.float64]:
    """Weight of the platform as a wrench ``(N, 6)`` [N, N m] about its reference point, F_b.

    Unlike ``RobotModel.weight_wrench`` this rotates the centre of mass with the pose.
    """
    p = as_pose_batch(poses)
    rot = rotation_matrices(p[:, 3:])
    f = np.array([0.0, 0.0, -robot.mass * robot.gravity])
    rc = rot @ np.asarray(robot.center_of_mass, dtype=np.float64)
    out = np.empty((p.shape[0], 6))
    out[:, :3] = f
    out[:, 3:] = np.cross(rc, f)
    return out


def _closed_form_one(w_mat: NDArray[np.float64], wrench: NDArray[np.float64], t_ref: NDArray[np.float64],
                     t_min: float, t_max: float) -> NDArray[np.float64] | None:
    m = w_mat.shape[1]
    free = np.ones(m, dtype=bool)
    t = t_ref.copy()
    tol = 1e-9 * max(1.0, t_max)
    for _ in range(m - 5):
        idx = np.flatnonzero(free)
        fixed_wrench = w_mat[:, ~free] @ t[~free]
        a = w_mat[:, idx]
        rhs = wrench - fixed_wrench - a @ t_ref[idx]
        t_free = t_ref[idx] + np.linalg.pinv(a) @ rhs
        if np.linalg.norm(a @ t_free + fixed_wrench - wrench) > 1e-6 * (1.0 + np.linalg.norm(wrench)):
            return None    # the remaining cables no longer span the wrench space
        viol = np.maximum(t_min - t_free, t_free - t_max)
        t[idx] = t_free
        if np.all(viol <= tol):
            return t
        if idx.size <= 6:
            return None
        worst = int(np.argmax(viol))
        j = idx[worst]
        t[j] = t_min if t_free[worst] < t_min else t_max
        free[j] = False
    return None


def _bounded_least_squares(w_mat: NDArray[np.float64], wrench: NDArray[np.float64], t_ref: NDArray[np.float64],
                           t_min: float, t_max: float) -> NDArray[np.float64]:
    m = w_mat.shape[1]
    # The equilibrium dominates; the small identity block picks the point closest to t_ref.
    weight = 1e4
    a = np.vstack([weight * w_mat, np.eye(m)])
    b = np.concatenate([weight * wrench, t_ref])
    res = lsq_linear(a, b, bounds=(np.full(m, t_min), np.full(m, t_max)), method="bvls", tol=1e-12)
    return np.clip(res.x, t_min, t_max)


def distribute(w_mats: ArrayLike, wrenches: ArrayLike, t_min: float, t_max: float,
               t_ref: ArrayLike | float | None = None) -> TensionDistribution:
    """Feasible tensions for given raw wrench matrices ``(N, 6, m)`` and wrenches ``(N, 6)``.

    ``t_ref`` [N] is the tension the solution stays closest to (scalar or ``(m,)``); default
    the middle of the bounds. Infeasible poses get the bounded least-squares compromise and
    ``feasible = False``; they do not raise.
    """
    w_mats = np.asarray(w_mats, dtype=np.float64)
    wrenches = np.asarray(wrenches, dtype=np.float64)
    if w_mats.ndim != 3 or w_mats.shape[1] != 6 or wrenches.shape != (w_mats.shape[0], 6):
        raise CdprError(f"distribute: need W (N, 6, m) and wrenches (N, 6), got {w_mats.shape} and {wrenches.shape}")
    n, _, m = w_mats.shape
    if t_ref is None:
        t_ref = 0.5 * (t_min + t_max)
    t_ref_v = np.broadcast_to(np.asarray(t_ref, dtype=np.float64), (m,)).copy()
    if not (np.all(np.isfinite(w_mats)) and np.all(np.isfinite(wrenches)) and np.all(np.isfinite(t_ref_v))):
        raise CdprError("distribute: NaN or inf in wrench matrices, wrenches or reference tension")
    # First pass for all poses at once; most poses of a feasible path need nothing more.
    pinv = np.linalg.pinv(w_mats)                                       # (N, m, 6)
    rhs = wrenches - np.einsum("nij,j->ni", w_mats, t_ref_v)
    tens = t_ref_v + np.einsum("nij,nj->ni", pinv, rhs)
    tol = 1e-9 * max(1.0, t_max)
    bad = np.flatnonzero(np.any((tens < t_min - tol) | (tens > t_max + tol), axis=1))
    for k in bad:
        t = _closed_form_one(w_mats[k], wrenches[k], t_ref_v, t_min, t_max)
        if t is None:
            t = _bounded_least_squares(w_mats[k], wrenches[k], t_ref_v, t_min, t_max)
        tens[k] = t
    tens = np.clip(tens, t_min, t_max)
    residual = np.linalg.norm(np.einsum("nij,nj->ni", w_mats, tens) - wrenches, axis=1)
    feasible = residual <= RESIDUAL_TOLERANCE * (1.0 + np.linalg.norm(wrenches, axis=1)) * 1e3
    return TensionDistribution(tensions=tens, feasible=feasible, residual=residual)


def distribute_with_margin(w_mats: ArrayLike, wrenches: ArrayLike, t_min: float, t_max: float, margin: float,
                           t_ref: ArrayLike | float | None = None) -> TensionDistribution:
    """:func:`distribute` inside the band ``[t_min + margin, t_max − margin]``, and inside
    ``[t_min, t_max]`` for the poses where the band has no solution (``feasible`` then refers
    to the full bounds). ``margin`` [N] >= 0 keeps a held or fed-forward distribution off the
    bounds, where any ripple of the elastic cables would cross them."""
    margin = float(margin)
    if not margin > 0 or t_min + margin >= t_max - margin:
        return distribute(w_mats, wrenches, t_min, t_max, t_ref)
    w_mats = np.asarray(w_mats, dtype=np.float64)
    wrenches = np.asarray(wrenches, dtype=np.float64)
    band = distribute(w_mats, wrenches, t_min + margin, t_max - margin, t_ref)
    if np.all(band.feasible):
        return band
    bad = np.flatnonzero(~band.feasible)
    full = distribute(w_mats[bad], wrenches[bad], t_min, t_max, t_ref)
    tens, feas, res = band.tensions.copy(), band.feasible.copy(), band.residual.copy()
    tens[bad], feas[bad], res[bad] = full.tensions, full.feasible, full.residual
    return TensionDistribution(tensions=tens, feasible=feas, residual=res)


def feasible_tensions(robot: RobotModel, poses: ArrayLike, *, wrenches: ArrayLike | None = None,
                      t_ref: ArrayLike | float | None = None, strict: bool = False) -> TensionDistribution:
    """Tensions [N] balancing ``wrenches`` (default: the platform's weight) at ``poses``.

    ``strict=True`` raises :class:`InfeasibleTensionError` naming the first infeasible pose.
    """
    p = as_pose_batch(poses)
    w_mats = raw_wrench_matrices(robot, p)
    w = gravity_wrenches(robot, p) if wrenches is None else np.broadcast_to(
        np.asarray(wrenches, dtype=np.float64), (p.shape[0], 6))
    dist = distribute(w_mats, w, robot.t_min, robot.t_max, t_ref)
    if strict and not np.all(dist.feasible):
        k = int(np.argmin(dist.feasible))
        raise InfeasibleTensionError(
            f"pose {k} {p[k, :3].round(4).tolist()}: no tensions in [{robot.t_min}, {robot.t_max}] N balance "
            f"the wrench (best residual {dist.residual[k]:.3g})")
    return dist
