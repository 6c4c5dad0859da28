"""Brute-force reference geometry for the collision tests (independent of cdpr_model.geometry and FCL).

Distances are evaluated on dense points; each helper states its resolution. Point-to-shape
distances are the textbook closed forms for a box, a sphere and a cylinder in their own frame.
"""
from __future__ import annotations

import numpy as np


def quat_to_matrix(q):
    x, y, z, w = np.moveaxis(np.asarray(q, dtype=float), -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def shape_distance(points, shape, dims, pose):
    """Distance from world points (..., 3) to a solid shape (0 inside)."""
    R = quat_to_matrix(pose[3:])
    q = (np.asarray(points) - pose[:3]) @ R          # world -> shape frame (R^T x)
    if shape == "box":
        return np.linalg.norm(np.maximum(np.abs(q) - 0.5 * np.asarray(dims), 0.0), axis=-1)
    if shape == "sphere":
        return np.maximum(np.linalg.norm(q, axis=-1) - dims[0], 0.0)
    height, radius = dims
    rad = np.maximum(np.hypot(q[..., 0], q[..., 1]) - radius, 0.0)
    ax = np.maximum(np.abs(q[..., 2]) - 0.5 * height, 0.0)
    return np.hypot(rad, ax)


def segment_min(fun, p0, p1, coarse=0.02, fine=0.0005):
    """min over the segment p0 -> p1 (..., 3) of a function convex along it (distance to a convex
    set). Coarse grid then a fine grid around the coarse minimum: exact to ``fine``·Lipschitz."""
    p0 = np.asarray(p0, dtype=float)
    p1 = np.asarray(p1, dtype=float)
    length = np.linalg.norm(p1 - p0, axis=-1).max()
    n = max(int(np.ceil(length / coarse)), 1) + 1
    t = np.linspace(0.0, 1.0, n)
    pts = p0[..., None, :] + t[:, None] * (p1 - p0)[..., None, :]
    vals = fun(pts)
    j = vals.argmin(axis=-1)
    lo = np.clip(j - 1, 0, n - 1) / (n - 1)
    hi = np.clip(j + 1, 0, n - 1) / (n - 1)
    m = max(int(np.ceil(2 * length / (n - 1) / fine)), 2) + 1
    s = np.linspace(0.0, 1.0, m)
    tt = lo[..., None] + s * (hi - lo)[..., None]
    pts = p0[..., None, :] + tt[..., None] * (p1 - p0)[..., None, :]
    return np.minimum(vals.min(axis=-1), fun(pts).min(axis=-1))


def point_segment(points, a, b):
    d = b - a
    t = np.clip(np.sum((points - a) * d, -1) / np.sum(d * d, -1), 0.0, 1.0)
    return np.linalg.norm(a + t[..., None] * d - points, axis=-1)


def box_surface_points(half, spacing):
    """Points on the surface of a centred box with half extents ``half`` at <= ``spacing``."""
    pts = []
    for ax in range(3):
        u, v = [k for k in range(3) if k != ax]
        nu = int(np.ceil(2 * half[u] / spacing)) + 1
        nv = int(np.ceil(2 * half[v] / spacing)) + 1
        gu, gv = np.meshgrid(np.linspace(-half[u], half[u], nu), np.linspace(-half[v], half[v], nv))
        for sgn in (-1, 1):
            p = np.zeros((gu.size, 3))
            p[:, u], p[:, v], p[:, ax] = gu.ravel(), gv.ravel(), sgn * half[ax]
            pts.append(p)
    return np.concatenate(pts)


def box_min(fun, half, coarse=0.01, fine=0.0005):
    """min over a box's surface (platform frame points -> values, convex on each face):
    coarse grid per face, then a fine grid around each face's coarse minimum."""
    best = None
    for ax in range(3):
        u, v = [k for k in range(3) if k != ax]
        for sgn in (-1, 1):
            nu = int(np.ceil(2 * half[u] / coarse)) + 1
            nv = int(np.ceil(2 * half[v] / coarse)) + 1
            su, sv = 2 * half[u] / (nu - 1), 2 * half[v] / (nv - 1)
            gu, gv = np.meshgrid(np.linspace(-half[u], half[u], nu), np.linspace(-half[v], half[v], nv), indexing="ij")
            p = np.zeros(gu.shape + (3,))
            p[..., u], p[..., v], p[..., ax] = gu, gv, sgn * half[ax]
            vals = fun(p.reshape(-1, 3))                       # (..., nu*nv)
            j = vals.argmin(axis=-1)
            ju, jv = np.unravel_index(j, (nu, nv))
            cu = -half[u] + ju * su
            cv = -half[v] + jv * sv
            f = np.linspace(-1.5, 1.5, int(np.ceil(3 * max(su, sv) / fine)) + 1)
            fu = np.clip(cu[..., None] + f * su, -half[u], half[u])
            fv = np.clip(cv[..., None] + f * sv, -half[v], half[v])
            FU = np.broadcast_to(fu[..., :, None], fu.shape + (f.size,))
            FV = np.broadcast_to(fv[..., None, :], fv.shape[:-1] + (f.size, f.size))
            q = np.zeros(FU.shape + (3,))
            q[..., u], q[..., v], q[..., ax] = FU, FV, sgn * half[ax]
            val = np.minimum(vals.min(axis=-1), fun_batched(fun, q).min(axis=(-2, -1)))
            best = val if best is None else np.minimum(best, val)
    return best


def fun_batched(fun, q):
    """Apply ``fun`` expecting (..., P, 3) to a (..., a, b, 3) grid."""
    sh = q.shape
    return fun(q.reshape(sh[:-3] + (sh[-3] * sh[-2], 3))).reshape(sh[:-1])
