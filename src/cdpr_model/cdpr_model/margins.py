"""Kinematic-stability margins of a CDPR (paper §III): capacity γC (HSM) and dexterity γD.

Capacity margin by the Hyperplane Shifting Method
-------------------------------------------------
With the homogenized wrench matrix ``W`` (6 × m, see :mod:`cdpr_model.robot`) and tensions
``t ∈ [t_min, t_max]^m``, the available wrench set is the zonotope

    Z = { W t } = c + Σ_i [-1, 1] g_i,   c = W 1 (t_min + t_max)/2,   g_i = w_i Δ/2,  Δ = t_max - t_min.

Every facet of Z is parallel to 5 (= n - 1) linearly independent columns ``W_S``; its unit
normal ``n`` (two signs) satisfies ``nᵀ W_S = 0`` and its support value is
``nᵀ c + (Δ/2) Σ_j |nᵀ w_j|``. The signed distance (eq. 7) of a task wrench ``w_e`` to the
pair of facets is therefore

    s(S, w_e) = (Δ/2) Σ_j |y_j| − |y · (t_c − τ)|,   y = nᵀ W,   W τ = w_e,

(``nᵀ w_e = nᵀ W τ = y · τ`` for any τ solving ``W τ = w_e``; we use the minimum-norm one),
and γC = min over facets and task-wrench vertices (eq. 8). Positive: w_e strictly inside Z.

Gale duality, used for the facet normals: ``y = Wᵀ n`` lies in the row space of W, i.e. it
is orthogonal to the null space of W. With ``N`` (m × (m−6)) a null-space basis and
``T`` = complement of ``S`` (|T| = m − 5), ``y`` is supported on ``T`` and solves
``N_Tᵀ y_T = 0``; so ``y_T`` is the generalized cross product of the m−6 columns of ``N_T``:
``y_{t_i} = (−1)^i det(N_T without row i)`` — for m = 8 a 3-vector cross product, for m = 7
a 2-vector rotated by 90°. The minors ``det(N_T without row i)`` are the Plücker coordinates
of the null space, computed once per pose and shared by the C(m, m−5) facets. The normal
itself is ``n = (W Wᵀ)⁻¹ W y`` and only its norm is needed: ``‖n‖² = yᵀ M y`` with
``M = Wᵀ (W Wᵀ)⁻² W``. ``y_T = 0`` exactly when ``W_S`` has rank < 5 (matroid duality):
such subsets span no facet and are skipped.

The normalized margin divides by ``2 r t_max`` as the paper does (§V-A); the raw margin is in
homogenized wrench units [N].

Dexterity margin
----------------
γD = 1/κ(J) with J = Wᵀ (homogenized), κ the 2-norm condition number (eq. 10–11).

Degenerate cases
----------------
* Rank-deficient W (σ_min ≤ ``RANK_TOLERANCE`` σ_max): Z is flat and has no interior, so no
  task wrench is strictly inside it. We return γD = 0 and γC_raw = −dist(w_e, aff Z), minus
  the Euclidean distance of the worst task wrench to the affine hull of Z, and
  ``wrench_feasible = False`` (even when that distance is 0: such an equilibrium does not
  survive any perturbation). This is not the limit of the facet formula as W becomes
  singular — that limit depends on the direction of approach — but a finite value that
  orders degenerate poses by how far the weight is from what the cables can produce.
  Ill-conditioned but full-rank W goes through the SVD path, which keeps ~``ε/γD``
  relative accuracy.
* An anchor on its exit point: :class:`cdpr_model.robot.SingularPoseError`.
* NaN/inf pose, zero or non-unit quaternion, wrong shape: :class:`cdpr_model.errors.PoseError`.

Implementation
--------------
Two paths give the same numbers: a reference path on stacked arrays using one SVD per pose
(used for single poses, for ill-conditioned poses and for m outside 7..9), and a fast batch
path that lays the poses of a chunk along the last axis ("structure of arrays") and does the
6 × 6 algebra (Cholesky of W Wᵀ, triangular solves, null space by pivoted Cholesky of the
projector onto it) with vector operations across poses; numpy's per-matrix LAPACK calls on
6 × 6 blocks are slower than that for large batches. That path costs a few hundred numpy
calls per chunk, so for small batches (2..``STACKED_BATCH`` poses, m = 8: the planner's
10–40 pose calls) a third path does the same algebra on stacked ``(n, 6, 8)`` arrays with
about forty calls: W from one matrix product of per-robot constants with the products
``q_a q_b p̄_c``, batched LAPACK (eigenvalues, Cholesky, triangular inverse) for γD and
``(W Wᵀ)⁻¹W``, and the Gale vectors of all 56 facet pairs gathered from the wedge of two
pivoted columns of the null projector.
"""
from __future__ import annotations

import math
import weakref
from dataclasses import dataclass
from functools import lru_cache
from itertools import combinations
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import CdprError
from .poses import QUATERNION_TOLERANCE, as_pose_batch

if TYPE_CHECKING:  # pragma: no cover
    from .robot import RobotModel

#: Squared minimum cable length [m²] (robot.MIN_CABLE_LENGTH = 1e-6 m).
MIN_CABLE_LENGTH_SQ = 1e-12
#: σ_min / σ_max of W at or below which W is treated as rank-deficient.
RANK_TOLERANCE = 1e-12
#: A facet candidate whose Gale vector has Σ|y| below this (null basis orthonormal, so its
#: Plücker coordinates are O(1)) comes from dependent generators and is skipped.
FACET_TOLERANCE = 1e-10
#: Poses with γD below this are recomputed on the SVD path (the fast path forms W Wᵀ,
#: which squares the condition number).
FAST_PATH_MIN_DEXTERITY = 1e-2
#: Below this γD the SVD path takes facet normals from each 5-column subset (Gale's
#: Plücker coordinates of genuine facets approach the null basis' rounding noise).
GALE_MIN_DEXTERITY = 1e-5
#: Poses per chunk of the fast path: keeps the working set in cache.
CHUNK = 2048
#: Batches of at most this many poses take the SVD path (less call overhead).
SMALL_BATCH = 8
#: Batches of 2 to this many poses (m = 8) take the stacked small-batch path; above it the
#: structure-of-arrays fast path is faster (measured crossover ≈ 130–150 poses).
STACKED_BATCH = 128


