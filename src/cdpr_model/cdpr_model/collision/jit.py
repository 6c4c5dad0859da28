"""The state check's broad phase compiled with numba: :func:`.state.state_valid_one`'s tests,
pose by pose, for one pose or a batch.

:func:`.state.state_valid_one` and :func:`.state._states_chunk` spend their time on the fixed
cost of numpy calls on tiny arrays (~0.18 ms a pose alone, ~18 µs a pose in the planner's
batches of ~35 sample candidates). Here each pose runs the same tests in compiled code
(~2 µs): frame and floor (``|R| h``), cable/obstacle by the obstacle centre's distance to the
cable (spheres exact; boxes and cylinders: slab tests in the obstacle frame, inflated by
``r + c`` for candidates and bare for a sure hit), platform/obstacle (spheres exact, boxes and
cylinders by the corners' AABB in the obstacle frame; a mesh's convex parts also by their face
planes: a cable both of whose ends are farther than ``r + c`` in front of one plane is free, one
that crosses every plane's half-space (the part) collides, a platform whose 8 corners are in
front of one plane by more than ``c`` is free — only the rest goes to GJK), cable/platform (face
separation, then the slab test of the truncated cable) and cable/cable (the Gram form of Ericson's closest
points, :meth:`.model.CollisionModel.cc_sqdist`, pair by pair).

A pose ends in one of three codes: ``INVALID`` (a broad-phase test proves a collision),
``FREE`` (no pair left for the narrow phase) or ``NARROW``: the surviving pairs are written
out, with the pose's rotation, anchors and truncated cables, and :func:`.state.narrow_states`
runs FCL's GJK on them exactly as for the numpy paths. A robot whose cables share end points
(no Gram form) or a degenerate cable is ``FALLBACK``: that pose takes the numpy path.

numba is optional (:data:`AVAILABLE`; ``CDPR_COLLISION_JIT=0`` in the environment disables this
kernel for a process, ``use_jit = False`` at run time): the numpy paths stay and are the
oracle. ``tests/unit/collision/test_twins.py`` pins this kernel to both numpy paths on random
and near-contact poses.
"""
from __future__ import annotations

import importlib.util
import math
import os
import time
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from .model import CollisionModel


class HasCollisionModel(Protocol):
    """What the warm-up needs of a scene (a :class:`cdpr_model.Scene`): its collision model."""

    @property
    def model(self) -> CollisionModel: ...

Array = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.int64]

AVAILABLE = (importlib.util.find_spec("numba") is not None
             and os.environ.get("CDPR_COLLISION_JIT", "1").strip().lower() not in ("0", "false", "no", "off"))
#: switch at run time (tests compare both paths); ignored when not :data:`AVAILABLE`
use_jit = True
#: seconds the first call of this process took to compile or load the kernel (None: not yet)
compile_seconds: float | None = None

INVALID, FREE, NARROW, FALLBACK = 0, 1, 2, 3
#: kinds of the narrow-phase work items (column 0 of ``work``)
W_CABLE, W_PLATFORM, W_CP = 0, 1, 2


def _seg_aabb(a0: float, a1: float, a2: float, b0: float, b1: float, b2: float,
              h0: float, h1: float, h2: float) -> bool:
    """:func:`cdpr_model.geometry.segments_overlap_aabb` for one segment (same slab test)."""
    enter = 0.0
    leave = 1.0
    for ax in range(3):
        if ax == 0:
            a, b, h = a0, b0, h0
        elif ax == 1:
            a, b, h = a1, b1, h1
        else:
            a, b, h = a2, b2, h2
        d = b - a
        if abs(d) < 1e-15:
            if abs(a) > h:
                return False
            continue
        inv = 1.0 / d
        t1 = (-h - a) * inv
        t2 = (h - a) * inv
        tmin = min(t1, t2)
        tmax = max(t1, t2)
        if tmin > enter:
            enter = tmin
        if tmax < leave:
            leave = tmax
    return enter <= leave


