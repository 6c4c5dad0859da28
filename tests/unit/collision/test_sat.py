"""geometry.polygons_overlap_aabb against an independent oracle: linear-programming feasibility
of a point in the polygon (convex combination of its vertices) inside the box."""
from __future__ import annotations

import numpy as np
from scipy.optimize import linprog

from cdpr_model.geometry import polygons_overlap_aabb

DELTA = 1e-6     # cases within this of touching are not decided by the oracle [m]


def lp_meets(verts, half):
    """Whether some convex combination of ``verts`` lies in |x| <= half."""
    v = np.asarray(verts)
    n = len(v)
    res = linprog(np.zeros(n), A_ub=np.vstack([v.T, -v.T]), b_ub=np.concatenate([half, half]),
                  A_eq=np.ones((1, n)), b_eq=[1.0], bounds=[(0, None)] * n, method="highs")
    return res.status == 0


def cases(rng, n, nv):
    centre = rng.normal(0, 0.5 if nv == 3 else 0.25, (n, 1, 3))
    if nv == 3:
        v = centre + rng.normal(0, 0.3, (n, 3, 3))
    else:                                  # planar trapezoids like the swept truncated cables
        b = centre + rng.normal(0, 0.1, (n, 1, 3))
        a0 = b + rng.normal(0, 0.6, (n, 1, 3))
        a1 = a0 + rng.normal(0, 0.2, (n, 1, 3))
        lam = rng.uniform(0.05, 0.9, (n, 1, 1))
        v = np.concatenate([b + lam * (a0 - b), a0, a1, b + lam * (a1 - b)], axis=1)
    half = rng.uniform(0.05, 0.4, (n, 3))
    return v, half


def test_triangles_and_quads_against_lp():
    rng = np.random.default_rng(4)
    for nv in (3, 4):
        v, half = cases(rng, 400, nv)
        got = polygons_overlap_aabb(v, half)
        decided = 0
        for k in range(len(v)):
            inner = lp_meets(v[k], half[k] - DELTA)
            outer = lp_meets(v[k], half[k] + DELTA)
            if inner:
                assert got[k], k
            if not outer:
                assert not got[k], k
            decided += inner or not outer
        assert decided >= 395
        assert 0.1 < got.mean() < 0.9          # both outcomes well represented
        # batched shapes broadcast like single calls
        np.testing.assert_array_equal(polygons_overlap_aabb(v.reshape(20, 20, nv, 3), half.reshape(20, 20, 3)),
                                      got.reshape(20, 20))


def test_degenerate_polygons():
    half = np.array([0.1, 0.1, 0.1])
    seg = np.array([[[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 0.0, 0.0]]])        # a segment through the box
    assert polygons_overlap_aabb(seg, half)[0]
    miss = seg + [0.0, 0.2, 0.0]
    assert not polygons_overlap_aabb(miss, half)[0]
    point = np.zeros((1, 3, 3)) + [0.05, -0.05, 0.09]
    assert polygons_overlap_aabb(point, half)[0]
    assert not polygons_overlap_aabb(point + [0.0, 0.0, 0.02], half)[0]
