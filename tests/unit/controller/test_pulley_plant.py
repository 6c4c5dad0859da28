"""Plan/control on the point-exit model, execute on a plant with exit pulleys (``plant=``):
homed encoders, where the platform ends up (against an independent static solution of the
pulley plant), and the default path untouched."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import least_squares

from cdpr_model import rotation_matrices
from cdpr_model.pulleys import Pulleys
from cdpr_controller_sim import ControllerConfig, ControllerSimulation, pose_trajectory, run_trajectory


@pytest.fixture(scope="module")
def plant(robot):
    return robot.with_pulleys(Pulleys.build(robot.exit_points, [0.0, 0.0, 1.0], 0.01))


@pytest.fixture(scope="module")
def trajectory(robot, free_waypoints):
    return pose_trajectory(robot, free_waypoints, [4.5, 4.5], rate=100.0)


def _rotvec_pose(base: np.ndarray, z: np.ndarray) -> np.ndarray:
    """``base`` moved by z = (dp, rotation vector) (world frame)."""
    ang = np.linalg.norm(z[3:])
    axis = z[3:] / ang if ang > 0 else np.array([0.0, 0.0, 1.0])
    dq = np.array([*(np.sin(ang / 2) * axis), np.cos(ang / 2)])
    x1, y1, z1, w1 = dq
    x2, y2, z2, w2 = base[3:]
    q = np.array([w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2, w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
                  w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2, w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2])
    return np.concatenate([base[:3] + z[:3], q / np.linalg.norm(q)])


def test_the_pulley_plant_settles_where_its_own_statics_put_it(robot, plant, trajectory):
    """After the trajectory and a long hold, the executed pose is the static equilibrium of the
    *pulley* model under the plant's final (true) free lengths — solved here independently,
    W_p(p) t(p) = −w_g with t_i = EA (l_p,i(p) − λ_i)/λ_i — and not the planned goal."""
    cfg = ControllerConfig.default()
    sim = ControllerSimulation(robot, None, cfg, plant=plant)
    sim.hold(trajectory.poses[0])
    np.testing.assert_allclose(sim.proto.measured_cable_lengths, robot.cable_lengths(trajectory.poses[0])[0],
                               atol=1e-12)
    sim.load(trajectory)
    sim.advance(trajectory.times[-1] + 3.0)
    assert sim.finished and not sim.faults
    ea = cfg.prototype.cable_ea
    lam = sim.proto.free_lengths + sim.proto.encoder_offsets
    settled = sim.proto.pose
    weight = np.array([0.0, 0.0, -plant.mass * plant.gravity])

    def residual(z):
        p = _rotvec_pose(settled, z)
        t = ea * (plant.cable_lengths(p)[0] - lam) / lam
        rc = rotation_matrices(p[None, 3:])[0] @ np.asarray(plant.center_of_mass)
        w = np.concatenate([weight, np.cross(rc, weight)])
        return plant.wrench_matrix(p, homogenized=False)[0] @ t - w          # −W t + w_e = 0 (eq. 2)

    sol = least_squares(residual, np.full(6, 1e-4), xtol=1e-15, ftol=1e-15, gtol=1e-15)
    assert np.max(np.abs(sol.fun)) < 1e-6
    np.testing.assert_allclose(sol.x, 0.0, atol=1e-6)           # settled = the plant's equilibrium (1 µm, 1 µrad)
    goal = trajectory.poses[-1]
    deviation = np.linalg.norm(settled[:3] - goal[:3])
    assert 2e-3 < deviation < 5e-2                              # the unmodelled wrap: millimetres to centimetres


def test_plant_equal_to_the_model_reproduces_the_default_run(robot, trajectory):
    """plant = the same robot runs the general stage with zero offsets: the same run as the
    default (optimized stage) to round-off; and without ``plant`` nothing changed."""
    ref = run_trajectory(robot, None, trajectory, compare=False)
    same = run_trajectory(robot, None, trajectory, compare=False, plant=robot)
    assert ref.state_name == same.state_name == "SUCCEEDED"
    np.testing.assert_allclose(same.log_poses, ref.log_poses, atol=1e-9)
    np.testing.assert_allclose(same.log_tensions, ref.log_tensions, atol=1e-6)
    again = run_trajectory(robot, None, trajectory, compare=False)
    np.testing.assert_array_equal(again.log_poses, ref.log_poses)


def test_executed_with_pulleys_deviates_and_the_comparison_shows_it(robot, plant, trajectory):
    res = run_trajectory(robot, None, trajectory, plant=plant)
    assert res.state_name == "SUCCEEDED"
    assert res.tracking_error_rms < 1e-4                       # the encoders follow the model's lengths...
    assert 1e-3 < res.length_error_max < 3e-2                  # ...but the pose is off by the wrap's change
    assert 1e-3 < res.comparison.max_position_deviation < 5e-2