def _seg_planes(a0: float, a1: float, a2: float, b0: float, b1: float, b2: float, planes: Array, f0: int,
                f1: int, thr: float, solid: bool) -> int:
    """A segment (base frame) against a convex part's supporting planes ``planes[f0:f1]``
    (``n·x <= d``): 0 = both ends more than ``thr`` in front of one plane (farther than ``thr``
    from the part: free), 1 = it crosses the planes' intersection (``solid``: the part itself;
    the segment meets it), 2 = undecided (the narrow phase decides)."""
    t_in = 0.0
    t_out = 1.0
    miss = False
    for f in range(f0, f1):
        d0 = planes[f, 0] * a0 + planes[f, 1] * a1 + planes[f, 2] * a2 - planes[f, 3]
        d1 = planes[f, 0] * b0 + planes[f, 1] * b1 + planes[f, 2] * b2 - planes[f, 3]
        if d0 > thr and d1 > thr:
            return 0
        if miss:
            continue
        if d0 > 0.0 and d1 > 0.0:
            miss = True
        elif d0 > 0.0:
            t = d0 / (d0 - d1)
            if t > t_in:
                t_in = t
        elif d1 > 0.0:
            t = d0 / (d0 - d1)
            if t < t_out:
                t_out = t
    if solid and not miss and t_in <= t_out:
        return 1
    return 2


def _points_free(pts: Array, npts: int, planes: Array, f0: int, f1: int, thr: float) -> bool:
    """Whether the points ``pts[:npts]`` (base frame) are all more than ``thr`` in front of one of
    the supporting planes ``planes[f0:f1]``: their convex hull is then farther than ``thr`` from
    the part."""
    for f in range(f0, f1):
        far = True
        for q in range(npts):
            if planes[f, 0] * pts[q, 0] + planes[f, 1] * pts[q, 1] + planes[f, 2] * pts[q, 2] - planes[f, 3] <= thr:
                far = False
                break
        if far:
            return True
    return False


def _push(work: NDArray[np.int32], n: int, nw: int, kind: int, i: int, k: int) -> int:
    """Append the narrow-phase item (kind, i, k) to pose n's list; the new count."""
    work[n, nw, 0] = kind
    work[n, nw, 1] = i
    work[n, nw, 2] = k
    return nw + 1


def _cc_min_gap2(dB: Array, pi: IntArray, pk: IntArray, A: Array, sel: IntArray, nsel: int, out: Array) -> bool:
    """Squared cable/cable distances of the pairs ``sel[:nsel]`` (Gram form, cc_sqdist) into
    ``out``; False if a cable is degenerate (the caller falls back)."""
    for q in range(nsel):
        p = sel[q]
        i = pi[p]
        k = pk[p]
        a = dB[i, 0] * dB[i, 0] + dB[i, 1] * dB[i, 1] + dB[i, 2] * dB[i, 2]
        e = dB[k, 0] * dB[k, 0] + dB[k, 1] * dB[k, 1] + dB[k, 2] * dB[k, 2]
        if not (a > 1e-12 and e > 1e-12):
            return False
        bb = dB[i, 0] * dB[k, 0] + dB[i, 1] * dB[k, 1] + dB[i, 2] * dB[k, 2]
        u0, u1, u2 = A[i, 0] - A[k, 0], A[i, 1] - A[k, 1], A[i, 2] - A[k, 2]
        cc = dB[i, 0] * u0 + dB[i, 1] * u1 + dB[i, 2] * u2
        f = dB[k, 0] * u0 + dB[k, 1] * u1 + dB[k, 2] * u2
        rr = u0 * u0 + u1 * u1 + u2 * u2
        ae = a * e
        denom = ae - bb * bb
        if denom <= 1e-12 * ae:
            s = 0.0
        else:
            s = min(max((bb * f - cc * e) / denom, 0.0), 1.0)
        t = (bb * s + f) / e
        if t < 0.0 or t > 1.0:
            t = min(max(t, 0.0), 1.0)
            s = min(max((bb * t - cc) / a, 0.0), 1.0)
        out[q] = max(rr + s * (s * a + 2.0 * cc) - t * (2.0 * f - t * e + 2.0 * s * bb), 0.0)
    return True


