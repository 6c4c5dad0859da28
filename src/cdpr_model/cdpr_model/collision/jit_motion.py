"""The motion check's broad phase compiled with numba: :func:`.motion._motions_chunk`'s tests,
motion by motion (robots without exit pulleys).

Per motion ``a -> b`` (lerp + slerp): the sub-motions of :func:`.motion.subdivide` (same count,
same deviation bounds), then on each sub-motion the frame and floor (16 end corners, rotation
deviation ``ρ_p θ²|ω × e|/8``), the truncated cable's trapezoid against the platform box,
each cable's swept triangle against each obstacle (bounding-sphere prefilter, separating-axis
test inflated by the threshold, bare for a sure hit on a box) and the platform's 16-corner
hull against each obstacle (whole-motion sphere prefilter of :func:`.motion.motion_valid_one`,
then the corners' AABB in the obstacle frame; for a mesh's convex part, a triangle or hull all of
whose vertices are in front of one of the part's face planes by more than the threshold is
free); last, cable/cable along the motion
(:func:`.motion.cable_cable_motions_ok`: 9 coarse samples with a Lipschitz margin, the
unsure pairs resampled to ``motion_tolerance``).

A motion ends ``INVALID``, ``FREE`` or ``NARROW``; a ``NARROW`` motion's swept sets that
survived are written out (kind, obstacle, threshold, vertices) and
:func:`motions_valid_fast` runs the same GJK calls on them (:func:`.motion._narrow_hit`).
``FALLBACK`` (shared cable end points: no Gram form; a degenerate cable; more sets than the
work buffer holds) sends the motion to the numpy path. The switches are those of :mod:`.jit`
(``CDPR_COLLISION_JIT=0``, ``jit.use_jit``); ``tests/unit/collision/test_twins.py`` pins this
kernel to the numpy paths.
"""
from __future__ import annotations

import math
import time
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from . import jit
from .jit import FALLBACK, FREE, INVALID, NARROW, HasCollisionModel, _cc_min_gap2, _contiguous, _points_free

if TYPE_CHECKING:
    from .model import CollisionModel


Array = NDArray[np.float64]

K_TRI, K_HULL, K_QUAD = 0, 1, 2
_KIND = ("tri", "hull", "quad")
#: swept sets per call the work buffer holds before motions fall back to numpy
WORK_CAP = 2048
compile_seconds: float | None = None


def _sat(v: Array, nv: int, h0: float, h1: float, h2: float) -> bool:
    """:func:`cdpr_model.geometry.polygons_overlap_aabb` for one planar convex polygon
    ``v[:nv]`` (box frame) against the box ``|x| <= h`` (the same 4 + 3 nv axes)."""
    # the box normals
    for ax in range(3):
        lo = v[0, ax]
        hi = lo
        for w in range(1, nv):
            lo = min(lo, v[w, ax])
            hi = max(hi, v[w, ax])
        rad = h0 if ax == 0 else (h1 if ax == 1 else h2)
        if lo > rad or hi < -rad:
            return False
    # the polygon normal (v1 - v0) x (v_last - v0)
    u0, u1, u2 = v[1, 0] - v[0, 0], v[1, 1] - v[0, 1], v[1, 2] - v[0, 2]
    w0, w1, w2 = v[nv - 1, 0] - v[0, 0], v[nv - 1, 1] - v[0, 1], v[nv - 1, 2] - v[0, 2]
    n0, n1, n2 = u1 * w2 - u2 * w1, u2 * w0 - u0 * w2, u0 * w1 - u1 * w0
    for q in range(1 + 3 * nv):
        if q == 0:
            a0, a1, a2 = n0, n1, n2
        else:
            j = (q - 1) % nv
            k = (q - 1) // nv
            jn = j + 1 if j + 1 < nv else 0
            f0, f1, f2 = v[jn, 0] - v[j, 0], v[jn, 1] - v[j, 1], v[jn, 2] - v[j, 2]
            if k == 0:
                a0, a1, a2 = 0.0, -f2, f1            # e_x x f
            elif k == 1:
                a0, a1, a2 = f2, 0.0, -f0            # e_y x f
            else:
                a0, a1, a2 = -f1, f0, 0.0            # e_z x f
        rad = abs(a0) * h0 + abs(a1) * h1 + abs(a2) * h2
        lo = a0 * v[0, 0] + a1 * v[0, 1] + a2 * v[0, 2]
        hi = lo
        for w in range(1, nv):
            p = a0 * v[w, 0] + a1 * v[w, 1] + a2 * v[w, 2]
            lo = min(lo, p)
            hi = max(hi, p)
        if lo > rad or hi < -rad:
            return False
    return True


