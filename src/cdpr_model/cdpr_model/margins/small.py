"""Fast small-batch kernel: the planner's calls of 1–``SMALL_BATCH`` poses on an 8-cable robot, full wrench space.

The batched kernel spends most of a small call on per-call overhead (pose validation, rotation
matrices, cable geometry: ~60 numpy calls before any margin). Here W comes from a single
matrix product and the margins from about forty numpy calls for all n poses:

* W as a linear map of the 64 products ``q_a q_b p̄_c`` (p̄ = (x, y, z, 1)), scaled by |q|²,
  which the column normalization removes: ``|q|² v_i = (|q|² R) b_i + (p − a_i) Σ_a q_a²`` and
  ``|q|² (R b_i × v_i) = (|q|² R) b_i × (p − a_i)``, with ``|q|² R(q/|q|)`` a quadratic form in q.
  Its coefficients are read off :func:`cdpr_model.rotations.rotation_matrices` by polarization
  (no second quaternion formula). One more column gives |q|² for the unit-norm check.
* The algebra of :mod:`.batched` (γD from eigvalsh of W Wᵀ, X = (W Wᵀ)⁻¹ W by Cholesky) with the
  null space (d = 2) spanned by two pivoted columns of the projector Π = I − Wᵀ X: their wedge
  ``c1 ∧ c2 = √μ (n0 ∧ n1)`` (μ the 2 × 2 principal minor of Π on the pivots) gives the
  Plücker coordinates of an orthonormal basis after one division; the facet stage is
  :func:`.reference.hsm_from_gale`.

Anything unusual — NaN/inf, a quaternion off unit norm, a cable of zero length, a position far
outside the frame — returns None and the caller takes the general path, which raises the precise
error; ill-conditioned poses are flagged for the reference kernel as in :mod:`.batched`.
test_small_batch pins this kernel to the reference kernel and to Qhull at every batch size.
"""
from __future__ import annotations

import math
import weakref
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from ..poses import QUATERNION_TOLERANCE
from ..rotations import rotation_matrices
from .batched import FAST_PATH_MIN_DEXTERITY
from .reference import GALE_MIN_DEXTERITY, facet_table, hsm_from_gale, plucker

if TYPE_CHECKING:  # pragma: no cover
    from ..robot import RobotModel

Array = NDArray[np.float64]

#: Largest batch this kernel takes (measured: above ~100–150 poses the batched kernel is as fast).
SMALL_BATCH = 128
#: Up to this many poses the kernel takes one SVD per pose instead of the Cholesky algebra (measured).
SVD_BATCH = 2

_max, _min = np.maximum.reduce, np.minimum.reduce


def quadratic_rotation() -> Array:
    """``C (4, 4, 3, 3)`` with ``|q|² R(q/|q|) = Σ_ab C[a, b] q_a q_b`` for any q = (x, y, z, w).

    ``rotation_matrices(q) = I + Q(q)`` with Q a homogeneous quadratic form (exact for unit q),
    so ``|q|² R(q/|q|) = |q|² I + Q(q)``; C follows from Q by polarization on the unit vectors.
    """
    e = np.eye(4)
    C = np.zeros((4, 4, 3, 3))
    Q = rotation_matrices(e) - np.eye(3)                         # Q(e_a), (4, 3, 3)
    for a in range(4):
        C[a, a] = Q[a] + np.eye(3)
        for b in range(a + 1, 4):
            C[a, b] = C[b, a] = 0.5 * (rotation_matrices(e[a] + e[b])[0] - np.eye(3) - Q[a] - Q[b])
    return C


class _Consts:
    """Per-robot constants (m = 8), built on first use."""

    def __init__(self, robot: "RobotModel") -> None:
        m = robot.num_cables
        self.tab = facet_table(m, 6)
        rb = np.einsum("abrc,ic->abri", quadratic_rotation(), robot.anchor_points)   # (4, 4, 3, m)
        eps = np.zeros((3, 3, 3))
        eps[0, 1, 2] = eps[1, 2, 0] = eps[2, 0, 1] = 1.0
        eps[0, 2, 1] = eps[2, 1, 0] = eps[1, 0, 2] = -1.0
        pa = np.zeros((4, 3, m))                                  # p − a_i as p̄ @ pa
        pa[:3] = np.eye(3)[:, :, None]
        pa[3] = -robot.exit_points.T
        H = np.zeros((4, 4, 4, 6, m))                             # [a, b, c, row of W, cable]
        H[:, :, 3, :3] = rb
        for a in range(4):
            H[a, a, :, :3] += pa
        H[:, :, :, 3:] = np.einsum("rst,absi,cti->abcri", eps, rb, pa) / robot.characteristic_length
        qnorm = np.zeros((4, 4, 4))
        qnorm[range(4), range(4), 3] = 1.0                        # Σ_a q_a q_a · 1 = |q|²
        self.H = np.ascontiguousarray(np.hstack([H.reshape(64, 6 * m), qnorm.reshape(64, 1)]))
        S = self.tab.plucker_subsets
        self.pair_index = S[:, 0] * m + S[:, 1]                   # Plücker coordinate (a, b) in P (m × m)
        self.eye = np.eye(m)
        self.ones = np.ones((SMALL_BATCH, 1))
        self.rows = np.arange(SMALL_BATCH)
        self.task = robot.homogenized_task_wrenches()             # (k, 6)
        # |x_j| ≤ max_abs implies the position is within robot.checked_poses' range; beyond it
        # the general path decides (and raises PoseOutOfRangeError when it is far out).
        corner = float(np.max(np.maximum(np.abs(robot.frame_min), np.abs(robot.frame_max))))
        self.max_abs = robot.position_limit - corner
        self.min_l2 = 1.01 * robot.min_cable_length ** 2          # |q|⁴ ≤ 1.004 within the tolerance