def _kernel_py(poses: Array, A: Array, b: Array, hp: Array, corners: Array, lo_tol: Array, hi_tol: Array,
               r: float, c: float, OA: Array, OA2: Array, sph_thr2: Array, near_thr2: Array, oc: Array,
               oR: Array, A_loc: Array, oh: Array, is_box: BoolArray, is_sphere: BoolArray, osph_r: Array,
               plat_thr2: Array, anchor_exclusion: float, cp_half: Array, cc_lean: bool, pi: IntArray,
               pk: IntArray, cc_need2: float, fstart: IntArray, planes: Array, solid: BoolArray,
               codes: NDArray[np.int8], work: NDArray[np.int32], nwork: NDArray[np.int32], rot_out: Array,
               B_out: Array, cp0_out: Array, ap_out: Array) -> None:
    """Codes (and narrow work) of poses ``(N, 7)``; compiled by numba below (see module doc)."""
    N = poses.shape[0]
    m = A.shape[0]
    K = oc.shape[0]
    P = pi.shape[0]
    R = np.empty((3, 3))
    B = np.empty((m, 3))
    dB = np.empty((m, 3))
    cc2 = np.empty(P)
    allp = np.arange(P)
    Cw = np.empty((8, 3))
    for n in range(N):
        nwork[n] = 0
        px, py, pz = poses[n, 0], poses[n, 1], poses[n, 2]
        x, y, z, w = poses[n, 3], poses[n, 4], poses[n, 5], poses[n, 6]
        xx, yy, zz = x * x, y * y, z * z
        xy, xz, yz = x * y, x * z, y * z
        wx, wy, wz = w * x, w * y, w * z
        R[0, 0], R[0, 1], R[0, 2] = 1 - 2 * (yy + zz), 2 * (xy - wz), 2 * (xz + wy)
        R[1, 0], R[1, 1], R[1, 2] = 2 * (xy + wz), 1 - 2 * (xx + zz), 2 * (yz - wx)
        R[2, 0], R[2, 1], R[2, 2] = 2 * (xz - wy), 2 * (yz + wx), 1 - 2 * (xx + yy)
        for i in range(3):
            for j in range(3):
                rot_out[n, i, j] = R[i, j]
        pos = (px, py, pz)
        # Frame and floor: the box's extreme corners are p -/+ |R| h.
        code = FREE
        for j in range(3):
            ext = abs(R[j, 0]) * hp[0] + abs(R[j, 1]) * hp[1] + abs(R[j, 2]) * hp[2]
            if pos[j] - ext < lo_tol[j] or pos[j] + ext > hi_tol[j]:
                code = INVALID
        if code == INVALID:
            codes[n] = INVALID
            continue
        min_len2 = math.inf
        for i in range(m):
            for j in range(3):
                B[i, j] = R[j, 0] * b[i, 0] + R[j, 1] * b[i, 1] + R[j, 2] * b[i, 2] + pos[j]
                B_out[n, i, j] = B[i, j]
                dB[i, j] = B[i, j] - A[i, j]
            l2 = dB[i, 0] * dB[i, 0] + dB[i, 1] * dB[i, 1] + dB[i, 2] * dB[i, 2]
            if l2 < min_len2:
                min_len2 = l2
        if not cc_lean or not min_len2 > 1e-12:
            codes[n] = FALLBACK
            continue
        nw = 0
        # Cable/obstacle: distance from each obstacle centre to each cable.
        for i in range(m):
            if code == INVALID:
                break
            len2 = dB[i, 0] * dB[i, 0] + dB[i, 1] * dB[i, 1] + dB[i, 2] * dB[i, 2]
            for k in range(K):
                proj = OA[i, k, 0] * dB[i, 0] + OA[i, k, 1] * dB[i, 1] + OA[i, k, 2] * dB[i, 2]
                t = min(max(proj / len2, 0.0), 1.0)
                dist2 = OA2[i, k] - t * (2.0 * proj - t * len2)
                if dist2 < sph_thr2[k]:
                    code = INVALID
                    break
                if dist2 <= near_thr2[k]:
                    q0 = B[i, 0] - oc[k, 0]
                    q1 = B[i, 1] - oc[k, 1]
                    q2 = B[i, 2] - oc[k, 2]
                    bl0 = q0 * oR[k, 0, 0] + q1 * oR[k, 1, 0] + q2 * oR[k, 2, 0]
                    bl1 = q0 * oR[k, 0, 1] + q1 * oR[k, 1, 1] + q2 * oR[k, 2, 1]
                    bl2 = q0 * oR[k, 0, 2] + q1 * oR[k, 1, 2] + q2 * oR[k, 2, 2]
                    al0, al1, al2 = A_loc[i, k, 0], A_loc[i, k, 1], A_loc[i, k, 2]
                    if _seg_aabb(al0, al1, al2, bl0, bl1, bl2, oh[k, 0] + r + c, oh[k, 1] + r + c, oh[k, 2] + r + c):
                        if is_box[k] and _seg_aabb(al0, al1, al2, bl0, bl1, bl2, oh[k, 0], oh[k, 1], oh[k, 2]):
                            code = INVALID       # the bare segment meets a box
                            break
                        if fstart[k + 1] > fstart[k]:
                            side = _seg_planes(A[i, 0], A[i, 1], A[i, 2], B[i, 0], B[i, 1], B[i, 2], planes,
                                               fstart[k], fstart[k + 1], r + c, solid[k])
                            if side == 1:
                                code = INVALID   # the segment crosses a convex part
                                break
                            if side == 0:
                                continue         # a face plane separates them
                        nw = _push(work, n, nw, W_CABLE, i, k)
        if code == INVALID:
            codes[n] = INVALID
            continue
        # Platform/obstacle: bounding spheres, then the corners' AABB in the obstacle frame.
        for k in range(K):
            d0, d1, d2 = px - oc[k, 0], py - oc[k, 1], pz - oc[k, 2]
            if d0 * d0 + d1 * d1 + d2 * d2 > plat_thr2[k]:
                continue
            if is_sphere[k]:
                # centre in the platform frame: R^T (o - p)
                s2 = 0.0
                for j in range(3):
                    cj = -(R[0, j] * d0 + R[1, j] * d1 + R[2, j] * d2)
                    e = abs(cj) - hp[j]
                    if e > 0.0:
                        s2 += e * e
                if math.sqrt(s2) - osph_r[k] < c:
                    code = INVALID
                    break
                continue
            lo0 = lo1 = lo2 = math.inf
            hi0 = hi1 = hi2 = -math.inf
            for q in range(8):
                w0 = R[0, 0] * corners[q, 0] + R[0, 1] * corners[q, 1] + R[0, 2] * corners[q, 2] + px - oc[k, 0]
                w1 = R[1, 0] * corners[q, 0] + R[1, 1] * corners[q, 1] + R[1, 2] * corners[q, 2] + py - oc[k, 1]
                w2 = R[2, 0] * corners[q, 0] + R[2, 1] * corners[q, 1] + R[2, 2] * corners[q, 2] + pz - oc[k, 2]
                l0 = w0 * oR[k, 0, 0] + w1 * oR[k, 1, 0] + w2 * oR[k, 2, 0]
                l1 = w0 * oR[k, 0, 1] + w1 * oR[k, 1, 1] + w2 * oR[k, 2, 1]
                l2 = w0 * oR[k, 0, 2] + w1 * oR[k, 1, 2] + w2 * oR[k, 2, 2]
                lo0, hi0 = min(lo0, l0), max(hi0, l0)
                lo1, hi1 = min(lo1, l1), max(hi1, l1)
                lo2, hi2 = min(lo2, l2), max(hi2, l2)
            h0, h1, h2 = oh[k, 0] + c, oh[k, 1] + c, oh[k, 2] + c
            if lo0 <= h0 and hi0 >= -h0 and lo1 <= h1 and hi1 >= -h1 and lo2 <= h2 and hi2 >= -h2:
                if fstart[k + 1] > fstart[k]:
                    for q in range(8):
                        for j in range(3):
                            Cw[q, j] = (R[j, 0] * corners[q, 0] + R[j, 1] * corners[q, 1] + R[j, 2] * corners[q, 2]
                                        + pos[j])
                    if _points_free(Cw, 8, planes, fstart[k], fstart[k + 1], c):
                        continue         # a face plane separates the platform from the part
                nw = _push(work, n, nw, W_PLATFORM, 0, k)
        if code == INVALID:
            codes[n] = INVALID
            continue
        # Cable/platform (platform frame): face separation first, slab test on the rest.
        for i in range(m):
            e0, e1, e2 = A[i, 0] - px, A[i, 1] - py, A[i, 2] - pz
            a0 = R[0, 0] * e0 + R[1, 0] * e1 + R[2, 0] * e2
            a1 = R[0, 1] * e0 + R[1, 1] * e1 + R[2, 1] * e2
            a2 = R[0, 2] * e0 + R[1, 2] * e1 + R[2, 2] * e2
            v0, v1, v2 = a0 - b[i, 0], a1 - b[i, 1], a2 - b[i, 2]
            length = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
            f = anchor_exclusion / max(length, 1e-12)
            s0, s1, s2 = b[i, 0] + f * v0, b[i, 1] + f * v1, b[i, 2] + f * v2
            cp0_out[n, i, 0], cp0_out[n, i, 1], cp0_out[n, i, 2] = s0, s1, s2
            ap_out[n, i, 0], ap_out[n, i, 1], ap_out[n, i, 2] = a0, a1, a2
            h0, h1, h2 = cp_half[0], cp_half[1], cp_half[2]
            sep = (length <= anchor_exclusion
                   or min(s0, a0) > h0 or max(s0, a0) < -h0
                   or min(s1, a1) > h1 or max(s1, a1) < -h1
                   or min(s2, a2) > h2 or max(s2, a2) < -h2)
            if not sep and _seg_aabb(s0, s1, s2, a0, a1, a2, h0, h1, h2):
                nw = _push(work, n, nw, W_CP, i, 0)
        # Cable/cable: the Gram form (cc_sqdist), pair by pair.
        _cc_min_gap2(dB, pi, pk, A, allp, P, cc2)        # cables are not degenerate (checked above)
        for q in range(P):
            if cc2[q] < cc_need2:
                code = INVALID
                break
        if code == INVALID:
            codes[n] = INVALID
            continue
        nwork[n] = nw
        codes[n] = NARROW if nw else FREE


