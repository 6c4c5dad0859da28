"""Motion validity: is the whole motion ``a -> b`` (position lerp + orientation slerp, the
motion of :func:`cdpr_model.rotations.interpolate_poses`) collision-free? (docs/collision.md)

* Translations are checked exactly on swept convex sets (a cable's triangle, the platform's
  16-corner hull, a truncated cable's trapezoid in the platform frame) with GJK; rotations
  are split into sub-motions whose deviation from the straight chords is bounded, and the
  bound is added to the thresholds (:func:`subdivide`).
* Cable/cable along a motion: samples with a Lipschitz margin (:func:`cable_cable_motions_ok`,
  one implementation, vectorized over motions, used by both paths below).

Two implementations of the swept-set tests, because a single query costs the number of
numpy calls (a batch of one through :func:`motions_valid` takes ~4x as long as
:func:`motion_valid_one`): :func:`motions_valid` vectorizes over motions and sub-motions;
:func:`motion_valid_one` works on the ``n + 1`` sub-motion end poses of one motion with
whole-motion early outs. Same sets, thresholds, sub-motions and cable/cable samples, so the
same answers: ``tests/unit/collision/test_twins.py`` pins them together.
"""
from __future__ import annotations

import copy
import math
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from .. import geometry as geo
from ..rotations import (relative_rotation, relative_rotation_one, rotate_quaternions, rotate_vectors,
                         rotation_matrices, rotation_matrix)
from .model import ONES3, CollisionModel

if TYPE_CHECKING:
    from ..pulleys import Pulleys

Array = NDArray[np.float64]

#: Motions per vectorized chunk (each has several sub-motions).
CHUNK = 128
_T9 = np.linspace(0.0, 1.0, 9)     # coarse cable/cable samples along a motion


def motions_valid(g: CollisionModel, a: Array, b: Array) -> NDArray[np.bool_]:
    """Whether each motion ``a[j] -> b[j]`` between validated poses ``(M, 7)`` is free: ``(M,)``."""
    out = np.empty(a.shape[0], dtype=bool)
    chunk = _motions_chunk if g.robot.pulleys is None else _pulley_motions_chunk
    for s in range(0, a.shape[0], CHUNK):
        out[s:s + CHUNK] = chunk(g, a[s:s + CHUNK], b[s:s + CHUNK])
    return out


def subdivide(g: CollisionModel, a: Array, b: Array, nmin: NDArray[np.int_] | None = None
              ) -> tuple[Array, Array, NDArray[np.intp], Array, Array, Array, Array, Array, Array]:
    """Split motions into sub-motions with bounded rotation; returns sub-motion data.

    For a sub-motion with rotation angle θ_s about a fixed axis and translation Δp_s,
    every platform point deviates from the straight chord between its end positions by
    at most ρ θ_s² / 8 (ρ = distance to the rotation axis through the platform centre),
    and the exit point seen from the platform by at most (ρ_A θ_s² + 2 θ_s |Δp_s|) / 8.
    The number of sub-motions makes the largest of these <= ``motion_tolerance`` (and is at
    least ``nmin (M,)`` if given: the exit pulleys' rule, :func:`_pulley_motions_chunk`).
    """
    tol = g.motion_tolerance
    angle, axis = relative_rotation(a[:, 3:], b[:, 3:])
    dp = np.linalg.norm(b[:, :3] - a[:, :3], axis=1)
    rho_a = np.maximum(np.linalg.norm(g.A[None] - a[:, None, :3], axis=2).max(axis=1),
                       np.linalg.norm(g.A[None] - b[:, None, :3], axis=2).max(axis=1))
    nsub = np.maximum(1, np.ceil(np.sqrt((rho_a * angle ** 2 + 2 * angle * dp) / (8 * tol)) - 1e-12)).astype(int)
    if nmin is not None:
        nsub = np.maximum(nsub, nmin)
    owner = np.repeat(np.arange(a.shape[0]), nsub)
    j = np.concatenate([np.arange(n) for n in nsub])
    f0 = j / nsub[owner]
    f1 = (j + 1) / nsub[owner]
    # Sub-motion end poses on the exact lerp/slerp path (per-row fractions).
    pos0 = a[owner, :3] + f0[:, None] * (b[owner, :3] - a[owner, :3])
    pos1 = a[owner, :3] + f1[:, None] * (b[owner, :3] - a[owner, :3])
    q0 = rotate_quaternions(a[owner, 3:], axis[owner], angle[owner] * f0)
    q1 = rotate_quaternions(a[owner, 3:], axis[owner], angle[owner] * f1)
    th = angle[owner] / nsub[owner]
    dps = dp[owner] / nsub[owner]
    eps_rot = th ** 2 / 8.0                              # per unit radius
    eps_A = (rho_a[owner] * th ** 2 + 2 * th * dps) / 8.0
    # Half-space deviation of a rotating point along base axis e: ρ θ² |ω × e| / 8.
    perp = np.sqrt(np.maximum(1.0 - axis[owner] ** 2, 0.0))     # (S, 3) |ω × e_x|, |ω × e_y|, |ω × e_z|
    return (np.concatenate([pos0, q0], 1), np.concatenate([pos1, q1], 1), owner,
            eps_rot, eps_A, perp, angle, axis, dp)


