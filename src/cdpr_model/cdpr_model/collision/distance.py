"""Which pairs collide at a pose, and the exact minimum distances per pair class.

:func:`collisions` lists the colliding pairs (labels like ``cable_3/box_07``) with their
distances; :func:`clearance` gives the :class:`Clearance` of one pose (exact per-class minima
by GJK, with bounding-sphere lower bounds to skip pairs that cannot be the minimum).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np
from numpy.typing import NDArray

from .. import geometry as geo
from .model import CollisionModel

Array = NDArray[np.float64]

#: Value reported by clearance functions when two bodies overlap (interpenetrate) [m].
OVERLAP = -1.0
CLASSES = ("cable_obstacle", "platform_obstacle", "cable_cable", "cable_platform")


@dataclass(frozen=True)
class Collision:
    """A colliding pair: body names (``cable_3``, ``platform``, an obstacle id, ``floor``,
    ``frame``) and the distance between their surfaces [m] (``-1`` = the bodies overlap;
    for ``floor``/``frame`` the signed distance, negative = outside)."""

    first: str
    second: str
    distance: float

    @property
    def label(self) -> str:
        return f"{self.first}/{self.second}"


@dataclass(frozen=True)
class Clearance:
    """Minimum surface distances [m] per pair class (floats, or ``(N,)`` arrays for batches).

    A value ``>= 0`` is the exact distance between surfaces; ``-1`` means two bodies of the
    class overlap; ``inf`` means the class is empty (e.g. no obstacles). ``platform_frame``
    is the signed distance of the platform to the floor and frame walls (0 = resting contact,
    negative = penetration by that much).
    """

    cable_obstacle: Any
    platform_obstacle: Any
    cable_cable: Any
    cable_platform: Any
    platform_frame: Any

    @property
    def minimum(self) -> Any:
        """Smallest of the body-pair clearances (excluding ``platform_frame``)."""
        return np.minimum.reduce([np.asarray(self.cable_obstacle), np.asarray(self.platform_obstacle),
                                  np.asarray(self.cable_cable), np.asarray(self.cable_platform)])


def collisions(g: CollisionModel, pose: Array) -> list[Collision]:
    """All colliding pairs at one validated pose ``(7,)``, with distances."""
    threshold = g.safety_clearance
    pairs, rot = _pair_distances(g, pose, prune=max(threshold, g.cable_platform_clearance) + 1e-9)
    limit = {"cable_platform": g.cable_platform_clearance}
    nearest: dict[tuple[str, str], float] = {}              # a mesh's parts: one entry per obstacle
    for a, b, d, cls in pairs:
        if d < limit.get(cls, threshold):
            nearest[(a, b)] = min(d, nearest.get((a, b), math.inf))
    hits = [Collision(a, b, (OVERLAP if d <= 0 else d)) for (a, b), d in nearest.items()]
    corners = pose[:3] + g.corners @ rot.T
    floor_gap = float(corners[:, 2].min() - g.floor_z)
    if floor_gap < -g.contact_tolerance:
        hits.append(Collision("platform", "floor", floor_gap))
    lo = g.robot.frame_min
    wall = float(min((corners[:, :2] - lo[:2]).min(), (g.robot.frame_max - corners).min()))
    if wall < -g.contact_tolerance:
        hits.append(Collision("platform", "frame", wall))
    return hits


def clearance(g: CollisionModel, pose: Array) -> Clearance:
    """Exact minimum surface distances [m] per pair class at one validated pose ``(7,)``."""
    best = dict.fromkeys(CLASSES, math.inf)
    # A two-pass branch and bound: exact distances only where the lower bound can beat the best.
    pairs, rot = _pair_distances(g, pose, prune=math.inf) if g.K <= 4 else _pruned_pairs(g, pose)
    for _, _, d, cls in pairs:
        if d < best[cls]:
            best[cls] = d
    vals = {k: (OVERLAP if v <= 0 else float(v)) for k, v in best.items()}
    corners = pose[:3] + g.corners @ rot.T
    vals["platform_frame"] = float(g.frame_gap(corners[None])[0])
    return Clearance(**vals)


Pair = tuple[str, str, float, str]


def _pair_distances(g: CollisionModel, pose: Array, *, prune: float) -> tuple[list[Pair], Array]:
    """Surface distances of every pair whose distance may be below ``prune`` [m].

    Returns [(first, second, distance, class)] and the rotation. Pairs certainly farther than
    ``prune`` are skipped using bounding-sphere lower bounds; ``prune = inf`` computes every pair.
    """
    r = g.r
    poses = pose[None]
    rot, B = g.anchors(poses)
    rot0, B0 = rot[0], B[0]
    names = g.robot.cable_names
    out = []
    gaps = g.cable_cable_gap(g.A, B0)
    for q, gap in enumerate(gaps):
        out.append((names[g.pi[q]], names[g.pk[q]], float(gap), "cable_cable"))
    cp0, cp1, cvoid = g.platform_cables(poses, rot)
    for i in range(g.m):
        if cvoid[0, i]:
            continue
        lb = geo.point_segment_distance(np.zeros(3), cp0[0, i], cp1[0, i]) - g.rho_p - r
        if lb < prune:
            d = g.segment_distance(cp0[0, i], cp1[0, i], g.plat_local) - r
            out.append((names[i], "platform", d, "cable_platform"))
    if g.K:
        lbc = geo.point_segment_distance(g.oc[None], g.A[:, None], B0[:, None]) - g.orad - r
        for i, k in zip(*np.nonzero(lbc < prune)):
            d = g.segment_distance(g.A[i], B0[i], g.fcl_obs[k]) - r
            out.append((names[i], g.body_ids[k], d, "cable_obstacle"))
        lbp = np.linalg.norm(g.oc - pose[:3], axis=1) - g.orad - g.rho_p
        for k in np.nonzero(lbp < prune)[0]:
            d = g.platform_distance(pose, rot0, g.fcl_obs[k])
            out.append(("platform", g.body_ids[k], d, "platform_obstacle"))
    return out, rot0


def _pruned_pairs(g: CollisionModel, pose: Array) -> tuple[list[Pair], Array]:
    """Exact per-class minima with bounding-sphere pruning (few GJK calls per pose)."""
    r = g.r
    poses = pose[None]
    rot, B = g.anchors(poses)
    rot0, B0 = rot[0], B[0]
    out = []
    gaps = g.cable_cable_gap(g.A, B0)
    out.append(("", "", float(gaps.min()) if gaps.size else math.inf, "cable_cable"))
    cp0, cp1, cvoid = g.platform_cables(poses, rot)
    lb = geo.point_segment_distance(np.zeros(3), cp0[0], cp1[0]) - g.rho_p - r
    lb = np.where(cvoid[0], np.inf, lb)
    out += _branch_bound(lb, lambda i: g.segment_distance(cp0[0, i], cp1[0, i], g.plat_local) - r,
                         "cable_platform")
    lbc = (geo.point_segment_distance(g.oc[None], g.A[:, None], B0[:, None]) - g.orad - r).ravel()
    K = g.K
    out += _branch_bound(lbc, lambda q: g.segment_distance(g.A[q // K], B0[q // K], g.fcl_obs[q % K]) - r,
                         "cable_obstacle")
    lbp = np.linalg.norm(g.oc - pose[:3], axis=1) - g.orad - g.rho_p
    out += _branch_bound(lbp, lambda k: g.platform_distance(pose, rot0, g.fcl_obs[k]), "platform_obstacle")
    return out, rot0


#: :func:`_branch_bound` pre-selects the pairs under the first exact distance above this many bounds
_SELECT_ABOVE = 512


def _branch_bound(lower: Array, exact: Callable[[int], float], cls: str) -> list[Pair]:
    """min over q of ``exact(q)``, given ``lower[q] <= exact(q)``: exact distances in increasing
    order of their bound until the bound reaches the best found. For a path's N·m·K bounds the
    pair of the smallest bound goes first and only the pairs whose bound is below its distance
    are sorted (a few percent of them); one pose's ~m·K bounds are simply all sorted."""
    best = math.inf
    if lower.size > _SELECT_ABOVE:
        q0 = int(np.argmin(lower))
        if not lower[q0] < math.inf:             # no pair to measure (e.g. every one void)
            return [("", "", best, cls)]
        best = exact(q0)
        order = np.flatnonzero(lower < best) if best > 0 else np.empty(0, dtype=np.intp)
        order = order[order != q0]
        order = order[np.argsort(lower[order], kind="stable")]
    else:
        order = np.argsort(lower, kind="stable")
    for q in order:
        if lower[q] >= best:
            break
        best = min(best, exact(int(q)))
        if best <= 0:
            break
    return [("", "", best, cls)]


