"""The one tension distribution (cdpr_model.dynamics.distribute_tensions, issue 22): the largest
minimum tension against scipy's LP, the exact closest point against a QP, the max-min raise."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import linprog, lsq_linear

from cdpr_model import pose_from_xyz_yaw
from cdpr_model.dynamics import MAX_MIN_SHARE, MAX_MIN_ZONE, cable_wrench_demand, distribute_tensions, max_min_tension


def _lp_max_min(w, wrench, hi):
    m = w.shape[1]
    res = linprog(np.r_[np.zeros(m), -1.0], A_ub=np.hstack([-np.eye(m), np.ones((m, 1))]), b_ub=np.zeros(m),
                  A_eq=np.hstack([w, np.zeros((6, 1))]), b_eq=wrench, bounds=[(None, hi)] * m + [(None, None)],
                  method="highs")
    return -res.fun if res.status == 0 else -np.inf


@pytest.fixture(scope="module")
def cases(robot):
    rng = np.random.default_rng(22)
    n = 120
    xyz = np.column_stack([rng.uniform(0.3, 3.3, n), rng.uniform(0.3, 3.8, n), rng.uniform(0.1, 2.5, n)])
    poses = pose_from_xyz_yaw(xyz, rng.uniform(-0.6, 0.6, n))
    w = robot.wrench_matrix(poses, homogenized=False)
    wrench = cable_wrench_demand(robot, poses)
    wrench[::2] += rng.normal(size=(n // 2, 6)) * 15.0            # dynamic demands, some infeasible
    return w, wrench


def test_max_min_tension_matches_the_lp(robot, cases):
    w, wrench = cases
    tau = max_min_tension(w, wrench, robot.t_max)
    lp = np.array([_lp_max_min(w[k], wrench[k], robot.t_max) for k in range(w.shape[0])])
    assert np.sum(np.isinf(lp)) > 3 and np.sum(np.isfinite(lp)) > 60        # both kinds are exercised
    np.testing.assert_array_equal(np.isinf(tau), np.isinf(lp))
    fin = np.isfinite(lp)
    np.testing.assert_allclose(tau[fin], lp[fin], atol=1e-6 * robot.t_max)


def test_closest_point_is_the_qp_optimum():
    """Where t_ref + W⁺(w − W t_ref) leaves the box, the 2-D null-space projection is the exact
    closest point to t_ref (its KKT conditions hold), not only a feasible one."""
    rng = np.random.default_rng(5)
    n = 200
    w = rng.normal(size=(n, 6, 8))
    lo, hi = 1.0, 20.0
    wrench = np.einsum("nij,nj->ni", w, rng.uniform(lo, hi, (n, 8)))     # feasible by construction
    dist = distribute_tensions(w, wrench, lo, hi)
    assert dist.feasible.all()
    ref = np.full(8, 0.5 * (lo + hi))
    checked = 0
    for k in np.flatnonzero(dist.feasible):
        plain = ref + np.linalg.pinv(w[k]) @ (wrench[k] - w[k] @ ref)
        if np.all((plain >= lo) & (plain <= hi)):
            continue
        # optimality of the convex QP min ‖t − t_ref‖² s.t. W t = w, lo ≤ t ≤ hi by its KKT
        # conditions: 2 (t − t_ref) = Wᵀ μ + Σ_lower ν_i e_i − Σ_upper ν_i e_i with ν ≥ 0
        t = dist.tensions[k]
        lower, upper = np.flatnonzero(t <= lo + 1e-7), np.flatnonzero(t >= hi - 1e-7)
        cols = [w[k].T] + [np.eye(8)[:, [i]] for i in lower] + [-np.eye(8)[:, [i]] for i in upper]
        g = np.hstack(cols)
        n_act = lower.size + upper.size
        assert n_act >= 1
        kkt = lsq_linear(g, 2.0 * (t - ref), bounds=(np.r_[np.full(6, -np.inf), np.zeros(n_act)], np.inf))
        assert np.linalg.norm(g @ kkt.x - 2.0 * (t - ref)) < 1e-6 * (1.0 + np.linalg.norm(t - ref))
        checked += 1
    assert checked > 25


def test_max_min_raises_the_lowest_tensions_where_the_lp_allows(robot, cases):
    w, wrench = cases
    lo, hi = robot.t_min + 0.5, robot.t_max - 0.5
    plain = distribute_tensions(w, wrench, lo, hi)
    raised = distribute_tensions(w, wrench, lo, hi, max_min=True)
    np.testing.assert_array_equal(raised.feasible, plain.feasible)
    ok = raised.feasible
    np.testing.assert_allclose(np.einsum("nij,nj->ni", w[ok], raised.tensions[ok]), wrench[ok], atol=1e-6 * hi)
    assert np.all((raised.tensions >= lo - 1e-9) & (raised.tensions <= hi + 1e-9))
    tau = max_min_tension(w[ok], wrench[ok], hi)
    floor = lo + np.minimum(MAX_MIN_SHARE * (tau - lo), MAX_MIN_ZONE * (hi - lo))
    low = raised.tensions[ok].min(axis=1)
    assert np.all(low >= np.minimum(floor, plain.tensions[ok].min(axis=1)) - 1e-6)
    assert np.sum(low > plain.tensions[ok].min(axis=1) + 0.1) > 5          # some were on the edge


def test_a_platform_on_the_floor_is_held_off_the_band_edge(robot):
    """Default start (on the floor): Pott's closed form (the distribution before issue 22) held
    cables 5-8 at the band's lower edge, 1.5 N, where the LP allows 2.07 N; the exact closest point
    to the middle gives 1.975 N, max-min ≥ 2.04 N."""
    start = pose_from_xyz_yaw(np.array([1.8, 0.4, 0.1]))[None]
    w, wrench = robot.wrench_matrix(start, homogenized=False), cable_wrench_demand(robot, start)
    lo = robot.t_min + 0.5
    assert distribute_tensions(w, wrench, lo, robot.t_max - 0.5).tensions.min() > lo + 0.4
    tau = float(max_min_tension(w, wrench, robot.t_max - 0.5)[0])
    assert tau == pytest.approx(_lp_max_min(w[0], wrench[0], robot.t_max - 0.5), abs=1e-6) and tau > 2.0
    raised = distribute_tensions(w, wrench, lo, robot.t_max - 0.5, max_min=True)
    assert raised.feasible[0] and raised.tensions.min() >= lo + MAX_MIN_SHARE * (tau - lo) - 1e-9