def _narrow_hit(g: CollisionModel, kind: str, verts: Any, k: int, thr: float) -> bool:
    """GJK on one swept set: a cable's triangle (A_i, B_i(s), B_i(s+1)) or the platform's
    hull vs obstacle ``k``, or a truncated cable's trapezoid vs the platform box."""
    if kind == "tri":
        return g.triangle_distance(verts[0], verts[1], verts[2], g.fcl_obs[k]) < thr
    if kind == "hull":
        return g.convex_distance(verts, g.fcl_obs[k]) < thr
    return g.convex_distance(verts, g.plat_local) < thr


def _motions_chunk(g: CollisionModel, a: Array, b: Array) -> NDArray[np.bool_]:
    M = a.shape[0]
    c, r = g.safety_clearance, g.r
    P0, P1, owner, eps_rot, eps_A, perp, angle, axis, dp = subdivide(g, a, b)
    S = P0.shape[0]
    R0, B0 = g.anchors(P0)
    R1, B1 = g.anchors(P1)
    ok_sub = np.ones(S, dtype=bool)
    # Frame and floor: the translated hull's corners are the 16 end corners (half-spaces);
    # rotation adds at most ρ_p θ² |ω × n| / 8 along a wall normal n.
    C0 = P0[:, None, :3] + np.einsum("sij,cj->sci", R0, g.corners)
    C1 = P1[:, None, :3] + np.einsum("sij,cj->sci", R1, g.corners)
    corners = np.concatenate([C0, C1], axis=1)                                     # (S, 16, 3)
    dev = (g.rho_p * eps_rot)[:, None] * perp                                      # (S, 3)
    ok_sub &= np.all(corners.min(axis=1) - dev >= g.lo_tol, axis=1)
    ok_sub &= np.all(corners.max(axis=1) + dev <= g.hi_tol, axis=1)
    # Cable/platform (platform frame): truncated cable sweeps a convex trapezoid.
    Ap0 = np.einsum("sji,smj->smi", R0, g.A[None] - P0[:, None, :3])
    Ap1 = np.einsum("sji,smj->smi", R1, g.A[None] - P1[:, None, :3])
    l0 = np.linalg.norm(Ap0 - g.b, axis=2)
    l1 = np.linalg.norm(Ap1 - g.b, axis=2)
    lam = g.anchor_exclusion / (np.maximum(l0, l1) + eps_A[:, None])
    quad = np.stack([g.b + lam[..., None] * (Ap0 - g.b), Ap0, Ap1,
                     g.b + lam[..., None] * (Ap1 - g.b)], axis=2)                  # (S, m, 4, 3)
    thr_cp = r + g.cable_platform_clearance + eps_A                                # (S,)
    cand_cp = geo.polygons_overlap_aabb(quad, g.hp + thr_cp[:, None, None]) & (lam < 1.0)
    cand_cp &= ok_sub[:, None]
    work: list[tuple[Any, ...]] = []
    if g.K:
        # Cable/obstacle: triangle (A_i, B_i(P0), B_i(P1)); prefilter by the bounding sphere.
        eps_b = eps_rot[:, None] * g.rho_b                                         # (S, m)
        thr = r + c + eps_b                                                        # (S, m)
        move = np.linalg.norm(B1 - B0, axis=2)                                     # (S, m)
        dcent = geo.point_segment_distance(g.oc[None, None], g.A[None, :, None], B0[:, :, None])
        near = dcent <= (g.orad + (thr + move)[..., None])                          # (S, m, K)
        near &= ok_sub[:, None, None]
        s_i, m_i, k_i = np.nonzero(near)
        if s_i.size:
            tri = np.stack([g.A[m_i], B0[s_i, m_i], B1[s_i, m_i]], axis=1) - g.oc[k_i][:, None]
            tri = np.einsum("qvc,qcd->qvd", tri, g.oR[k_i])
            thr_q = thr[s_i, m_i]
            cand = geo.polygons_overlap_aabb(tri, g.oh[k_i] + thr_q[:, None])
            hit = cand & g.is_box[k_i] & geo.polygons_overlap_aabb(tri, g.oh[k_i])
            if np.any(hit):
                ok_sub[s_i[hit]] = False
            keep = cand & ~hit
            work += [("tri", int(s), int(i), int(k), float(t))
                     for s, i, k, t in zip(s_i[keep], m_i[keep], k_i[keep], thr_q[keep])]
        # Platform/obstacle: hull of the 16 corners, AABB in the obstacle frame.
        cl = np.einsum("sqkc,kcd->sqkd", corners[:, :, None, :] - g.oc, g.oR)
        thr_p = c + g.rho_p * eps_rot                                              # (S,)
        pcand = geo.boxes_aabb_overlap(cl.min(axis=1), cl.max(axis=1), g.oh + thr_p[:, None, None])
        pcand &= ok_sub[:, None]
        work += [("hull", int(s), -1, int(k), float(thr_p[s])) for s, k in zip(*np.nonzero(pcand))]
    work += [("quad", int(s), int(i), -1, float(thr_cp[s])) for s, i in zip(*np.nonzero(cand_cp))]
    ok = np.ones(M, dtype=bool)
    np.logical_and.at(ok, owner, ok_sub)
    # Cable/cable: sampled with a Lipschitz margin (cheap, numpy) before any GJK call.
    idx = np.nonzero(ok)[0]
    if idx.size:
        ok[idx] = cable_cable_motions_ok(g, a[idx], b[idx], angle[idx], axis[idx], dp[idx],
                                         rotation_matrices(a[idx, 3:]))
    for kind, s, i, k, t in work:
        if not ok[owner[s]]:
            continue
        verts: Any
        if kind == "tri":
            verts = (g.A[i], B0[s, i], B1[s, i])
        elif kind == "hull":
            verts = corners[s]
        else:
            verts = quad[s, i]
        if _narrow_hit(g, kind, verts, k, t):
            ok[owner[s]] = False
    return ok