def _rot_at(Ra: Array, ax0: float, ax1: float, ax2: float, phi: float, out: Array) -> None:
    """``out = Rot(axis, phi) Ra`` (Rodrigues; the slerp of the motion at angle ``phi``)."""
    s = math.sin(phi)
    c1 = 1.0 - math.cos(phi)
    for col in range(3):
        x0, x1, x2 = Ra[0, col], Ra[1, col], Ra[2, col]
        u0, u1, u2 = ax1 * x2 - ax2 * x1, ax2 * x0 - ax0 * x2, ax0 * x1 - ax1 * x0      # axis x x
        v0, v1, v2 = ax1 * u2 - ax2 * u1, ax2 * u0 - ax0 * u2, ax0 * u1 - ax1 * u0      # axis x (axis x x)
        out[0, col] = x0 + s * u0 + c1 * v0
        out[1, col] = x1 + s * u1 + c1 * v1
        out[2, col] = x2 + s * u2 + c1 * v2


def _cables_at(pa: Array, pb: Array, Ra: Array, ax0: float, ax1: float, ax2: float, angle: float, tt: float,
               bp: Array, A: Array, Rt: Array, dB: Array) -> None:
    """``dB = B(t) - A`` at the fraction ``tt`` of the motion ``pa -> pb`` (lerp + the slerp
    ``Rot(axis, angle tt) Ra``; ``Rt`` scratch): the cables of cable_cable_motions_ok's samples."""
    _rot_at(Ra, ax0, ax1, ax2, angle * tt, Rt)
    for i in range(A.shape[0]):
        for u in range(3):
            dB[i, u] = (Rt[u, 0] * bp[i, 0] + Rt[u, 1] * bp[i, 1] + Rt[u, 2] * bp[i, 2]
                        + pa[u] + tt * (pb[u] - pa[u]) - A[i, u])


