"""Exact distances to a triangle mesh from point and segment tests on its triangles.

Independent of cdpr_model's collision code and of FCL (no convex parts, no GJK): the test oracle
for mesh obstacles. Every distance here is a closed form over the triangles themselves:

* point/triangle: the plane distance when the projection falls inside the triangle (barycentric
  coordinates), else the nearest edge (point/segment);
* segment/segment: the interior critical point of the two lines when it lies in both segments,
  else the best endpoint/segment distance (the minimum of a convex function on the unit square
  is at an interior critical point or on the boundary);
* segment/triangle: 0 when the segment pierces the triangle, else the minimum of its endpoints
  against the triangle and of the segment against the three edges (the closest pair of a
  segment and a triangle is endpoint/face or edge/edge);
* box/triangle (the platform): 0 when a triangle edge crosses the box or a box edge crosses the
  triangle or a triangle vertex is inside, else the minimum of box corners against the
  triangle, triangle corners against the box and box edges against triangle edges.

``tests/unit/collision/test_mesh.py::test_oracle_agrees_with_brute_force_sampling`` checks the
closed forms against dense sampling.
"""
from __future__ import annotations

import numpy as np

EPS = 1e-12


def point_segment(p, a, b):
    """|p - closest point of segment a-b|, broadcasting over leading axes (..., 3)."""
    d = b - a
    t = np.clip(np.sum((p - a) * d, -1) / np.maximum(np.sum(d * d, -1), EPS), 0.0, 1.0)
    return np.linalg.norm(a + t[..., None] * d - p, axis=-1)


def point_triangle(p, tri):
    """Distances (P, T) of points (P, 3) to triangles (T, 3, 3)."""
    p = np.asarray(p, dtype=float)[:, None, :]
    a, b, c = (tri[None, :, k, :] for k in range(3))
    n = np.cross(b - a, c - a)
    n2 = np.maximum(np.sum(n * n, -1), EPS)
    dist_plane = np.sum((p - a) * n, -1) / np.sqrt(n2)
    q = p - (np.sum((p - a) * n, -1) / n2)[..., None] * n                    # projection on the plane
    w0 = np.sum(np.cross(b - q, c - q) * n, -1)
    w1 = np.sum(np.cross(c - q, a - q) * n, -1)
    w2 = np.sum(np.cross(a - q, b - q) * n, -1)
    inside = (w0 >= 0) & (w1 >= 0) & (w2 >= 0)
    edge = np.minimum(np.minimum(point_segment(p, a, b), point_segment(p, b, c)), point_segment(p, c, a))
    return np.where(inside, np.abs(dist_plane), edge)


def segment_segment(p0, p1, q0, q1):
    """Distances between segments p0-p1 and q0-q1 (broadcasting, (..., 3))."""
    d1, d2, r = p1 - p0, q1 - q0, p0 - q0
    a = np.sum(d1 * d1, -1)
    e = np.sum(d2 * d2, -1)
    b = np.sum(d1 * d2, -1)
    c = np.sum(d1 * r, -1)
    f = np.sum(d2 * r, -1)
    den = a * e - b * b
    ok = den > 1e-14 * np.maximum(a * e, EPS)
    s = np.where(ok, (b * f - c * e) / np.where(ok, den, 1.0), -1.0)
    t = np.where(ok, (a * f - b * c) / np.where(ok, den, 1.0), -1.0)
    interior = ok & (s >= 0) & (s <= 1) & (t >= 0) & (t <= 1)
    di = np.linalg.norm(p0 + s[..., None] * d1 - (q0 + t[..., None] * d2), axis=-1)
    ends = np.minimum(np.minimum(point_segment(p0, q0, q1), point_segment(p1, q0, q1)),
                      np.minimum(point_segment(q0, p0, p1), point_segment(q1, p0, p1)))
    return np.where(interior, np.minimum(di, ends), ends)


def segment_pierces(p0, p1, tri):
    """Whether segments (S, 3) -> (S, 3) cross triangles (T, 3, 3): (S, T) bool."""
    p0 = p0[:, None, :]
    p1 = p1[:, None, :]
    a, b, c = (tri[None, :, k, :] for k in range(3))
    n = np.cross(b - a, c - a)
    s0 = np.sum((p0 - a) * n, -1)
    s1 = np.sum((p1 - a) * n, -1)
    cross = (s0 * s1 <= 0) & (np.abs(s0 - s1) > EPS)
    t = np.where(cross, s0 / np.where(cross, s0 - s1, 1.0), 0.0)
    x = p0 + t[..., None] * (p1 - p0)
    w0 = np.sum(np.cross(b - x, c - x) * n, -1)
    w1 = np.sum(np.cross(c - x, a - x) * n, -1)
    w2 = np.sum(np.cross(a - x, b - x) * n, -1)
    return cross & (w0 >= 0) & (w1 >= 0) & (w2 >= 0)


