"""The search's bookkeeping compiled with numba: the pose metric over the tree, the transition
law for one pose, and the sampling, gathering and costing of a star of candidate edges.

A profile of the default plan (``icra2021``, ~310 iterations) put ~55 ms of its ~145 ms search
outside the margin and collision kernels, in the fixed cost of ~100 numpy calls on tiny arrays
per iteration: :meth:`cdpr_planner.tree.Tree.distances` (the pose metric to every node, twice
an iteration), :func:`cdpr_planner.transition.transition` and, in
:meth:`cdpr_planner.validity.ValidityModel.star_edges`, the edge samples (lerp + slerp), the
index arithmetic that lays every edge's samples out back to back and the margin-deficit
trapezoids. Here those run in compiled loops with the same arithmetic:

* :func:`pose_distances` — d = ‖Δp‖ + w·2 acos(min(|q₁·q₂|, 1)) (:func:`.transition.pose_distance`);
* :func:`transition` — eqs. 12–13 for one pose (:func:`.transition.transition`);
* :func:`edge_samples` — the inner samples of every edge ``sources[j] → target`` spaced ≤ the
  resolution (:func:`.transition.interpolate_rows` on :meth:`~.validity.ValidityModel.star_edges`'
  fractions);
* :func:`afg_candidates` — eqs. 14–16 from the numbers the sampler drew (its random stream
  unchanged: the draws stay in numpy, in the same order);
* :func:`edge_layout` — the back-to-back arrays (source, inner samples, target) of γC, γD and
  arc length, the per-edge minimum of γC against the threshold and, for the built-in
  objectives, the edge costs (:meth:`.objectives.MarginDeficitObjective.edge_costs`).

numba is optional, as for the margin and collision kernels: :data:`AVAILABLE` is False without
it or with ``CDPR_PLANNER_JIT=0`` in the environment, ``use_jit = False`` switches the kernels
off at run time, and the numpy code in :mod:`.transition`, :mod:`.tree` and :mod:`.validity`
is then used (it is the oracle: ``tests/unit/planner/test_kernels.py`` pins these kernels to it
to 1e-12, and a seeded plan grows the same tree either way).
"""
from __future__ import annotations

import importlib.util
import math
import os
import time

import numpy as np
from cdpr_model.rotations import _SLERP_EPS as SLERP_EPS   # slerp's threshold: below it, linear weights
from numpy.typing import NDArray

from . import objectives as o

Array = NDArray[np.float64]

AVAILABLE = (importlib.util.find_spec("numba") is not None
             and os.environ.get("CDPR_PLANNER_JIT", "1").strip().lower() not in ("0", "false", "no", "off"))
#: switch at run time (tests compare both paths); ignored when not :data:`AVAILABLE`
use_jit = True
#: seconds the first call of this process took to compile or load the kernels (None: not yet)
compile_seconds: float | None = None

#: objective kinds :func:`edge_layout` costs itself (else the caller's objective does)
KIND_NONE, KIND_LENGTH, KIND_COMBINED, KIND_CAPACITY, KIND_DEXTERITY = 0, 1, 2, 3, 4


def _slerp_into(a, b, t, out, o):
    """``out[o:o+4]`` = slerp(a, b, t) of unit quaternions ``a``, ``b`` (rotations.slerp's math)."""
    dot = a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3]
    sign = 1.0
    if dot < 0.0:
        sign = -1.0
        dot = -dot
    if dot > 1.0:
        dot = 1.0
    omega = math.acos(dot)
    so = math.sin(omega)
    if so < SLERP_EPS:
        w1 = 1.0 - t
        w2 = t
    else:
        w1 = math.sin((1.0 - t) * omega) / so
        w2 = math.sin(t * omega) / so
    w2 *= sign
    x0 = w1 * a[0] + w2 * b[0]
    x1 = w1 * a[1] + w2 * b[1]
    x2 = w1 * a[2] + w2 * b[2]
    x3 = w1 * a[3] + w2 * b[3]
    nrm = math.sqrt(x0 * x0 + x1 * x1 + x2 * x2 + x3 * x3)
    out[o] = x0 / nrm
    out[o + 1] = x1 / nrm
    out[o + 2] = x2 / nrm
    out[o + 3] = x3 / nrm