def _kernel_py(a: Array, b: Array, A: Array, bp: Array, hp: Array, corners: Array, lo_tol: Array, hi_tol: Array,
               r: float, c: float, tol: float, rho_p: float, rho_b: Array, oc: Array, oR: Array, oh: Array,
               orad: Array, is_box: NDArray[np.bool_], anchor_exclusion: float, cpc: float, cc_lean: bool,
               pi: NDArray[np.int64], pk: NDArray[np.int64], fstart: NDArray[np.int64], planes: Array,
               codes: NDArray[np.int8], wkind: NDArray[np.int8], wmot: NDArray[np.int64], wobj: NDArray[np.int64],
               wthr: Array, wverts: Array) -> int:
    """Codes of motions ``a -> b (M, 7)`` and their narrow-phase sets; returns the number of
    sets written (see module doc). Compiled by numba below."""
    M = a.shape[0]
    m = A.shape[0]
    K = oc.shape[0]
    P = pi.shape[0]
    cap = wkind.shape[0]
    nw = 0
    Ra = np.empty((3, 3))
    R0 = np.empty((3, 3))
    R1 = np.empty((3, 3))
    Rt = np.empty((3, 3))
    C0 = np.empty((8, 3))
    C1 = np.empty((8, 3))
    B0 = np.empty((m, 3))
    B1 = np.empty((m, 3))
    Ap0 = np.empty((m, 3))
    Ap1 = np.empty((m, 3))
    poly = np.empty((4, 3))
    tw = np.empty((3, 3))
    C01 = np.empty((16, 3))
    dB = np.empty((m, 3))
    L = np.empty(P)
    gmin = np.empty(P)
    d2 = np.empty(P)
    allp = np.arange(P)
    sel = np.empty(P, dtype=np.int64)
    kfar = np.empty(K, dtype=np.bool_)
    for j in range(M):
        nw0 = nw
        pa0, pa1, pa2 = a[j, 0], a[j, 1], a[j, 2]
        de0, de1, de2 = b[j, 0] - pa0, b[j, 1] - pa1, b[j, 2] - pa2
        dp = math.sqrt(de0 * de0 + de1 * de1 + de2 * de2)
        # relative rotation (rotations.relative_rotation): rel = q_b * conj(q_a)
        x1, y1, z1, w1 = b[j, 3], b[j, 4], b[j, 5], b[j, 6]
        x2, y2, z2, w2 = -a[j, 3], -a[j, 4], -a[j, 5], a[j, 6]
        rx = w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2
        ry = w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2
        rz = w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2
        rw = w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2
        if rw < 0.0:
            rx, ry, rz, rw = -rx, -ry, -rz, -rw
        sn = math.sqrt(rx * rx + ry * ry + rz * rz)
        angle = 2.0 * math.atan2(sn, min(max(rw, -1.0), 1.0))
        if sn > 1e-12:
            ax0, ax1, ax2 = rx / sn, ry / sn, rz / sn
        else:
            ax0, ax1, ax2 = 0.0, 0.0, 1.0
        # sub-motions (motion.subdivide)
        rho_a = 0.0
        for i in range(m):
            for end in range(2):
                q0 = A[i, 0] - (pa0 if end == 0 else b[j, 0])
                q1 = A[i, 1] - (pa1 if end == 0 else b[j, 1])
                q2 = A[i, 2] - (pa2 if end == 0 else b[j, 2])
                rho_a = max(rho_a, math.sqrt(q0 * q0 + q1 * q1 + q2 * q2))
        nsub = max(1, int(math.ceil(math.sqrt((rho_a * angle * angle + 2.0 * angle * dp) / (8.0 * tol)) - 1e-12)))
        th = angle / nsub
        dps = dp / nsub
        eps_rot = th * th / 8.0
        eps_A = (rho_a * th * th + 2.0 * th * dps) / 8.0
        perp0 = math.sqrt(max(1.0 - ax0 * ax0, 0.0))
        perp1 = math.sqrt(max(1.0 - ax1 * ax1, 0.0))
        perp2 = math.sqrt(max(1.0 - ax2 * ax2, 0.0))
        # R(a) from the quaternion (rotations._matrix_entries)
        x, y, z, w = a[j, 3], a[j, 4], a[j, 5], a[j, 6]
        Ra[0, 0], Ra[0, 1], Ra[0, 2] = 1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)
        Ra[1, 0], Ra[1, 1], Ra[1, 2] = 2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)
        Ra[2, 0], Ra[2, 1], Ra[2, 2] = 2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)
        # platform/obstacle whole-motion prefilter (motion_valid_one)
        thr_p = c + rho_p * eps_rot
        for k in range(K):
            o0, o1, o2 = oc[k, 0] - pa0, oc[k, 1] - pa1, oc[k, 2] - pa2
            if dp * dp > 0:
                tt = min(max((o0 * de0 + o1 * de1 + o2 * de2) / (dp * dp), 0.0), 1.0)
            else:
                tt = 0.0
            f0, f1, f2 = o0 - tt * de0, o1 - tt * de1, o2 - tt * de2
            lim = rho_p + orad[k] + thr_p
            kfar[k] = f0 * f0 + f1 * f1 + f2 * f2 > lim * lim
        code = FREE
        thr_cp = r + cpc + eps_A
        for s in range(nsub + 1):
            # R, P and anchors at the sub-motion end s (R0/B0/C0/Ap0 keep end s - 1)
            if s > 0:
                for u in range(3):
                    for v in range(3):
                        R0[u, v] = R1[u, v]
                for q in range(8):
                    for u in range(3):
                        C0[q, u] = C1[q, u]
                for i in range(m):
                    for u in range(3):
                        B0[i, u] = B1[i, u]
                        Ap0[i, u] = Ap1[i, u]
            fr = s / nsub
            if angle > 0.0:
                _rot_at(Ra, ax0, ax1, ax2, angle * fr, R1)
            else:
                for u in range(3):
                    for v in range(3):
                        R1[u, v] = Ra[u, v]
            p0, p1, p2 = pa0 + fr * de0, pa1 + fr * de1, pa2 + fr * de2
            for q in range(8):
                for u in range(3):
                    C1[q, u] = (R1[u, 0] * corners[q, 0] + R1[u, 1] * corners[q, 1] + R1[u, 2] * corners[q, 2]
                                + (p0 if u == 0 else (p1 if u == 1 else p2)))
            for i in range(m):
                e0, e1, e2 = A[i, 0] - p0, A[i, 1] - p1, A[i, 2] - p2
                for u in range(3):
                    B1[i, u] = (R1[u, 0] * bp[i, 0] + R1[u, 1] * bp[i, 1] + R1[u, 2] * bp[i, 2]
                                + (p0 if u == 0 else (p1 if u == 1 else p2)))
                    Ap1[i, u] = R1[0, u] * e0 + R1[1, u] * e1 + R1[2, u] * e2
            if s == 0:
                continue
            # frame and floor over the 16 corners of the sub-motion
            for u in range(3):
                lo = math.inf
                hi = -math.inf
                for q in range(8):
                    lo = min(lo, C0[q, u], C1[q, u])
                    hi = max(hi, C0[q, u], C1[q, u])
                dev = rho_p * eps_rot * (perp0 if u == 0 else (perp1 if u == 1 else perp2))
                if lo - dev < lo_tol[u] or hi + dev > hi_tol[u]:
                    code = INVALID
            if code == INVALID:
                break
            # cable/platform: the truncated cable's trapezoid in the platform frame
            for i in range(m):
                l0 = math.sqrt((Ap0[i, 0] - bp[i, 0]) ** 2 + (Ap0[i, 1] - bp[i, 1]) ** 2 + (Ap0[i, 2] - bp[i, 2]) ** 2)
                l1 = math.sqrt((Ap1[i, 0] - bp[i, 0]) ** 2 + (Ap1[i, 1] - bp[i, 1]) ** 2 + (Ap1[i, 2] - bp[i, 2]) ** 2)
                lam = anchor_exclusion / (max(l0, l1) + eps_A)
                if not lam < 1.0:
                    continue
                for u in range(3):
                    poly[0, u] = bp[i, u] + lam * (Ap0[i, u] - bp[i, u])
                    poly[1, u] = Ap0[i, u]
                    poly[2, u] = Ap1[i, u]
                    poly[3, u] = bp[i, u] + lam * (Ap1[i, u] - bp[i, u])
                if _sat(poly, 4, hp[0] + thr_cp, hp[1] + thr_cp, hp[2] + thr_cp):
                    if nw >= cap:
                        code = FALLBACK
                        break
                    wkind[nw], wmot[nw], wobj[nw], wthr[nw] = K_QUAD, j, -1, thr_cp
                    for q in range(4):
                        for u in range(3):
                            wverts[nw, q, u] = poly[q, u]
                    nw += 1
            if code == FALLBACK:
                break
            # cable/obstacle: the swept triangle (A_i, B_i(s-1), B_i(s))
            for i in range(m):
                if code != FREE:
                    break
                thr = r + c + eps_rot * rho_b[i]
                mv = math.sqrt((B1[i, 0] - B0[i, 0]) ** 2 + (B1[i, 1] - B0[i, 1]) ** 2 + (B1[i, 2] - B0[i, 2]) ** 2)
                d0, d1, d2_ = B0[i, 0] - A[i, 0], B0[i, 1] - A[i, 1], B0[i, 2] - A[i, 2]
                len2 = d0 * d0 + d1 * d1 + d2_ * d2_
                for k in range(K):
                    o0, o1, o2 = oc[k, 0] - A[i, 0], oc[k, 1] - A[i, 1], oc[k, 2] - A[i, 2]
                    proj = o0 * d0 + o1 * d1 + o2 * d2_
                    t = min(max(proj / max(len2, 1e-18), 0.0), 1.0)
                    f0, f1, f2 = o0 - t * d0, o1 - t * d1, o2 - t * d2_
                    lim = orad[k] + thr + mv
                    if f0 * f0 + f1 * f1 + f2 * f2 > lim * lim:
                        continue
                    for q in range(3):
                        if q == 0:
                            g0, g1, g2 = A[i, 0] - oc[k, 0], A[i, 1] - oc[k, 1], A[i, 2] - oc[k, 2]
                        elif q == 1:
                            g0, g1, g2 = B0[i, 0] - oc[k, 0], B0[i, 1] - oc[k, 1], B0[i, 2] - oc[k, 2]
                        else:
                            g0, g1, g2 = B1[i, 0] - oc[k, 0], B1[i, 1] - oc[k, 1], B1[i, 2] - oc[k, 2]
                        for u in range(3):
                            poly[q, u] = g0 * oR[k, 0, u] + g1 * oR[k, 1, u] + g2 * oR[k, 2, u]
                    if not _sat(poly, 3, oh[k, 0] + thr, oh[k, 1] + thr, oh[k, 2] + thr):
                        continue
                    if is_box[k] and _sat(poly, 3, oh[k, 0], oh[k, 1], oh[k, 2]):
                        code = INVALID
                        break
                    if fstart[k + 1] > fstart[k]:
                        for u in range(3):
                            tw[0, u] = A[i, u]
                            tw[1, u] = B0[i, u]
                            tw[2, u] = B1[i, u]
                        if _points_free(tw, 3, planes, fstart[k], fstart[k + 1], thr):
                            continue             # a face plane of the convex part separates the triangle
                    if nw >= cap:
                        code = FALLBACK
                        break
                    wkind[nw], wmot[nw], wobj[nw], wthr[nw] = K_TRI, j, k, thr
                    for u in range(3):
                        wverts[nw, 0, u] = A[i, u]
                        wverts[nw, 1, u] = B0[i, u]
                        wverts[nw, 2, u] = B1[i, u]
                    nw += 1
            if code != FREE:
                break
            # platform/obstacle: the 16 corners' AABB in the obstacle frame
            for k in range(K):
                if kfar[k]:
                    continue
                inside = True
                for u in range(3):
                    lo = math.inf
                    hi = -math.inf
                    for q in range(16):
                        if q < 8:
                            g0, g1, g2 = C0[q, 0] - oc[k, 0], C0[q, 1] - oc[k, 1], C0[q, 2] - oc[k, 2]
                        else:
                            g0, g1, g2 = C1[q - 8, 0] - oc[k, 0], C1[q - 8, 1] - oc[k, 1], C1[q - 8, 2] - oc[k, 2]
                        pr = g0 * oR[k, 0, u] + g1 * oR[k, 1, u] + g2 * oR[k, 2, u]
                        lo = min(lo, pr)
                        hi = max(hi, pr)
                    hh = oh[k, u] + thr_p
                    if lo > hh or hi < -hh:
                        inside = False
                        break
                if not inside:
                    continue
                if fstart[k + 1] > fstart[k]:
                    for q in range(8):
                        for u in range(3):
                            C01[q, u] = C0[q, u]
                            C01[8 + q, u] = C1[q, u]
                    if _points_free(C01, 16, planes, fstart[k], fstart[k + 1], thr_p):
                        continue                 # a face plane of the convex part separates the hull
                if nw >= cap:
                    code = FALLBACK
                    break
                wkind[nw], wmot[nw], wobj[nw], wthr[nw] = K_HULL, j, k, thr_p
                for q in range(8):
                    for u in range(3):
                        wverts[nw, q, u] = C0[q, u]
                        wverts[nw, 8 + q, u] = C1[q, u]
                nw += 1
            if code != FREE:
                break
        if code == FREE:
            # cable/cable along the motion (cable_cable_motions_ok)
            if not cc_lean:
                code = FALLBACK
            else:
                Lmax = 0.0
                for p in range(P):
                    L[p] = dp + angle * rho_b[pi[p]] + dp + angle * rho_b[pk[p]]
                    Lmax = max(Lmax, L[p])
                    gmin[p] = math.inf
                # coarse pass: 9 samples
                for si in range(9):
                    _cables_at(a[j], b[j], Ra, ax0, ax1, ax2, angle, si / 8.0, bp, A, Rt, dB)
                    if not _cc_min_gap2(dB, pi, pk, A, allp, P, d2):
                        code = FALLBACK
                        break
                    for p in range(P):
                        gmin[p] = min(gmin[p], math.sqrt(d2[p]) - 2.0 * r)
                if code == FREE:
                    for p in range(P):
                        if gmin[p] < c:
                            code = INVALID
                            break
                if code == FREE and Lmax > 0.0:
                    nsel = 0
                    for p in range(P):
                        if gmin[p] < c + L[p] * (0.5 / 8.0):
                            sel[nsel] = p
                            nsel += 1
                    if nsel:
                        nt = max(int(math.ceil(Lmax / (2.0 * tol))) + 1, 9)
                        for si in range(nt):
                            _cables_at(a[j], b[j], Ra, ax0, ax1, ax2, angle, si / (nt - 1), bp, A, Rt, dB)
                            if not _cc_min_gap2(dB, pi, pk, A, sel, nsel, d2):
                                code = FALLBACK
                                break
                            for q in range(nsel):
                                p = sel[q]
                                if math.sqrt(d2[q]) - 2.0 * r < c + L[p] * (0.5 / (nt - 1)):
                                    code = INVALID
                                    break
                            if code != FREE:
                                break
        if code == FREE and nw > nw0:
            code = NARROW
        if code != NARROW:
            nw = nw0                       # drop this motion's sets
        codes[j] = code
    return nw