@dataclass(frozen=True)
class MarginSet:
    """Margins at N poses, all ``(N,)`` arrays.

    ``capacity``: γC / (2 r t_max) [-]; ``capacity_raw``: γC [N] (homogenized wrench space);
    ``dexterity``: γD = 1/κ(Wᵀ) in [0, 1]; ``global_index``: capacity + dexterity (eq. 17);
    ``wrench_feasible``: ``capacity_raw >= 0`` and W of full rank.
    """

    capacity: NDArray[np.float64]
    capacity_raw: NDArray[np.float64]
    dexterity: NDArray[np.float64]
    global_index: NDArray[np.float64]
    wrench_feasible: NDArray[np.bool_]

    def __len__(self) -> int:
        return int(self.capacity.shape[0])

    def __getitem__(self, index) -> "MarginSet":
        """Sub-selection (slice, index array or mask); keeps 1-D arrays."""
        def pick(a: NDArray) -> NDArray:
            return np.atleast_1d(a[index])
        return MarginSet(pick(self.capacity), pick(self.capacity_raw), pick(self.dexterity),
                         pick(self.global_index), pick(self.wrench_feasible))


# ----------------------------------------------------------------------------- facet tables
@dataclass(frozen=True)
class _FacetTable:
    """Index tables of the C(m, m−5) facet pairs of a zonotope with m generators in R^6."""

    m: int
    complements: NDArray[np.intp]       # (K, d+1) the sets T, sorted
    plucker_subsets: NDArray[np.intp]   # (C, d) all d-subsets of range(m), d = m − 6
    plucker_index: NDArray[np.intp]     # (d+1, K): index into plucker_subsets of T∖{t_i}
    sign: NDArray[np.float64]           # (d+1,) (−1)^i
    scatter: NDArray[np.intp]           # (K, d+1) flat positions k*m + t_i in a (K, m) array


@lru_cache(maxsize=16)
def _facet_table(m: int) -> _FacetTable:
    d = m - 6
    comps = list(combinations(range(m), d + 1))
    subsets = list(combinations(range(m), d))
    where = {s: i for i, s in enumerate(subsets)}
    pidx = np.array([[where[tuple(x for j, x in enumerate(t) if j != i)] for t in comps]
                     for i in range(d + 1)], dtype=np.intp)
    comps_arr = np.array(comps, dtype=np.intp).reshape(len(comps), d + 1)
    scatter = np.arange(len(comps))[:, None] * m + comps_arr
    return _FacetTable(m, comps_arr, np.array(subsets, dtype=np.intp).reshape(len(subsets), d),
                       pidx, np.array([(-1.0) ** i for i in range(d + 1)]), scatter)


def facet_count(m: int) -> int:
    """Number of facet pairs C(m, 5) examined for m cables (some may be degenerate)."""
    return math.comb(m, 5)


# ----------------------------------------------------------------------------- checks
def _check_wrench_batch(W: ArrayLike) -> NDArray[np.float64]:
    arr = np.asarray(W, dtype=np.float64)
    if arr.ndim == 2:
        arr = arr[None]
    if arr.ndim != 3 or arr.shape[1] != 6 or arr.shape[2] < 7:
        raise CdprError(f"wrench matrices must have shape (6, m) or (N, 6, m) with m >= 7, got {np.shape(W)}",
                        code="BAD_WRENCH_MATRIX")
    if not np.all(np.isfinite(arr)):
        raise CdprError("wrench matrix contains NaN or inf", code="BAD_WRENCH_MATRIX")
    return arr


def _check_tasks(task: ArrayLike, n: int) -> NDArray[np.float64]:
    arr = np.asarray(task, dtype=np.float64)
    if arr.ndim == 1:
        arr = arr[None]
    if arr.ndim == 2:
        arr = np.broadcast_to(arr[None], (n,) + arr.shape)
    if arr.ndim != 3 or arr.shape[0] != n or arr.shape[2] != 6 or arr.shape[1] < 1:
        raise CdprError(f"task wrenches must have shape (6,), (k, 6) or (N, k, 6), got {np.shape(task)}",
                        code="BAD_TASK_WRENCH")
    if not np.all(np.isfinite(arr)):
        raise CdprError("task wrenches contain NaN or inf", code="BAD_TASK_WRENCH")
    return arr


def _check_bounds(t_min: float, t_max: float) -> None:
    if not (math.isfinite(t_min) and math.isfinite(t_max) and t_min < t_max):
        raise CdprError(f"tension bounds must be finite with t_min < t_max, got {t_min}, {t_max}",
                        code="BAD_TENSION_BOUNDS")


