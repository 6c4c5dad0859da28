"""The fast kernel (:mod:`.fast`) compiled with numba: the same algebra, pose by pose.

:func:`.fast.fast_kernel` spends its time on numpy's per-matrix LAPACK dispatch for stacks of
6 × 6 and 6 × 8 matrices (``eigvalsh`` ≈ 3.7 µs and ``solve`` ≈ 1.7 µs a pose at the planner's
~50-pose calls) and on the fixed cost of ~40 numpy calls (~70 µs for one pose). Here each pose
runs the same steps in compiled code: W from the 64 products ``q_a q_b p̄_c`` (the same matrix
``H``), the column normalization, ``G = W Wᵀ``, γD from the extreme eigenvalues of G (Householder + QL), ``X = G⁻¹ W``, the
projector ``Π = I − Wᵀ X`` and its two pivoted columns, and the facet stage of
:func:`.fast._facets` (Gale vectors gathered from the antisymmetric P, ``h = |P| · half_pairs``,
``ZE = [X; t_mid − τᵀ] Y``). Degenerate facets (``h < FACET_TOLERANCE · half · scale``) are
skipped pose by pose (the numpy kernel decides that test for the whole batch first; they agree
wherever no facet is degenerate, i.e. everywhere the tests sample).

:func:`jit_task_kernel` does the same for γC in a 4-row task wrench space (fx, fy, fz, mz; the
general path's batched Gale kernel took ~39 µs a pose there, this ~3 µs): each of the C(8, 3)
facet normals directly as the generalized cross product of its three cables' columns (signed
3 × 3 minors), γD still from the 6-D W; ``test_jit_kernel.py`` pins it to the general path and
``test_task_space.py`` to Qhull.

The same acceptance as the numpy kernel: anything unusual (quaternion off unit norm, a position
far outside the frame, a zero-length cable, non-finite values) makes the whole call return None
and the caller takes the general path; ill-conditioned poses (γD < ``FAST_PATH_MIN_DEXTERITY``)
and non-finite results are flagged for the reference kernel.

numba is optional: :data:`AVAILABLE` is False without it, or with ``CDPR_MARGINS_JIT=0`` in the
environment, and :mod:`cdpr_model.margins` then uses the numpy kernel. The compiled code is
cached on disk (numba ``cache=True``), so only the first process after an install pays the
compilation (measured in docs/results.md); :func:`warm_up` compiles or loads it eagerly.
``tests/unit/margins/test_jit_kernel.py`` pins this kernel to the numpy kernel and the reference.
"""
from __future__ import annotations

import importlib.util
import itertools
import math
import os
import time
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from ..poses import QUATERNION_TOLERANCE
from .batched import FAST_PATH_MIN_DEXTERITY
from .reference import FACET_TOLERANCE

if TYPE_CHECKING:  # pragma: no cover
    from ..robot import RobotModel

Array = NDArray[np.float64]

#: numba is installed and not disabled by ``CDPR_MARGINS_JIT=0`` (it is imported, and the kernel
#: compiled or loaded, only at the first call: importing cdpr_model stays as cheap as before)
AVAILABLE = (importlib.util.find_spec("numba") is not None
             and os.environ.get("CDPR_MARGINS_JIT", "1").strip().lower() not in ("0", "false", "no", "off"))
#: seconds the first call of this process took to compile or load the kernel (None: not yet)
compile_seconds: float | None = None


def _sym_eig_extremes(G, E):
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


def _sym_eig_ql(G, E, V):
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


def _chol_solve(G, W, L, X):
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


def _pose_w_py(p, s, Hs, fa, fb, acc48, W, max_abs, min_l2, qtol):
    """W (6 × 8, homogenized, unit cable directions) of pose ``p[s]`` into ``W`` from the 64
    products ``q_a q_b p̄_c`` (``Hs``: see :func:`_kernel_py`); False when the pose is unusual
    (position far out, quaternion off unit norm, a cable too short, non-finite values)."""
    x, y, z = p[s, 0], p[s, 1], p[s, 2]
    if not (abs(x) <= max_abs and abs(y) <= max_abs and abs(z) <= max_abs):
        return False
    pbar = (x, y, z, 1.0)
    for col in range(49):
        acc48[col] = 0.0
    for ab in range(10):
        qab = p[s, 3 + fa[ab]] * p[s, 3 + fb[ab]]
        if qab == 0.0:
            continue                                            # yaw-only poses: 3 of the 10 pairs
        for c in range(4):
            f = qab * pbar[c]
            if f == 0.0:
                continue
            row = ab * 4 + c
            for col in range(49):
                acc48[col] += f * Hs[row, col]
    if not abs(math.sqrt(acc48[48]) - 1.0) <= qtol:
        return False
    for r in range(6):
        for i in range(8):
            W[r, i] = acc48[r * 8 + i]
    for i in range(8):
        l2 = W[0, i] * W[0, i] + W[1, i] * W[1, i] + W[2, i] * W[2, i]
        if not (l2 >= min_l2 and math.isfinite(l2)):
            return False
        inv = 1.0 / math.sqrt(l2)
        for r in range(6):
            W[r, i] *= inv
    return True