def motion_valid_one(g: CollisionModel, a: Array, b: Array) -> bool:
    """Whether the motion between validated poses ``a``, ``b`` ``(7,)`` is free.

    The same sets, thresholds, sub-motions and cable/cable samples as :func:`motions_valid`
    (so both give the same answers), computed on the ``n + 1`` sub-motion end poses only
    once each, with whole-motion broad phases first: obstacles whose bounding sphere is
    farther than the swept platform's reach (ρ_p from the centre's segment) are dropped,
    quads separated by a platform face skip the separating-axis test.

    With exit pulleys (``robot.pulleys``) this is the batch path on one motion
    (:func:`_pulley_motions_chunk`: one implementation, so the same answers by construction).
    """
    if g.robot.pulleys is not None:
        return bool(_pulley_motions_chunk(g, a[None], b[None])[0])
    tol, c, r = g.motion_tolerance, g.safety_clearance, g.r
    pa, pb = a[:3], b[:3]
    angle, axis = relative_rotation_one(a[3:], b[3:])
    delta = pb - pa
    dp = math.sqrt(float(delta @ delta))
    # Sub-motions (same rule as subdivide).
    if angle > 0.0:
        rho_a = max(float(np.sqrt(((g.A - pa) ** 2) @ ONES3).max()),
                    float(np.sqrt(((g.A - pb) ** 2) @ ONES3).max()))
        n = max(1, math.ceil(math.sqrt((rho_a * angle ** 2 + 2 * angle * dp) / (8 * tol)) - 1e-12))
    else:
        rho_a, n = 0.0, 1
    th, dps = angle / n, dp / n
    eps_rot = th * th / 8.0
    eps_A = (rho_a * th * th + 2 * th * dps) / 8.0
    frac = np.arange(n + 1) / n
    P = pa + frac[:, None] * delta                                            # (n+1, 3)
    rot_a = rotation_matrix(a[3:])
    if angle > 0.0:
        Rt = rotate_vectors(rot_a.T, axis, angle * frac)                      # (n+1, 3, 3): slerp, R^T
    else:
        Rt = rot_a.T[None]                                                    # (1, 3, 3), broadcast
    R = Rt.transpose(0, 2, 1)
    # Frame and floor: extreme corners p -/+ |R| h; rotation adds ρ_p θ² |ω × e| / 8.
    ext = np.abs(R) @ g.hp                                                     # (n+1, 3)
    dev = (g.rho_p * eps_rot) * np.sqrt(np.maximum(1.0 - axis * axis, 0.0))
    if ((P - ext).min(axis=0) - dev < g.lo_tol).any() or ((P + ext).max(axis=0) + dev > g.hi_tol).any():
        return False
    B = g.b @ Rt + P[:, None, :]                                               # (n+1, m, 3)
    work: list[tuple[Any, ...]] = []
    if g.K:
        # Cable/obstacle: triangle (A_i, B_i(s), B_i(s+1)); bounding sphere grown by the motion.
        B0, B1 = B[:-1], B[1:]
        dB0 = B0 - g.A                                                         # (n, m, 3)
        thr = r + c + eps_rot * g.rho_b                                        # (m,)
        mv = B1 - B0
        move = np.sqrt((mv * mv) @ ONES3)                                      # (n, m)
        len2 = ((dB0 * dB0) @ ONES3)[..., None]
        proj = (g.OA[None] @ dB0[..., None])[..., 0]                           # (n, m, K)
        t = np.minimum(np.maximum(proj / len2, 0.0), 1.0)
        dist2 = g.OA2 - t * (2.0 * proj - t * len2)
        lim = g.orad + (thr + move)[..., None]
        near = dist2 <= lim * lim
        if near.any():
            s_i, m_i, k_i = np.nonzero(near)
            tri = np.stack([g.A[m_i], B0[s_i, m_i], B1[s_i, m_i]], axis=1) - g.oc[k_i][:, None]
            tri = tri @ g.oR[k_i]
            thr_q = thr[m_i]
            cand = geo.polygons_overlap_aabb(tri, g.oh[k_i] + thr_q[:, None])
            hb = cand & g.is_box[k_i]
            if hb.any() and geo.polygons_overlap_aabb(tri[hb], g.oh[k_i[hb]]).any():
                return False
            work += [("tri", (g.A[i], B[s, i], B[s + 1, i]), int(k), float(q))
                     for s, i, k, q in zip(s_i[cand], m_i[cand], k_i[cand], thr_q[cand])]
        # Platform/obstacle: every platform point stays within ρ_p of the segment pa -> pb.
        thr_p = c + g.rho_p * eps_rot
        OP = g.oc - pa
        dd = dp * dp
        tt = np.minimum(np.maximum((OP @ delta) / dd, 0.0), 1.0) if dd > 0 else np.zeros(g.K)
        diff = OP - tt[:, None] * delta
        lim_p = g.rho_p + g.orad + thr_p
        pk = np.nonzero((diff * diff) @ ONES3 <= lim_p * lim_p)[0]
        if pk.size:
            C = g.corners @ Rt + P[:, None, :]                                   # (n+1, 8, 3)
            cl = C[None] @ g.oR[pk][:, None] - (g.oc[pk][:, None] @ g.oR[pk])[:, None]
            lo, hi = cl.min(axis=2), cl.max(axis=2)                              # (kp, n+1, 3)
            lo = np.minimum(lo[:, :-1], lo[:, 1:])
            hi = np.maximum(hi[:, :-1], hi[:, 1:])
            pc = geo.boxes_aabb_overlap(lo, hi, g.oh[pk][:, None] + thr_p)       # (kp, n)
            hull = np.concatenate([C[:-1], C[1:]], axis=1)                      # (n, 16, 3)
            work += [("hull", hull[s], int(pk[j]), thr_p) for j, s in zip(*np.nonzero(pc))]
    # Cable/platform (platform frame): the truncated cable sweeps a trapezoid.
    Ap = (g.A - P[:, None, :]) @ R                                              # (n+1, m, 3)
    v = Ap - g.b
    ln = np.sqrt((v * v) @ ONES3)                                               # (n+1, m)
    lam = (g.anchor_exclusion / (np.maximum(ln[:-1], ln[1:]) + eps_A))[..., None]
    Ap0, Ap1 = Ap[:-1], Ap[1:]
    q0 = g.b + lam * (Ap0 - g.b)
    q3 = g.b + lam * (Ap1 - g.b)
    h = g.hp + (r + g.cable_platform_clearance + eps_A)
    vmin = np.minimum(np.minimum(q0, q3), np.minimum(Ap0, Ap1))
    vmax = np.maximum(np.maximum(q0, q3), np.maximum(Ap0, Ap1))
    sep = ((vmin > h) | (vmax < -h)).any(axis=-1) | (lam[..., 0] >= 1.0)          # (n, m)
    if not sep.all():
        s_i, m_i = np.nonzero(~sep)
        quad = np.stack([q0[s_i, m_i], Ap0[s_i, m_i], Ap1[s_i, m_i], q3[s_i, m_i]], axis=1)
        cand = geo.polygons_overlap_aabb(quad, h)
        thr_cp = r + g.cable_platform_clearance + eps_A
        work += [("quad", quad[j], -1, thr_cp) for j in np.nonzero(cand)[0]]
    # Cable/cable: samples with a Lipschitz margin (the same function as the batch path).
    if not cable_cable_motions_ok(g, a[None], b[None], np.array([angle]), axis[None], np.array([dp]), rot_a[None])[0]:
        return False
    return not any(_narrow_hit(g, kind, verts, k, q) for kind, verts, k, q in work)


