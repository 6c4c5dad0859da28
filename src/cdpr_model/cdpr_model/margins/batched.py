"""Batched kernel of the margins: the reference HSM formulas with Cholesky algebra instead of an SVD.

For a stack of well-conditioned wrench matrices ``W (n, r, m)`` the two objects the HSM needs —
an orthonormal null-space basis of W and ``X = (W Wᵀ)⁻¹ W`` — come from the r × r Gram matrix
``G = W Wᵀ``: with its Cholesky factor ``L``, ``V = L⁻¹ W`` has orthonormal rows, ``X = L⁻ᵀ V``
and ``Π = I − Vᵀ V`` is the orthogonal projector onto the null space; d = m − r steps of a
pivoted Cholesky of Π give an orthonormal basis of it. γD comes from the eigenvalues of G.
Batched LAPACK on r × r blocks (eigvalsh, cholesky, inv) is several times cheaper than an SVD of
each r × m block, which is what the reference kernel pays.

Forming G squares the condition number, so poses with γD < ``FAST_PATH_MIN_DEXTERITY`` (of the
W the margin is computed on) are flagged, and the caller recomputes them with the reference
kernel. Every other pose agrees with the reference to ~1e-12 relative.
"""
from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .reference import FacetTable, KernelOut, hsm_from_gale, plucker

Array = NDArray[np.float64]

#: Poses with γD below this are flagged for the reference kernel (G = W Wᵀ squares κ).
FAST_PATH_MIN_DEXTERITY = 1e-2


def gram_dexterity(G: Array) -> Array:
    """1/κ(W) ``(n,)`` from the Gram matrices ``G = W Wᵀ (n, r, r)``; NaN where eigvalsh fails."""
    try:
        ev = np.linalg.eigvalsh(G)
    except np.linalg.LinAlgError:                          # pragma: no cover - no convergence
        return np.full(G.shape[0], np.nan)
    dex: Array = np.sqrt(np.maximum(ev[:, 0], 0.0) / ev[:, -1])     # callers ignore fp warnings
    return dex


def batched_kernel(W: Array, task: Array, t_min: float, t_max: float, tab: FacetTable,
                   delta: Array | None = None) -> KernelOut:
    """γC_raw, the band's γC_raw (``delta (n,)``, else None), 1/κ(W) and a redo flag for
    stacked ``W (n, r, m)``, tasks ``(n, k, r)``.

    Flagged poses (ill-conditioned, or a non-finite result) hold meaningless numbers; the
    caller replaces them with the reference kernel's.
    """
    n, r, m = W.shape
    d = m - r
    G = W @ W.transpose(0, 2, 1)
    dex = gram_dexterity(G)
    ok = dex >= FAST_PATH_MIN_DEXTERITY                     # False for NaN too
    if not ok.all():
        G = np.where(ok[:, None, None], G, np.eye(r))        # keeps cholesky from raising
    # (callers run this under np.errstate(all="ignore"): flagged poses may hold NaN)
    Li = np.linalg.inv(np.linalg.cholesky(G))
    V = Li @ W                                           # orthonormal rows
    X = Li.transpose(0, 2, 1) @ V                        # (W Wᵀ)⁻¹ W; ~10× less rounding than via G⁻¹
    Pi = np.eye(m) - V.transpose(0, 2, 1) @ V
    rows = np.arange(n)
    null = np.empty((n, d, m))
    for step in range(d):
        diag = Pi.diagonal(axis1=1, axis2=2)
        piv = np.argmax(diag, axis=1)
        vec = Pi[rows, piv] / np.sqrt(diag[rows, piv])[:, None]
        null[:, step] = vec
        if step + 1 < d:
            Pi = Pi - vec[:, :, None] * vec[:, None, :]
    raw, band = hsm_from_gale(plucker(null, tab), X, W, task, tab, t_min, t_max, delta)
    return raw, band, dex, ~ok | ~np.isfinite(raw)
