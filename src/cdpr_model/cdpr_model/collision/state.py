"""State validity: is a platform pose free of every collision (all pairs, docs/collision.md)?

Two implementations of the same test, because a single query costs the number of numpy calls
and not the flops (a batch of one through :func:`states_valid` takes ~3x as long as
:func:`state_valid_one`, measured on the planner's one-pose-per-call pattern):

* :func:`states_valid` — ``(N, 7)`` poses, vectorized over poses and pairs, in chunks;
* :func:`state_valid_one` — one pose: the same sets and thresholds, cheapest and most often
  failing tests first, returning at the first collision.

``tests/unit/collision/test_twins.py`` pins the two together (same answers on random and
near-contact poses). Both end in :func:`narrow_states` (FCL/GJK on the broad-phase survivors).
"""
from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import geometry as geo
from ..poses import QUATERNION_TOLERANCE, as_pose_batch
from ..rotations import rotation_matrix
from . import jit
from .model import CollisionModel

Array = NDArray[np.float64]
#: a narrow-phase work item: ("cable", pose, cable, body), ("platform", pose, body) or ("cp", pose, cable)
WorkItem = tuple[Any, ...]

#: Number of poses processed per vectorized chunk (bounds temporary memory).
CHUNK = 1024


def single_pose(p: ArrayLike) -> Array | None:
    """A validated ``(7,)`` pose (unit quaternion), or None when ``p`` is not one pose.

    Same acceptance and normalisation as :func:`as_pose_batch`, without its array
    machinery; anything it would reject is handed to it for the error message.
    """
    arr: Array = np.asarray(p, dtype=np.float64)
    if arr.shape == (1, 7):
        arr = arr[0]
    elif arr.shape != (7,):
        return None
    x = arr.tolist()
    norm = math.sqrt(x[3] * x[3] + x[4] * x[4] + x[5] * x[5] + x[6] * x[6])
    if not (math.isfinite(sum(x)) and abs(norm - 1.0) <= QUATERNION_TOLERANCE):
        checked: Array = as_pose_batch(arr)[0]    # raises PoseError, or handles an overflowing sum
        return checked
    out: Array = arr.copy()
    out[3:] /= norm
    return out


def states_valid(g: CollisionModel, poses: Array) -> NDArray[np.bool_]:
    """Whether each validated pose ``(N, 7)`` is collision-free: ``(N,)`` bool."""
    out = np.empty(poses.shape[0], dtype=bool)
    for s in range(0, poses.shape[0], CHUNK):
        out[s:s + CHUNK] = _states_chunk(g, poses[s:s + CHUNK])
    return out


