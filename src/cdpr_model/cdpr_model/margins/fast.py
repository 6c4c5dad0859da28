"""Fast numpy kernel for 8 cables, full wrench space, chunks of up to ``FAST_CHUNK`` poses
(the numpy twin of the compiled kernel :mod:`.jit`, which serves any m; without numba other
cable counts take the general batched kernel).

The general batched kernel spends most of a small call on per-call overhead (pose validation,
rotation matrices, cable geometry: ~60 numpy calls before any margin), and on large batches
its generic null-space and facet stages cost more than this specialization. Here W comes from a
single matrix product and the margins from about forty numpy calls for all n poses of a chunk
(measured: the planner's 16-pose calls at parity with the former private-numpy code, large
batches ~1.4× the general kernel):

* W as a linear map of the 64 products ``q_a q_b p̄_c`` (p̄ = (x, y, z, 1)), scaled by |q|²,
  which the column normalization removes: ``|q|² v_i = (|q|² R) b_i + (p − a_i) Σ_a q_a²`` and
  ``|q|² (R b_i × v_i) = (|q|² R) b_i × (p − a_i)``, with ``|q|² R(q/|q|)`` a quadratic form in q.
  Its coefficients are read off :func:`cdpr_model.rotations.rotation_matrices` by polarization
  (no second quaternion formula). One more column gives |q|² for the unit-norm check.
* The algebra of :mod:`.batched` (γD from eigvalsh of W Wᵀ), except ``X = (W Wᵀ)⁻¹ W`` by one
  LU solve (fewer calls than Cholesky + inverse; relative error ≲ ε/γD² ≤ 2e-12 on the poses it
  keeps, γD ≥ ``FAST_PATH_MIN_DEXTERITY``), with the
  null space (d = 2) spanned by two pivoted columns of the projector Π = I − Wᵀ X: their wedge
  ``c1 ∧ c2 = √μ (n0 ∧ n1)`` (μ the 2 × 2 principal minor of Π on the pivots) gives the
  Plücker coordinates of an orthonormal basis up to that scale; the facet stage
  (:func:`_facets`) is :func:`.reference.hsm_from_gale` arranged for fewer calls.

Anything unusual — NaN/inf, a quaternion off unit norm, a cable of zero length, a position far
outside the frame — returns None and the caller takes the general path, which raises the precise
error; ill-conditioned poses are flagged for the reference kernel as in :mod:`.batched`.
The constants (:class:`Consts`, per :class:`~cdpr_model.wrench_model.WrenchModel`) hold W's
linear map for any m, so the compiled kernel shares them; the Gale gather tables are those of
m = 8 (d = 2) only.
test_small_batch pins this kernel to the reference kernel and to Qhull at every batch size, and
test_capacity_oracle the whole batched path.
"""
from __future__ import annotations

import math
import weakref
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..poses import QUATERNION_TOLERANCE
from ..rotations import rotation_matrices
from ..wrench_model import WrenchModel
from .batched import FAST_PATH_MIN_DEXTERITY
from .reference import FACET_TOLERANCE, GALE_MIN_DEXTERITY, KernelOut, facet_table

Array = NDArray[np.float64]

#: Poses per call of the kernel (measured best for large batches: 64–128; keeps the working set in cache).
FAST_CHUNK = 128
#: Up to this many poses the kernel takes one SVD per pose instead of eigvalsh + solve (measured).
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


