"""The fast kernel (:mod:`.fast`) compiled with numba: the same algebra, pose by pose, any m.

:func:`.fast.fast_kernel` spends its time on numpy's per-matrix LAPACK dispatch for stacks of
6 × 6 and 6 × 8 matrices (``eigvalsh`` ≈ 3.7 µs and ``solve`` ≈ 1.7 µs a pose at the planner's
~50-pose calls) and on the fixed cost of ~40 numpy calls (~70 µs for one pose). Here each pose
runs the same steps in compiled code: W from the 64 products ``q_a q_b p̄_c`` (the same matrix
``H``), the column normalization, ``G = W Wᵀ``, γD from the extreme eigenvalues of G (Householder + QL), ``X = G⁻¹ W``, the
projector ``Π = I − Wᵀ X``, an orthonormal-up-to-scale basis of its range (the null space of W,
d = m − 6) and its Plücker coordinates, and the facet stage of :func:`.fast._facets` (Gale
vectors gathered from the Plücker coordinates, ``h = (Δ/2) Σ |y|``, ``ZE = [X; t_mid − τᵀ] Y``).

* d = 2 (m = 8, the default robot): the wedge ``c1 ∧ c2`` of two pivoted columns of Π, as
  :mod:`.fast` (scale √μ), stored antisymmetric so that a Gale entry's sign is a transposition.
* any other d (m = 7, 9, 10, 12, ...): d pivoted Cholesky steps of Π give an orthonormal basis N
  (as :mod:`.batched`), and its d × d minors on every d-subset (the Plücker coordinates) come
  level by level by Laplace expansion along the last row: the k-minors of the first k rows
  from the (k − 1)-minors (Σ_k k·C(m, k) products: 12,288 for m = 12 against ~83,000 for 924
  separate 6 × 6 eliminations). Stored with their negatives, so a Gale entry is one lookup.

Degenerate facets (``Σ|y| < FACET_TOLERANCE · scale``) are skipped pose by pose (the numpy
kernel decides that test for the whole batch first; they agree wherever no facet is
degenerate, i.e. everywhere the tests sample). With a tension margin δ (one per pose) every
facet also gives the narrowed band's distance ``(Σ|y| (Δ/2 − δ) − |n·(c − w_e)|)/|n|``:
γC of [t_min + δ, t_max − δ] from the same facets.

:func:`jit_task_kernel` does the same for γC in a 4-row task wrench space (fx, fy, fz, mz; the
general path's batched Gale kernel took ~39 µs a pose there, this ~3 µs): each of the C(m, 3)
facet normals directly as the generalized cross product of its three cables' columns (signed
3 × 3 minors), γD still from the 6-D W; ``test_jit_kernel.py`` pins it to the general path and
``test_task_space.py`` to Qhull.

A task wrench that turns with the platform (the weight with the centre of mass off P) comes in
per pose (``(n, k, 6)``, computed by :meth:`~cdpr_model.wrench_model.WrenchModel.task_wrenches_at`).
The same acceptance as the numpy kernel: anything unusual (quaternion off unit norm, a position
far outside the frame, a zero-length cable, non-finite values) makes the whole call return None
and the caller takes the general path; ill-conditioned poses (γD < ``FAST_PATH_MIN_DEXTERITY``)
and non-finite results are flagged for the reference kernel.

numba is optional: :data:`AVAILABLE` is False without it, or with ``CDPR_MARGINS_JIT=0`` in the
environment, and :mod:`cdpr_model.margins` then uses the numpy kernels. The compiled code is
cached on disk (numba ``cache=True``), so only the first process after an install pays the
compilation (measured in docs/results.md); :func:`warm_up` compiles or loads it eagerly.
``tests/unit/model/test_jit_kernel.py`` pins this kernel to the numpy kernels and the reference,
``tests/unit/model/test_cable_count_kernels.py`` for m = 7, 9, 12 and the library robots.
"""
from __future__ import annotations

import importlib.util
import itertools
import math
import os
import time
from typing import Any, Callable

import numpy as np
from numpy.typing import NDArray