_cache: "weakref.WeakKeyDictionary[RobotModel, _Consts]" = weakref.WeakKeyDictionary()


def small_kernel(robot: "RobotModel", p: Array) -> tuple[Array, Array, NDArray[np.bool_]] | None:
    """γC_raw, γD and a redo flag for float64 poses ``p (n, 7)`` (not validated), n ≤ SMALL_BATCH.

    None: something unusual (see the module doc); the caller takes the general path.
    Run under ``np.errstate(all="ignore")``.
    """
    cst = _cache.get(robot)
    if cst is None:
        cst = _cache[robot] = _Consts(robot)
    n = p.shape[0]
    q = p[:, 3:]
    pbar = np.concatenate((p[:, :3], cst.ones[:n]), axis=1)
    feat = (q[:, :, None, None] * (q[:, :, None] * pbar[:, None, :])[:, None]).reshape(n, 64)
    out = feat @ cst.H
    W = out[:, :48].reshape(n, 6, 8)                              # |q|² W, columns not normalized
    l2 = np.einsum("nim,nim->nm", W[:, :3], W[:, :3])             # |q|⁴ l_i²
    if not (float(_max(np.abs(np.sqrt(out[:, 48]) - 1.0), axis=None)) <= QUATERNION_TOLERANCE
            and float(_max(np.abs(p[:, :3]), axis=None)) <= cst.max_abs
            and math.isfinite(float(np.add.reduce(l2, axis=None)))
            and float(_min(l2, axis=None)) >= cst.min_l2):
        return None
    W = W / np.sqrt(l2)[:, None, :]
    if robot._pose_dependent_task:  # type: ignore[attr-defined]
        task = robot.homogenized_task_wrenches_at(p)[0]
    else:
        task = np.broadcast_to(cst.task, (n,) + cst.task.shape)
    if n <= SVD_BATCH:
        # One SVD per pose is cheaper than eigvalsh + cholesky + inv for a pose or two.
        U, sv, Vt = np.linalg.svd(W, full_matrices=True)
        dex = sv[:, 5] / sv[:, 0]
        X = (U / sv[:, None, :]) @ Vt[:, :6, :]
        raw = hsm_from_gale(plucker(Vt[:, 6:, :], cst.tab), X, W, task, cst.tab, robot.t_min, robot.t_max)
        return raw, dex, ~(dex >= GALE_MIN_DEXTERITY) | ~np.isfinite(raw)
    J = W.transpose(0, 2, 1).copy()                               # contiguous operands keep matmul on BLAS
    G = W @ J
    try:
        ev = np.linalg.eigvalsh(G)
    except np.linalg.LinAlgError:                                 # pragma: no cover - no convergence
        return None
    dex = np.sqrt(np.maximum(ev[:, 0], 0.0) / ev[:, 5])
    ok = dex >= FAST_PATH_MIN_DEXTERITY
    good = bool(ok.all())
    if not good:
        G = np.where(ok[:, None, None], G, np.eye(6))             # keeps cholesky from raising
    Li = np.linalg.inv(np.linalg.cholesky(G))
    X = Li.transpose(0, 2, 1).copy() @ (Li @ W)                   # (W Wᵀ)⁻¹ W
    Pi = cst.eye - J @ X
    rows = cst.rows[:n]
    diag = Pi.diagonal(axis1=1, axis2=2)
    j1 = np.argmax(diag, axis=1)
    c1 = Pi[rows, j1]
    minor = diag * diag[rows, j1][:, None] - c1 * c1              # 2 × 2 principal minors with j1
    j2 = np.argmax(minor, axis=1)
    P = c1[:, :, None] * Pi[rows, j2][:, None, :]
    P = (P - P.transpose(0, 2, 1)).reshape(n, 64)
    pl = P.take(cst.pair_index, axis=1) / np.sqrt(minor[rows, j2])[:, None]
    raw = hsm_from_gale(pl, X, W, task, cst.tab, robot.t_min, robot.t_max)
    redo = ~ok | ~np.isfinite(raw)
    return raw, dex, redo
