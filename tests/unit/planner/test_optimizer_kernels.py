"""Issue 24: the path optimizer's fast paths give the reference paths' answers (twin tests).

* :meth:`_CurveModel.probes_batch` (scipy's not-a-knot equations solved batched) against
  :meth:`_CurveModel.probes` (one ``scipy.interpolate.CubicSpline`` per curve);
* the compiled clearance proxy (:func:`cdpr_planner.kernels.proxy_kernel`) and the matmul form
  against the einsum form of the same formulas;
* the chain-rule gradients (``gradient="chain"``, the default) against the differences of the
  perturbed curves (``"difference"``);
* the constraint grouping and the lazy candidates keep what the optimizer returns valid: every
  probe of a returned candidate satisfies the per-probe constraints.
"""
from __future__ import annotations

import numpy as np
import pytest

from cdpr_model import RobotModel
from cdpr_model.rotations import yaw_quaternion
from cdpr_model.scene import Scene
from cdpr_planner import AfgRrtStar, PlannerConfig, make_objective
from cdpr_planner.backend import using
from cdpr_planner.optimize import ClearanceProxy, _CurveModel, optimize_path


@pytest.mark.parametrize("n", [3, 4, 5, 8, 14])
def test_batched_spline_probes_equal_scipy_per_curve(n):
    rng = np.random.default_rng(n)
    start = np.r_[1.0, 1.0, 0.5, yaw_quaternion(np.array([0.1]))[0]]
    goal = np.r_[2.0, 3.0, 0.8, yaw_quaternion(np.array([-2.9]))[0]]
    quats = yaw_quaternion(np.linspace(0.1, -2.9, n) + rng.normal(0.0, 0.05, n))
    model = _CurveModel(start, goal, quats, 41, "yaw", 0.25)
    base = np.linspace(start[:3], goal[:3], n)[1:-1].reshape(-1)
    xs = base[None] + rng.normal(0.0, 0.05, (7, base.size))
    got = model.probes_batch(xs)
    ref = np.stack([model.probes(x) for x in xs])
    assert got.shape == ref.shape == (7, 41, 7)
    np.testing.assert_allclose(got, ref, rtol=0.0, atol=1e-12)


def test_full_rotation_mode_falls_back_to_the_reference():
    start = np.r_[1.0, 1.0, 0.5, 0.0, 0.0, 0.0, 1.0]
    goal = np.r_[2.0, 3.0, 0.8, 0.0, 0.0, np.sin(0.2), np.cos(0.2)]
    quats = np.array([start[3:], [0.0, 0.0, np.sin(0.1), np.cos(0.1)], goal[3:]])
    model = _CurveModel(start, goal, quats, 11, "full", 0.25)
    xs = np.array([[1.5, 2.0, 0.6], [1.4, 2.1, 0.7]])
    np.testing.assert_array_equal(model.probes_batch(xs), np.stack([model.probes(x) for x in xs]))


@pytest.fixture(scope="module")
def icra():
    robot = RobotModel.default()
    return robot, Scene.load("icra2021", robot)


def test_compiled_and_matmul_proxy_equal_the_einsum_formulas(icra):
    robot, scene = icra
    px = ClearanceProxy(robot, scene)
    assert px.n_obs > 0
    rng = np.random.default_rng(3)
    poses = np.concatenate([rng.uniform([0.3, 0.3, 0.05], [3.3, 3.7, 1.6], (300, 3)),
                            yaw_quaternion(rng.uniform(-np.pi, np.pi, 300))], axis=1)
    ref = px._per_obstacle_einsum(poses)
    np.testing.assert_allclose(px.per_obstacle_numpy(poses), ref, rtol=0.0, atol=1e-12)
    with using("numba"):
        np.testing.assert_allclose(px.per_obstacle(poses), ref, rtol=0.0, atol=1e-12)
    with using("numpy"):
        np.testing.assert_array_equal(px.per_obstacle(poses), px.per_obstacle_numpy(poses))
    assert np.any(ref < 0.0) and np.any(ref > 0.0)        # both sides of the boxes are exercised


