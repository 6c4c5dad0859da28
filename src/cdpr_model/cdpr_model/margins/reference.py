"""Reference kernel of the capacity margin (HSM, Gale duality) and of the dexterity margin.

Capacity margin by the Hyperplane Shifting Method
-------------------------------------------------
With a wrench matrix ``W`` (r × m, r = 6 for the full wrench space, 4 for the task space of
the planner's DoF) and tensions ``t ∈ [t_min, t_max]^m``, the available wrench set is the
zonotope

    Z = { W t } = c + Σ_i [-1, 1] g_i,   c = W 1 (t_min + t_max)/2,   g_i = w_i Δ/2,  Δ = t_max - t_min.

Every facet of Z is parallel to r − 1 linearly independent columns ``W_S``; its normal ``n``
(two signs) satisfies ``nᵀ W_S = 0`` and its support value is ``nᵀ c + (Δ/2) Σ_j |nᵀ w_j|``.
The signed distance (eq. 7) of a task wrench ``w_e`` to the pair of facets is

    s(S, w_e) = ((Δ/2) Σ_j |y_j| − |nᵀ (c − w_e)|) / ‖n‖,   y = Wᵀ n,

and γC = min over facets and task-wrench vertices (eq. 8). Positive: w_e strictly inside Z.

Gale duality gives the facet normals of all C(m, r − 1) facet pairs at once: ``y = Wᵀ n`` lies
in the row space of W, i.e. it is orthogonal to the null space of W. With ``N`` (d × m,
d = m − r) an orthonormal null-space basis and ``T`` = complement of ``S`` (|T| = d + 1), ``y``
is supported on ``T`` and solves ``N_T y_T = 0``; so ``y_T`` is the generalized cross product
of the d rows of ``N_T``: ``y_{t_i} = (−1)^i det(N_T without column t_i)``. These d-minors are
the Plücker coordinates of the null space, computed once per pose and shared by all facets.
Then ``n = (W Wᵀ)⁻¹ W y``. ``y_T = 0`` exactly when ``W_S`` has rank < r − 1 (matroid
duality): such subsets span no facet and are skipped (``Σ|y| < FACET_TOLERANCE``).

This module computes the null basis and ``(W Wᵀ)⁻¹ W`` from one SVD per pose: robust and
exact to ~``ε/γD``. :mod:`.batched` computes the same two objects by Cholesky algebra (faster,
for well-conditioned W) and shares :func:`hsm_from_gale`.

Dexterity margin
----------------
γD = 1/κ(J) with J = Wᵀ (homogenized), κ the 2-norm condition number (eq. 10–11).

Degenerate cases
----------------
* Rank-deficient W (σ_min ≤ ``RANK_TOLERANCE`` σ_max): Z is flat and has no interior, so no
  task wrench is strictly inside it. γD = 0 and γC_raw = −dist(w_e, aff Z), minus the Euclidean
  distance of the worst task wrench to the affine hull of Z (``flat`` = True: the caller reports
  it as not wrench-feasible even when that distance is 0). This is not the limit of the facet
  formula as W becomes singular — that limit depends on the direction of approach — but a
  finite value that orders degenerate poses by how far the weight is from what the cables can
  produce.
* Near-singular W (γD < ``GALE_MIN_DEXTERITY``): the Plücker coordinates of genuine facets
  approach the rounding noise of the null basis; the facet normals are then taken from the SVD
  of each (r − 1)-column subset instead (:func:`_direct_capacity`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from itertools import combinations
from typing import Tuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import CdprError

Array = NDArray[np.float64]

#: σ_min / σ_max of W at or below which W is treated as rank-deficient.
RANK_TOLERANCE = 1e-12
#: A facet candidate whose Gale vector has Σ|y| below this (null basis orthonormal, so its
#: Plücker coordinates are O(1)) comes from dependent generators and is skipped.
FACET_TOLERANCE = 1e-10
#: Below this γD (of the W the margin is computed on) the facet normals come from each
#: (r − 1)-column subset instead of Gale duality.
GALE_MIN_DEXTERITY = 1e-5
#: Poses per chunk of a batched call: keeps the working set in cache.
CHUNK = 256


#: What every margins kernel returns for n poses (a plain tuple: the compiled path's per-call
#: cost counts): ``(raw, band, dex, flag)`` = γC_raw ``(n,)``; γC_raw at the narrowed band
#: [t_min + δ, t_max − δ] ``(n,)`` from the same facets (None when no δ was asked); γD = 1/κ(W)
#: ``(n,)``; a flag ``(n,)``: rank-deficient W (reference kernel) or "redo with the reference
#: kernel" (the faster kernels).
KernelOut = Tuple[Array, "Array | None", Array, NDArray[np.bool_]]


# ----------------------------------------------------------------------------- facet tables
@dataclass(frozen=True)
class FacetTable:
    """Index tables of the C(m, d + 1) facet pairs of a zonotope of m generators in R^r, d = m − r."""

    m: int
    r: int
    complements: NDArray[np.intp]       # (K, d+1) the sets T, sorted
    plucker_subsets: NDArray[np.intp]   # (C, d) all d-subsets of range(m)
    gather: NDArray[np.intp]            # (K, m) index into the Plücker coordinates of y's entries
    gsign: NDArray[np.float64]          # (K, m) (−1)^i on T (entry t_i), 0 off T


@lru_cache(maxsize=32)
def facet_table(m: int, r: int = 6) -> FacetTable:
    """The index tables of the C(m, r − 1) facet pairs (cached)."""
    d = m - r
    comps = list(combinations(range(m), d + 1))
    subsets = list(combinations(range(m), d))
    where = {s: i for i, s in enumerate(subsets)}
    gather = np.zeros((len(comps), m), dtype=np.intp)
    gsign = np.zeros((len(comps), m))
    for k, T in enumerate(comps):
        for i, t in enumerate(T):
            gather[k, t] = where[T[:i] + T[i + 1:]]
            gsign[k, t] = (-1.0) ** i
    return FacetTable(m, r, np.array(comps, dtype=np.intp).reshape(len(comps), d + 1),
                      np.array(subsets, dtype=np.intp).reshape(len(subsets), d), gather, gsign)


def facet_count(m: int, r: int = 6) -> int:
    """Number of facet pairs C(m, r − 1) examined for m cables in an r-D wrench space (some may be degenerate)."""
    return math.comb(m, r - 1)


# ----------------------------------------------------------------------------- checks
def check_wrench_batch(W: ArrayLike) -> Array:
    """``W`` as a float ``(N, r, m)`` batch, or CdprError ``BAD_WRENCH_MATRIX``."""
    arr = np.asarray(W, dtype=np.float64)
    if arr.ndim == 2:
        arr = arr[None]
    if arr.ndim != 3 or not (2 <= arr.shape[1] <= 6) or arr.shape[2] < arr.shape[1]:
        raise CdprError(f"wrench matrices must have shape (r, m) or (N, r, m) with 2 <= r <= 6 and m >= r "
                        f"(r = 6: full wrench space), got {np.shape(W)}", code="BAD_WRENCH_MATRIX")
    if not np.all(np.isfinite(arr)):
        raise CdprError("wrench matrix contains NaN or inf", code="BAD_WRENCH_MATRIX")
    return arr


def check_tasks(task: ArrayLike, n: int, r: int = 6) -> Array:
    """Task wrenches as ``(n, k, r)``, or CdprError ``BAD_TASK_WRENCH``."""
    arr = np.asarray(task, dtype=np.float64)
    if arr.ndim == 1:
        arr = arr[None]
    if arr.ndim == 2:
        arr = np.broadcast_to(arr[None], (n,) + arr.shape)
    if arr.ndim != 3 or arr.shape[0] != n or arr.shape[2] != r or arr.shape[1] < 1:
        raise CdprError(f"task wrenches must have shape ({r},), (k, {r}) or (N, k, {r}) to match the wrench "
                        f"matrix, got {np.shape(task)}", code="BAD_TASK_WRENCH")
    if not np.all(np.isfinite(arr)):
        raise CdprError("task wrenches contain NaN or inf", code="BAD_TASK_WRENCH")
    return arr


def check_bounds(t_min: float, t_max: float) -> None:
    """CdprError ``BAD_TENSION_BOUNDS`` unless t_min < t_max, both finite."""
    if not (math.isfinite(t_min) and math.isfinite(t_max) and t_min < t_max):
        raise CdprError(f"tension bounds must be finite with t_min < t_max, got {t_min}, {t_max}",
                        code="BAD_TENSION_BOUNDS")


# ----------------------------------------------------------------------------- shared HSM stage
def plucker(null: Array, tab: FacetTable) -> Array:
    """d-minors ``(n, C)`` of the null bases ``(n, d, m)`` on the d-subsets of the table."""
    d = null.shape[1]
    S = tab.plucker_subsets
    if d == 1:
        return null[:, 0, :]
    if d == 2:
        a, b = S[:, 0], S[:, 1]
        n0, n1 = null[:, 0], null[:, 1]
        return n0[:, a] * n1[:, b] - n0[:, b] * n1[:, a]
    if d == 3:
        a, b, c = S[:, 0], S[:, 1], S[:, 2]
        n0, n1, n2 = null[:, 0], null[:, 1], null[:, 2]
        return (n0[:, a] * (n1[:, b] * n2[:, c] - n1[:, c] * n2[:, b])
                - n0[:, b] * (n1[:, a] * n2[:, c] - n1[:, c] * n2[:, a])
                + n0[:, c] * (n1[:, a] * n2[:, b] - n1[:, b] * n2[:, a]))
    det: Array = np.linalg.det(null[:, :, S].transpose(0, 2, 1, 3))
    return det


def hsm_from_gale(pl: Array, X: Array, W: Array, task: Array, tab: FacetTable,
                  t_min: float, t_max: float, delta: Array | None = None) -> tuple[Array, Array | None]:
    """γC_raw ``(n,)`` from the Plücker coordinates ``pl (n, C)`` of orthonormal null bases, and
    with ``delta (n,)`` γC_raw of the bands [t_min + δ, t_max − δ] (else None).

    ``X (n, r, m)`` = (W Wᵀ)⁻¹ W; ``task (n, k, r)``. Facet normals ``n = X y`` (unnormalized);
    the distance is taken on ``c − w_e`` directly: near a singularity the tension-space form
    ``y·(t_c − τ)`` cancels huge terms (τ ~ |w_e|/σ_min). Narrowing the band by δ keeps every
    facet's normal and the centre c and shrinks its support by δ Σ_j |y_j|: the distance drops
    by δ Σ_j |y_j| / ‖n‖.
    """
    n = W.shape[0]
    half = 0.5 * (t_max - t_min)
    Y = pl.take(tab.gather, axis=1) * tab.gsign              # (n, K, m) Gale vectors y
    h = np.add.reduce(np.abs(Y), axis=2)                     # Σ_j |y_j|
    nv = Y @ X.transpose(0, 2, 1)                            # (n, K, r)
    q = np.add.reduce(nv * nv, axis=2)
    c = np.add.reduce(W, axis=2) * (0.5 * (t_max + t_min))   # (n, r) centre of the zonotope
    dd = np.abs(nv @ (c[:, None, :] - task).transpose(0, 2, 1))   # (n, K, k)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = (half * h[..., None] - dd) / np.sqrt(q)[..., None]
        sb = None if delta is None else \
            ((half - delta)[:, None, None] * h[..., None] - dd) / np.sqrt(q)[..., None]
    if not np.minimum.reduce(h, axis=None) >= FACET_TOLERANCE:
        s[h < FACET_TOLERANCE] = np.inf
        if sb is not None:
            sb[h < FACET_TOLERANCE] = np.inf
    raw: Array = np.minimum.reduce(s.reshape(n, -1), axis=1)
    return raw, None if sb is None else np.minimum.reduce(sb.reshape(n, -1), axis=1)


# ----------------------------------------------------------------------------- reference kernel
def reference_kernel(W: Array, task: Array, t_min: float, t_max: float, delta: Array | None = None
                     ) -> KernelOut:
    """γC_raw, the band's γC_raw (``delta (n,)``, else None), 1/κ(W) and the rank-deficiency
    flag for stacked ``W (n, r, m)``, tasks ``(n, k, r)``."""
    n, r, m = W.shape
    tab = facet_table(m, r)
    U, sv, Vt = np.linalg.svd(W, full_matrices=True)
    smax = sv[:, 0]
    flat = sv[:, -1] <= RANK_TOLERANCE * smax               # also catches W = 0
    dex = np.where(flat, 0.0, sv[:, -1] / np.where(smax > 0, smax, 1.0))
    safe = np.where(flat[:, None], 1.0, sv)
    X = (U / safe[:, None, :]) @ Vt[:, :r, :]                # (W Wᵀ)⁻¹ W = pinv(W)ᵀ
    raw, band = hsm_from_gale(plucker(Vt[:, r:, :], tab), X, W, task, tab, t_min, t_max, delta)
    weak = ~flat & (dex < GALE_MIN_DEXTERITY)
    if np.any(weak):
        got = _direct_capacity(W[weak], task[weak], t_min, t_max, None if delta is None else delta[weak])
        raw[weak] = got[0]
        if band is not None and got[1] is not None:
            band[weak] = got[1]
    if np.any(flat):
        c = W.sum(axis=2) * (0.5 * (t_max + t_min))
        for i in np.flatnonzero(flat):
            ranks = sv[i] > RANK_TOLERANCE * max(smax[i], 1e-300)
            u0 = U[i][:, ~ranks]                             # left null space of W
            off = (task[i] - c[i]) @ u0                      # (k, r − rank)
            raw[i] = -float(np.max(np.linalg.norm(off, axis=1)))
            if band is not None:                             # the distance to aff Z: no band in it
                band[i] = raw[i]
    return raw, band, dex, flat


def _direct_capacity(W: Array, task: Array, t_min: float, t_max: float, delta: Array | None = None
                     ) -> tuple[Array, Array | None]:
    """γC_raw (and with ``delta (n,)`` the band's) with each facet normal from the SVD of its
    r − 1 generators (slow; near-singular W)."""
    n, r, m = W.shape
    half = 0.5 * (t_max - t_min)
    subsets = np.array(list(combinations(range(m), r - 1)), dtype=np.intp)   # (K, r − 1)
    Ws = W[:, :, subsets].transpose(0, 2, 1, 3)                              # (n, K, r, r − 1)
    U, sv, _ = np.linalg.svd(Ws, full_matrices=True)
    normal = U[..., :, r - 1]                                                # (n, K, r) unit
    smax = np.linalg.norm(W, axis=(1, 2), ord=2)
    independent = sv[..., r - 2] > 1e-13 * smax[:, None]
    c = W.sum(axis=2) * (0.5 * (t_max + t_min))
    spread = np.abs(normal @ W).sum(axis=2)                                   # (n, K)
    support = half * spread
    dd = np.abs(normal @ (c[:, None, :] - task).transpose(0, 2, 1))           # (n, K, k)
    s = support[..., None] - dd
    s[~independent] = np.inf
    raw: Array = s.reshape(n, -1).min(axis=1)
    if delta is None:
        return raw, None
    sb = ((half - delta)[:, None] * spread)[..., None] - dd
    sb[~independent] = np.inf
    return raw, sb.reshape(n, -1).min(axis=1)


# ----------------------------------------------------------------------------- kernels on W
def hsm_capacity(W: ArrayLike, task_wrenches: ArrayLike, t_min: float, t_max: float) -> Array:
    """Raw capacity margin γC [units of W·t] of wrench matrices ``(r, m)``/``(N, r, m)``.

    ``task_wrenches``: vertices of the task wrench polytope, ``(r,)``, ``(k, r)`` or
    ``(N, k, r)``, in the same (homogenized) units as W t. Any m >= r (m = r: a parallelotope); r = 6 is the full
    wrench space, r = 4 the rows (fx, fy, fz, mz) of the planner's DoF.
    """
    check_bounds(t_min, t_max)
    Wb = check_wrench_batch(W)
    task = check_tasks(task_wrenches, Wb.shape[0], Wb.shape[1])
    out = np.empty(Wb.shape[0])
    for lo in range(0, Wb.shape[0], CHUNK):
        hi = lo + CHUNK
        out[lo:hi] = reference_kernel(Wb[lo:hi], task[lo:hi], t_min, t_max)[0]
    return out


def dexterity_of(W: ArrayLike) -> Array:
    """γD = 1/κ(Wᵀ) of wrench matrices ``(r, m)``/``(N, r, m)``; 0 when rank-deficient."""
    Wb = check_wrench_batch(W)
    sv = np.linalg.svd(Wb, compute_uv=False)
    smax = sv[:, 0]
    flat = sv[:, -1] <= RANK_TOLERANCE * smax
    dex: Array = np.where(flat, 0.0, sv[:, -1] / np.where(smax > 0, smax, 1.0))
    return dex


def zonotope_facets(W: ArrayLike, t_min: float, t_max: float) -> tuple[Array, Array]:
    """Facet hyperplanes ``A x <= b`` of the available wrench set of one W (r, m).

    Returns unit normals ``A (F, r)`` and offsets ``b (F,)`` (both signs of every non-degenerate
    facet pair; duplicates possible when > r − 1 generators share a facet). For plots, debugging
    and tests; the margins never build this list.
    """
    check_bounds(t_min, t_max)
    Wm = check_wrench_batch(W)
    if Wm.shape[0] != 1:
        raise CdprError("zonotope_facets takes a single (r, m) wrench matrix", code="BAD_WRENCH_MATRIX")
    Wm = Wm[0]
    r, m = Wm.shape
    normals = []
    for S in combinations(range(m), r - 1):
        u, s, _ = np.linalg.svd(Wm[:, S], full_matrices=True)
        if s[r - 2] <= 1e-12 * max(s[0], 1e-300):
            continue
        nvec = u[:, r - 1]
        normals.extend([nvec, -nvec])
    A = np.array(normals).reshape(-1, r)
    c = Wm @ np.full(m, 0.5 * (t_min + t_max))
    b = A @ c + 0.5 * (t_max - t_min) * np.abs(A @ Wm).sum(axis=1)
    return A, b