def cable_cable_motions_ok(g: CollisionModel, a: Array, b: Array, angle: Array, axis: Array, dp: Array,
                           rot_a: Array) -> NDArray[np.bool_]:
    """Cable/cable along motions ``a -> b`` ``(M, 7)`` (rotation ``angle (M,)`` about ``axis
    (M, 3)``, translation length ``dp (M,)``, ``rot_a (M, 3, 3)`` = R(a)): samples with a
    Lipschitz margin (conservative). ``(M,)`` bool.

    A point of cable i moves at most v_i = |Δp| + θ |b_i| per unit of the motion parameter
    (the shared-end truncation point at most v_i (1 + e / l_min)); so between samples h
    apart the pair distance drops by at most (v_i + v_k) h / 2 below the sampled values.
    A coarse pass with 9 samples decides most pairs; only the rest are resampled so that
    the margin is <= ``motion_tolerance``.
    """
    v = dp[:, None] + angle[:, None] * g.rho_b                                  # (M, m)
    if g.cc_lean:
        L = v[:, g.pi] + v[:, g.pk]
    else:
        e = g.shared_end_exclusion
        lmin = np.minimum(g.robot.cable_lengths(a), g.robot.cable_lengths(b)) - 0.5 * v
        L = (v[:, g.pi] * np.where(g.shared, 1.0 + e / np.maximum(lmin[:, g.pi], 1e-3), 1.0)
             + v[:, g.pk] * np.where(g.shared, 1.0 + e / np.maximum(lmin[:, g.pk], 1e-3), 1.0))   # (M, P)
    need = g.safety_clearance
    # The motions' frames, shared by both passes: p(t) + R(t) b - A = base + t Δp + R(t) b.
    Rb = g.b @ rot_a.transpose(0, 2, 1)                                           # (M, m, 3) R(a) b
    base = (a[:, None, :3] - g.A)[:, None]                                         # (M, 1, m, 3)
    delta = (b[:, :3] - a[:, :3])[:, None, None]                                   # (M, 1, 1, 3)
    rotating = bool(angle.any())
    gmin = _gaps_along(g, Rb, base, delta, axis, angle, rotating, _T9).min(axis=1)  # (M, P)
    good = gmin.min(axis=1) >= need                                               # the samples themselves
    unsure = (gmin < need + L * (0.5 / (_T9.size - 1))) & good[:, None]
    for q in np.nonzero(unsure.any(axis=1))[0]:
        Lq = L[q]
        if float(Lq.max()) <= 0.0:                                                 # no motion
            continue
        nt = max(int(math.ceil(float(Lq.max()) / (2.0 * g.motion_tolerance))) + 1, 9)
        tt = np.arange(nt) / (nt - 1)                                              # (np.linspace is slower)
        pairs = np.nonzero(unsure[q])[0]
        sl = slice(q, q + 1)
        gp = _gaps_along(g, Rb[sl], base[sl], delta[sl], axis[sl], angle[sl], rotating, tt, pairs)[0]   # (T, p)
        good[q] = not bool(np.any(gp.min(axis=0) < need + Lq[pairs] * (0.5 / (nt - 1))))
    out: NDArray[np.bool_] = good
    return out