_kernel: Any = None


def _compile() -> None:
    global _kernel, _seg_aabb, _cc_min_gap2, _push, _seg_planes, _points_free
    import numba
    _seg_aabb = numba.njit(cache=True, nogil=True, inline="always")(_seg_aabb)
    _seg_planes = numba.njit(cache=True, nogil=True)(_seg_planes)
    _points_free = numba.njit(cache=True, nogil=True)(_points_free)
    _cc_min_gap2 = numba.njit(cache=True, nogil=True)(_cc_min_gap2)
    _push = numba.njit(cache=True, nogil=True, inline="always")(_push)
    _kernel = numba.njit(cache=True, nogil=True)(_kernel_py)


def enabled() -> bool:
    """Whether the state checks take this kernel now."""
    return AVAILABLE and use_jit


def broad_phase(g: CollisionModel, poses: Array) -> tuple[NDArray[np.int8], NDArray[np.int32], NDArray[np.int32],
                                                           Array, Array, Array, Array]:
    """Codes ``(N,)`` and the narrow-phase inputs of validated poses ``(N, 7)`` on the
    collision model ``g`` (a robot without pulleys): ``(codes, work (N, W, 3), nwork (N,),
    rot (N, 3, 3), B (N, m, 3), cp0 (N, m, 3), Ap (N, m, 3))``."""
    global compile_seconds
    t0 = time.perf_counter() if compile_seconds is None else 0.0
    if _kernel is None:
        _compile()
    n, m, K = poses.shape[0], g.m, g.K
    cap = m * K + K + m
    codes = np.empty(n, dtype=np.int8)
    work = np.empty((n, max(cap, 1), 3), dtype=np.int32)
    nwork = np.zeros(n, dtype=np.int32)
    rot = np.empty((n, 3, 3))
    B = np.empty((n, m, 3))
    cp0 = np.empty((n, m, 3))
    ap = np.empty((n, m, 3))
    k = _consts(g)
    _kernel(np.ascontiguousarray(poses, dtype=np.float64), *k, codes, work, nwork, rot, B, cp0, ap)
    if compile_seconds is None:
        compile_seconds = time.perf_counter() - t0
    return codes, work, nwork, rot, B, cp0, ap


