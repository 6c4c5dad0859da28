"""The search's bookkeeping as compiled loops (numba): the numba side of :mod:`cdpr_planner.backend`.

A profile of the default plan (``icra2021``, ~310 iterations) put ~55 ms of its ~145 ms search
outside the margin and collision kernels, in the fixed cost of ~100 numpy calls on tiny arrays
per iteration: the pose metric to every tree node (twice an iteration), the transition law,
and, for the star of candidate edges, the edge samples (lerp + slerp), the index arithmetic
that lays every edge's samples out back to back and the margin-deficit trapezoids. Here those
run in compiled loops with the numpy code's arithmetic:

* :func:`_pose_distances_py` — d = ‖Δp‖ + w·2 acos(min(|q₁·q₂|, 1)) (:func:`.transition.pose_distance`);
* :func:`_transition_py` — eqs. 12–13 for one pose: :func:`cdpr_model.rotations.pose_motion_into`,
  the scalar twin of the one motion model :func:`cdpr_model.rotations.pose_motion`;
* :func:`_edge_samples_py` — the inner samples of every edge ``sources[j] → target`` spaced ≤ the
  resolution (the same motion model);
* :func:`_afg_candidates_py` — eqs. 14–16 from the numbers the sampler drew (its random stream
  unchanged: the draws stay in numpy, in the same order);
* :func:`_edge_layout_py` — the back-to-back arrays (source, inner samples, target) of γC, γD and
  arc length, the per-edge minimum of γC against the threshold and, when the objective has a
  compiled form (:class:`~cdpr_planner.interfaces.DeficitCost`), the edge costs;
* :func:`_proxy_py` — the path optimizer's clearance proxy (:class:`.optimize.ClearanceProxy`,
  box distances of platform and cables; :func:`proxy_kernel`, compiled apart from :class:`Kernels`
  and used by the optimizer when the numba backend is current).

The ``*_py`` functions are plain Python that numba compiles (:func:`compile_kernels`); nothing
calls them uncompiled. Whether they are used at all is decided once, by :mod:`.backend`. The
motion model's scalar twin comes from ``cdpr_model.rotations`` and is compiled inline into these
kernels (numba's on-disk cache is keyed on this file: after editing ``rotations.slerp_into``,
clear ``__pycache__`` or touch this file).
"""
from __future__ import annotations

import math
import types
from typing import Any, Callable, NamedTuple

import numpy as np

from cdpr_model.rotations import pose_motion_into as _pose_motion_into
from cdpr_model.rotations import slerp_into as _slerp_into

__all__ = ["Kernels", "compile_kernels", "proxy_kernel"]


def _pose_distances_py(P: Any, n: int, q: Any, w: float, alive: Any, out: Any) -> None:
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


def _transition_py(a: Any, b: Any, lam: float, out: Any) -> None:
    _pose_motion_into(a, b, lam, out)


def _edge_samples_py(S: Any, tgt: Any, lengths: Any, res: float, nseg: Any, inner: Any, pts: Any) -> int:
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
            _pose_motion_into(S[j], tgt, k / ns, pts[r])
            r += 1
    return r


def _edge_layout_py(c_all: Any, d_all: Any, src_c: Any, src_d: Any, inner: Any, nseg: Any, lengths: Any,
                    thr: float, has_cost: bool, wc: float, wd: float, gamma_max: float, eta: float,
                    cap: Any, dex: Any, arc: Any, offsets: Any, ok: Any, costs: Any) -> None:
    """Edge j's samples back to back in ``cap``/``dex``/``arc`` at ``offsets[j]:offsets[j+1]``
    (source, inner samples, target); ``ok[j]`` = min γC ≥ thr; with ``has_cost``, ``costs[j]`` =
    ∫ max(γ_max − (wc γC + wd γD), 0) ds + η L (:class:`~cdpr_planner.interfaces.DeficitCost`)."""
    J = inner.shape[0]
    pos = 0
    src = 1                                              # next inner sample in c_all
    pure_length = gamma_max == 0.0 and wc == 0.0 and wd == 0.0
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
        if has_cost:
            integral = 0.0
            if not pure_length:
                prev = 0.0
                for k in range(n):
                    g = 0.0
                    if wc != 0.0:
                        g += wc * cap[pos + k]
                    if wd != 0.0:
                        g += wd * dex[pos + k]
                    v = gamma_max - g
                    if v < 0.0:
                        v = 0.0
                    if k > 0:
                        integral += 0.5 * (v + prev) * (arc[pos + k] - arc[pos + k - 1])
                    prev = v
            costs[j] = integral + eta * length
        pos += n
    offsets[J] = pos


def _afg_candidates_py(centres: Any, dist: Any, psi: Any, phi: Any, omega: Any, lam: Any, out: Any) -> None:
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


