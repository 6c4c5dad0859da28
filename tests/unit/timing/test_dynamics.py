"""cdpr_model.dynamics against independent oracles: Newton–Euler by finite differences of a
rigid-body motion, and scipy's LP for the available wrench set and the tension distribution."""
from __future__ import annotations

import copy

import numpy as np
import pytest
import yaml
from scipy.optimize import linprog
from scipy.spatial.transform import Rotation

from cdpr_model import RobotModel
from cdpr_model.dynamics import (available_wrench_facets, bias_wrench, cable_wrench_demand, distribute_tensions,
                                 gravity_wrench, path_wrench_coefficients, spatial_inertia, wrench_feasibility)
from cdpr_model.paths import config_path


def _doc() -> dict:
    return yaml.safe_load(config_path("robot", "icra2021_8cable.yaml").read_text())


@pytest.fixture(scope="module")
def offset_robot() -> RobotModel:
    """The default robot with the centre of mass off P and a full (non-diagonal) inertia."""
    doc = _doc()
    doc["platform"]["center_of_mass"] = [0.03, -0.02, 0.05]
    doc["platform"]["inertia"] = [[0.08, 0.01, -0.004], [0.01, 0.06, 0.003], [-0.004, 0.003, 0.07]]
    return RobotModel.from_dict(doc, source="offset")


def _motion(t: np.ndarray) -> np.ndarray:
    """A smooth 6-DoF pose trajectory (N, 7)."""
    p = np.column_stack([1.8 + 0.3 * np.sin(1.3 * t), 2.0 + 0.4 * np.cos(0.7 * t), 1.0 + 0.2 * np.sin(2.1 * t)])
    rv = np.column_stack([0.2 * np.sin(1.1 * t), 0.15 * np.cos(0.9 * t), 0.8 * np.sin(0.6 * t)])
    return np.hstack([p, Rotation.from_rotvec(rv).as_quat()])


def test_newton_euler_matches_finite_differences_of_a_rigid_motion(offset_robot):
    r = offset_robot
    h = 1e-4
    t = np.linspace(0.0, 3.0, 7)
    # pose, twist, twist rate by central differences (angular velocity from R(t+h) R(t-h)ᵀ)
    x = _motion(t)
    ts = np.concatenate([t - 2 * h, t - h, t, t + h, t + 2 * h])
    xs = _motion(ts).reshape(5, t.size, 7)
    rot = Rotation.from_quat(xs.reshape(-1, 4 + 3)[:, 3:]).as_matrix().reshape(5, t.size, 3, 3)

    def omega(k0, k1, dt):
        return Rotation.from_matrix(rot[k1] @ rot[k0].transpose(0, 2, 1)).as_rotvec() / dt

    w = omega(1, 3, 2 * h)
    wdot = (omega(2, 4, 2 * h) - omega(0, 2, 2 * h)) / (2 * h)
    v = (xs[3, :, :3] - xs[1, :, :3]) / (2 * h)
    vdot = (xs[3, :, :3] - 2 * xs[2, :, :3] + xs[1, :, :3]) / h ** 2
    # independent Newton–Euler: CoM acceleration, angular momentum about the CoM in F_b
    com = xs[..., :3] + np.einsum("knij,j->kni", rot, r.center_of_mass)
    cdd = (com[3] - 2 * com[2] + com[1]) / h ** 2
    inertia = rot @ r.inertia @ rot.transpose(0, 1, 3, 2)
    ang = [np.einsum("nij,nj->ni", inertia[k], omega(k - 1, k + 1, 2 * h)) for k in (1, 3)]
    hdot = (ang[1] - ang[0]) / (2 * h)
    arm = com[2] - xs[2, :, :3]
    g = np.array([0.0, 0.0, -r.mass * r.gravity])
    force = r.mass * cdd - g                                   # what the cables must add to gravity
    moment = hdot + np.cross(arm, r.mass * cdd) - np.cross(arm, g)
    expected = -np.hstack([force, moment])                      # = W t (cables pull with −W t)
    nu = np.hstack([v, w])
    nudot = np.hstack([vdot, wdot])
    got = cable_wrench_demand(r, x, nu, nudot)
    np.testing.assert_allclose(got, expected, atol=2e-4 * r.mass * r.gravity)
    # the pieces: M symmetric positive definite, gravity wrench, C(ν)ν quadratic in ν
    m = spatial_inertia(r, x)
    np.testing.assert_allclose(m, m.transpose(0, 2, 1), atol=1e-12)
    assert np.all(np.linalg.eigvalsh(m) > 0)
    np.testing.assert_allclose(gravity_wrench(r, x)[:, 3:], np.cross(arm, g), atol=1e-12)
    np.testing.assert_allclose(bias_wrench(r, x, 2 * nu), 4 * bias_wrench(r, x, nu), rtol=1e-12)