def _pose_scratch_py():
    """Scratch of :func:`_pose_w_dexterity`: ``(W, G, E, V, acc48)``."""
    return np.empty((6, 8)), np.empty((6, 6)), np.empty((6, 6)), np.empty((2, 6)), np.empty(49)


def _pose_w_dexterity_py(p, s, Hs, fa, fb, scratch, max_abs, min_l2, qtol):
    """W of pose ``p[s]`` into ``scratch[0]`` (:func:`_pose_w`) and γD (:func:`_gram_dexterity`,
    G = W Wᵀ left in ``scratch[1]``); −1 when the pose is unusual (the caller's general path)."""
    W, G, E, V, acc48 = scratch
    if not _pose_w(p, s, Hs, fa, fb, acc48, W, max_abs, min_l2, qtol):
        return -1.0
    return _gram_dexterity(W, G, E, V)


def _gram_dexterity_py(W, G, E, V):
    """γD = √(λ_min / λ_max) of G = W Wᵀ (``G`` filled, ``E``/``V`` scratch)."""
    for r in range(6):
        for t in range(r, 6):
            acc = 0.0
            for i in range(8):
                acc += W[r, i] * W[t, i]
            G[r, t] = acc
            G[t, r] = acc
    lo, hi = _sym_eig_fast(G, E, V)
    return math.sqrt(max(lo, 0.0) / hi)


def _task_kernel_py(p, Hs, fa, fb, trip, rows, task, t_mid, half, max_abs, min_l2, qtol, min_dex, ftol,
                    raw, dex, redo):
    """:func:`_kernel_py` for γC in a task wrench space of 4 rows of W (``rows``, e.g. fx, fy, fz,
    mz): the 4-D zonotope's facet normals directly, each orthogonal to the 3 cables of a triple
    ``trip[k]`` (the generalized cross product: signed 3 × 3 minors), h = half Σ |n·w_i| over the
    other cables, distance (h − |n·(c − w_e)|)/|n| for each task vertex ``task (kt, 4)`` (c =
    W_task t_mid, the zonotope's centre); a triple whose normal is below ``ftol`` of the product
    of its column norms spans no facet. γD stays that of the 6-D W. A pose with γD(W) <
    ``min_dex`` is flagged (κ(W_task) ≤ κ(W): the 4-row matrix is then well-conditioned too)."""
    n = p.shape[0]
    K = trip.shape[0]
    kt = task.shape[0]
    scratch = _pose_scratch()
    W = scratch[0]
    T = np.empty((4, 8))
    cw = np.empty((kt, 4))
    for s in range(n):
        d = _pose_w_dexterity(p, s, Hs, fa, fb, scratch, max_abs, min_l2, qtol)
        if d < 0.0:
            return False
        dex[s] = d
        if not d >= min_dex:
            raw[s] = np.nan
            redo[s] = True
            continue
        for r in range(4):
            c = 0.0
            for i in range(8):
                T[r, i] = W[rows[r], i]
                c += T[r, i]
            for t in range(kt):
                cw[t, r] = t_mid * c - task[t, r]
        out = np.inf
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
            h = 0.0
            for i in range(8):
                if i != a and i != b and i != c3:
                    h += abs(n0 * T[0, i] + n1 * T[1, i] + n2 * T[2, i] + n3 * T[3, i])
            h *= half
            for t in range(kt):
                v = (h - abs(n0 * cw[t, 0] + n1 * cw[t, 1] + n2 * cw[t, 2] + n3 * cw[t, 3])) / nn
                if v < out:
                    out = v
        raw[s] = out
        redo[s] = not math.isfinite(out)
    return True


