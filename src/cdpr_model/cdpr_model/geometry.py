"""Vectorized geometric primitives for the collision checker (no ROS, numpy only).

Every function broadcasts over leading dimensions, so one call tests many segments,
triangles or poses at once. Lengths are in metres. Boxes are axis-aligned in their own
frame, centred at the origin and described by their half extents ``H``; callers move
the other geometry into that frame first.

The tests here are *exact* for the sets they describe (closed-form or separating-axis
tests); the collision module uses the overlap tests on boxes inflated by a distance as a
conservative broad phase: a set within distance ``d`` of a box always overlaps the box
inflated by ``d`` along each axis (the inflated box contains the rounded one).
"""
from __future__ import annotations

from typing import cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]

#: Squared length below which a segment is treated as a point [m^2].
_DEGENERATE = 1e-18


def _dot(a: Array, b: Array) -> Array:
    return cast(Array, np.einsum("...i,...i->...", a, b))


def point_segment_distance(points: ArrayLike, p0: ArrayLike, p1: ArrayLike) -> Array:
    """Distance [m] from points to segments ``p0 -> p1`` (all ``(..., 3)``, broadcast)."""
    pt, a, b = (np.asarray(x, dtype=np.float64) for x in (points, p0, p1))
    d = b - a
    dd = np.maximum(_dot(d, d), _DEGENERATE)
    t = np.clip(_dot(pt - a, d) / dd, 0.0, 1.0)
    return cast(Array, np.linalg.norm(a + t[..., None] * d - pt, axis=-1))


def segment_segment_distance(p1: ArrayLike, q1: ArrayLike, p2: ArrayLike, q2: ArrayLike) -> Array:
    """Closest distance [m] between segments ``p1 -> q1`` and ``p2 -> q2`` (``(..., 3)``).

    Closed form of Ericson, *Real-Time Collision Detection* §5.1.9, vectorized; degenerate
    (point) segments and parallel segments are handled without division by zero.
    """
    p1, q1, p2, q2 = (np.asarray(x, dtype=np.float64) for x in (p1, q1, p2, q2))
    d1 = q1 - p1
    d2 = q2 - p2
    r = p1 - p2
    a = _dot(d1, d1)
    e = _dot(d2, d2)
    f = _dot(d2, r)
    c = _dot(d1, r)
    b = _dot(d1, d2)
    a_safe = np.maximum(a, _DEGENERATE)
    e_safe = np.maximum(e, _DEGENERATE)
    denom = a * e - b * b
    # Non-parallel: closest point of the infinite lines, clamped; parallel: any s works, take 0.
    par = denom <= 1e-12 * np.maximum(a * e, _DEGENERATE)
    s = np.where(par, 0.0, np.clip((b * f - c * e) / np.where(par, 1.0, denom), 0.0, 1.0))
    t = (b * s + f) / e_safe
    lo = t < 0.0
    hi = t > 1.0
    t = np.clip(t, 0.0, 1.0)
    s = np.where(lo, np.clip(-c / a_safe, 0.0, 1.0), s)
    s = np.where(hi, np.clip((b - c) / a_safe, 0.0, 1.0), s)
    # Degenerate segments: a point against the other segment.
    s = np.where(a <= _DEGENERATE, 0.0, s)
    t = np.where(a <= _DEGENERATE, np.clip(f / e_safe, 0.0, 1.0), t)
    t = np.where(e <= _DEGENERATE, 0.0, t)
    s = np.where((e <= _DEGENERATE) & (a > _DEGENERATE), np.clip(-c / a_safe, 0.0, 1.0), s)
    c1 = p1 + s[..., None] * d1
    c2 = p2 + t[..., None] * d2
    return cast(Array, np.linalg.norm(c1 - c2, axis=-1))


def point_box_distance(points: ArrayLike, half: ArrayLike) -> Array:
    """Distance [m] from points (box frame) to a centred box of half extents ``half`` (0 inside)."""
    q = np.abs(np.asarray(points, dtype=np.float64)) - np.asarray(half, dtype=np.float64)
    return cast(Array, np.linalg.norm(np.maximum(q, 0.0), axis=-1))