def _pose_distances_py(P, n, q, w, alive, out):
    """``out[i]`` = pose metric from ``P[i]`` to ``q`` for i < n (inf where not ``alive``)."""
    for i in range(n):
        if not alive[i]:
            out[i] = np.inf
            continue
        dx = P[i, 0] - q[0]
        dy = P[i, 1] - q[1]
        dz = P[i, 2] - q[2]
        d = abs(P[i, 3] * q[3] + P[i, 4] * q[4] + P[i, 5] * q[5] + P[i, 6] * q[6])
        if d > 1.0:
            d = 1.0
        out[i] = math.sqrt(dx * dx + dy * dy + dz * dz) + w * (2.0 * math.acos(d))


def _transition_py(a, b, lam, out):
    for k in range(3):
        out[k] = a[k] + lam * (b[k] - a[k])
    _slerp_into(a[3:], b[3:], lam, out, 3)


def _edge_samples_py(S, tgt, lengths, res, nseg, inner, pts):
    """Fill ``nseg``/``inner`` (J,) and the inner samples ``pts`` (sum inner, 7); the count, or
    −1 (nothing written) if a length is negative or not finite."""
    for j in range(S.shape[0]):
        if not (lengths[j] >= 0.0 and lengths[j] < np.inf):
            return -1
    r = 0
    for j in range(S.shape[0]):
        ns = max(1, int(math.ceil(lengths[j] / res - 1e-12)))
        nseg[j] = ns
        inner[j] = ns - 1
        for k in range(1, ns):
            t = k / ns
            for c in range(3):
                pts[r, c] = S[j, c] + t * (tgt[c] - S[j, c])
            _slerp_into(S[j, 3:], tgt[3:], t, pts[r], 3)
            r += 1
    return r


def _edge_layout_py(c_all, d_all, src_c, src_d, inner, nseg, lengths, thr, kind, gamma_max, eta,
                    cap, dex, arc, offsets, ok, costs):
    """Edge j's samples back to back in ``cap``/``dex``/``arc`` at ``offsets[j]:offsets[j+1]``
    (source, inner samples, target); ``ok[j]`` = min γC ≥ thr; ``costs[j]`` for ``kind``."""
    J = inner.shape[0]
    pos = 0
    src = 1                                              # next inner sample in c_all
    for j in range(J):
        offsets[j] = pos
        n = inner[j] + 2
        step = lengths[j] / nseg[j]
        mn = np.inf
        for k in range(n):
            if k == 0:
                c, d = src_c[j], src_d[j]
            elif k == n - 1:
                c, d = c_all[0], d_all[0]
            else:
                c, d = c_all[src], d_all[src]
                src += 1
            cap[pos + k] = c
            dex[pos + k] = d
            arc[pos + k] = k * step
            if c < mn:
                mn = c
        ok[j] = mn >= thr
        length = arc[pos + n - 1] - arc[pos]
        if kind == KIND_LENGTH:
            costs[j] = length
        elif kind != KIND_NONE:
            integral = 0.0
            prev = 0.0
            for k in range(n):
                if kind == KIND_COMBINED:
                    g = cap[pos + k] + dex[pos + k]
                elif kind == KIND_CAPACITY:
                    g = cap[pos + k]
                else:
                    g = dex[pos + k]
                v = gamma_max - g
                if v < 0.0:
                    v = 0.0
                if k > 0:
                    integral += 0.5 * (v + prev) * (arc[pos + k] - arc[pos + k - 1])
                prev = v
            costs[j] = integral + eta * length
        pos += n
    offsets[J] = pos