def _kernel_py(p, Hs, fa, fb, fcol, fpp, fhp, task, t_mid, half, max_abs, min_l2, qtol, min_dex, ftol,
               raw, dex, redo):
    """Pose-by-pose fast kernel (compiled by numba below). Returns False when the call must take
    the general path (the numpy kernel's None).

    ``Hs (40, 49)``: the rows of :class:`.fast._Consts` ``H`` for the products q_a q_b p̄_c with
    a ≤ b (the (a, b) and (b, a) rows summed; ``fa``/``fb`` (10,): the pairs). Facet k is
    supported on the cables ``fcol[k]`` (d + 1 = 3 of them), its Gale vector entries are
    ``P.flat[fpp[k]]`` (signs by the transposition, as ``gidx``) and ``h_k = half Σ |P.flat[fhp[k]]|``.
    """
    n = p.shape[0]
    K = fcol.shape[0]
    nt = fcol.shape[1]
    kt = task.shape[0]
    scratch = _pose_scratch()
    W, G = scratch[0], scratch[1]
    L = np.zeros((6, 6))
    X = np.empty((6, 8))
    Pi = np.empty((8, 8))
    PP = np.empty(64)
    A = np.empty((6 + kt, 8))
    for s in range(n):
        d = _pose_w_dexterity(p, s, Hs, fa, fb, scratch, max_abs, min_l2, qtol)
        if d < 0.0:
            return False
        dex[s] = d
        if not (d >= min_dex and _solve(G, W, L, X)):              # X = (W Wᵀ)⁻¹ W
            raw[s] = np.nan
            redo[s] = True
            continue
        for i in range(8):
            for j in range(8):
                acc = 0.0
                for r in range(6):
                    acc += W[r, i] * X[r, j]
                Pi[i, j] = (1.0 if i == j else 0.0) - acc
        j1 = 0
        for i in range(1, 8):
            if Pi[i, i] > Pi[j1, j1]:
                j1 = i
        j2 = 0
        best = -np.inf
        for i in range(8):
            mnr = Pi[i, i] * Pi[j1, j1] - Pi[j1, i] * Pi[j1, i]
            if mnr > best:
                best = mnr
                j2 = i
        scale = math.sqrt(best)
        for a in range(8):
            for b in range(8):
                PP[a * 8 + b] = Pi[j1, a] * Pi[j2, b] - Pi[j1, b] * Pi[j2, a]
        for r in range(6):
            for i in range(8):
                A[r, i] = X[r, i]
        for t in range(kt):
            for i in range(8):
                acc = 0.0
                for r in range(6):
                    acc += task[t, r] * X[r, i]
                A[6 + t, i] = t_mid - acc
        tol = ftol * half * scale
        out = np.inf
        for k in range(K):
            h = 0.0
            for e in range(fhp.shape[1]):
                h += abs(PP[fhp[k, e]])
            h *= half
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
        raw[s] = out
        redo[s] = not math.isfinite(out)
    return True


def _tables(cst) -> tuple:
    """The compiled kernel's constants, derived once from :class:`.fast._Consts` (cached on it)."""
    got = getattr(cst, "_jit_tables", None)
    if got is not None:
        return got
    m = 8
    H = cst.H.reshape(4, 4, 4, 49)
    pairs = [(a, b) for a in range(4) for b in range(a, 4)]
    Hs = np.empty((len(pairs) * 4, 49))
    for r, (a, b) in enumerate(pairs):
        for c in range(4):
            Hs[r * 4 + c] = H[a, b, c] if a == b else H[a, b, c] + H[b, a, c]
    tab = cst.tab
    K = len(tab.complements)
    gidx = cst.gidx.reshape(m, K)
    fcol = np.array([list(T) for T in tab.complements], dtype=np.int64)
    fpp = np.array([[gidx[i, k] for i in T] for k, T in enumerate(tab.complements)], dtype=np.int64)
    fhp = np.array([[T[i] * m + T[j] for i in range(len(T)) for j in range(i + 1, len(T))]
                    for T in tab.complements], dtype=np.int64)
    got = (np.ascontiguousarray(Hs), np.array([a for a, _ in pairs], dtype=np.int64),
           np.array([b for _, b in pairs], dtype=np.int64), fcol, fpp, fhp)
    cst._jit_tables = got
    return got


# the helpers are looked up as globals by the compiled kernel: compiled versions replace them
_sym_eig, _sym_eig_fast, _solve, _kernel = _sym_eig_extremes, _sym_eig_ql, _chol_solve, None
_pose_w, _gram_dexterity, _task_kernel = _pose_w_py, _gram_dexterity_py, None
_pose_scratch, _pose_w_dexterity = _pose_scratch_py, _pose_w_dexterity_py


