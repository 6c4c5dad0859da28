"""Feasible cable-tension distributions for the controller's feed-forward and holds.

Problem: find ``t`` with ``W t = w`` and ``t_min <= t <= t_max`` where ``W`` is the *raw*
(non-homogenized) wrench matrix ``[u_i; (R b_i) x u_i]`` (u_i from exit point A_i to anchor
B_i) and ``w`` the external wrench that the cables must balance: for a platform at rest,
its weight ``[m g; (R c) x m g]`` about the platform's reference point (paper eq. 2,
``-W t + w_e = 0``).

There is ONE distribution in the project: :func:`cdpr_model.dynamics.distribute_tensions`
with ``max_min`` (the lowest tensions raised off t_min where the equilibrium allows, then the
distribution closest to the reference — by default the middle of the bounds), the one the
planner's timing uses for the planned tensions (issue 22). This module only adapts it to the
controller's calls (input checks, the ``t_ref`` conventions, the margin band with its fallback,
the strict mode). Units: N, N m.
"""
from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cdpr_model import RobotModel, as_pose_batch
from cdpr_model.dynamics import Tensions, distribute_tensions, gravity_wrench
from cdpr_model.errors import CdprError

#: Equilibrium residual [N, N m] below which a distribution is accepted as exact (that of
#: :func:`cdpr_model.dynamics.distribute_tensions`).
RESIDUAL_TOLERANCE = 1e-6

#: Result of :func:`distribute` for ``N`` poses: ``tensions (N, m)`` [N]; ``feasible (N,)``
#: whether the equilibrium holds within the bounds; ``residual (N,)`` the equilibrium error
#: ‖W t - w‖ [N, N m] of the returned (always bound-respecting) tensions.
TensionDistribution = Tensions


class InfeasibleTensionError(CdprError):
    """No tension vector inside [t_min, t_max] balances the wrench at some pose."""

    code = "NOT_WRENCH_FEASIBLE"


def raw_wrench_matrices(robot: RobotModel, poses: ArrayLike) -> NDArray[np.float64]:
    """Non-homogenized wrench matrices ``(N, 6, m)`` (moments in N m per N of tension)."""
    return robot.wrench_matrix(poses, homogenized=False)


def gravity_wrenches(robot: RobotModel, poses: ArrayLike) -> NDArray[np.float64]:
    """Weight of the platform as a wrench ``(N, 6)`` [N, N m] about its reference point, F_b
    (:func:`cdpr_model.dynamics.gravity_wrench`: the centre of mass turns with the pose)."""
    return gravity_wrench(robot, as_pose_batch(poses))


def distribute(w_mats: ArrayLike, wrenches: ArrayLike, t_min: float, t_max: float,
               t_ref: ArrayLike | float | None = None) -> TensionDistribution:
    """Feasible tensions for given raw wrench matrices ``(N, 6, m)`` and wrenches ``(N, 6)``.

    ``t_ref`` [N] is the tension the solution stays closest to (scalar or ``(m,)``); default
    the middle of the bounds. The lowest tensions are first raised off ``t_min`` where the
    equilibrium allows (``max_min``). Infeasible poses get the bounded least-squares
    compromise and ``feasible = False``; they do not raise.
    """
    w_mats = np.asarray(w_mats, dtype=np.float64)
    wrenches = np.asarray(wrenches, dtype=np.float64)
    if w_mats.ndim != 3 or w_mats.shape[1] != 6 or wrenches.shape != (w_mats.shape[0], 6):
        raise CdprError(f"distribute: need W (N, 6, m) and wrenches (N, 6), got {w_mats.shape} and {wrenches.shape}")
    m = w_mats.shape[2]
    ref = None if t_ref is None else np.broadcast_to(np.asarray(t_ref, dtype=np.float64), (m,)).copy()
    if not (np.all(np.isfinite(w_mats)) and np.all(np.isfinite(wrenches))
            and (ref is None or np.all(np.isfinite(ref)))):
        raise CdprError("distribute: NaN or inf in wrench matrices, wrenches or reference tension")
    return distribute_tensions(w_mats, wrenches, float(t_min), float(t_max), t_ref=ref,
                               tolerance=RESIDUAL_TOLERANCE, max_min=True)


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