def _box_sd_py(x: float, y: float, z: float, hx: float, hy: float, hz: float) -> float:
    qx = abs(x) - hx
    qy = abs(y) - hy
    qz = abs(z) - hz
    ox, oy, oz = max(qx, 0.0), max(qy, 0.0), max(qz, 0.0)
    return math.sqrt(ox * ox + oy * oy + oz * oz) + min(max(max(qx, qy), qz), 0.0)


def _proxy_py(p: Any, rot_p: Any, anchors: Any, exits: Any, centre: Any, rot_o: Any, half: Any, h_p: Any,
              out: Any) -> None:
    """:meth:`cdpr_planner.optimize.ClearanceProxy.per_obstacle` as loops: ``out[n, o]`` = the
    smaller of the platform's (its centre vs the obstacle's box inflated by |R_oᵀ R_p| h_p) and
    the cables' (each cable's point closest to the box centre) signed distances to box o."""
    for n in range(p.shape[0]):
        for o in range(centre.shape[0]):
            v0, v1, v2 = p[n, 0] - centre[o, 0], p[n, 1] - centre[o, 1], p[n, 2] - centre[o, 2]
            loc = np.empty(3)
            inf = np.empty(3)
            for i in range(3):
                loc[i] = rot_o[o, 0, i] * v0 + rot_o[o, 1, i] * v1 + rot_o[o, 2, i] * v2
                acc = 0.0
                for k in range(3):
                    mik = rot_o[o, 0, i] * rot_p[n, 0, k] + rot_o[o, 1, i] * rot_p[n, 1, k] + rot_o[o, 2, i] * rot_p[n, 2, k]
                    acc += abs(mik) * h_p[k]
                inf[i] = half[o, i] + acc
            best = _box_sd_py(loc[0], loc[1], loc[2], inf[0], inf[1], inf[2])
            for j in range(exits.shape[0]):
                d0 = anchors[n, j, 0] - exits[j, 0]
                d1 = anchors[n, j, 1] - exits[j, 1]
                d2 = anchors[n, j, 2] - exits[j, 2]
                a0, a1, a2 = centre[o, 0] - exits[j, 0], centre[o, 1] - exits[j, 1], centre[o, 2] - exits[j, 2]
                t = (d0 * a0 + d1 * a1 + d2 * a2) / max(d0 * d0 + d1 * d1 + d2 * d2, 1e-12)
                t = min(max(t, 0.0), 1.0)
                w0, w1, w2 = t * d0 - a0, t * d1 - a1, t * d2 - a2      # closest point − centre
                for i in range(3):
                    loc[i] = rot_o[o, 0, i] * w0 + rot_o[o, 1, i] * w1 + rot_o[o, 2, i] * w2
                sd = _box_sd_py(loc[0], loc[1], loc[2], half[o, 0], half[o, 1], half[o, 2])
                if sd < best:
                    best = sd
            out[n, o] = best


_PROXY: Callable[..., None] | None = None


def proxy_kernel() -> Callable[..., None]:
    """:func:`_proxy_py` compiled (or loaded from numba's on-disk cache) at the first call; needs numba."""
    global _PROXY
    if _PROXY is None:
        import numba
        box = numba.njit(nogil=True, inline="always")(_box_sd_py)
        _PROXY = numba.njit(cache=True, nogil=True)(_with_globals(_proxy_py, _box_sd_py=box))
    return _PROXY


class Kernels(NamedTuple):
    """The compiled functions (numba dispatchers; signatures of the ``*_py`` sources)."""

    pose_distances: Callable[..., None]
    transition: Callable[..., None]
    edge_samples: Callable[..., int]
    edge_layout: Callable[..., None]
    afg_candidates: Callable[..., None]


def _with_globals(fn: Callable[..., Any], **names: Any) -> Callable[..., Any]:
    """``fn`` with some of its global names bound to other objects (the compiled callees)."""
    g = dict(fn.__globals__)
    g.update(names)
    out = types.FunctionType(fn.__code__, g, fn.__name__, fn.__defaults__, fn.__closure__)
    out.__qualname__ = fn.__qualname__
    out.__module__ = fn.__module__
    return out


def compile_kernels() -> Kernels:
    """Compile (or load from numba's on-disk cache) every kernel; needs numba."""
    import numba
    inline = numba.njit(nogil=True, inline="always")
    slerp = inline(_slerp_into)
    motion = inline(_with_globals(_pose_motion_into, slerp_into=slerp))
    jit = numba.njit(cache=True, nogil=True)
    here = {"_slerp_into": slerp, "_pose_motion_into": motion}
    return Kernels(pose_distances=jit(_pose_distances_py),
                   transition=jit(_with_globals(_transition_py, **here)),
                   edge_samples=jit(_with_globals(_edge_samples_py, **here)),
                   edge_layout=jit(_edge_layout_py),
                   afg_candidates=jit(_with_globals(_afg_candidates_py, **here)))