class Consts:
    """Per-model constants, built on first use: W's linear map ``H`` (any m), the Gale gather
    tables of m = 8 (``gidx``, ``half_pairs``; None otherwise) and the acceptance bounds."""

    def __init__(self, model: WrenchModel) -> None:
        m = model.num_cables
        self.m = m
        self.tab = facet_table(m, 6)
        rb = np.einsum("abrc,ic->abri", quadratic_rotation(), model.anchor_points)   # (4, 4, 3, m)
        eps = np.zeros((3, 3, 3))
        eps[0, 1, 2] = eps[1, 2, 0] = eps[2, 0, 1] = 1.0
        eps[0, 2, 1] = eps[2, 1, 0] = eps[1, 0, 2] = -1.0
        pa = np.zeros((4, 3, m))                                  # p − a_i as p̄ @ pa
        pa[:3] = np.eye(3)[:, :, None]
        pa[3] = -model.exit_points.T
        H = np.zeros((4, 4, 4, 6, m))                             # [a, b, c, row of W, cable]
        H[:, :, 3, :3] = rb
        for a in range(4):
            H[a, a, :, :3] += pa
        H[:, :, :, 3:] = np.einsum("rst,absi,cti->abcri", eps, rb, pa) / model.characteristic_length
        qnorm = np.zeros((4, 4, 4))
        qnorm[range(4), range(4), 3] = 1.0                        # Σ_a q_a q_a · 1 = |q|²
        self.H = np.ascontiguousarray(np.hstack([H.reshape(64, 6 * m), qnorm.reshape(64, 1)]))
        self.half = 0.5 * (model.t_max - model.t_min)
        self.gidx: NDArray[np.intp] | None = None
        self.half_pairs: Array | None = None
        if m == 8:
            # Gale vector of facet k, entry t: gsign · pl(subset gather[k, t]); pl(a, b) = P[a, b] for
            # a < b and −pl = P[b, a], so the sign is a transposition; entries off T read P[0, 0] = 0.
            S, tab = self.tab.plucker_subsets, self.tab
            a, b = S[tab.gather, 0], S[tab.gather, 1]                 # (K, m)
            gidx = np.where(tab.gsign > 0, a * m + b, np.where(tab.gsign < 0, b * m + a, 0))
            self.gidx = np.ascontiguousarray(gidx.T).ravel()          # (m, K) flat: Gale vectors as columns
            half_pairs = np.zeros((m * m, len(tab.complements)))      # |P| @ this = (Δ/2) Σ_j |y_j|
            for k, T in enumerate(tab.complements):
                for i in range(len(T)):
                    for j in range(i + 1, len(T)):
                        half_pairs[T[i] * m + T[j], k] = self.half
            self.half_pairs = half_pairs
        self.t_mid = 0.5 * (model.t_max + model.t_min)
        self.eye = np.eye(m)
        self.ones = np.ones((FAST_CHUNK, 1))
        self.rows = np.arange(FAST_CHUNK)
        self.task = np.array(model.task_wrenches, dtype=np.float64)  # (k, 6)
        self.task_c = np.ascontiguousarray(self.task, dtype=np.float64)
        # |x_j| ≤ max_abs implies the position is within checked_poses' range; beyond it
        # the general path decides (and raises PoseOutOfRangeError when it is far out).
        corner = float(np.max(np.maximum(np.abs(model.frame_min), np.abs(model.frame_max))))
        self.max_abs = model.position_limit - corner
        self.min_l2 = 1.01 * model.min_cable_length ** 2          # |q|⁴ ≤ 1.004 within the tolerance
        #: derived tables of the compiled kernels (:mod:`.jit`), cached here per model
        self.derived: dict[Any, Any] = {}


_cache: "weakref.WeakKeyDictionary[WrenchModel, Consts]" = weakref.WeakKeyDictionary()


def consts(model: WrenchModel) -> Consts:
    """The model's constants (built on first use, cached per model)."""
    cst = _cache.get(model)
    if cst is None:
        cst = _cache[model] = Consts(model)
    return cst