from ..poses import QUATERNION_TOLERANCE
from ..wrench_model import WrenchModel, WrenchModelSource, wrench_model_of
from .batched import FAST_PATH_MIN_DEXTERITY
from .fast import Consts, consts
from .reference import FACET_TOLERANCE, KernelOut, facet_table

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: numba is installed and not disabled by ``CDPR_MARGINS_JIT=0`` (it is imported, and the kernel
#: compiled or loaded, only at the first call: importing cdpr_model stays as cheap as before)
AVAILABLE = (importlib.util.find_spec("numba") is not None
             and os.environ.get("CDPR_MARGINS_JIT", "1").strip().lower() not in ("0", "false", "no", "off"))
#: seconds the first call of this process took to compile or load the kernel (None: not yet)
compile_seconds: float | None = None
#: successful compiled calls in this process, by kernel ("full", "task"); tests read it to
#: prove which path served a robot
calls: dict[str, int] = {"full": 0, "task": 0}


def _sym_eig_extremes(G: Array, E: Array) -> tuple[float, float]:
    """Smallest and largest eigenvalue of the symmetric 6 × 6 ``G`` by cyclic Jacobi sweeps on
    the copy ``E`` (stopped when the off-diagonal mass is below 1e-24 of the diagonal's: the eigenvalues' error is second order in it)."""
    for i in range(6):
        for j in range(6):
            E[i, j] = G[i, j]
    for _sweep in range(50):
        off = 0.0
        dia = 0.0
        for i in range(6):
            dia += E[i, i] * E[i, i]
            for j in range(i + 1, 6):
                off += E[i, j] * E[i, j]
        if off <= 1e-24 * dia:
            break
        for i in range(5):
            for j in range(i + 1, 6):
                aij = E[i, j]
                if aij == 0.0:
                    continue
                theta = (E[j, j] - E[i, i]) / (2.0 * aij)
                t = (1.0 if theta >= 0.0 else -1.0) / (abs(theta) + math.sqrt(theta * theta + 1.0))
                c = 1.0 / math.sqrt(t * t + 1.0)
                sn = t * c
                for k in range(6):                       # columns i, j
                    eki, ekj = E[k, i], E[k, j]
                    E[k, i] = c * eki - sn * ekj
                    E[k, j] = sn * eki + c * ekj
                for k in range(6):                       # rows i, j
                    eik, ejk = E[i, k], E[j, k]
                    E[i, k] = c * eik - sn * ejk
                    E[j, k] = sn * eik + c * ejk
    lo = E[0, 0]
    hi = E[0, 0]
    for i in range(1, 6):
        lo = min(lo, E[i, i])
        hi = max(hi, E[i, i])
    return lo, hi


def _sym_eig_ql(G: Array, E: Array, V: Array) -> tuple[float, float]:
    """Smallest and largest eigenvalue of the symmetric 6 × 6 ``G``: Householder reduction of
    the copy ``E`` (``V (2, 6)``: scratch) to tridiagonal form, then implicit QL with Wilkinson-type shifts on the
    tridiagonal (EISPACK's tred1 + tql1; eigenvalues only). About 6x cheaper than the Jacobi
    sweeps of :func:`_sym_eig_extremes`, which it falls back to if QL does not converge in 30
    iterations per eigenvalue (never seen). Absolute error ~ ε·λ_max, so γD = √(λ_min/λ_max)
    keeps ~1e-16·κ relative accuracy: far inside the 1e-9 the tests ask, for every pose the
    fast path keeps (κ ≤ 100, :data:`.batched.FAST_PATH_MIN_DEXTERITY`)."""
    n = 6
    for i in range(n):
        for j in range(n):
            E[i, j] = G[i, j]
    d = V[0]
    e = V[1]
    # --- Householder: row i (from the last) zeroed left of the subdiagonal
    for i in range(n - 1, 0, -1):
        l = i - 1
        h = 0.0
        if l > 0:
            scale = 0.0
            for k in range(i):
                scale += abs(E[i, k])
            if scale == 0.0:
                e[i] = E[i, l]
            else:
                for k in range(i):
                    E[i, k] /= scale
                    h += E[i, k] * E[i, k]
                f = E[i, l]
                g = -math.sqrt(h) if f >= 0.0 else math.sqrt(h)
                e[i] = scale * g
                h -= f * g
                E[i, l] = f - g
                f = 0.0
                for j in range(i):
                    g = 0.0
                    for k in range(j + 1):
                        g += E[j, k] * E[i, k]
                    for k in range(j + 1, i):
                        g += E[k, j] * E[i, k]
                    e[j] = g / h
                    f += e[j] * E[i, j]
                hh = f / (h + h)
                for j in range(i):
                    f = E[i, j]
                    g = e[j] - hh * f
                    e[j] = g
                    for k in range(j + 1):
                        E[j, k] -= f * e[k] + g * E[i, k]
        else:
            e[i] = E[i, l]
    for i in range(n):
        d[i] = E[i, i]
    # --- implicit QL on (d, e): e[i] couples d[i] and d[i + 1]
    for i in range(1, n):
        e[i - 1] = e[i]
    e[n - 1] = 0.0
    eps = 2.220446049250313e-16
    for l in range(n):
        it = 0
        while True:
            m = l
            while m < n - 1:
                dd = abs(d[m]) + abs(d[m + 1])
                if abs(e[m]) <= eps * dd:
                    break
                m += 1
            if m == l:
                break
            it += 1
            if it > 30:
                return _sym_eig(G, E)
            g = (d[l + 1] - d[l]) / (2.0 * e[l])
            r = math.sqrt(g * g + 1.0)
            g = d[m] - d[l] + e[l] / (g + (r if g >= 0.0 else -r))
            s = 1.0
            c = 1.0
            p = 0.0
            i = m - 1
            underflow = False
            while i >= l:
                f = s * e[i]
                b = c * e[i]
                r = math.sqrt(f * f + g * g)
                e[i + 1] = r
                if r == 0.0:
                    d[i + 1] -= p
                    e[m] = 0.0
                    underflow = True
                    break
                s = f / r
                c = g / r
                g = d[i + 1] - p
                r = (d[i] - g) * s + 2.0 * c * b
                p = s * r
                d[i + 1] = g + p
                g = c * r - b
                i -= 1
            if underflow:
                continue
            d[l] -= p
            e[l] = g
            e[m] = 0.0
    lo = d[0]
    hi = d[0]
    for i in range(1, n):
        lo = min(lo, d[i])
        hi = max(hi, d[i])
    return lo, hi


def _chol_solve(G: Array, W: Array, L: Array, X: Array) -> bool:
    """``X = G⁻¹ W`` for the SPD 6 × 6 ``G`` by Cholesky (``L`` scratch); False if G is not SPD."""
    for j in range(6):
        acc = G[j, j]
        for k in range(j):
            acc -= L[j, k] * L[j, k]
        if not acc > 0.0:
            return False
        L[j, j] = math.sqrt(acc)
        for i in range(j + 1, 6):
            acc = G[i, j]
            for k in range(j):
                acc -= L[i, k] * L[j, k]
            L[i, j] = acc / L[j, j]
    for col in range(W.shape[1]):
        for i in range(6):                               # L z = w
            acc = W[i, col]
            for k in range(i):
                acc -= L[i, k] * X[k, col]
            X[i, col] = acc / L[i, i]
        for i in range(5, -1, -1):                       # Lᵀ x = z
            acc = X[i, col]
            for k in range(i + 1, 6):
                acc -= L[k, i] * X[k, col]
            X[i, col] = acc / L[i, i]
    return True




def _pose_w_py(p: Array, s: int, Hs: Array, fa: IntArray, fb: IntArray, acc: Array, W: Array,
               max_abs: float, min_l2: float, qtol: float, m: int) -> bool:
    """W (6 × m, homogenized, unit cable directions) of pose ``p[s]`` into ``W`` from the 64
    products ``q_a q_b p̄_c`` (``Hs``: see :func:`_kernel_py`; ``acc`` (6m + 1,) scratch);
    False when the pose is unusual (position far out, quaternion off unit norm, a cable too
    short, non-finite values)."""
    ncol = 6 * m + 1
    x, y, z = p[s, 0], p[s, 1], p[s, 2]
    if not (abs(x) <= max_abs and abs(y) <= max_abs and abs(z) <= max_abs):
        return False
    pbar = (x, y, z, 1.0)
    for col in range(ncol):
        acc[col] = 0.0
    for ab in range(10):
        qab = p[s, 3 + fa[ab]] * p[s, 3 + fb[ab]]
        if qab == 0.0:
            continue                                            # yaw-only poses: 3 of the 10 pairs
        for c in range(4):
            f = qab * pbar[c]
            if f == 0.0:
                continue
            row = ab * 4 + c
            for col in range(ncol):
                acc[col] += f * Hs[row, col]
    if not abs(math.sqrt(acc[ncol - 1]) - 1.0) <= qtol:
        return False
    for r in range(6):
        for i in range(m):
            W[r, i] = acc[r * m + i]
    for i in range(m):
        l2 = W[0, i] * W[0, i] + W[1, i] * W[1, i] + W[2, i] * W[2, i]
        if not (l2 >= min_l2 and math.isfinite(l2)):
            return False
        inv = 1.0 / math.sqrt(l2)
        for r in range(6):
            W[r, i] *= inv
    return True


def _pose_scratch_py(m: int) -> tuple[Array, Array, Array, Array, Array]:
    """Scratch of :func:`_pose_w_dexterity` for m cables: ``(W, G, E, V, acc)``."""
    return np.empty((6, m)), np.empty((6, 6)), np.empty((6, 6)), np.empty((2, 6)), np.empty(6 * m + 1)


def _pose_w_dexterity_py(p: Array, s: int, Hs: Array, fa: IntArray, fb: IntArray,
                         scratch: tuple[Array, Array, Array, Array, Array],
                         max_abs: float, min_l2: float, qtol: float, m: int) -> float:
    """W of pose ``p[s]`` into ``scratch[0]`` (:func:`_pose_w`) and γD (:func:`_gram_dexterity`,
    G = W Wᵀ left in ``scratch[1]``); −1 when the pose is unusual (the caller's general path)."""
    W, G, E, V, acc = scratch
    if not _pose_w(p, s, Hs, fa, fb, acc, W, max_abs, min_l2, qtol, m):
        return -1.0
    return _gram_dexterity(W, G, E, V, m)


def _gram_dexterity_py(W: Array, G: Array, E: Array, V: Array, m: int) -> float:
    """γD = √(λ_min / λ_max) of G = W Wᵀ (``G`` filled, ``E``/``V`` scratch), m cables."""
    for r in range(6):
        for t in range(r, 6):
            acc = 0.0
            for i in range(m):
                acc += W[r, i] * W[t, i]
            G[r, t] = acc
            G[t, r] = acc
    lo, hi = _sym_eig_fast(G, E, V)
    return math.sqrt(max(lo, 0.0) / hi)


def _task_kernel_py(p: Array, Hs: Array, fa: IntArray, fb: IntArray, trip: IntArray, rows: IntArray,
                    task: Array, fc: Array, delta: Array, out3: Array, redo: NDArray[np.bool_]) -> bool:
    """:func:`_task_body` for m cables; m = 8 (the default robot) gets its own copy, compiled
    with the constant trip counts (measured ~3 % faster than the same loops over a variable m)."""
    m = (Hs.shape[1] - 1) // 6
    if m == 8:
        return _task_body(p, Hs, fa, fb, trip, rows, task, fc, delta, out3, redo, 8)
    return _task_body(p, Hs, fa, fb, trip, rows, task, fc, delta, out3, redo, m)


def _task_body_py(p: Array, Hs: Array, fa: IntArray, fb: IntArray, trip: IntArray, rows: IntArray,
                  task: Array, fc: Array, delta: Array, out3: Array, redo: NDArray[np.bool_], m: int) -> bool:
    """:func:`_kernel_py` for γC in a task wrench space of 4 rows of W (``rows``, e.g. fx, fy, fz,
    mz): the 4-D zonotope's facet normals directly, each orthogonal to the 3 cables of a triple
    ``trip[k]`` (the generalized cross product: signed 3 × 3 minors), h = half Σ |n·w_i| over the
    other cables, distance (h − |n·(c − w_e)|)/|n| for each task vertex ``task (1 | n, kt, 4)``
    (c = W_task t_mid, the zonotope's centre); a triple whose normal is below ``ftol`` of the
    product of its column norms spans no facet. γD stays that of the 6-D W. A pose with γD(W) <
    ``min_dex`` is flagged (κ(W_task) ≤ κ(W): the 4-row matrix is then well-conditioned too).
    ``fc``, ``delta``, ``out3``: as :func:`_kernel_py`."""
    t_mid, half, max_abs, min_l2, qtol, min_dex, ftol = fc[0], fc[1], fc[2], fc[3], fc[4], fc[5], fc[6]
    band = delta.shape[0] > 0
    raw, dex, raw_band = out3[0], out3[1], out3[2]
    n = p.shape[0]
    K = trip.shape[0]
    kt = task.shape[1]
    per_pose = task.shape[0] > 1
    scratch = _pose_scratch(m)
    W = scratch[0]
    T = np.empty((4, m))
    cw = np.empty((kt, 4))
    for s in range(n):
        d = _pose_w_dexterity(p, s, Hs, fa, fb, scratch, max_abs, min_l2, qtol, m)
        if d < 0.0:
            return False
        dex[s] = d
        if not d >= min_dex:
            raw[s] = np.nan
            redo[s] = True
            continue
        ts = s if per_pose else 0
        for r in range(4):
            c = 0.0
            for i in range(m):
                T[r, i] = W[rows[r], i]
                c += T[r, i]
            for t in range(kt):
                cw[t, r] = t_mid * c - task[ts, t, r]
        hb = half - delta[s] if band else half
        out = np.inf
        outb = np.inf
        for k in range(K):
            a, b, c3 = trip[k, 0], trip[k, 1], trip[k, 2]
            # n_r = (−1)^r det(rows ≠ r of [w_a w_b w_c])
            n0 = (T[1, a] * (T[2, b] * T[3, c3] - T[3, b] * T[2, c3])
                  - T[2, a] * (T[1, b] * T[3, c3] - T[3, b] * T[1, c3])
                  + T[3, a] * (T[1, b] * T[2, c3] - T[2, b] * T[1, c3]))
            n1 = -(T[0, a] * (T[2, b] * T[3, c3] - T[3, b] * T[2, c3])
                   - T[2, a] * (T[0, b] * T[3, c3] - T[3, b] * T[0, c3])
                   + T[3, a] * (T[0, b] * T[2, c3] - T[2, b] * T[0, c3]))
            n2 = (T[0, a] * (T[1, b] * T[3, c3] - T[3, b] * T[1, c3])
                  - T[1, a] * (T[0, b] * T[3, c3] - T[3, b] * T[0, c3])
                  + T[3, a] * (T[0, b] * T[1, c3] - T[1, b] * T[0, c3]))
            n3 = -(T[0, a] * (T[1, b] * T[2, c3] - T[2, b] * T[1, c3])
                   - T[1, a] * (T[0, b] * T[2, c3] - T[2, b] * T[0, c3])
                   + T[2, a] * (T[0, b] * T[1, c3] - T[1, b] * T[0, c3]))
            nn = math.sqrt(n0 * n0 + n1 * n1 + n2 * n2 + n3 * n3)
            la = math.sqrt(T[0, a] ** 2 + T[1, a] ** 2 + T[2, a] ** 2 + T[3, a] ** 2)
            lb = math.sqrt(T[0, b] ** 2 + T[1, b] ** 2 + T[2, b] ** 2 + T[3, b] ** 2)
            lc = math.sqrt(T[0, c3] ** 2 + T[1, c3] ** 2 + T[2, c3] ** 2 + T[3, c3] ** 2)
            if not nn > ftol * la * lb * lc:
                continue                                            # dependent generators: no facet
            hs = 0.0
            for i in range(m):
                if i != a and i != b and i != c3:
                    hs += abs(n0 * T[0, i] + n1 * T[1, i] + n2 * T[2, i] + n3 * T[3, i])
            h = hs * half
            for t in range(kt):
                dd = abs(n0 * cw[t, 0] + n1 * cw[t, 1] + n2 * cw[t, 2] + n3 * cw[t, 3])
                v = (h - dd) / nn
                if v < out:
                    out = v
                if band:
                    vb = (hs * hb - dd) / nn
                    if vb < outb:
                        outb = vb
        raw[s] = out
        if band:
            raw_band[s] = outb
        redo[s] = not math.isfinite(out)
    return True


def _null_plucker_py(Pi: Array, Q: Array, N: Array, lap: IntArray, M: Array, PP: Array) -> None:
    """Plücker coordinates of the null space (d ≠ 2): d pivoted Cholesky steps of the projector
    ``Pi (m, m)`` (copied to ``Q``) give an orthonormal basis ``N (d, m)``; its d × d minors on
    the d-subsets (lexicographic) by Laplace expansion level by level into ``M``. ``lap`` (see
    :func:`_laplace_table`): level k's entry s, at ``M[lap[1 + k] + s]``, is the k-minor of N's
    first k rows on the s-th k-subset S; its k terms (expansion along row k − 1, column S_j, sign
    (−1)^(k−1+j)) read the (k − 1)-minor ``M[lap[c]]`` and the column ``lap[c + 1]``,
    c = lap[d + 3 + k] + 2 (s k + j). ``PP[s]`` = the s-th d-minor, ``PP[C + s]`` = its negative."""
    m = Pi.shape[0]
    d = lap[0]                                   # N has one row even for d = 0 (m = 6 cables)
    for i in range(m):
        for j in range(m):
            Q[i, j] = Pi[i, j]
    for step in range(d):
        piv = 0
        for i in range(1, m):
            if Q[i, i] > Q[piv, piv]:
                piv = i
        inv = 1.0 / math.sqrt(Q[piv, piv])
        for i in range(m):
            N[step, i] = Q[piv, i] * inv
        if step + 1 < d:
            for i in range(m):
                for j in range(m):
                    Q[i, j] -= N[step, i] * N[step, j]
    M[0] = 1.0
    for k in range(1, d + 1):
        base = lap[1 + k]
        cb = lap[d + 3 + k]
        for s in range(lap[2 + k] - base):
            acc = 0.0
            for j in range(k):
                c = cb + 2 * (s * k + j)
                term = N[k - 1, lap[c + 1]] * M[lap[c]]
                acc += term if (k - 1 + j) % 2 == 0 else -term
            M[base + s] = acc
    base = lap[1 + d]
    C = lap[2 + d] - base
    for s in range(C):
        PP[s] = M[base + s]
        PP[C + s] = -M[base + s]


def _kernel_py(p: Array, Hs: Array, fa: IntArray, fb: IntArray, fcol: IntArray, fpp: IntArray, fhp: IntArray,
               lap: IntArray, task: Array, fc: Array, delta: Array, out3: Array, redo: NDArray[np.bool_]) -> bool:
    """:func:`_kernel_body` for m cables; m = 8 (the default robot) gets its own copy, compiled
    with the constant trip counts (measured ~3 % faster than the same loops over a variable m)."""
    m = (Hs.shape[1] - 1) // 6
    if m == 8:
        return _kernel_body(p, Hs, fa, fb, fcol, fpp, fhp, lap, task, fc, delta, out3, redo, 8)
    return _kernel_body(p, Hs, fa, fb, fcol, fpp, fhp, lap, task, fc, delta, out3, redo, m)


def _kernel_body_py(p: Array, Hs: Array, fa: IntArray, fb: IntArray, fcol: IntArray, fpp: IntArray,
                    fhp: IntArray, lap: IntArray, task: Array, fc: Array, delta: Array, out3: Array,
                    redo: NDArray[np.bool_], m: int) -> bool:
    """Pose-by-pose fast kernel, any m ≥ 7 (compiled by numba below). Returns False when the
    call must take the general path (the numpy kernel's None).

    ``Hs (40, 6m + 1)``: the rows of :class:`.fast.Consts` ``H`` for the products q_a q_b p̄_c
    with a ≤ b (the (a, b) and (b, a) rows summed; ``fa``/``fb`` (10,): the pairs). Facet k is
    supported on the cables ``fcol[k]`` (d + 1 of them), its Gale vector entries are
    ``PP[fpp[k]]`` (signs by the storage: antisymmetric for d = 2, negatives for other d) and
    ``h_k = half Σ |PP[fhp[k]]|``. ``lap``: the Laplace table of :func:`_null_plucker` (d ≠ 2).
    ``task (1 | n, kt, 6)``: the task wrench vertices (one set, or one per pose). ``fc``: t_mid,
    half = Δ/2, max_abs, min_l2, the quaternion tolerance, the smallest γD kept, the facet
    tolerance. Out: γC_raw into ``out3[0]``, γD into ``out3[1]``, the redo flags; with a
    tension margin per pose (``delta (n,)``; size 0: none) the band's γC_raw into ``out3[2]``.
    """
    t_mid, half, max_abs, min_l2, qtol, min_dex, ftol = fc[0], fc[1], fc[2], fc[3], fc[4], fc[5], fc[6]
    band = delta.shape[0] > 0
    raw, dex, raw_band = out3[0], out3[1], out3[2]
    n = p.shape[0]
    d = m - 6
    K = fcol.shape[0]
    nt = fcol.shape[1]
    kt = task.shape[1]
    per_pose = task.shape[0] > 1
    scratch = _pose_scratch(m)
    W, G = scratch[0], scratch[1]
    L = np.zeros((6, 6))
    X = np.empty((6, m))
    Pi = np.empty((m, m))
    npp = m * m
    nm = 0
    if d != 2:
        npp = 2 * (lap[2 + d] - lap[1 + d])
        nm = lap[2 + d]
    PP = np.empty(npp)
    Q = np.empty((m, m))
    N = np.empty((max(d, 1), m))
    M = np.empty(nm)
    A = np.empty((6 + kt, m))
    for s in range(n):
        dd = _pose_w_dexterity(p, s, Hs, fa, fb, scratch, max_abs, min_l2, qtol, m)
        if dd < 0.0:
            return False
        dex[s] = dd
        if not (dd >= min_dex and _solve(G, W, L, X)):             # X = (W Wᵀ)⁻¹ W
            raw[s] = np.nan
            redo[s] = True
            continue
        for i in range(m):
            for j in range(m):
                acc = 0.0
                for r in range(6):
                    acc += W[r, i] * X[r, j]
                Pi[i, j] = (1.0 if i == j else 0.0) - acc
        if d == 2:
            j1 = 0
            for i in range(1, m):
                if Pi[i, i] > Pi[j1, j1]:
                    j1 = i
            j2 = 0
            best = -np.inf
            for i in range(m):
                mnr = Pi[i, i] * Pi[j1, j1] - Pi[j1, i] * Pi[j1, i]
                if mnr > best:
                    best = mnr
                    j2 = i
            scale = math.sqrt(best)
            for a in range(m):
                for b in range(m):
                    PP[a * m + b] = Pi[j1, a] * Pi[j2, b] - Pi[j1, b] * Pi[j2, a]
        else:
            _null_plucker(Pi, Q, N, lap, M, PP)
            scale = 1.0                                                 # orthonormal basis
        for r in range(6):
            for i in range(m):
                A[r, i] = X[r, i]
        ts = s if per_pose else 0
        for t in range(kt):
            for i in range(m):
                acc = 0.0
                for r in range(6):
                    acc += task[ts, t, r] * X[r, i]
                A[6 + t, i] = t_mid - acc
        tol = ftol * half * scale
        hb = half - delta[s] if band else half
        out = np.inf
        outb = np.inf
        for k in range(K):
            hs = 0.0
            for e in range(fhp.shape[1]):
                hs += abs(PP[fhp[k, e]])
            h = hs * half
            if h < tol:
                continue                                            # no facet on this subset
            qn = 0.0
            for r in range(6):
                acc = 0.0
                for e in range(nt):
                    acc += A[r, fcol[k, e]] * PP[fpp[k, e]]
                qn += acc * acc
            rq = 1.0 / math.sqrt(qn)
            for t in range(kt):
                acc = 0.0
                for e in range(nt):
                    acc += A[6 + t, fcol[k, e]] * PP[fpp[k, e]]
                v = (h - abs(acc)) * rq
                if v < out:
                    out = v
                if band:
                    vb = (hs * hb - abs(acc)) * rq
                    if vb < outb:
                        outb = vb
        raw[s] = out
        if band:
            raw_band[s] = outb
        redo[s] = not math.isfinite(out)
    return True


def _laplace_table(m: int, d: int) -> tuple[IntArray, dict[tuple[int, ...], int]]:
    """The Laplace table of :func:`_null_plucker` for the d-minors of a d × m matrix, and the
    index of each d-subset (lexicographic, as ``facet_table(m).plucker_subsets``). Layout:
    ``[d, start of level 0..d+1 in M (d + 2), first term of level 0..d (d + 1), terms...]``,
    a term = (index in M of the (k − 1)-minor, column)."""
    levels = [list(itertools.combinations(range(m), k)) for k in range(d + 1)]
    where = [{S: i for i, S in enumerate(lv)} for lv in levels]
    start = np.cumsum([0] + [len(lv) for lv in levels]).tolist()
    head = 1 + (d + 2) + (d + 1)
    first = [0] * (d + 1)
    terms: list[int] = []
    for k in range(1, d + 1):
        first[k] = head + len(terms)
        for S in levels[k]:
            for j in range(k):                     # expansion along row k − 1, column S_j
                terms += [start[k - 1] + where[k - 1][S[:j] + S[j + 1:]], S[j]]
    return np.array([d] + start + first + terms, dtype=np.int64), where[d]


def _tables(cst: Consts) -> tuple[Any, ...]:
    """The compiled kernel's constants, derived once from :class:`.fast.Consts` (cached on it):
    ``Hs, fa, fb, fcol, fpp, fhp, lap, task (1, k, 6), fc``."""
    cached: tuple[Any, ...] | None = cst.derived.get("full")
    if cached is not None:
        return cached
    m = cst.m
    d = m - 6
    H = cst.H.reshape(4, 4, 4, 6 * m + 1)
    pairs = [(a, b) for a in range(4) for b in range(a, 4)]
    Hs = np.empty((len(pairs) * 4, 6 * m + 1))
    for r, (a, b) in enumerate(pairs):
        for c in range(4):
            Hs[r * 4 + c] = H[a, b, c] if a == b else H[a, b, c] + H[b, a, c]
    tab = cst.tab
    comps = [tuple(int(t) for t in T) for T in tab.complements]
    fcol = np.array(comps, dtype=np.int64)
    if d == 2:
        assert cst.gidx is not None
        gidx = cst.gidx.reshape(m, len(comps))
        fpp = np.array([[gidx[i, k] for i in T] for k, T in enumerate(comps)], dtype=np.int64)
        fhp = np.array([[T[i] * m + T[j] for i in range(len(T)) for j in range(i + 1, len(T))] for T in comps],
                       dtype=np.int64)
        lap = np.zeros(1, dtype=np.int64)
    else:
        lap, where = _laplace_table(m, d)
        C = len(where)
        # y_{t_i} = (−1)^i pl(T without t_i): the negatives are stored at C + s
        fpp = np.array([[where[T[:i] + T[i + 1:]] + (0 if i % 2 == 0 else C) for i in range(len(T))]
                        for T in comps], dtype=np.int64)
        fhp = np.array([[where[T[:i] + T[i + 1:]] for i in range(len(T))] for T in comps], dtype=np.int64)
    fa = np.array([a for a, _ in pairs], dtype=np.int64)
    fb = np.array([b for _, b in pairs], dtype=np.int64)
    fc = np.array([cst.t_mid, cst.half, cst.max_abs, cst.min_l2, QUATERNION_TOLERANCE, FAST_PATH_MIN_DEXTERITY,
                   FACET_TOLERANCE])
    got = (np.ascontiguousarray(Hs), fa, fb, fcol, fpp, fhp, lap, _task_array(cst.task_c), fc)
    cst.derived["full"] = got
    return got


# the helpers are looked up as globals by the compiled kernel: compiled versions replace them
_sym_eig: Callable[[Array, Array], tuple[float, float]] = _sym_eig_extremes
_sym_eig_fast: Callable[[Array, Array, Array], tuple[float, float]] = _sym_eig_ql
_solve: Callable[[Array, Array, Array, Array], bool] = _chol_solve
_pose_w = _pose_w_py
_gram_dexterity = _gram_dexterity_py
_pose_scratch = _pose_scratch_py
_pose_w_dexterity = _pose_w_dexterity_py
_null_plucker = _null_plucker_py
_kernel_body = _kernel_body_py
_task_body = _task_body_py
_kernel: Callable[..., bool] | None = None
_task_kernel: Callable[..., bool] | None = None


def _compile() -> None:
    global _sym_eig, _sym_eig_fast, _solve, _kernel, _pose_w, _gram_dexterity, _task_kernel
    global _pose_scratch, _pose_w_dexterity, _null_plucker, _kernel_body, _task_body
    import numba
    _sym_eig = numba.njit(cache=True, nogil=True)(_sym_eig_extremes)
    _sym_eig_fast = numba.njit(cache=True, nogil=True)(_sym_eig_ql)
    # inlined where they are called, so that the m = 8 copies of the kernels see a constant m
    _pose_w = numba.njit(cache=True, nogil=True, inline="always")(_pose_w_py)
    _gram_dexterity = numba.njit(cache=True, nogil=True, inline="always")(_gram_dexterity_py)
    _kernel_body = numba.njit(cache=True, nogil=True, inline="always")(_kernel_body_py)
    _task_body = numba.njit(cache=True, nogil=True, inline="always")(_task_body_py)
    _pose_scratch = numba.njit(cache=True, nogil=True, inline="always")(_pose_scratch_py)
    _pose_w_dexterity = numba.njit(cache=True, nogil=True, inline="always")(_pose_w_dexterity_py)
    _null_plucker = numba.njit(cache=True, nogil=True)(_null_plucker_py)
    _solve = numba.njit(cache=True, nogil=True)(_chol_solve)
    _kernel = numba.njit(cache=True, nogil=True)(_kernel_py)
    _task_kernel = numba.njit(cache=True, nogil=True)(_task_kernel_py)


def _task_array(task: Array) -> Array:
    """Task wrenches ``(k, r)`` or ``(n, k, r)`` as a contiguous ``(1 | n, k, r)`` array."""
    return np.ascontiguousarray(task[None] if task.ndim == 2 else task, dtype=np.float64)


#: ``delta`` of the kernels when no band is asked (size 0)
_NO_DELTA = np.zeros(0)


def jit_kernel(model: WrenchModel, cst: Consts, p: Array, task: Array | None = None,
               delta: Array | None = None) -> KernelOut | None:
    """γC_raw, the band's γC_raw (``delta (n,)``, else None), γD and the redo flags of
    :func:`.fast.fast_kernel` for float64 poses ``p (n, 7)`` (any n, any m), or None (the
    general path). ``cst``: the model's :class:`.fast.Consts`; ``task``: the homogenized task
    wrenches ``(k, 6)`` or per pose ``(n, k, 6)`` (default: the model's pose-independent ones)."""
    global compile_seconds
    import_s = 0.0
    if _kernel is None:
        t0 = time.perf_counter()
        _compile()
        import_s = time.perf_counter() - t0
    assert _kernel is not None
    n = p.shape[0]
    redo = np.zeros(n, dtype=bool)
    out3 = np.empty((3, n))
    t0 = time.perf_counter() if compile_seconds is None else 0.0
    Hs, fa, fb, fcol, fpp, fhp, lap, tk, fc = cst.derived.get("full") or _tables(cst)
    ok = _kernel(np.ascontiguousarray(p), Hs, fa, fb, fcol, fpp, fhp, lap, tk if task is None else _task_array(task),
                 fc, _NO_DELTA if delta is None else np.ascontiguousarray(delta, dtype=np.float64), out3, redo)
    if compile_seconds is None:
        compile_seconds = time.perf_counter() - t0 + import_s
    if not ok:
        return None
    calls["full"] += 1
    return out3[0], None if delta is None else out3[2], out3[1], redo


def jit_task_kernel(model: WrenchModel, cst: Consts, p: Array, rows: tuple[int, ...], task: Array | None = None,
                    delta: Array | None = None) -> KernelOut | None:
    """:func:`jit_kernel` with γC in the 4-row task wrench space ``rows`` (γD 6-D), or None.
    ``task``: all 6 rows, ``(k, 6)`` or ``(n, k, 6)`` (default: the model's pose-independent ones)."""
    if _task_kernel is None:
        _compile()
    assert _task_kernel is not None
    n = p.shape[0]
    redo = np.zeros(n, dtype=bool)
    out3 = np.empty((3, n))
    dl = _NO_DELTA if delta is None else np.ascontiguousarray(delta, dtype=np.float64)
    tables = _tables(cst)
    Hs, fa, fb, fc = tables[0], tables[1], tables[2], tables[8]
    key = ("task", tuple(rows))
    got = cst.derived.get(key)
    if got is None:
        trip = np.array(list(itertools.combinations(range(cst.m), 3)), dtype=np.int64)
        r = np.array(rows, dtype=np.int64)
        got = cst.derived[key] = (trip, r, _task_array(cst.task_c[:, r]))
    trip, r, task_rows = got
    tk = _task_array(task_rows if task is None else task[..., r])
    ok = _task_kernel(np.ascontiguousarray(p), Hs, fa, fb, trip, r, tk, fc, dl, out3, redo)
    if not ok:
        return None
    calls["task"] += 1
    return out3[0], None if delta is None else out3[2], out3[1], redo


def warm_up(source: WrenchModelSource) -> float:
    """Compile (or load from the cache) and run the kernels once (full and task wrench space,
    with and without a band) for a robot or its wrench model; the seconds it took (0 without numba)."""
    if not AVAILABLE:
        return 0.0
    model = wrench_model_of(source)
    t0 = time.perf_counter()
    centre = 0.5 * (np.asarray(model.frame_min, dtype=np.float64) + np.asarray(model.frame_max, dtype=np.float64))
    pose = np.concatenate([centre, [0.0, 0.0, 0.0, 1.0]])[None]
    cst = consts(model)
    delta = np.zeros(1)
    for dl in (None, delta):
        jit_kernel(model, cst, pose, None, dl)
        jit_task_kernel(model, cst, pose, (0, 1, 2, 5), None, dl)
    return time.perf_counter() - t0


__all__ = ["AVAILABLE", "calls", "compile_seconds", "jit_kernel", "jit_task_kernel", "warm_up"]