def _consts(g: CollisionModel) -> tuple[Any, ...]:
    """The kernel's per-model constants (cached on the model: they never change)."""
    k = g.__dict__.get("_jit_consts")
    if k is None or k[0] is not g.A:
        K = g.K
        f = _contiguous
        m = g.m
        k = (g.A, f(g.A, (m, 3)), f(g.b, (m, 3)), f(g.hp, (3,)), f(g.corners, (8, 3)), f(g.lo_tol, (3,)),
             f(g.hi_tol, (3,)), float(g.r), float(g.safety_clearance), f(g.OA, (m, K, 3)), f(g.OA2, (m, K)),
             f(g.sph_thr2, (K,)), f(g.near_thr2, (K,)), f(g.oc, (K, 3)), f(g.oR, (K, 3, 3)),
             f(g.A_loc, (m, K, 3)), f(g.oh, (K, 3)), np.ascontiguousarray(g.is_box.reshape(K), dtype=np.bool_),
             np.ascontiguousarray(g.is_sphere.reshape(K), dtype=np.bool_), f(g.osph_r, (K,)), f(g.plat_thr2, (K,)),
             float(g.anchor_exclusion), f(g.cp_half, (3,)), bool(g.cc_lean),
             np.ascontiguousarray(g.pi, dtype=np.int64), np.ascontiguousarray(g.pk, dtype=np.int64),
             float(g.cc_need2), np.ascontiguousarray(g.face_start, dtype=np.int64), f(g.face_planes, (-1, 4)),
             np.ascontiguousarray(g.solid.reshape(K), dtype=np.bool_))
        g.__dict__["_jit_consts"] = k
    return k[1:]