def segments_overlap_aabb(p0: ArrayLike, p1: ArrayLike, half: ArrayLike) -> NDArray[np.bool_]:
    """Whether segments ``p0 -> p1`` (box frame) meet the closed box ``|x| <= half`` (slab test).

    Exact, including segments parallel to a face and segments lying in a face plane.
    """
    a = np.asarray(p0, dtype=np.float64)
    b = np.asarray(p1, dtype=np.float64)
    h = np.asarray(half, dtype=np.float64)
    d = b - a
    flat = np.abs(d) < 1e-15
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / np.where(flat, 1.0, d)
        t1 = (-h - a) * inv
        t2 = (h - a) * inv
    inside = np.abs(a) <= h
    tmin = np.where(flat, np.where(inside, -np.inf, np.inf), np.minimum(t1, t2))
    tmax = np.where(flat, np.where(inside, np.inf, -np.inf), np.maximum(t1, t2))
    enter = np.maximum(tmin.max(axis=-1), 0.0)
    leave = np.minimum(tmax.min(axis=-1), 1.0)
    return cast(NDArray[np.bool_], enter <= leave)


def _edge_axes_map() -> Array:
    """(3, 9) matrix M with ``f @ M`` = [e_x × f, e_y × f, e_z × f] (row-major) for edges f."""
    eye = np.eye(3)
    m = np.zeros((3, 9))
    for k in range(3):
        for j in range(3):
            m[j, 3 * k:3 * k + 3] = np.cross(eye[k], eye[j])
    return m


_EDGE_AXES = _edge_axes_map()
_EYE3 = np.eye(3)


def polygons_overlap_aabb(verts: ArrayLike, half: ArrayLike) -> NDArray[np.bool_]:
    """Separating-axis test: planar convex polygons ``(..., V, 3)`` (box frame) vs box ``|x| <= half``.

    Axes: the 3 box normals, the polygon normal and the 3·V cross products of the box axes
    with the polygon edges (complete for a convex polygon against a box). Triangles are
    ``V = 3`` (Akenine-Möller's test); degenerate (zero) axes never separate, so collinear
    or point-like polygons are handled conservatively. All axes are projected with one
    matrix product (small arrays: the cost is the number of numpy calls, not the flops).
    """
    v = np.asarray(verts, dtype=np.float64)
    h = np.asarray(half, dtype=np.float64)
    lead = v.shape[:-2]
    nv = v.shape[-2]
    e = np.concatenate([v[..., 1:, :], v[..., :1, :]], axis=-2) - v           # (..., V, 3) edges
    edge_axes = (e @ _EDGE_AXES).reshape(lead + (3 * nv, 3))                  # rows e_k × f_j
    # Polygon normal n = (v1 - v0) × (v_last - v0); n_k = (e_k × (v1 - v0)) · (v_last - v0).
    n = edge_axes[..., 0:3, :] @ (v[..., -1, :] - v[..., 0, :])[..., None]      # (..., 3, 1)
    axes = np.concatenate([np.broadcast_to(_EYE3, lead + (3, 3)), np.swapaxes(n, -1, -2), edge_axes], axis=-2)
    proj = axes @ np.swapaxes(v, -1, -2)                                       # (..., 4 + 3V, V)
    rad = (np.abs(axes) @ h[..., :, None])[..., 0]                             # (..., 4 + 3V)
    # (reductions over a short last axis are slow in numpy: unrolled over the V vertices)
    lo = proj[..., 0]
    hi = lo
    for w in range(1, nv):
        lo = np.minimum(lo, proj[..., w])
        hi = np.maximum(hi, proj[..., w])
    return cast(NDArray[np.bool_], ~((lo > rad) | (hi < -rad)).any(axis=-1))


def boxes_aabb_overlap(lo: ArrayLike, hi: ArrayLike, half: ArrayLike) -> NDArray[np.bool_]:
    """Whether axis-aligned boxes ``[lo, hi]`` meet the centred box ``|x| <= half``."""
    lo_ = np.asarray(lo, dtype=np.float64)
    hi_ = np.asarray(hi, dtype=np.float64)
    h = np.asarray(half, dtype=np.float64)
    return cast(NDArray[np.bool_], np.all((lo_ <= h) & (hi_ >= -h), axis=-1))


# Rotation and pose-motion helpers live in rotations.py; re-exported here for existing callers.
from .rotations import interpolate_poses as interpolate_poses  # noqa: E402
from .rotations import quaternion_multiply as quaternion_multiply  # noqa: E402
from .rotations import relative_rotation as relative_rotation  # noqa: E402