def fast_kernel(model: WrenchModel, p: Array, delta: Array | None = None) -> KernelOut | None:
    """γC_raw, the band's γC_raw (``delta (n,)``, else None), γD and a redo flag for float64
    poses ``p (n, 7)`` (not validated), n ≤ FAST_CHUNK, m = 8.

    None: something unusual (see the module doc); the caller takes the general path.
    Run under ``np.errstate(all="ignore")``.
    """
    cst = _cache.get(model)
    if cst is None:
        cst = _cache[model] = Consts(model)
    if cst.m != 8:
        raise ValueError("fast_kernel: the numpy fast kernel is the m = 8 one")
    n = p.shape[0]
    q = p[:, 3:]
    pbar = np.concatenate((p[:, :3], cst.ones[:n]), axis=1)
    feat = (q[:, :, None, None] * (q[:, :, None] * pbar[:, None, :])[:, None]).reshape(n, 64)
    out = feat @ cst.H
    W = out[:, :48].reshape(n, 6, 8)                              # |q|² W, columns not normalized
    W3 = W[:, :3]
    l2 = np.add.reduce(W3 * W3, axis=1)                           # |q|⁴ l_i²
    if not (float(_max(np.abs(np.sqrt(out[:, 48]) - 1.0), axis=None)) <= QUATERNION_TOLERANCE
            and float(_max(np.abs(p[:, :3]), axis=None)) <= cst.max_abs
            and math.isfinite(float(np.add.reduce(l2, axis=None)))
            and float(_min(l2, axis=None)) >= cst.min_l2):
        return None
    W = W / np.sqrt(l2)[:, None, :]
    if n <= SVD_BATCH:
        # One SVD per pose is cheaper than eigvalsh + solve and the projector for a pose or two.
        U, sv, Vt = np.linalg.svd(W, full_matrices=True)
        dex = sv[:, 5] / sv[:, 0]
        X = (U / sv[:, None, :]) @ Vt[:, :6, :]
        P = Vt[:, 6, :, None] * Vt[:, 7, None, :]                  # orthonormal null basis: μ = 1
        raw, band = _facets(model, cst, p, (P - P.transpose(0, 2, 1)).reshape(n, 64), X, np.ones(n), delta)
        return raw, band, dex, ~(dex >= GALE_MIN_DEXTERITY) | ~np.isfinite(raw)
    J = W.transpose(0, 2, 1).copy()                               # contiguous operands keep matmul on BLAS
    G = W @ J
    try:
        ev = np.linalg.eigvalsh(G)
    except np.linalg.LinAlgError:                                 # pragma: no cover - no convergence
        return None
    dex = np.sqrt(np.maximum(ev[:, 0], 0.0) / ev[:, 5])
    ok = dex >= FAST_PATH_MIN_DEXTERITY
    if not ok.all():
        G = np.where(ok[:, None, None], G, np.eye(6))             # keeps solve from raising
    X = np.linalg.solve(G, W)                                     # (W Wᵀ)⁻¹ W (LU: one LAPACK call)
    Pi = cst.eye - J @ X
    rows = cst.rows[:n]
    diag = Pi.diagonal(axis1=1, axis2=2)
    j1 = np.argmax(diag, axis=1)
    c1 = Pi[rows, j1]
    minor = diag * diag[rows, j1][:, None] - c1 * c1              # 2 × 2 principal minors with j1
    j2 = np.argmax(minor, axis=1)
    P = c1[:, :, None] * Pi[rows, j2][:, None, :]
    raw, band = _facets(model, cst, p, (P - P.transpose(0, 2, 1)).reshape(n, 64), X, np.sqrt(minor[rows, j2]),
                        delta)
    return raw, band, dex, ~ok | ~np.isfinite(raw)


def _facets(model: WrenchModel, cst: Consts, p: Array, P: Array, X: Array, scale: Array,
            delta: Array | None) -> tuple[Array, Array | None]:
    """γC_raw (and the band's, with ``delta``) from ``P (n, 64)`` = scale · (Plücker coordinates
    of an orthonormal null basis) at a·m + b.

    The formulas of :func:`.reference.hsm_from_gale`, arranged for few calls: the Gale vectors
    as columns gathered straight from the antisymmetric P (signs by transposition), Σ|y| as one
    product, and the normals ``n = X y`` together with ``y·(t_mid 1 − τ) = n·(c − w_e)`` (τ the
    minimum-norm tensions of w_e) as another. Every term is linear in y, so the scale cancels
    except in the degeneracy test.
    """
    assert cst.gidx is not None and cst.half_pairs is not None
    n = P.shape[0]
    Y = P.take(cst.gidx, axis=1).reshape(n, 8, -1)                # (n, m, K)
    h = np.abs(P) @ cst.half_pairs                                # (Δ/2) Σ_j |y_j|
    if model.pose_dependent_task:
        tw = model.task_wrenches_at(p)[0] @ X                     # (n, k, m) = τᵀ
    else:
        tw = cst.task @ X
    ZE = np.concatenate((X, cst.t_mid - tw), axis=1) @ Y          # (n, 6 + k, K)
    qn = np.add.reduce(ZE[:, :6] * ZE[:, :6], axis=1)
    num = h[:, None, :] - np.abs(ZE[:, 6:])
    numb = None if delta is None else (h * (1.0 - delta / cst.half)[:, None])[:, None, :] - np.abs(ZE[:, 6:])
    tol = FACET_TOLERANCE * cst.half
    if not float(_min(h, axis=None)) >= tol * float(_min(scale)):
        degenerate = np.broadcast_to((h < tol * scale[:, None])[:, None, :], num.shape)
        num[degenerate] = np.inf
        if numb is not None:
            numb[degenerate] = np.inf
    rq = np.sqrt(qn)[:, None, :]
    raw: Array = _min((num / rq).reshape(n, -1), axis=1)
    return raw, None if numb is None else _min((numb / rq).reshape(n, -1), axis=1)