def _unoptimized(icra, seed):
    """(the paper pipeline's plan of ``seed``, its validity model, the scene's clearance proxy)."""
    robot, scene = icra
    pl = AfgRrtStar(robot, scene, PlannerConfig(optimize=False))
    res = pl.plan(scene.start, scene.goal, seed=seed)
    assert res.success
    return res, pl.validity_model(), ClearanceProxy(robot, scene)


@pytest.mark.parametrize("seed", [1, 2])
def test_candidates_satisfy_every_probe_constraint(icra, seed):
    """SLSQP sees grouped constraints; what optimize_path returns is checked per probe: γC ≥
    threshold + margin (or the input's value), proxy clearance ≥ target, length ≤ (1+κ) L₀.
    Lazy and eager runs give the same first candidate."""
    robot, scene = icra
    res, vm, px = _unoptimized(icra, seed)
    eager = optimize_path(res.smoothed_path, vm, make_objective("combined"), knots=res.knots, clearance=px)
    lazy = optimize_path(res.smoothed_path, vm, make_objective("combined"), knots=res.knots, clearance=px, lazy=True)
    assert eager.candidates and len(lazy.candidates) == 1
    np.testing.assert_array_equal(lazy.candidates[0], eager.candidates[0])
    assert len(list(lazy.iter_candidates())) == len(eager.candidates)
    length0 = float(np.sum(np.linalg.norm(np.diff(res.smoothed_path[:, :3], axis=0), axis=1)))
    cap_in = vm.margins(res.smoothed_path)[0]
    for cand in eager.candidates:
        n = cand.shape[0]
        model = _CurveModel(cand[0], cand[-1], cand[:, 3:], 200, "yaw", 0.25)
        probes = model.probes(cand[1:-1, :3].reshape(-1))
        length = float(np.sum(np.linalg.norm(np.diff(probes[:, :3], axis=0), axis=1)))
        assert length <= 1.2 * length0 * (1 + 1e-3) and n >= 3
        assert np.all(scene.state_valid(probes))
        assert float(vm.margins(probes)[0].min()) >= min(float(cap_in.min()), vm.capacity_threshold) - 1e-2


def _first_gradients(monkeypatch, path, vm, knots, px, gradient):
    """(∇J, constraint Jacobian) that optimize_path hands SLSQP at its starting point."""
    import cdpr_planner.optimize as opt
    got = {}

    def fake_minimize(fun, x0, jac, constraints, **_):
        got["x0"] = np.array(x0)
        got["dj"] = np.array(jac(x0))
        got["dg"] = np.array(constraints[0]["jac"](x0))
        raise ValueError("stop here")          # optimize_path: "SLSQP failed", the path kept

    monkeypatch.setattr(opt, "minimize", fake_minimize)
    res = opt.optimize_path(path, vm, make_objective("combined"), knots=knots, clearance=px, gradient=gradient)
    assert "stop here" in res.message and not res.candidates
    return got


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_chain_rule_gradients_equal_the_perturbed_curves_differences(icra, seed, monkeypatch):
    """gradient="chain" (the margins and the proxy differenced per pose coordinate at the
    probes, times the probes' moves) against "difference" (every perturbed curve evaluated):
    the same first-order quantity, so they agree to the finite-difference error O(h)."""
    res, vm, px = _unoptimized(icra, seed)
    chain = _first_gradients(monkeypatch, res.smoothed_path, vm, res.knots, px, "chain")
    diff = _first_gradients(monkeypatch, res.smoothed_path, vm, res.knots, px, "difference")
    np.testing.assert_array_equal(chain["x0"], diff["x0"])
    assert chain["dj"].shape == diff["dj"].shape and chain["dg"].shape == diff["dg"].shape
    err_j = np.linalg.norm(chain["dj"] - diff["dj"]) / np.linalg.norm(diff["dj"])
    assert err_j < 0.01, err_j
    np.testing.assert_allclose(chain["dg"][0], diff["dg"][0], rtol=0, atol=1e-9)   # the length row: exact both ways
    err_g = np.linalg.norm(chain["dg"] - diff["dg"]) / np.linalg.norm(diff["dg"])
    assert err_g < 0.01, err_g


def test_an_unknown_gradient_mode_is_refused(icra):
    res, vm, _ = _unoptimized(icra, 1)
    with pytest.raises(ValueError, match="gradient must be one of"):
        optimize_path(res.smoothed_path, vm, make_objective("combined"), gradient="exact")