def _gaps_along(g: CollisionModel, Rb: Array, base: Array, delta: Array, axis: Array, angle: Array,
                rotating: bool, ts: Array, pairs: NDArray[np.intp] | None = None) -> Array:
    """Cable/cable surface distances (M, T, P) at the fractions ``ts (T,)`` of the motions
    (frames as in :func:`cable_cable_motions_ok`; ``rotating``: some angle is not 0)."""
    R_b = rotate_vectors(Rb, axis, angle[:, None] * ts) if rotating else Rb[:, None]   # slerp, (M, T, m, 3)
    return g.cc_gaps(R_b + (base + ts[:, None, None] * delta), pairs)


# ---------------------------------------------------------------------- exit pulleys
#: Most sub-motions the exit pulleys' rule asks for (beyond it the deviation bound grows instead).
PULLEY_MAX_SUB = 64


def exit_speed_factors(pulleys: Pulleys, B0: Array, B1: Array, eps: Array) -> Array:
    """k ``(..., m)`` with |dC_i| <= k_i |dB_i| (C_i the pulley's leaving point) while each anchor
    B_i stays within ``eps (..., m)`` of the chord ``B0 -> B1 (..., m, 3)``; inf where that is
    not proven (the anchor may come within ρ of the swivel axis or within 2ρ of D).

    In cylindrical coordinates about the swivel axis, C_i = D_i + ρ(1 + cos φ) w(ψ) + ρ sin φ e:
    its speed is sqrt((ρ(1 + cos φ) ψ')² + (ρ φ')²). The swivel angle ψ is B's azimuth,
    |ψ'| <= |B'_az| / R_B (R_B = B's distance from the axis); the wrap angle φ = atan2(b_z, b_x)
    + arccos(ρ/d) has |φ'| <= |B'_plane| / span (Cauchy-Schwarz on its two terms). So
    k = max(2ρ / R_B, ρ / span), with the lower bounds R_B >= dist(axis, chord) - eps and
    span >= sqrt(d² - ρ²), d >= dist(D, chord) - eps - ρ.
    """
    D, e, rho = pulleys.entry_points, pulleys.axes, pulleys.radii
    r0, r1 = B0 - D, B1 - D
    p0 = r0 - np.einsum("...mk,mk->...m", r0, e)[..., None] * e
    p1 = r1 - np.einsum("...mk,mk->...m", r1, e)[..., None] * e
    zero = np.zeros(3)
    R_lb = geo.point_segment_distance(zero, p0, p1) - eps
    d_lb = geo.point_segment_distance(zero, r0, r1) - eps - rho
    span_lb = np.sqrt(np.maximum(d_lb * d_lb - rho * rho, 0.0))
    good = (R_lb > rho) & (span_lb > 1e-6 * rho)
    with np.errstate(divide="ignore", invalid="ignore"):
        k = np.maximum(2.0 * rho / R_lb, rho / span_lb)
    return np.where(good, k, np.inf)