_kernel: Any = None


def _compile() -> None:
    global _kernel, _sat, _rot_at, _cc_min_gap2, _cables_at, _points_free
    import numba
    if jit._kernel is None:
        jit._compile()
    _cc_min_gap2 = jit._cc_min_gap2                  # the state kernel's compiled Gram form
    _points_free = jit._points_free                  # and its plane separation test
    _sat = numba.njit(cache=True, nogil=True)(_sat)
    _rot_at = numba.njit(cache=True, nogil=True)(_rot_at)
    _cables_at = numba.njit(cache=True, nogil=True)(_cables_at)
    _kernel = numba.njit(cache=True, nogil=True)(_kernel_py)


def _consts(g: CollisionModel) -> tuple[Any, ...]:
    k = g.__dict__.get("_jit_motion_consts")
    if k is None or k[0] is not g.A:
        K, m = g.K, g.m
        f = _contiguous
        k = (g.A, f(g.A, (m, 3)), f(g.b, (m, 3)), f(g.hp, (3,)), f(g.corners, (8, 3)), f(g.lo_tol, (3,)),
             f(g.hi_tol, (3,)), float(g.r), float(g.safety_clearance), float(g.motion_tolerance), float(g.rho_p),
             f(g.rho_b, (m,)), f(g.oc, (K, 3)), f(g.oR, (K, 3, 3)), f(g.oh, (K, 3)), f(g.orad, (K,)),
             np.ascontiguousarray(g.is_box.reshape(K), dtype=np.bool_), float(g.anchor_exclusion),
             float(g.cable_platform_clearance), bool(g.cc_lean),
             np.ascontiguousarray(g.pi, dtype=np.int64), np.ascontiguousarray(g.pk, dtype=np.int64),
             np.ascontiguousarray(g.face_start, dtype=np.int64), f(g.face_planes, (-1, 4)))
        g.__dict__["_jit_motion_consts"] = k
    return k[1:]