def test_path_coefficients_are_the_demand_along_a_path(offset_robot):
    r = offset_robot
    rng = np.random.default_rng(3)
    x = _motion(np.linspace(0, 2, 5))
    d1, d2 = rng.normal(size=(5, 6)), rng.normal(size=(5, 6))
    a, b, c = path_wrench_coefficients(r, x, d1, d2)
    for sd, sdd in ((0.7, -1.3), (1.9, 0.4)):
        demand = cable_wrench_demand(r, x, d1 * sd, d1 * sdd + d2 * sd ** 2)
        np.testing.assert_allclose(a * sdd + b * sd ** 2 + c, demand, atol=1e-10)


def _random_poses(rng, n):
    yaw = rng.uniform(-0.6, 0.6, n)
    return np.column_stack([rng.uniform(0.6, 3.1, n), rng.uniform(0.6, 3.6, n), rng.uniform(0.1, 2.0, n),
                            np.zeros(n), np.zeros(n), np.sin(yaw / 2), np.cos(yaw / 2)])


@pytest.mark.parametrize("cables", [8, 7])
def test_available_wrench_facets_agree_with_the_lp(robot, cables):
    if cables == 7:
        doc = _doc()
        doc["exit_points"], doc["anchor_points"] = doc["exit_points"][:7], doc["anchor_points"][:7]
        robot = RobotModel.from_dict(doc, source="seven")
    rng = np.random.default_rng(cables)
    poses = _random_poses(rng, 150)
    w_mats = robot.wrench_matrix(poses, homogenized=False)
    wrenches = np.column_stack([rng.normal(0, 15, (150, 3)), rng.normal(0, 2.5, (150, 3))])
    wrenches[:, 2] -= robot.mass * robot.gravity
    lo, hi = 2.0, 70.0
    viol = wrench_feasibility(w_mats, wrenches, lo, hi)
    f, g = available_wrench_facets(w_mats, lo, hi)
    assert f.shape == (150, 2 * (56 if cables == 8 else 21), 6)
    n_feasible = 0
    for k in range(150):
        res = linprog(np.zeros(cables), A_eq=w_mats[k], b_eq=wrenches[k], bounds=[(lo, hi)] * cables, method="highs")
        lp_ok = res.status == 0
        n_feasible += lp_ok
        # the facet test says feasible exactly when the LP does (away from the boundary)
        if abs(viol[k]) > 1e-6:
            assert lp_ok == (viol[k] < 0), (k, viol[k], res.status)
    assert 20 < n_feasible < 130          # the sample has both kinds


def test_distribution_balances_the_wrench_inside_per_point_bounds(robot):
    rng = np.random.default_rng(5)
    poses = _random_poses(rng, 60)
    w_mats = robot.wrench_matrix(poses, homogenized=False)
    demand = cable_wrench_demand(robot, poses)
    lo = rng.uniform(1.0, 2.0, 60)
    hi = rng.uniform(60.0, 86.0, 60)
    dist = distribute_tensions(w_mats, demand, lo, hi)
    for k in range(60):
        res = linprog(np.zeros(8), A_eq=w_mats[k], b_eq=demand[k], bounds=[(lo[k], hi[k])] * 8, method="highs")
        assert bool(dist.feasible[k]) == (res.status == 0)
        if dist.feasible[k]:
            np.testing.assert_allclose(w_mats[k] @ dist.tensions[k], demand[k], atol=1e-6)
    assert np.all(dist.tensions >= lo[:, None] - 1e-12) and np.all(dist.tensions <= hi[:, None] + 1e-12)


def test_zero_gravity_rest_needs_only_internal_tension():
    doc = copy.deepcopy(_doc())
    doc["gravity"] = 0.0
    r = RobotModel.from_dict(doc, source="no-gravity")
    x = _random_poses(np.random.default_rng(1), 4)
    np.testing.assert_array_equal(cable_wrench_demand(r, x), 0.0)