def _states_chunk(g: CollisionModel, poses: Array) -> NDArray[np.bool_]:
    n = poses.shape[0]
    c, r = g.safety_clearance, g.r
    rot, B = g.anchors(poses)
    corners = poses[:, None, :3] + np.einsum("nij,cj->nci", rot, g.corners)          # (N, 8, 3)
    valid = g.frame_gap(corners) >= -g.contact_tolerance
    # Cable/cable: exact closed form.
    valid &= np.all(g.cc_gaps(B - g.A, B=B) >= c, axis=1)
    # Cable/platform, platform frame: slab test on the box inflated by r + c, GJK on survivors.
    cp0, cp1, cvoid = g.platform_cables(poses, rot)
    cand_cp = geo.segments_overlap_aabb(cp0, cp1, g.cp_half) & ~cvoid & valid[:, None]
    work: list[WorkItem] = []
    if g.K:
        # Cable/obstacle. Bounding spheres first (rotation-free, all pairs), then, for the few
        # pairs left, slab tests in the obstacle's frame: inflated by r + c (candidates) and
        # bare (a box met by the segment itself collides).
        dc = geo.point_segment_distance(g.oc[None, None], g.A[None, :, None], B[:, :, None])
        if g.any_sphere:
            sph_hit = g.is_sphere & (dc - g.osph_r < r + c)
            valid &= ~np.any(sph_hit, axis=(1, 2))
        near = (dc <= g.orad + r + c) & ~g.is_sphere & valid[:, None, None]
        qn, qi, qk = np.nonzero(near)
        Bl = np.einsum("qc,qcd->qd", B[qn, qi] - g.oc[qk], g.oR[qk])
        Al = g.A_loc[qi, qk]
        keep = geo.segments_overlap_aabb(Al, Bl, g.oh[qk] + r + c)
        hit = keep & g.is_box[qk]
        hit[hit] = geo.segments_overlap_aabb(Al[hit], Bl[hit], g.oh[qk[hit]])
        valid[qn[hit]] = False
        keep &= ~hit
        cand = (qn[keep], qi[keep], qk[keep])
        # Platform/obstacle: AABB of the platform corners in the obstacle frame.
        pn, pk = np.nonzero(np.linalg.norm(poses[:, None, :3] - g.oc, axis=2) <= g.rho_p + g.orad + c)
        cl = np.einsum("nqc,ncd->nqd", corners[pn] - g.oc[pk][:, None], g.oR[pk])        # (q, 8, 3)
        pcand = np.zeros((n, g.K), dtype=bool)
        pcand[pn, pk] = geo.boxes_aabb_overlap(cl.min(axis=1), cl.max(axis=1), g.oh[pk] + c)
        if g.any_sphere:
            cs = np.einsum("nji,nkj->nki", rot, g.oc[None] - poses[:, None, :3])         # centres, F_p
            sd = geo.point_box_distance(cs, g.hp) - g.osph_r
            valid &= ~np.any(g.is_sphere & (sd < c), axis=1)
            pcand &= ~g.is_sphere
        pcand &= valid[:, None]
        work = [("cable", *ix) for ix in zip(*cand)]
        work += [("platform", *ix) for ix in zip(*np.nonzero(pcand))]
    work += [("cp", *ix) for ix in zip(*np.nonzero(cand_cp))]
    if work:
        narrow_states(g, poses, rot, B, cp0, cp1, work, valid)
    return valid


def state_valid_one(g: CollisionModel, pose: Array) -> bool:
    """Whether one validated pose ``(7,)`` is collision-free: the tests of :func:`states_valid`,
    cheapest and most often failing first, each a few calls on small fixed-size arrays."""
    c, r = g.safety_clearance, g.r
    pos = pose[:3]
    rot = rotation_matrix(pose[3:])
    # Frame and floor: the box's extreme corners are p -/+ |R| h.
    ext = np.abs(rot) @ g.hp
    if (pos - ext < g.lo_tol).any() or (pos + ext > g.hi_tol).any():
        return False
    B = g.b @ rot.T + pos                                                     # (m, 3)
    dB = B - g.A
    work: list[WorkItem] = []
    if g.K:
        # Cable/obstacle: distance from each obstacle centre to each cable.
        len2 = np.einsum("mc,mc->m", dB, dB)[:, None]
        proj = np.einsum("mkc,mc->mk", g.OA, dB)
        t = np.minimum(np.maximum(proj / len2, 0.0), 1.0)
        dist2 = g.OA2 - t * (2.0 * proj - t * len2)                           # (m, K)
        if (dist2 < g.sph_thr2).any():                                         # spheres: exact
            return False
        near = dist2 <= g.near_thr2
        if near.any():
            qi, qk = np.nonzero(near)
            Bl = np.einsum("qc,qcd->qd", B[qi] - g.oc[qk], g.oR[qk])
            Al = g.A_loc[qi, qk]
            keep = geo.segments_overlap_aabb(Al, Bl, g.oh[qk] + r + c)
            hit = keep & g.is_box[qk]
            if hit.any() and geo.segments_overlap_aabb(Al[hit], Bl[hit], g.oh[qk[hit]]).any():
                return False                  # the bare segment meets a box
            work += [("cable", 0, int(i), int(k)) for i, k in zip(qi[keep], qk[keep])]
        # Platform/obstacle: bounding spheres, then corners' AABB in the obstacle frame.
        dpo = pos - g.oc
        pk = np.nonzero(np.einsum("kc,kc->k", dpo, dpo) <= g.plat_thr2)[0]
        if pk.size:
            sph = g.is_sphere[pk]
            if sph.any():
                ks = pk[sph]
                cs = (g.oc[ks] - pos) @ rot                                     # centres in F_p
                if (geo.point_box_distance(cs, g.hp) - g.osph_r[ks] < c).any():
                    return False
                pk = pk[~sph]
            if pk.size:
                corners = g.corners @ rot.T + pos
                cl = np.einsum("qc,kcd->kqd", corners, g.oR[pk]) - np.einsum(
                    "kc,kcd->kd", g.oc[pk], g.oR[pk])[:, None]
                pc = geo.boxes_aabb_overlap(cl.min(axis=1), cl.max(axis=1), g.oh[pk] + c)
                work += [("platform", 0, int(k)) for k in pk[pc]]
    # Cable/platform (platform frame): face-separation first, slab test on the rest.
    Ap = (g.A - pos) @ rot                                                    # R^T (A - p)
    v = Ap - g.b
    length = np.sqrt(np.einsum("mc,mc->m", v, v))
    cp0 = g.b + (g.anchor_exclusion / np.maximum(length, 1e-12))[:, None] * v
    h = g.cp_half
    sep = ((np.minimum(cp0, Ap) > h) | (np.maximum(cp0, Ap) < -h)).any(axis=1) | (length <= g.anchor_exclusion)
    if not sep.all():
        ic = np.nonzero(~sep)[0]
        ic = ic[geo.segments_overlap_aabb(cp0[ic], Ap[ic], h)]
        work += [("cp", 0, int(i)) for i in ic]
    # Cable/cable: exact closed form.
    if g.cc_lean and float(np.einsum("mc,mc->m", dB, dB).min()) > 1e-12:
        if g.cc_sqdist(dB).min() < g.cc_need2:
            return False
    elif not np.all(g.cable_cable_gap(g.A, B) >= c):
        return False
    if work:
        valid = np.ones(1, dtype=bool)
        narrow_states(g, pose[None], rot[None], B[None], cp0[None], Ap[None], work, valid)
        return bool(valid[0])
    return True