def broad_phase(g: CollisionModel, a: Array, b: Array) -> tuple[NDArray[np.int8], int, NDArray[np.int8],
                                                               NDArray[np.int64], NDArray[np.int64], Array, Array]:
    """``(codes (M,), n, kind, motion, obstacle, threshold, vertices)`` of motions ``a -> b``
    between validated poses ``(M, 7)`` (the first ``n`` rows of the work arrays are used)."""
    global compile_seconds
    t0 = time.perf_counter() if compile_seconds is None else 0.0
    if _kernel is None:
        _compile()
    M = a.shape[0]
    codes = np.empty(M, dtype=np.int8)
    wkind = np.empty(WORK_CAP, dtype=np.int8)
    wmot = np.empty(WORK_CAP, dtype=np.int64)
    wobj = np.empty(WORK_CAP, dtype=np.int64)
    wthr = np.empty(WORK_CAP)
    wverts = np.empty((WORK_CAP, 16, 3))
    n = _kernel(np.ascontiguousarray(a, dtype=np.float64), np.ascontiguousarray(b, dtype=np.float64), *_consts(g),
                codes, wkind, wmot, wobj, wthr, wverts)
    if compile_seconds is None:
        compile_seconds = time.perf_counter() - t0
    return codes, int(n), wkind, wmot, wobj, wthr, wverts