def min_clearances(g: CollisionModel, poses: Array) -> dict[str, float]:
    """Exact minima over validated ``poses (N, 7)`` of the cable–obstacle, platform–obstacle and
    cable–cable clearances [m] (``OVERLAP`` when bodies overlap, inf for an empty class).

    The same values as the minima of :func:`clearance` over the poses, at a fraction of the GJK
    calls: bounding-sphere lower bounds of every (pose, pair) at once, then exact distances in
    increasing order of their bound until the bound reaches the best distance found.
    """
    n = poses.shape[0]
    out = dict.fromkeys(("cable_obstacle", "platform_obstacle", "cable_cable"), math.inf)
    if n == 0:
        return out
    rot, B = g.anchors(poses)
    gaps = g.cable_cable_gap(g.A[None], B)
    if gaps.size:
        out["cable_cable"] = float(gaps.min())
    if g.K:
        r = g.r
        # (N, m, K) lower bounds: obstacle bounding sphere to the cable segment
        lbc = (geo.point_segment_distance(g.oc[None, None], g.A[None, :, None], B[:, :, None]) - g.orad - r).ravel()
        m, K = g.m, g.K
        out["cable_obstacle"] = _branch_bound(
            lbc, lambda q: g.segment_distance(g.A[(q // K) % m], B[q // (m * K), (q // K) % m], g.fcl_obs[q % K]) - r,
            "cable_obstacle")[0][2]
        lbp = (np.linalg.norm(g.oc[None] - poses[:, None, :3], axis=2) - g.orad - g.rho_p).ravel()
        out["platform_obstacle"] = _branch_bound(
            lbp, lambda q: g.platform_distance(poses[q // K], rot[q // K], g.fcl_obs[q % K]), "platform_obstacle")[0][2]
    return {k: (OVERLAP if v <= 0 else float(v)) for k, v in out.items()}