def _compile() -> None:
    global _sym_eig, _sym_eig_fast, _solve, _kernel, _pose_w, _gram_dexterity, _task_kernel
    global _pose_scratch, _pose_w_dexterity
    import numba
    _sym_eig = numba.njit(cache=True, nogil=True)(_sym_eig_extremes)
    _sym_eig_fast = numba.njit(cache=True, nogil=True)(_sym_eig_ql)
    _pose_w = numba.njit(cache=True, nogil=True)(_pose_w_py)
    _gram_dexterity = numba.njit(cache=True, nogil=True)(_gram_dexterity_py)
    _pose_scratch = numba.njit(cache=True, nogil=True, inline="always")(_pose_scratch_py)
    _pose_w_dexterity = numba.njit(cache=True, nogil=True, inline="always")(_pose_w_dexterity_py)
    _solve = numba.njit(cache=True, nogil=True)(_chol_solve)
    _kernel = numba.njit(cache=True, nogil=True)(_kernel_py)
    _task_kernel = numba.njit(cache=True, nogil=True)(_task_kernel_py)


def jit_kernel(robot: "RobotModel", cst, p: Array) -> tuple[Array, Array, NDArray[np.bool_]] | None:
    """γC_raw, γD and the redo flags of :func:`.fast.fast_kernel` for float64 poses ``p (n, 7)``
    (any n), or None (the general path). ``cst``: the robot's :class:`.fast._Consts`."""
    global compile_seconds
    import_s = 0.0
    if _kernel is None:
        t0 = time.perf_counter()
        _compile()
        import_s = time.perf_counter() - t0
    n = p.shape[0]
    raw, dex, redo = np.empty(n), np.empty(n), np.zeros(n, dtype=bool)
    t0 = time.perf_counter() if compile_seconds is None else 0.0
    Hs, fa, fb, fcol, fpp, fhp = _tables(cst)
    ok = _kernel(np.ascontiguousarray(p), Hs, fa, fb, fcol, fpp, fhp, cst.task_c, cst.t_mid, cst.half,
                 cst.max_abs, cst.min_l2, QUATERNION_TOLERANCE, FAST_PATH_MIN_DEXTERITY, FACET_TOLERANCE,
                 raw, dex, redo)
    if compile_seconds is None:
        compile_seconds = time.perf_counter() - t0 + import_s
    if not ok:
        return None
    return raw, dex, redo


def jit_task_kernel(robot: "RobotModel", cst, p: Array, rows: tuple[int, ...]
                    ) -> tuple[Array, Array, NDArray[np.bool_]] | None:
    """:func:`jit_kernel` with γC in the 4-row task wrench space ``rows`` (γD 6-D), or None."""
    if _task_kernel is None:
        _compile()
    n = p.shape[0]
    raw, dex, redo = np.empty(n), np.empty(n), np.zeros(n, dtype=bool)
    Hs, fa, fb = _tables(cst)[:3]
    key = ("_jit_task", tuple(rows))
    got = cst.__dict__.get(key)
    if got is None:
        trip = np.array(list(itertools.combinations(range(8), 3)), dtype=np.int64)
        r = np.array(rows, dtype=np.int64)
        got = cst.__dict__[key] = (trip, r, np.ascontiguousarray(cst.task_c[:, r]))
    trip, r, task = got
    ok = _task_kernel(np.ascontiguousarray(p), Hs, fa, fb, trip, r, task, cst.t_mid, cst.half, cst.max_abs,
                      cst.min_l2, QUATERNION_TOLERANCE, FAST_PATH_MIN_DEXTERITY, FACET_TOLERANCE, raw, dex, redo)
    if not ok:
        return None
    return raw, dex, redo


def warm_up(robot: "RobotModel") -> float:
    """Compile (or load from the cache) and run the kernels once (full and task wrench space); the
    seconds it took (0 without numba)."""
    if not AVAILABLE:
        return 0.0
    from . import margins
    t0 = time.perf_counter()
    centre = 0.5 * (np.asarray(robot.frame_min, dtype=np.float64) + np.asarray(robot.frame_max, dtype=np.float64))
    pose = np.concatenate([centre, [0.0, 0.0, 0.0, 1.0]])[None]
    margins(robot, pose)
    margins(robot, pose, "task")          # and the task-space kernel
    return time.perf_counter() - t0