def motions_valid_fast(g: CollisionModel, a: Array, b: Array) -> NDArray[np.bool_]:
    """:func:`.motion.motions_valid` through the compiled broad phase when numba is there (the
    same answers; the same GJK calls on the surviving swept sets)."""
    from . import motion as _motion
    if not jit.enabled() or g.robot.pulleys is not None or a.shape[0] == 0:
        return _motion.motions_valid(g, a, b)
    codes, n, wkind, wmot, wobj, wthr, wverts = broad_phase(g, a, b)
    ok: NDArray[np.bool_] = codes == FREE
    narrow = codes == NARROW
    ok |= narrow
    for q in range(n):
        j = int(wmot[q])
        if not ok[j]:
            continue
        kind = int(wkind[q])
        nv = 3 if kind == K_TRI else (16 if kind == K_HULL else 4)
        verts = wverts[q, :nv]
        if _motion._narrow_hit(g, _KIND[kind], verts if kind != K_TRI else (verts[0], verts[1], verts[2]),
                               int(wobj[q]), float(wthr[q])):
            ok[j] = False
    rest = np.flatnonzero(codes == FALLBACK)
    if rest.size:
        ok[rest] = _motion.motions_valid(g, a[rest], b[rest])
    return ok



def motion_valid_one_fast(g: CollisionModel, a: Array, b: Array) -> bool:
    """:func:`.motion.motion_valid_one` (one motion between validated poses ``(7,)``) through the
    compiled broad phase when numba is there; the numpy single-motion path otherwise."""
    from . import motion as _motion
    if not jit.enabled() or g.robot.pulleys is not None:
        return _motion.motion_valid_one(g, a, b)
    return bool(motions_valid_fast(g, a[None], b[None])[0])


def warm_up(scene: HasCollisionModel) -> float:
    """Compile (or load) and run the kernel once on ``scene``'s model; seconds (0 when off)."""
    if not jit.enabled():
        return 0.0
    g = scene.model
    t0 = time.perf_counter()
    centre = 0.5 * (np.asarray(g.lo, dtype=np.float64) + np.asarray(g.hi, dtype=np.float64))
    p = np.concatenate([centre, [0.0, 0.0, 0.0, 1.0]])[None]
    q = p.copy()
    q[0, 0] += 0.01
    broad_phase(g, p, q)
    return time.perf_counter() - t0