def _afg_candidates_py(centres, dist, psi, phi, omega, lam, out):
    """Eqs. 14–16 from the drawn numbers: ``out[:, :3]`` = centre + D (sin ψ cos φ, sin ψ sin φ,
    cos ψ), ``out[:, 3:]`` = slerp(Q, R_z(Ω) Q, λ_r) (:class:`.samplers.AfgSampler`'s math)."""
    q = np.empty(4)
    t = np.empty(4)
    for i in range(centres.shape[0]):
        sp = math.sin(psi[i])
        out[i, 0] = centres[i, 0] + dist[i] * (sp * math.cos(phi[i]))
        out[i, 1] = centres[i, 1] + dist[i] * (sp * math.sin(phi[i]))
        out[i, 2] = centres[i, 2] + dist[i] * math.cos(psi[i])
        x2, y2, z2, w2 = centres[i, 3], centres[i, 4], centres[i, 5], centres[i, 6]
        s = math.sin(omega[i] / 2)
        c = math.cos(omega[i] / 2)
        q[0], q[1], q[2], q[3] = x2, y2, z2, w2
        t[0] = c * x2 - s * y2
        t[1] = c * y2 + s * x2
        t[2] = c * z2 + s * w2
        t[3] = c * w2 - s * z2
        _slerp_into(q, t, lam[i], out[i], 3)


_pose_distances = _transition = _edge_samples = _edge_layout = _afg_candidates = None


def _compile() -> None:
    global _slerp_into, _pose_distances, _transition, _edge_samples, _edge_layout, _afg_candidates
    import numba
    jit = numba.njit(cache=True, nogil=True)
    _slerp_into = numba.njit(cache=True, nogil=True, inline="always")(_slerp_into)
    _pose_distances = jit(_pose_distances_py)
    _transition = jit(_transition_py)
    _edge_samples = jit(_edge_samples_py)
    _edge_layout = jit(_edge_layout_py)
    _afg_candidates = jit(_afg_candidates_py)


def enabled() -> bool:
    """Whether the planner takes these kernels now."""
    return AVAILABLE and use_jit


def _ready() -> None:
    global compile_seconds
    if _pose_distances is None:
        t0 = time.perf_counter()
        _compile()
        _warm()
        compile_seconds = time.perf_counter() - t0


def _warm() -> None:
    p = np.array([[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0], [1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0]])
    _pose_distances(p, 2, p[1], 0.25, np.ones(2, dtype=np.bool_), np.empty(2))
    _transition(p[0], p[1], 0.5, np.empty(7))
    L = np.array([0.05])
    ns, inner = np.empty(1, dtype=np.int64), np.empty(1, dtype=np.int64)
    pts = np.empty((8, 7))
    r = _edge_samples(p[:1], p[1], L, 0.01, ns, inner, pts)
    t = int(inner.sum()) + 2
    _edge_layout(np.ones(1 + r), np.ones(1 + r), np.ones(1), np.ones(1), inner, ns, L, 0.0, KIND_COMBINED,
                 2.0, 0.1, np.empty(t), np.empty(t), np.empty(t), np.empty(2, dtype=np.int64),
                 np.empty(1, dtype=np.bool_), np.empty(1))
    one = np.ones(1)
    _afg_candidates(p[:1], one, one, one, one, 0.5 * one, np.empty((1, 7)))


# ---------------------------------------------------------------------------------- wrappers
def pose_distances(poses: Array, n: int, pose: Array, w: float, alive: NDArray[np.bool_]) -> Array:
    """Pose metric of ``poses[:n]`` to ``pose`` (float64, contiguous), inf where not ``alive``."""
    _ready()
    out = np.empty(n)
    _pose_distances(poses, n, pose, float(w), alive, out)
    return out


def transition(a: Array, b: Array, lam: float) -> Array:
    """Eqs. 12–13 for one pose ``a → b`` at ``lam``: ``(7,)``."""
    _ready()
    out = np.empty(7)
    _transition(a, b, float(lam), out)
    return out