def _pulley_motions_chunk(g: CollisionModel, a: Array, b: Array) -> NDArray[np.bool_]:
    """:func:`_motions_chunk` with exit pulleys: each cable starts at its moving leaving point C.

    Over a sub-motion the cable C(t) -> B(t) lies within max(ε_C, ε_B) of the tetrahedron
    (C0, B0, B1, C1) of its end cables: B(t) is within ε_B = ρ_b θ²/8 of its chord, and C(t)
    within ε_C = sqrt(ℓ² - |C1 - C0|²)/2 of its chord, ℓ = k V the bound on C's path length
    (:func:`exit_speed_factors`, V = |Δp_s| + θ_s |b_i| the anchor's); a curve of length ℓ
    between two points stays in the ellipsoid with those foci, within its semi-minor axis
    of the chord. Seen from the platform, C - p is within ε_C of a point moving linearly, so
    its deviation is (|C - p|_max θ² + 2 θ |Δ(C - p)|)/8 + ε_C. Extra sub-motions make
    k V / 2 <= ``motion_tolerance`` (at most :data:`PULLEY_MAX_SUB`). Motions on which k is not
    bounded (an anchor may pass within ρ of a swivel axis) are rejected.
    """
    pul = g.robot.pulleys
    assert pul is not None                        # the pulley path runs for robots with pulleys only
    M = a.shape[0]
    out = np.zeros(M, dtype=bool)
    c, r, tol = g.safety_clearance, g.r, g.motion_tolerance
    angle, _ = relative_rotation(a[:, 3:], b[:, 3:])
    dp = np.linalg.norm(b[:, :3] - a[:, :3], axis=1)
    Ba = g.anchors(a)[1]
    Bb = g.anchors(b)[1]
    V = dp[:, None] + angle[:, None] * g.rho_b                                      # (M, m)
    k = exit_speed_factors(pul, Ba, Bb, (angle ** 2 / 8.0)[:, None] * g.rho_b)
    idx = np.nonzero(np.isfinite(k).all(axis=1))[0]
    if not idx.size:
        return out
    a, b, k, V, Ba, Bb = a[idx], b[idx], k[idx], V[idx], Ba[idx], Bb[idx]
    nmin = np.clip(np.ceil((k * V).max(axis=1) / (2.0 * tol) - 1e-12), 1, PULLEY_MAX_SUB).astype(int)
    P0, P1, owner, eps_rot, _, perp, angle, axis, dp = subdivide(g, a, b, nmin)
    nsub = np.bincount(owner, minlength=a.shape[0])[owner]
    th = angle[owner] / nsub
    dps = dp[owner] / nsub
    R0, B0 = g.anchors(P0)
    R1, B1 = g.anchors(P1)
    C0 = pul.geometry(B0).leave_points
    C1 = pul.geometry(B1).leave_points
    eps_b = eps_rot[:, None] * g.rho_b                                               # (S, m)
    ks = exit_speed_factors(pul, B0, B1, eps_b)
    lenC = np.linalg.norm(C1 - C0, axis=2)
    with np.errstate(invalid="ignore"):
        ell = ks * (dps[:, None] + th[:, None] * g.rho_b)
        eps_C = 0.5 * np.sqrt(np.maximum(ell * ell - lenC * lenC, 0.0))
    fin = np.isfinite(eps_C)
    ok_sub = fin.all(axis=1)
    eps_C = np.where(fin, eps_C, 0.0)
    # Frame and floor: as without pulleys.
    C0p = P0[:, None, :3] + np.einsum("sij,cj->sci", R0, g.corners)
    C1p = P1[:, None, :3] + np.einsum("sij,cj->sci", R1, g.corners)
    corners = np.concatenate([C0p, C1p], axis=1)                                     # (S, 16, 3)
    dev = (g.rho_p * eps_rot)[:, None] * perp
    ok_sub &= np.all(corners.min(axis=1) - dev >= g.lo_tol, axis=1)
    ok_sub &= np.all(corners.max(axis=1) + dev <= g.hi_tol, axis=1)
    # Cable/platform (platform frame): the exit point C - p seen from the platform.
    w0 = C0 - P0[:, None, :3]
    w1 = C1 - P1[:, None, :3]
    rho_w = np.maximum(np.linalg.norm(w0, axis=2), np.linalg.norm(w1, axis=2))
    eps_A = (rho_w * th[:, None] ** 2 + 2.0 * th[:, None] * np.linalg.norm(w1 - w0, axis=2)) / 8.0 + eps_C
    Ap0 = np.einsum("sji,smj->smi", R0, w0)
    Ap1 = np.einsum("sji,smj->smi", R1, w1)
    l0 = np.linalg.norm(Ap0 - g.b, axis=2)
    l1 = np.linalg.norm(Ap1 - g.b, axis=2)
    lam = g.anchor_exclusion / (np.maximum(l0, l1) + eps_A)
    quad = np.stack([g.b + lam[..., None] * (Ap0 - g.b), Ap0, Ap1,
                     g.b + lam[..., None] * (Ap1 - g.b)], axis=2)                    # (S, m, 4, 3)
    thr_cp = r + g.cable_platform_clearance + eps_A                                  # (S, m)
    cand_cp = geo.polygons_overlap_aabb(quad, g.hp + thr_cp[..., None]) & (lam < 1.0)
    cand_cp &= ok_sub[:, None]
    work: list[tuple[Any, ...]] = []
    if g.K:
        # Cable/obstacle: tetrahedron (C0, B0, B1, C1); it lies within max(|B1 - B0|, |C1 - C0|)
        # of the segment C0 -> B0 (bounding-sphere prefilter), then the (sound) SAT prefilter.
        thr = r + c + np.maximum(eps_b, eps_C)                                       # (S, m)
        move = np.maximum(np.linalg.norm(B1 - B0, axis=2), lenC)
        dcent = geo.point_segment_distance(g.oc[None, None], C0[:, :, None], B0[:, :, None])
        near = dcent <= (g.orad + (thr + move)[..., None])
        near &= ok_sub[:, None, None]
        s_i, m_i, k_i = np.nonzero(near)
        if s_i.size:
            tet = np.stack([C0[s_i, m_i], B0[s_i, m_i], B1[s_i, m_i], C1[s_i, m_i]], axis=1) - g.oc[k_i][:, None]
            tet = np.einsum("qvc,qcd->qvd", tet, g.oR[k_i])
            thr_q = thr[s_i, m_i]
            cand = geo.polygons_overlap_aabb(tet, g.oh[k_i] + thr_q[:, None])
            work += [("tet", int(s), int(i), int(kk), float(t))
                     for s, i, kk, t in zip(s_i[cand], m_i[cand], k_i[cand], thr_q[cand])]
        cl = np.einsum("sqkc,kcd->sqkd", corners[:, :, None, :] - g.oc, g.oR)
        thr_p = c + g.rho_p * eps_rot
        pcand = geo.boxes_aabb_overlap(cl.min(axis=1), cl.max(axis=1), g.oh + thr_p[:, None, None])
        pcand &= ok_sub[:, None]
        work += [("hull", int(s), -1, int(kk), float(thr_p[s])) for s, kk in zip(*np.nonzero(pcand))]
    work += [("quad", int(s), int(i), -1, float(thr_cp[s, i])) for s, i in zip(*np.nonzero(cand_cp))]
    ok = np.ones(a.shape[0], dtype=bool)
    np.logical_and.at(ok, owner, ok_sub)
    j = np.nonzero(ok)[0]
    if j.size:
        ok[j] = pulley_cable_cable_motions_ok(g, a[j], b[j], angle[j], axis[j], dp[j], k[j], Ba[j], Bb[j])
    for kind, s, i, kk, t in work:
        if not ok[owner[s]]:
            continue
        verts: Any
        if kind == "tet":
            verts = (C0[s, i], B0[s, i], B1[s, i], C1[s, i])
        elif kind == "hull":
            verts = corners[s]
        else:
            verts = quad[s, i]
        if _pulley_narrow_hit(g, kind, verts, kk, t):
            ok[owner[s]] = False
    out[idx] = ok
    return out