def _contiguous(x: Any, shape: tuple[int, ...]) -> Array:
    """``x`` as a C-contiguous float array of ``shape`` (a kernel constant)."""
    return np.ascontiguousarray(np.asarray(x, dtype=np.float64).reshape(shape))


def work_items(work: NDArray[np.int32], nwork: NDArray[np.int32], rows: NDArray[np.intp]) -> list[tuple[Any, ...]]:
    """The work list of :func:`.state.narrow_states` for poses ``rows``, renumbered 0, 1, ...
    (the caller passes those poses' rows only)."""
    items: list[tuple[Any, ...]] = []
    for idx, n in enumerate(rows):
        for kind, i, k in work[n, :nwork[n]].tolist():
            if kind == W_CABLE:
                items.append(("cable", idx, i, k))
            elif kind == W_PLATFORM:
                items.append(("platform", idx, k))
            else:
                items.append(("cp", idx, i))
    return items


def warm_up(scene: HasCollisionModel) -> float:
    """Compile (or load from numba's on-disk cache) and run the kernel once on ``scene``'s
    model; the seconds it took (0 when the kernel is off)."""
    if not enabled():
        return 0.0
    g = scene.model
    t0 = time.perf_counter()
    centre = 0.5 * (np.asarray(g.lo, dtype=np.float64) + np.asarray(g.hi, dtype=np.float64))
    broad_phase(g, np.concatenate([centre, [0.0, 0.0, 0.0, 1.0]])[None])
    return time.perf_counter() - t0