# ----------------------------------------------------------------------------- reference path
def _svd_path(W: NDArray[np.float64], task: NDArray[np.float64], t_min: float, t_max: float
              ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
    """γC_raw, γD and the rank-deficiency flag for stacked ``W (n, 6, m)``, tasks ``(n, k, 6)``."""
    n, _, m = W.shape
    tab = _facet_table(m)
    d = m - 6
    half = 0.5 * (t_max - t_min)
    t_mid = 0.5 * (t_max + t_min)
    U, sv, Vt = np.linalg.svd(W, full_matrices=True)
    smax = sv[:, 0]
    flat = sv[:, -1] <= RANK_TOLERANCE * smax          # also catches W = 0
    with np.errstate(divide="ignore", invalid="ignore"):
        dex = np.where(flat, 0.0, sv[:, -1] / np.where(smax > 0, smax, 1.0))
    nb = Vt[:, 6:, :]                                   # (n, d, m) orthonormal null basis (rows)
    if d == 1:
        pl = nb[:, 0, :]
    elif d == 2:
        a, b = tab.plucker_subsets[:, 0], tab.plucker_subsets[:, 1]
        pl = nb[:, 0, a] * nb[:, 1, b] - nb[:, 0, b] * nb[:, 1, a]
    else:
        pl = np.linalg.det(nb[:, :, tab.plucker_subsets].transpose(0, 2, 1, 3))
    K = tab.complements.shape[0]
    y = pl[:, tab.plucker_index.T] * tab.sign             # (n, K, d+1)
    Y = np.zeros((n, K * m))
    Y[:, tab.scatter.ravel()] = y.reshape(n, -1)
    Y = Y.reshape(n, K, m)
    safe = np.where(flat[:, None], 1.0, sv)
    X = (U / safe[:, None, :]) @ Vt[:, :6, :]           # (W Wᵀ)⁻¹ W = pinv(W)ᵀ, (n, 6, m)
    # Unnormalized facet normals n = (W Wᵀ)⁻¹ W y. Near a singularity the tension-space form
    # y·(t_c − τ) cancels huge terms (τ ~ |w_e|/σ_min), so project c − w_e on n directly.
    nv = Y @ X.transpose(0, 2, 1)                          # (n, K, 6)
    q = np.einsum("nkj,nkj->nk", nv, nv)
    c = W @ np.full(m, t_mid)                              # (n, 6) centre of the zonotope
    h = np.abs(y).sum(axis=2)                              # (n, K)
    dd = np.abs(nv @ (c[:, None, :] - task).transpose(0, 2, 1))   # (n, K, k)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = (half * h[..., None] - dd) / np.sqrt(q)[..., None]
    s[h < FACET_TOLERANCE] = np.inf
    raw = s.reshape(n, -1).min(axis=1)
    # Near a singularity the Plücker coordinates of genuine facets shrink towards the rounding
    # noise of the null basis; there, normals straight from each 5-column subset are accurate.
    weak = ~flat & (dex < GALE_MIN_DEXTERITY)
    if np.any(weak):
        raw = raw.copy()
        raw[weak] = _direct_path(W[weak], task[weak], t_min, t_max)
    if np.any(flat):
        raw = raw.copy()
        for i in np.flatnonzero(flat):
            ranks = sv[i] > RANK_TOLERANCE * max(smax[i], 1e-300)
            u0 = U[i][:, ~ranks]                           # left null space of W
            off = (task[i] - c[i]) @ u0                       # (k, 6-rank)
            raw[i] = -float(np.max(np.linalg.norm(off, axis=1)))
    return raw, dex, flat


def _direct_path(W: NDArray[np.float64], task: NDArray[np.float64], t_min: float, t_max: float
                 ) -> NDArray[np.float64]:
    """γC_raw with each facet normal from the SVD of its 5 generators (slow, for near-singular W)."""
    n, _, m = W.shape
    half = 0.5 * (t_max - t_min)
    subsets = np.array(list(combinations(range(m), 5)), dtype=np.intp)        # (K, 5)
    Ws = W[:, :, subsets].transpose(0, 2, 1, 3)                               # (n, K, 6, 5)
    U, sv, _ = np.linalg.svd(Ws, full_matrices=True)
    normal = U[..., :, 5]                                                     # (n, K, 6) unit
    smax = np.linalg.norm(W, axis=(1, 2), ord=2)
    independent = sv[..., 4] > 1e-13 * smax[:, None]
    c = W @ np.full(m, 0.5 * (t_min + t_max))
    support = half * np.abs(normal @ W).sum(axis=2)                            # (n, K)
    dd = np.abs(normal @ (c[:, None, :] - task).transpose(0, 2, 1))            # (n, K, k)
    s = support[..., None] - dd
    s[~independent] = np.inf
    return s.reshape(n, -1).min(axis=1)


# ----------------------------------------------------------------------------- fast path
def _chol6(G: list[list[NDArray]]) -> tuple[list[list[NDArray]], NDArray[np.bool_]]:
    """Cholesky of 6 × 6 SPD blocks stored entry-wise along the pose axis; flags bad pivots."""
    L: list[list[NDArray]] = [[None] * 6 for _ in range(6)]  # type: ignore[list-item]
    scale = G[0][0] + G[1][1] + G[2][2] + G[3][3] + G[4][4] + G[5][5]
    bad = np.zeros(scale.shape, dtype=bool)
    for j in range(6):
        acc = G[j][j].copy()
        for k in range(j):
            acc -= L[j][k] * L[j][k]
        low = acc <= 1e-13 * scale
        if low.any():
            bad |= low
            acc[low] = 1.0
        ljj = np.sqrt(acc)
        L[j][j] = ljj
        inv = 1.0 / ljj
        for i in range(j + 1, 6):
            acc = G[i][j].copy()
            for k in range(j):
                acc -= L[i][k] * L[j][k]
            L[i][j] = acc * inv
    return L, bad


def _fast_chunk(Wr: list[NDArray], task: NDArray[np.float64],
                t_min: float, t_max: float, tab: _FacetTable
                ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
    """Fast path on one chunk. ``Wr``: 6 arrays (m, n), the rows of W for n poses.

    ``task``: (k, 6), or (k, 6, n) for per-pose task wrenches. Returns γC_raw, γD (from the
    eigenvalues of W Wᵀ) and a flag for poses to redo on the SVD path.
    """
    m, n = Wr[0].shape
    d = m - 6
    half = 0.5 * (t_max - t_min)
    t_mid = 0.5 * (t_max + t_min)
    G = [[None] * 6 for _ in range(6)]
    for i in range(6):
        for j in range(i + 1):
            G[i][j] = G[j][i] = np.einsum("mn,mn->n", Wr[i], Wr[j])
    Gs = np.empty((n, 6, 6))
    for i in range(6):
        for j in range(6):
            Gs[:, i, j] = G[i][j]
    ev = np.linalg.eigvalsh(Gs)
    with np.errstate(invalid="ignore", divide="ignore"):
        dex = np.sqrt(np.clip(ev[:, 0], 0.0, None) / ev[:, 5])
    L, bad = _chol6(G)
    redo = bad | ~(dex >= FAST_PATH_MIN_DEXTERITY)
    # V = L⁻¹ W has orthonormal rows; X = L⁻ᵀ V = (W Wᵀ)⁻¹ W.
    V: list[NDArray] = []
    for i in range(6):
        acc = Wr[i].copy()
        for k in range(i):
            acc -= L[i][k] * V[k]
        V.append(acc / L[i][i])
    X: list[NDArray] = [None] * 6  # type: ignore[list-item]
    for i in range(5, -1, -1):
        acc = V[i].copy()
        for k in range(i + 1, 6):
            acc -= L[k][i] * X[k]
        X[i] = acc / L[i][i]
    # Projector onto the null space, then its pivoted Cholesky: since Π is an orthogonal
    # projector of rank d, the d pivoted columns are an orthonormal null-space basis.
    P = np.eye(m)[:, :, None] - V[0][:, None, :] * V[0][None, :, :]
    for i in range(1, 6):
        P -= V[i][:, None, :] * V[i][None, :, :]
    cols = np.arange(n)
    null: list[NDArray] = []
    for step in range(d):
        diag = np.einsum("iin->in", P)
        piv = np.argmax(diag, axis=0)
        pivval = diag[piv, cols]
        vec = P[:, piv, cols] / np.sqrt(pivval)
        null.append(vec)
        if step + 1 < d:
            P = P - vec[:, None, :] * vec[None, :, :]
    # Plücker coordinates of the null space (d-minors of its basis), shared by all facets.
    S = tab.plucker_subsets
    if d == 1:
        pl = null[0]
    elif d == 2:
        a, b = S[:, 0], S[:, 1]
        pl = null[0][a] * null[1][b] - null[0][b] * null[1][a]
    elif d == 3:
        a, b, c = S[:, 0], S[:, 1], S[:, 2]
        n0, n1, n2 = null
        pl = (n0[a] * (n1[b] * n2[c] - n1[c] * n2[b])
              - n0[b] * (n1[a] * n2[c] - n1[c] * n2[a])
              + n0[c] * (n1[a] * n2[b] - n1[b] * n2[a]))
    else:  # pragma: no cover - routed to the SVD path by the caller
        raise AssertionError("fast path supports 7 <= m <= 9")
    M = X[0][:, None, :] * X[0][None, :, :]
    for i in range(1, 6):
        M += X[i][:, None, :] * X[i][None, :, :]
    M = M.reshape(m * m, n)
    T = tab.complements
    ys = [pl[tab.plucker_index[i]] for i in range(d + 1)]    # unsigned; true y_i = (−1)^i ys[i]
    h = np.abs(ys[0])
    for i in range(1, d + 1):
        h += np.abs(ys[i])
    q = ys[0] * ys[0] * M[T[:, 0] * (m + 1)]
    for i in range(1, d + 1):
        q += ys[i] * ys[i] * M[T[:, i] * (m + 1)]
    for i in range(d + 1):
        for j in range(i + 1, d + 1):
            term = ys[i] * ys[j] * M[T[:, i] * m + T[:, j]]
            if (i + j) % 2:
                q -= 2.0 * term
            else:
                q += 2.0 * term
    degenerate = h < FACET_TOLERANCE
    rq = 1.0 / np.sqrt(np.where(degenerate, 1.0, q))
    k = task.shape[0]
    best = np.full(n, np.inf)
    for j in range(k):
        w = task[j]                                       # (6,) or, per pose, (6, n)
        e = t_mid - (X[0] * w[0] + X[1] * w[1] + X[2] * w[2] + X[3] * w[3] + X[4] * w[4] + X[5] * w[5])
        dot = ys[0] * e[T[:, 0]]
        for i in range(1, d + 1):
            if i % 2:
                dot -= ys[i] * e[T[:, i]]
            else:
                dot += ys[i] * e[T[:, i]]
        s = (half * h - np.abs(dot)) * rq
        s[degenerate] = np.inf
        np.minimum(best, s.min(axis=0), out=best)
    return best, dex, redo


def _wrench_rows(robot: "RobotModel", p: NDArray[np.float64]) -> list[NDArray]:
    """Rows of the homogenized W for poses ``p (n, 7)`` as 6 arrays ``(m, n)``; checks singularity."""
    x, y, z, qx, qy, qz, qw = (np.ascontiguousarray(c) for c in p.T)
    xx, yy, zz = qx * qx, qy * qy, qz * qz
    xy, xz, yz = qx * qy, qx * qz, qy * qz
    wx, wy, wz = qw * qx, qw * qy, qw * qz
    r00, r01, r02 = 1 - 2 * (yy + zz), 2 * (xy - wz), 2 * (xz + wy)
    r10, r11, r12 = 2 * (xy + wz), 1 - 2 * (xx + zz), 2 * (yz - wx)
    r20, r21, r22 = 2 * (xz - wy), 2 * (yz + wx), 1 - 2 * (xx + yy)
    b = robot.anchor_points
    a = robot.exit_points
    bx, by, bz = b[:, 0:1], b[:, 1:2], b[:, 2:3]
    rbx = r00 * bx + r01 * by + r02 * bz
    rby = r10 * bx + r11 * by + r12 * bz
    rbz = r20 * bx + r21 * by + r22 * bz
    vx = rbx + (x - a[:, 0:1])
    vy = rby + (y - a[:, 1:2])
    vz = rbz + (z - a[:, 2:3])
    length = np.sqrt(vx * vx + vy * vy + vz * vz)
    _raise_if_singular(length)
    inv = 1.0 / length
    ux, uy, uz = vx * inv, vy * inv, vz * inv
    ir = 1.0 / robot.characteristic_length
    return [ux, uy, uz, (rby * uz - rbz * uy) * ir, (rbz * ux - rbx * uz) * ir, (rbx * uy - rby * ux) * ir]


def _raise_if_singular(length_mn: NDArray[np.float64]) -> None:
    from .robot import MIN_CABLE_LENGTH, SingularPoseError
    if length_mn.min() < MIN_CABLE_LENGTH:
        i, n = np.argwhere(length_mn < MIN_CABLE_LENGTH)[0]
        raise SingularPoseError(f"pose {int(n)}: anchor B_{int(i) + 1} coincides with exit point "
                                f"A_{int(i) + 1}; cable direction undefined")


# ----------------------------------------------------------------------------- single pose
class _SingleConsts:
    """Per-robot constants of the single-pose path (m = 8, pose-independent task wrenches)."""

    def __init__(self, robot: "RobotModel") -> None:
        m = robot.num_cables
        tab = _facet_table(m)
        T = tab.complements                                     # (K, 3)
        K = T.shape[0]
        # y_{t_i} = (−1)^i det(N_T without row i) = P[t_{i+1}, t_{i+2}] (indices cyclic in T),
        # with P = N0 N1ᵀ − N1 N0ᵀ; P's diagonal is exactly 0 and fills the entries off T.
        gidx = np.zeros((K, m), dtype=np.intp)
        for k, (t0, t1, t2) in enumerate(T):
            gidx[k, t0] = t1 * m + t2
            gidx[k, t1] = t2 * m + t0
            gidx[k, t2] = t0 * m + t1
        self.gidx = gidx
        self.anchors = np.ascontiguousarray(robot.anchor_points)
        self.exits = np.ascontiguousarray(robot.exit_points)
        # rb9 = B @ (Rᵀ S) gives R b, and the two cyclic permutations of its components used
        # by the cross product, in one product; u @ SU gives the matching permutations of u.
        perm = np.eye(3)
        self.SU = np.hstack([perm[:, [2, 0, 1]], perm[:, [1, 2, 0]]])
        self.anchors_h = np.hstack([robot.anchor_points, np.ones((m, 1))])    # [b_i, 1]
        self.inv_r = 1.0 / robot.characteristic_length
        self.t_mid = np.full(m, 0.5 * (robot.t_min + robot.t_max))
        self.half = 0.5 * (robot.t_max - robot.t_min)
        self.ones = np.ones(m)
        self.task_t = np.ascontiguousarray(robot.homogenized_task_wrenches().T)   # (6, k)
        self.min_len2 = None


def _svd_public(a: NDArray[np.float64]):
    return np.linalg.svd(a, full_matrices=True)


try:
    # The gufunc np.linalg.svd calls, without its ~4 µs of wrapping; a failed convergence gives
    # NaN (→ the general path) instead of an exception.
    from numpy.linalg import _umath_linalg as _ul

    def _svd_full(a: NDArray[np.float64]):
        return _ul.svd_f(a, signature="d->ddd")
    _svd_full(np.eye(6, 8))
except Exception:  # pragma: no cover - numpy without the private module
    _svd_full = _svd_public


_fmin = np.minimum.reduce   # skips ndarray.min's Python-level wrapper

_single_cache: "weakref.WeakKeyDictionary[RobotModel, _SingleConsts]" = weakref.WeakKeyDictionary()


def _single_pose(robot: "RobotModel", pose: NDArray[np.float64]) -> tuple[float, float, bool] | None:
    """γC_raw, γD, flat for one valid-looking (7,) pose on an 8-cable robot; None = use the general path."""
    x, y, z, qx, qy, qz, qw = pose.tolist()
    if not (math.isfinite(x + y + z + qx + qy + qz + qw)):
        return None
    nq = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
    if abs(nq - 1.0) > QUATERNION_TOLERANCE:
        return None
    cst = _single_cache.get(robot)
    if cst is None:
        cst = _single_cache[robot] = _SingleConsts(robot)
    qx, qy, qz, qw = qx / nq, qy / nq, qz / nq, qw / nq
    xx, yy, zz, xy, xz, yz = qx * qx, qy * qy, qz * qz, qx * qy, qx * qz, qy * qz
    wx, wy, wz = qw * qx, qw * qy, qw * qz
    r00, r01, r02 = 1 - 2 * (yy + zz), 2 * (xy - wz), 2 * (xz + wy)
    r10, r11, r12 = 2 * (xy + wz), 1 - 2 * (xx + zz), 2 * (yz - wx)
    r20, r21, r22 = 2 * (xz - wy), 2 * (yz + wx), 1 - 2 * (xx + yy)
    k = cst.inv_r
    # [b_i 1] @ this = [p + R b_i | (R b_i)/r permuted (y, z, x) | (R b_i)/r permuted (z, x, y)]
    rb9 = cst.anchors_h @ np.array([
        [r00, r10, r20, r10 * k, r20 * k, r00 * k, r20 * k, r00 * k, r10 * k],
        [r01, r11, r21, r11 * k, r21 * k, r01 * k, r21 * k, r01 * k, r11 * k],
        [r02, r12, r22, r12 * k, r22 * k, r02 * k, r22 * k, r02 * k, r12 * k],
        [x, y, z, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]])
    vec = rb9[:, :3] - cst.exits
    l2 = (vec * vec) @ cst.ones[:3]
    if _fmin(l2) < MIN_CABLE_LENGTH_SQ:
        return None                                   # the general path raises SingularPoseError
    u = vec / np.sqrt(l2)[:, None]
    up = u @ cst.SU
    W = np.concatenate((u, rb9[:, 3:6] * up[:, :3] - rb9[:, 6:] * up[:, 3:]), axis=1).T
    U, sv, Vt = _svd_full(W)
    s0, s5 = float(sv[0]), float(sv[5])
    dex = s5 / s0
    if not dex >= GALE_MIN_DEXTERITY:
        return None                                   # near-singular or flat: general path
    n0, n1 = Vt[6], Vt[7]
    P = n0[:, None] * n1
    P -= P.T
    Y = P.ravel().take(cst.gidx)                      # (K, m) Gale vectors y
    h = np.abs(Y) @ cst.ones
    B = (Y @ Vt[:6].T) / sv                           # n = U Bᵀ
    q = (B * B) @ cst.ones[:6]
    z = U.T @ ((W @ cst.t_mid)[:, None] - cst.task_t)     # Uᵀ (c − w_e), (6, k)
    s = (cst.half * h[:, None] - np.abs(B @ z)) / np.sqrt(q)[:, None]
    if _fmin(h) < FACET_TOLERANCE:
        s[h < FACET_TOLERANCE] = np.inf
    return float(_fmin(s, axis=None)), dex, False


# ----------------------------------------------------------------------------- small batches
def _quadratic_rotation() -> NDArray[np.float64]:
    """``C (4, 4, 3, 3)`` with ``|q|² R[r, c] = Σ_ab C[a, b, r, c] q_a q_b``, R the rotation of q/|q|.

    q = (x, y, z, w) of any norm. On the diagonal ``|q|² − 2(y² + z²) = w² + x² − y² − z²``,
    so every entry of |q|² R is a quadratic form in q, and |q|² R b is linear in the 16
    products ``q_a q_b``.
    """
    x, y, z, w = range(4)
    C = np.zeros((4, 4, 3, 3))
    for a, b, r_, c_, v in ((w, w, 0, 0, 1), (x, x, 0, 0, 1), (y, y, 0, 0, -1), (z, z, 0, 0, -1),
                            (w, w, 1, 1, 1), (x, x, 1, 1, -1), (y, y, 1, 1, 1), (z, z, 1, 1, -1),
                            (w, w, 2, 2, 1), (x, x, 2, 2, -1), (y, y, 2, 2, -1), (z, z, 2, 2, 1),
                            (x, y, 0, 1, 1), (w, z, 0, 1, -1), (x, z, 0, 2, 1), (w, y, 0, 2, 1),
                            (x, y, 1, 0, 1), (w, z, 1, 0, 1), (y, z, 1, 2, 1), (w, x, 1, 2, -1),
                            (x, z, 2, 0, 1), (w, y, 2, 0, -1), (y, z, 2, 1, 1), (w, x, 2, 1, 1)):
        C[a, b, r_, c_] += v
        if a != b:                                      # 2 q_a q_b = q_a q_b + q_b q_a
            C[b, a, r_, c_] += v
    return C


class _StackConsts:
    """Per-robot constants of the small-batch path (m = 8), built on first use."""

    def __init__(self, robot: "RobotModel") -> None:
        m = robot.num_cables
        tab = _facet_table(m)
        # W as a linear map of the 64 products q_a q_b p̄_c, p̄ = (x, y, z, 1), scaled by |q|²
        # (which the column normalization removes, so q need not be normalized first):
        #   v_i |q|² = R b_i |q|² + (p − a_i) Σ_a q_a²,   (R b_i × v_i) |q|² = R b_i |q|² × (p − a_i).
        rb = np.einsum("abrc,ic->abri", _quadratic_rotation(), robot.anchor_points)    # (4, 4, 3, m)
        eps = np.zeros((3, 3, 3))
        eps[0, 1, 2] = eps[1, 2, 0] = eps[2, 0, 1] = 1.0
        eps[0, 2, 1] = eps[2, 1, 0] = eps[1, 0, 2] = -1.0
        pa = np.zeros((4, 3, m))                                # p − a_i as p̄ @ pa
        pa[:3] = np.eye(3)[:, :, None]
        pa[3] = -robot.exit_points.T
        H = np.zeros((4, 4, 4, 6, m))                           # [a, b, c, row of W, cable]
        H[:, :, 3, :3] = rb
        for a in range(4):
            H[a, a, :, :3] += pa
        H[:, :, :, 3:] = np.einsum("rst,absi,cti->abcri", eps, rb, pa) / robot.characteristic_length
        # One more column gives |q|² = Σ_a q_a q_a · 1, for the unit-norm check.
        qnorm = np.zeros((4, 4, 4))
        qnorm[range(4), range(4), 3] = 1.0
        self.H = np.ascontiguousarray(np.hstack([H.reshape(64, 6 * m), qnorm.reshape(64, 1)]))
        self.ones = np.ones((STACKED_BATCH, 1))
        self.eye = np.eye(m)
        # Gale vector y of facet pair k, entry t_i of T_k: (−1)^i pl(T_k∖t_i), pl(a, b) = P[a, b]
        # for P = c1 c2ᵀ − c2 c1ᵀ (c1, c2 spanning the null space). (−1)^i = −1 is read from
        # the transposed entry, and entries off T from P[0, 0], which is exactly 0.
        K = tab.complements.shape[0]
        gidx = np.zeros((K, m), dtype=np.intp)
        S = tab.plucker_subsets
        for i in range(3):
            a, b = S[tab.plucker_index[i], 0], S[tab.plucker_index[i], 1]
            gidx[np.arange(K), tab.complements[:, i]] = np.where(tab.sign[i] > 0, a * m + b, b * m + a)
        self.gidx = np.ascontiguousarray(gidx.T).ravel()        # (m, K) flat: Gale vectors as columns
        inc = np.zeros((m * m, K))                              # 1 where pair a < b lies in T_k
        for k, T in enumerate(tab.complements):
            for a, b in combinations(T, 2):
                inc[a * m + b, k] = 1.0
        self.half = 0.5 * (robot.t_max - robot.t_min)
        self.half_pairs = self.half * inc                        # |P| @ this = (Δ/2) Σ_j |y_j|
        self.task = robot.homogenized_task_wrenches()           # (k, 6)
        self.t_mid = 0.5 * (robot.t_max + robot.t_min)
        self.rows = np.arange(STACKED_BATCH)


_stack_cache: "weakref.WeakKeyDictionary[RobotModel, _StackConsts]" = weakref.WeakKeyDictionary()

try:
    from numpy._core.multiarray import c_einsum as _einsum   # np.einsum minus its Python wrapper
except ImportError:  # pragma: no cover
    _einsum = np.einsum

try:
    # The gufuncs behind np.linalg.eigvalsh / inv / cholesky, without their wrappers (~3 µs each); a
    # failure gives NaN (→ the SVD path) instead of an exception, under errstate("ignore").
    _eigvalsh = _ul.eigvalsh_lo            # type: ignore[name-defined]
    _inv = _ul.inv                          # type: ignore[name-defined]
    _cholesky = _ul.cholesky_lo             # type: ignore[name-defined]
except NameError:  # pragma: no cover - numpy without the private module
    _eigvalsh = _inv = _cholesky = None


def _stacked_path(robot: "RobotModel", p: NDArray[np.float64]
                  ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]] | None:
    """Small batches, m = 8: the fast path's algebra on stacked ``(n, ·, ·)`` arrays.

    The structure-of-arrays fast path makes a few hundred numpy calls per chunk whatever n;
    here about forty calls on stacked arrays (batched 6 × 6 LAPACK kernels, matrix products)
    do all n poses. Same formulas: γD from the eigenvalues of W Wᵀ, Gale vectors from the
    null projector Π = I − Wᵀ(W Wᵀ)⁻¹W. ``p``: float64 ``(n, 7)`` poses, not yet validated.
    Returns γC_raw [N], γD and a redo flag (ill-conditioned or non-finite: the caller
    recomputes those on the SVD path; None if there are none), or None for anything unusual — a NaN/inf, a
    quaternion off unit norm, a cable of zero length — which the general path then reports.
    """
    cst = _stack_cache.get(robot)
    if cst is None:
        cst = _stack_cache[robot] = _StackConsts(robot)
    n = p.shape[0]
    if n > cst.rows.size:                                    # STACKED_BATCH raised after first use
        cst.rows, cst.ones = np.arange(n), np.ones((n, 1))
    q = p[:, 3:]
    pbar = np.concatenate((p[:, :3], cst.ones[:n]), axis=1)
    feat = (q[:, :, None, None] * (q[:, :, None] * pbar[:, None, :])[:, None]).reshape(n, 64)
    out = feat @ cst.H
    W = out[:, :48].reshape(n, 6, 8)                         # |q|² W with unnormalized columns
    l2 = _einsum("nim,nim->nm", W[:, :3], W[:, :3])          # |q|⁴ l_i²
    # A NaN or inf anywhere in p makes l2 or |q|² non-finite; then, and for a quaternion off
    # unit norm or a cable of zero length, the general path gives the precise error.
    if not (float(np.maximum.reduce(np.abs(np.sqrt(out[:, 48]) - 1.0))) <= QUATERNION_TOLERANCE
            and math.isfinite(float(np.add.reduce(l2, axis=None)))
            and float(np.minimum.reduce(l2, axis=None)) >= 1.01 * MIN_CABLE_LENGTH_SQ):   # |q|⁴ ≤ 1.004
        return None
    W = W / np.sqrt(l2)[:, None, :]
    J = W.transpose(0, 2, 1).copy()                          # contiguous operands keep matmul on BLAS
    G = W @ J
    ev = _eigvalsh(G, signature="d->d")
    dex = np.sqrt(ev[:, 0] / ev[:, 5])                      # NaN if ev[0] < 0: redone below
    # X = (W Wᵀ)⁻¹ W through the Cholesky factor, X = L⁻ᵀ (L⁻¹ W): about 10× less rounding
    # error than through (W Wᵀ)⁻¹ itself near γD = 0.01 (κ(L) = 1/γD, κ(W Wᵀ) = 1/γD²).
    Li = _inv(_cholesky(G, signature="d->d"), signature="d->d")
    X = Li.transpose(0, 2, 1).copy() @ (Li @ W)
    # Two pivoted columns c1, c2 of the rank-2 projector Π span the null space, and
    # c1 ∧ c2 = √μ (n0 ∧ n1) for an orthonormal basis (n0, n1), μ the 2 × 2 principal minor
    # of Π on the pivots: the same Plücker coordinates as the pivoted Cholesky of the fast path.
    Pi = cst.eye - J @ X
    rows = cst.rows[:n]
    diag = Pi.diagonal(axis1=1, axis2=2)
    j1 = np.argmax(diag, axis=1)
    c1 = Pi[rows, j1]
    minor = diag * diag[rows, j1][:, None] - c1 * c1
    j2 = np.argmax(minor, axis=1)
    P = c1[:, :, None] * Pi[rows, j2][:, None, :]
    P = (P - P.transpose(0, 2, 1)).reshape(n, 64)          # √μ pl(a, b) at a·m + b
    # √μ · Gale vectors as columns, (n, m, K); take() keeps the result C-ordered (fancy
    # indexing would put the pose axis innermost and push the matmul below off BLAS).
    Y = P.take(cst.gidx, axis=1).reshape(n, 8, -1)
    h = np.abs(P) @ cst.half_pairs                           # (Δ/2) Σ_j |y_j|: the 3 pairs of each T
    if robot._pose_dependent_task:  # type: ignore[attr-defined]
        tw = robot.homogenized_task_wrenches_at(p)[0] @ X     # (n, k, m): w_eᵀ X = τᵀ
    else:
        tw = cst.task @ X
    # One product gives the unnormalized normals n = (W Wᵀ)⁻¹ W y, as X y, and
    # y·(t_mid 1 − τ) = n·(c − w_e), τ the minimum-norm tensions of each task wrench.
    ZE = np.concatenate((X, cst.t_mid - tw), axis=1) @ Y     # (n, 6 + k, K)
    qn = _einsum("nck,nck->nk", ZE[:, :6], ZE[:, :6])
    num = h[:, None, :] - np.abs(ZE[:, 6:])
    # Dependent generators: Σ|y| < FACET_TOLERANCE for the orthonormal basis, i.e. h < tol·√μ·Δ/2;
    # μ ≤ 1 (a principal minor of a projector), so nothing is degenerate if min h ≥ tol·Δ/2.
    tol = FACET_TOLERANCE * cst.half
    if not float(np.minimum.reduce(h, axis=None)) >= tol:      # NaN (a pose to redo) included
        degenerate = h < tol * np.sqrt(minor[rows, j2])[:, None]
        num[np.broadcast_to(degenerate[:, None, :], num.shape)] = np.inf
    raw = np.minimum.reduce((num / np.sqrt(qn)[:, None, :]).reshape(n, -1), axis=1)
    if float(np.minimum.reduce(dex)) >= FAST_PATH_MIN_DEXTERITY and math.isfinite(float(np.add.reduce(raw))):
        return raw, dex, None                                # (a NaN in dex fails the first test)
    return raw, dex, ~(dex >= FAST_PATH_MIN_DEXTERITY) | ~np.isfinite(raw)


# ----------------------------------------------------------------------------- kernels on W
def hsm_capacity(W: ArrayLike, task_wrenches: ArrayLike, t_min: float, t_max: float) -> NDArray[np.float64]:
    """Raw capacity margin γC [units of W·t] of wrench matrices ``(6, m)``/``(N, 6, m)``.

    ``task_wrenches``: vertices of the task wrench polytope, ``(6,)``, ``(k, 6)`` or
    ``(N, k, 6)``, in the same (homogenized) units as W t. Works for any m >= 7.
    """
    _check_bounds(t_min, t_max)
    Wb = _check_wrench_batch(W)
    task = _check_tasks(task_wrenches, Wb.shape[0])
    out = np.empty(Wb.shape[0])
    for lo in range(0, Wb.shape[0], CHUNK):
        hi = lo + CHUNK
        out[lo:hi] = _svd_path(Wb[lo:hi], task[lo:hi], t_min, t_max)[0]
    return out


def dexterity_of(W: ArrayLike) -> NDArray[np.float64]:
    """γD = 1/κ(Wᵀ) of wrench matrices ``(6, m)``/``(N, 6, m)``; 0 when rank-deficient."""
    Wb = _check_wrench_batch(W)
    sv = np.linalg.svd(Wb, compute_uv=False)
    smax = sv[:, 0]
    flat = sv[:, -1] <= RANK_TOLERANCE * smax
    return np.where(flat, 0.0, sv[:, -1] / np.where(smax > 0, smax, 1.0))


def zonotope_facets(W: ArrayLike, t_min: float, t_max: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Facet hyperplanes ``A x <= b`` of the available wrench set of one W (6, m).

    Returns unit normals ``A (F, 6)`` and offsets ``b (F,)`` (both signs of every
    non-degenerate facet pair; duplicates possible when > 5 generators share a facet).
    For plots, debugging and tests; the margins never build this list.
    """
    _check_bounds(t_min, t_max)
    Wm = _check_wrench_batch(W)
    if Wm.shape[0] != 1:
        raise CdprError("zonotope_facets takes a single (6, m) wrench matrix", code="BAD_WRENCH_MATRIX")
    Wm = Wm[0]
    m = Wm.shape[1]
    normals = []
    for S in combinations(range(m), 5):
        u, s, _ = np.linalg.svd(Wm[:, S], full_matrices=True)
        if s[4] <= 1e-12 * max(s[0], 1e-300):
            continue
        nvec = u[:, 5]
        normals.extend([nvec, -nvec])
    A = np.array(normals).reshape(-1, 6)
    c = Wm @ np.full(m, 0.5 * (t_min + t_max))
    b = A @ c + 0.5 * (t_max - t_min) * np.abs(A @ Wm).sum(axis=1)
    return A, b


# ----------------------------------------------------------------------------- robot API
def _task_for(robot: "RobotModel", p: NDArray[np.float64]) -> tuple[NDArray[np.float64], bool]:
    """Homogenized task wrenches: (k, 6) constant, or (n, k, 6) when the weight's moment turns with R."""
    return robot.homogenized_task_wrenches_at(p)


def _evaluate(robot: "RobotModel", poses: ArrayLike
              ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_] | None]:
    """γC_raw, γD and the rank-deficiency flags (None: no pose is rank-deficient) at ``poses``."""
    if (type(poses) is np.ndarray and (poses.shape == (7,) or poses.shape == (1, 7))
            and poses.dtype == np.float64 and robot.num_cables == 8
            and not robot._pose_dependent_task):  # type: ignore[attr-defined]
        one = _single_pose(robot, poses.reshape(7))
        if one is not None:
            return np.array([one[0]]), np.array([one[1]]), np.array([one[2]])
    if (type(poses) is np.ndarray and poses.ndim == 2 and 1 < poses.shape[0] <= STACKED_BATCH
            and poses.shape[1] == 7 and poses.dtype == np.float64 and robot.num_cables == 8
            and _inv is not None):
        with np.errstate(all="ignore"):   # ill-conditioned poses are flagged and redone below
            got = _stacked_path(robot, poses)
        if got is not None:
            raw, dex, redo = got
            if redo is None:
                return raw, dex, None
            flat = np.zeros(raw.shape[0], dtype=bool)
            if redo.any():
                idx = np.flatnonzero(redo)
                task, per_pose = _task_for(robot, poses[idx])
                tk = task if per_pose else np.broadcast_to(task[None], (idx.size,) + task.shape)
                raw[idx], dex[idx], flat[idx] = _svd_path(robot.wrench_matrix(poses[idx]), tk,
                                                          robot.t_min, robot.t_max)
            return raw, dex, flat
    p = as_pose_batch(poses)
    n = p.shape[0]
    m = robot.num_cables
    if n == 1 and m == 8 and not robot._pose_dependent_task:  # type: ignore[attr-defined]
        one = _single_pose(robot, p[0])
        if one is not None:
            return np.array([one[0]]), np.array([one[1]]), np.array([one[2]])
    t_min, t_max = robot.t_min, robot.t_max
    task, per_pose = _task_for(robot, p)
    raw = np.empty(n)
    dex = np.empty(n)
    flat = np.zeros(n, dtype=bool)
    if n <= SMALL_BATCH or not (7 <= m <= 9):
        for lo in range(0, n, CHUNK):
            hi = min(lo + CHUNK, n)
            W = robot.wrench_matrix(p[lo:hi])
            tk = task[lo:hi] if per_pose else np.broadcast_to(task[None], (hi - lo,) + task.shape)
            raw[lo:hi], dex[lo:hi], flat[lo:hi] = _svd_path(W, tk, t_min, t_max)
        return raw, dex, flat
    tab = _facet_table(m)
    for lo in range(0, n, CHUNK):
        hi = min(lo + CHUNK, n)
        rows = _wrench_rows(robot, p[lo:hi])
        tk = task[lo:hi].transpose(1, 2, 0) if per_pose else task
        with np.errstate(all="ignore"):   # ill-conditioned poses are flagged and redone below
            r_c, d_c, redo = _fast_chunk(rows, tk, t_min, t_max, tab)
        redo |= ~np.isfinite(r_c)
        raw[lo:hi], dex[lo:hi] = r_c, d_c
        if redo.any():
            idx = np.flatnonzero(redo) + lo
            W = robot.wrench_matrix(p[idx])
            tk = task[idx] if per_pose else np.broadcast_to(task[None], (idx.size,) + task.shape)
            raw[idx], dex[idx], flat[idx] = _svd_path(W, tk, t_min, t_max)
    return raw, dex, flat


def capacity_margin(robot: "RobotModel", poses: ArrayLike, normalized: bool = True) -> NDArray[np.float64]:
    """γC at poses ``(7,)``/``(N, 7)`` → ``(N,)``: normalized by 2 r t_max, or raw [N]."""
    raw, _, _ = _evaluate(robot, poses)
    return raw / robot.capacity_normalization if normalized else raw


def dexterity_margin(robot: "RobotModel", poses: ArrayLike) -> NDArray[np.float64]:
    """γD = 1/κ(J), J = Wᵀ (homogenized) at poses ``(7,)``/``(N, 7)`` → ``(N,)`` in [0, 1]."""
    p = as_pose_batch(poses)
    out = np.empty(p.shape[0])
    for lo in range(0, p.shape[0], CHUNK):
        out[lo:lo + CHUNK] = dexterity_of(robot.wrench_matrix(p[lo:lo + CHUNK]))
    return out


def margins(robot: "RobotModel", poses: ArrayLike) -> MarginSet:
    """γC (normalized and raw), γD, γ = γC + γD and wrench feasibility at once."""
    raw, dex, flat = _evaluate(robot, poses)
    cap = raw / robot.capacity_normalization
    feasible = raw >= 0.0
    if flat is not None:
        feasible &= ~flat
    return MarginSet(capacity=cap, capacity_raw=raw, dexterity=dex, global_index=cap + dex,
                     wrench_feasible=feasible)


__all__ = ["MarginSet", "capacity_margin", "dexterity_margin", "margins", "hsm_capacity", "dexterity_of",
           "zonotope_facets", "facet_count", "RANK_TOLERANCE", "FACET_TOLERANCE"]