def narrow_states(g: CollisionModel, poses: Array, rot: Array, B: Array, cp0: Array, cp1: Array,
                  work: Sequence[WorkItem], valid: NDArray[np.bool_]) -> None:
    """FCL/GJK on the broad-phase survivors ``work``; clears ``valid[n]`` at the first pair of
    pose n below its threshold (and skips the rest of that pose's pairs)."""
    c, r = g.safety_clearance, g.r
    for item in work:
        kind, nidx = item[0], item[1]
        if not valid[nidx]:
            continue
        if kind == "cable":
            _, _, i, k = item
            d = g.segment_distance(g.A[i], B[nidx, i], g.fcl_obs[k]) - r
        elif kind == "platform":
            _, _, k = item
            d = g.platform_distance(poses[nidx], rot[nidx], g.fcl_obs[k])
        else:
            _, _, i = item
            d = g.segment_distance(cp0[nidx, i], cp1[nidx, i], g.plat_local) - r + c - g.cable_platform_clearance
        if d < c:
            valid[nidx] = False


def states_valid_fast(g: CollisionModel, poses: Array) -> NDArray[np.bool_]:
    """:func:`states_valid` through the compiled broad phase (:mod:`.jit`) when numba is there:
    the same answers (``tests/unit/collision/test_twins.py``); FCL/GJK on the same survivors."""
    if not jit.enabled() or g.robot.pulleys is not None or poses.shape[0] == 0:
        return states_valid(g, poses)
    codes, work, nwork, rot, B, cp0, ap = jit.broad_phase(g, poses)
    valid: NDArray[np.bool_] = codes == jit.FREE
    if poses.shape[0] == 1 and codes[0] != jit.NARROW and codes[0] != jit.FALLBACK:
        return valid                              # the common single pose: decided by the broad phase
    narrow = np.flatnonzero(codes == jit.NARROW)
    if narrow.size:
        sub = np.ones(narrow.size, dtype=bool)
        narrow_states(g, poses[narrow], rot[narrow], B[narrow], cp0[narrow], ap[narrow],
                      jit.work_items(work, nwork, narrow), sub)
        valid[narrow] = sub
    rest = np.flatnonzero(codes == jit.FALLBACK)
    if rest.size:
        valid[rest] = states_valid(g, poses[rest])
    return valid


def state_valid_one_fast(g: CollisionModel, pose: Array) -> bool:
    """:func:`state_valid_one` through the compiled broad phase when numba is there."""
    if not jit.enabled() or g.robot.pulleys is not None:
        return state_valid_one(g, pose)
    return bool(states_valid_fast(g, pose[None])[0])