def segment_triangle(p0, p1, tri):
    """Distances (S, T) of segments p0 (S, 3) -> p1 (S, 3) to triangles (T, 3, 3)."""
    p0 = np.asarray(p0, dtype=float)
    p1 = np.asarray(p1, dtype=float)
    best = np.minimum(point_triangle(p0, tri), point_triangle(p1, tri))
    for k in range(3):
        a, b = tri[None, :, k, :], tri[None, :, (k + 1) % 3, :]
        best = np.minimum(best, segment_segment(p0[:, None, :], p1[:, None, :], a, b))
    return np.where(segment_pierces(p0, p1, tri), 0.0, best)


def point_box(p, half):
    """Distances of points (..., 3) in the box frame to the box |x| <= half (0 inside)."""
    return np.linalg.norm(np.maximum(np.abs(p) - half, 0.0), axis=-1)


def segment_crosses_box(p0, p1, half):
    """Slab test: does segment p0 -> p1 (..., 3) (box frame) meet the box |x| <= half?"""
    d = p1 - p0
    lo = np.zeros(p0.shape[:-1])
    hi = np.ones(p0.shape[:-1])
    for ax in range(3):
        da = d[..., ax]
        small = np.abs(da) < EPS
        inv = 1.0 / np.where(small, 1.0, da)
        t1 = (-half[ax] - p0[..., ax]) * inv
        t2 = (half[ax] - p0[..., ax]) * inv
        lo = np.where(small, np.where(np.abs(p0[..., ax]) > half[ax], 2.0, lo), np.maximum(lo, np.minimum(t1, t2)))
        hi = np.where(small, hi, np.minimum(hi, np.maximum(t1, t2)))
    return lo <= hi


BOX_EDGES = [(i, j) for i in range(8) for j in range(i + 1, 8) if bin(i ^ j).count("1") == 1]


def box_triangle(pos, rot, half, tri):
    """Distance of the box (centre ``pos``, rotation ``rot`` box -> world, half extents) to each
    triangle (T, 3, 3) in the world frame: (T,)."""
    signs = np.array([[(k >> 2) & 1, (k >> 1) & 1, k & 1] for k in range(8)], dtype=float) * 2 - 1
    corners = pos + (signs * half) @ rot.T                                   # (8, 3) world
    local = (tri - pos) @ rot                                                # triangles in the box frame
    best = point_triangle(corners, tri).min(axis=0)
    best = np.minimum(best, point_box(local, half).min(axis=1))
    e0 = np.array([corners[i] for i, _ in BOX_EDGES])
    e1 = np.array([corners[j] for _, j in BOX_EDGES])
    for k in range(3):
        a, b = tri[:, k], tri[:, (k + 1) % 3]
        best = np.minimum(best, segment_segment(e0[:, None], e1[:, None], a[None], b[None]).min(axis=0))
    hit = segment_pierces(e0, e1, tri).any(axis=0)
    for k in range(3):
        hit |= segment_crosses_box(local[:, k], local[:, (k + 1) % 3], half)
    return np.where(hit, 0.0, best)


def inside_solid(points, tri, direction=(0.5773, 0.5774, 0.5773503)):
    """Ray-parity point-in-solid test of points (P, 3) against a closed mesh (T, 3, 3)."""
    d = np.asarray(direction, dtype=float)
    d = d / np.linalg.norm(d)
    far = np.asarray(points, dtype=float) + 1e3 * d
    out = np.zeros(len(points), dtype=bool)
    for s in range(0, len(points), 256):
        out[s:s + 256] = segment_pierces(points[s:s + 256], far[s:s + 256], tri).sum(axis=1) % 2 == 1
    return out


def robot_mesh_clearance(scene, pose, tri, r, cutoff=np.inf):
    """(cable clearance, platform clearance) [m] of the robot at ``pose`` to triangles (T, 3, 3)
    in the world frame: surface distances (cables minus their radius ``r``). With a finite
    ``cutoff`` [m], triangles whose bounding sphere is farther than that from a body are skipped
    (a value above ``cutoff`` then only means "at least cutoff")."""
    from collision_oracle import quat_to_matrix

    robot = scene.robot
    rot = quat_to_matrix(pose[3:])
    exits = np.asarray(robot.exit_points, dtype=float)
    anchors = pose[:3] + robot.anchor_points @ rot.T
    half = 0.5 * np.asarray(robot.platform_size, dtype=float)
    centre = tri.mean(axis=1)
    rad = np.linalg.norm(tri - centre[:, None], axis=2).max(axis=1)
    cab = plat = np.inf
    near_c = (point_segment(centre[None], exits[:, None], anchors[:, None]) - rad - r < cutoff).any(axis=0)
    if near_c.any():
        cab = segment_triangle(exits, anchors, tri[near_c]).min() - r
    near_p = np.linalg.norm(centre - pose[:3], axis=1) - rad - np.linalg.norm(half) < cutoff
    if near_p.any():
        plat = box_triangle(pose[:3], rot, half, tri[near_p]).min()
    return float(cab), float(plat)