def edge_samples(sources: Array, target: Array, lengths: Array, resolution: float
                 ) -> tuple[Array, NDArray[np.int64], NDArray[np.int64]] | None:
    """``(pts (Σ inner, 7), nseg (J,), inner (J,))``: edge j has ``nseg[j]`` segments of equal
    pose-metric length, its ``inner[j] = nseg[j] − 1`` inner samples are rows of ``pts`` in order.
    None when a length is not a finite non-negative number (the caller takes the numpy path)."""
    _ready()
    J = sources.shape[0]
    nseg, inner = np.empty(J, dtype=np.int64), np.empty(J, dtype=np.int64)
    total = float(lengths.sum())
    if not (0.0 <= total < math.inf):
        return None
    # Σ (nseg − 1) ≤ Σ ceil(L/res) ≤ ΣL/res + J: room for every inner sample
    pts = np.empty((int(total / resolution) + J + 1, 7))
    r = _edge_samples(np.ascontiguousarray(sources), np.ascontiguousarray(target),
                      np.ascontiguousarray(lengths, dtype=np.float64), float(resolution), nseg, inner, pts)
    if r < 0:
        return None
    return pts[:r], nseg, inner


def edge_layout(c_all: Array, d_all: Array, src_c: Array, src_d: Array, inner: NDArray[np.int64],
                nseg: NDArray[np.int64], lengths: Array, threshold: float, kind: int, gamma_max: float,
                eta: float) -> tuple[Array, Array, Array, NDArray[np.int64], NDArray[np.bool_], Array]:
    """``(cap, dex, arc, offsets, ok, costs)`` of the edges laid back to back (see module doc);
    ``c_all``/``d_all`` = margins at [target, inner samples...]; costs NaN for ``KIND_NONE``."""
    _ready()
    J = inner.shape[0]
    total = int(inner.sum()) + 2 * J
    cap, dex, arc = np.empty(total), np.empty(total), np.empty(total)
    offsets = np.empty(J + 1, dtype=np.int64)
    ok = np.empty(J, dtype=np.bool_)
    costs = np.full(J, np.nan)
    _edge_layout(c_all, d_all, np.ascontiguousarray(src_c, dtype=np.float64),
                 np.ascontiguousarray(src_d, dtype=np.float64), inner, nseg, lengths, float(threshold), int(kind),
                 float(gamma_max), float(eta), cap, dex, arc, offsets, ok, costs)
    return cap, dex, arc, offsets, ok, costs


def afg_candidates(centres: Array, dist: Array, psi: Array, phi: Array, omega: Array, lam: Array) -> Array:
    """AFG candidates ``(n, 7)`` from their centres and drawn numbers (see :func:`_afg_candidates_py`)."""
    _ready()
    out = np.empty((centres.shape[0], 7))
    _afg_candidates(np.ascontiguousarray(centres), dist, psi, phi, omega, lam, out)
    return out


def objective_kind(objective) -> tuple[int, float, float]:
    """``(kind, γ_max, η)`` when :func:`edge_layout` can cost ``objective`` itself (one of the
    built-in classes exactly, not a subclass that may change the cost), else ``(KIND_NONE, 0, 0)``."""
    t = type(objective)
    if t is o.PathLengthObjective:
        return KIND_LENGTH, 0.0, 0.0
    kind = _KINDS.get(t)
    if kind is not None:
        return kind, float(objective.gamma_max), float(objective.length_weight)
    return KIND_NONE, 0.0, 0.0


_KINDS = {o.CombinedObjective: KIND_COMBINED, o.CapacityObjective: KIND_CAPACITY,
          o.DexterityObjective: KIND_DEXTERITY}


def warm_up() -> float:
    """Compile (or load from numba's on-disk cache) the kernels now; the seconds it took (0 when off)."""
    if not enabled():
        return 0.0
    t0 = time.perf_counter()
    _ready()
    return time.perf_counter() - t0