def _pulley_narrow_hit(g: CollisionModel, kind: str, verts: Any, k: int, thr: float) -> bool:
    """GJK on one swept set of the pulley path: a cable's tetrahedron (C0, B0, B1, C1) (a
    triangle when the exit does not move), the platform's hull, a truncated cable's quad."""
    if kind == "tet":
        c0, b0, b1, c1 = verts
        if np.linalg.norm(c1 - c0) < 1e-9:
            return g.triangle_distance(c0, b0, b1, g.fcl_obs[k]) < thr
        return g.convex_distance(np.stack(verts), g.fcl_obs[k]) < thr
    return _narrow_hit(g, kind, verts, k, thr)


def pulley_cable_cable_motions_ok(g: CollisionModel, a: Array, b: Array, angle: Array, axis: Array, dp: Array,
                                  k: Array, Ba: Array, Bb: Array) -> NDArray[np.bool_]:
    """Cable/cable along motions with exit pulleys: :func:`cable_cable_motions_ok` with the cables
    C_i(t) -> B_i(t) at the samples and a margin covering the moving exits. A point of cable i
    moves at most max(1, k_i) v_i (k_i from :func:`exit_speed_factors` over the whole motion,
    v_i = |Δp| + θ |b_i|); the shared-anchor truncation point B + e u at most v_i + e (1 + k_i)
    v_i / l_min (|u'| <= (|B'| + |C'|)/l), l_min the smallest free span (spans move at most
    (1 + k_i) v_i). Exits never count as shared (two pulleys' leaving points differ)."""
    pul = g.robot.pulleys
    assert pul is not None
    v = dp[:, None] + angle[:, None] * g.rho_b                                      # (M, m)
    li = v * np.maximum(1.0, k)
    if g.shared_b.any():
        e = g.shared_end_exclusion
        spans = np.minimum(pul.geometry(Ba).spans, pul.geometry(Bb).spans) - 0.5 * (1.0 + k) * v
        extra = e * (1.0 + k) * v / np.maximum(spans, 1e-3)
        L = li[:, g.pi] + li[:, g.pk] + np.where(g.shared_b, extra[:, g.pi] + extra[:, g.pk], 0.0)
    else:
        L = li[:, g.pi] + li[:, g.pk]
    gm = copy.copy(g)
    gm.shared_a = np.zeros_like(g.shared_a)
    gm.shared = g.shared_b.copy()
    need = g.safety_clearance
    Rb = g.b @ rotation_matrices(a[:, 3:]).transpose(0, 2, 1)                      # (M, m, 3)
    p0 = a[:, None, None, :3]
    delta = (b[:, :3] - a[:, :3])[:, None, None]

    def gaps(sl: slice, ts: Array, pairs: NDArray[np.intp] | None = None) -> Array:
        assert pul is not None
        Bt = rotate_vectors(Rb[sl], axis[sl], angle[sl, None] * ts) + (p0[sl] + ts[:, None, None] * delta[sl])
        gap = gm.cable_cable_gap(pul.geometry(Bt.reshape(-1, g.m, 3)).leave_points.reshape(Bt.shape), Bt)
        return gap if pairs is None else gap[..., pairs]

    gmin = gaps(slice(None), _T9).min(axis=1)                                       # (M, P)
    good = gmin.min(axis=1) >= need
    unsure = (gmin < need + L * (0.5 / (_T9.size - 1))) & good[:, None]
    for q in np.nonzero(unsure.any(axis=1))[0]:
        Lq = L[q]
        if float(Lq.max()) <= 0.0:
            continue
        nt = max(int(math.ceil(float(Lq.max()) / (2.0 * g.motion_tolerance))) + 1, 9)
        tt = np.arange(nt) / (nt - 1)
        pairs = np.nonzero(unsure[q])[0]
        gp = gaps(slice(q, q + 1), tt, pairs)[0]
        good[q] = not bool(np.any(gp.min(axis=0) < need + Lq[pairs] * (0.5 / (nt - 1))))
    result: NDArray[np.bool_] = good
    return result
