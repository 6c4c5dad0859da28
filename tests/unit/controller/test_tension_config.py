"""Feasible tension distribution (oracle: scipy LP) and the controller configuration."""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from scipy.optimize import linprog

from cdpr_model import pose_from_xyz_yaw
from cdpr_model.errors import ConfigError
from cdpr_model.paths import config_path
from cdpr_controller_sim import ControllerConfig, InfeasibleTensionError, distribute, feasible_tensions


def _lp_feasible(w_mat, wrench, t_min, t_max) -> bool:
    m = w_mat.shape[1]
    res = linprog(np.zeros(m), A_eq=w_mat, b_eq=wrench, bounds=[(t_min, t_max)] * m, method="highs")
    return res.status == 0


def test_distribution_balances_weight_within_bounds(robot):
    rng = np.random.default_rng(3)
    xyz = np.column_stack([rng.uniform(0.6, 3.0, 40), rng.uniform(0.6, 3.6, 40), rng.uniform(0.2, 2.0, 40)])
    poses = pose_from_xyz_yaw(xyz, rng.uniform(-0.5, 0.5, 40))
    dist = feasible_tensions(robot, poses)
    w_raw = robot.wrench_matrix(poses, homogenized=False)
    weight = np.array([0, 0, -robot.mass * robot.gravity, 0, 0, 0])
    for k in range(len(poses)):
        lp = _lp_feasible(w_raw[k], weight, robot.t_min, robot.t_max)
        assert dist.feasible[k] == lp
        if lp:
            np.testing.assert_allclose(w_raw[k] @ dist.tensions[k], weight, atol=1e-6)
    assert np.all((dist.tensions >= robot.t_min) & (dist.tensions <= robot.t_max))


def test_distribution_clipping_path_against_lp():
    """A planar-ish toy where the minimum-norm solution violates a bound but a feasible one exists."""
    rng = np.random.default_rng(7)
    hits = 0
    for _ in range(60):
        w_mat = rng.normal(size=(6, 8))
        t_true = rng.uniform(1.0, 20.0, 8)
        wrench = w_mat @ t_true
        d = distribute(w_mat[None], wrench[None], 1.0, 20.0, t_ref=10.0)
        assert d.feasible[0]                                   # t_true proves feasibility
        np.testing.assert_allclose(w_mat @ d.tensions[0], wrench, atol=1e-5)
        plain = 10.0 + np.linalg.pinv(w_mat) @ (wrench - w_mat @ np.full(8, 10.0))
        hits += bool(np.any((plain < 1.0) | (plain > 20.0)))
    assert hits > 5                                            # the clipping/fallback path was exercised


def test_infeasible_pose_flagged_and_strict_raises(robot):
    heavy = replace(robot, mass=200.0)
    pose = pose_from_xyz_yaw(np.array([1.8, 2.1, 1.0]))
    dist = feasible_tensions(heavy, pose)
    assert not dist.feasible[0]
    assert not _lp_feasible(heavy.wrench_matrix(pose, homogenized=False)[0],
                            np.array([0, 0, -200.0 * heavy.gravity, 0, 0, 0]), heavy.t_min, heavy.t_max)
    with pytest.raises(InfeasibleTensionError) as info:
        feasible_tensions(heavy, pose, strict=True)
    assert info.value.code == "NOT_WRENCH_FEASIBLE"


def test_config_file_loads_and_matches_documented_values():
    cfg = ControllerConfig.from_yaml(config_path("controller.yaml"))
    assert cfg.control_rate == pytest.approx(1000.0)
    assert cfg.prototype.drum_radius > 0 and cfg.prototype.torque_limit > 0
    assert cfg.pid.gravity_feedforward is True
    assert cfg.faults.collision_check_rate == pytest.approx(50.0)


def test_config_rejects_bad_values():
    with pytest.raises(ConfigError):
        ControllerConfig.from_parameters({"control_rate": 500.0})          # below 1 kHz
    with pytest.raises(ConfigError):
        ControllerConfig.from_parameters({"kp": "fast"})
    with pytest.raises(ConfigError):
        ControllerConfig.from_parameters({"gravity_feedforward": 1})
    with pytest.raises(ConfigError):
        ControllerConfig.from_parameters({"drum_radius": -0.01})
    cfg = ControllerConfig.from_parameters({"robot_file": "", "control_rate": 2000, "kp": 10})
    assert cfg.prototype.dt == pytest.approx(5e-4) and cfg.pid.kp == 10.0
