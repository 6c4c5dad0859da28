"""Scaling the controller to the robot (ControllerConfig.for_robot, docs/controller.md).

The law multiplies every force-like constant of winch, cable and PID by s = t_max / t_max,ref.
Oracle of the law itself: a *force-scaled twin* of the default robot (t_min, t_max, mass and
inertia all times s, same geometry) is, under the scaled constants, the same dynamical system
with every force times s; so the simulated run must reproduce the default robot's run exactly:
the same cable lengths, tracking errors and poses, and the tensions times s.
"""
from __future__ import annotations

from dataclasses import fields, replace

import numpy as np
import pytest

from cdpr_model.errors import ConfigError
from cdpr_model.robot_files import load_robot
from cdpr_controller_sim import ControllerConfig, ControllerSimulation, pose_trajectory, run_trajectory

SCALED = {"prototype": ("torque_limit", "rotor_inertia", "viscous_friction", "cable_ea", "cable_specific_damping"),
          "pid": ("kp", "ki", "kd", "feedforward_reference_tension", "feedforward_tension_margin")}


@pytest.fixture(scope="module")
def config() -> ControllerConfig:
    return ControllerConfig.default()


def test_the_default_robots_keep_the_tuned_constants(config):
    for name in ("icra2021_8cable", "icra2021_8cable_fast"):
        robot = load_robot(name)
        assert config.scale_factor(robot) == 1.0
        assert config.for_robot(robot) == config
        assert ControllerSimulation(robot, None, config).config == config


def test_for_robot_scales_the_force_like_constants_only(config):
    cfg = replace(config, pid=replace(config.pid, feedforward_reference_tension=40.0))
    robot = load_robot("cogiro")
    s = 5000.0 / 86.0
    assert cfg.scale_factor(robot) == pytest.approx(s, rel=1e-15)
    out = cfg.for_robot(robot)
    for group in ("prototype", "pid", "faults"):
        before, after = getattr(cfg, group), getattr(out, group)
        for f in fields(before):
            want = getattr(before, f.name)
            if f.name in SCALED.get(group, ()):
                want = s * want
            assert getattr(after, f.name) == pytest.approx(want, rel=1e-14), (group, f.name)
    assert out.prototype.drum_radius == cfg.prototype.drum_radius and out.control_rate == cfg.control_rate
    # cable-side torque headroom and winch mass per unit of t_max: those of the tuned robot
    p, q = cfg.prototype, out.prototype
    assert q.torque_limit / (q.drum_radius * robot.t_max) == pytest.approx(p.torque_limit / (p.drum_radius * 86.0))
    assert q.rotor_inertia / q.drum_radius ** 2 / robot.t_max == pytest.approx(p.rotor_inertia / p.drum_radius ** 2 / 86.0)
    # idempotent (the result is tuned for t_max), and off means off
    assert out.reference_max_tension == robot.t_max and out.for_robot(robot) == out
    off = replace(cfg, scale_to_robot=False)
    assert off.for_robot(robot) is off
    assert ControllerSimulation(robot, None, cfg).config == out


def test_scaling_parameters_are_validated():
    with pytest.raises(ConfigError):
        ControllerConfig.from_parameters({"reference_max_tension": 0.0})
    with pytest.raises(ConfigError):
        ControllerConfig.from_parameters({"scale_to_robot": 1})
    cfg = ControllerConfig.from_parameters({"scale_to_robot": False, "reference_max_tension": 500.0})
    assert cfg.scale_to_robot is False and cfg.reference_max_tension == 500.0


def test_a_force_scaled_twin_runs_the_same_motion_with_scaled_tensions(config):
    base = load_robot("")
    s = 37.0
    twin = replace(base, t_min=s * base.t_min, t_max=s * base.t_max, mass=s * base.mass,
                   inertia=s * np.asarray(base.inertia))
    xyz = np.array([[1.8, 0.4, 0.1], [1.8, 0.8, 0.7], [1.4, 1.6, 1.1]])
    yaw = np.array([0.0, 0.05, 0.2])
    from cdpr_model import pose_from_xyz_yaw
    tr = pose_trajectory(base, pose_from_xyz_yaw(xyz, yaw), [3.5, 4.5], rate=100.0)
    a = run_trajectory(base, None, tr, config, compare=False)
    b = run_trajectory(twin, None, tr, config, compare=False)
    assert a.success and b.success
    assert a.tracking_error_max > 1e-6                     # a real motion with a real error to compare
    np.testing.assert_allclose(b.log_lengths, a.log_lengths, rtol=0, atol=1e-10)
    np.testing.assert_allclose(b.log_poses, a.log_poses, rtol=0, atol=1e-10)
    assert b.tracking_error_max == pytest.approx(a.tracking_error_max, rel=1e-6)
    np.testing.assert_allclose(b.log_tensions, s * a.log_tensions, rtol=1e-8, atol=1e-8 * s)
    np.testing.assert_allclose(b.log_torques, s * a.log_torques, rtol=1e-8, atol=1e-8 * s)
    # without the scaling the twin is a different (stiffness-starved) system
    c = run_trajectory(twin, None, tr, replace(config, scale_to_robot=False), compare=False)
    assert not c.success or c.tracking_error_max > 10 * a.tracking_error_max


def test_the_hold_keeps_the_scaled_margin_off_the_tension_bounds(config):
    """Held without planned tensions, CoGiRo's distribution closest to the middle of [100, 5000] N
    puts cables on t_min; the controller's distribution (max-min first, issue 22) raises them as
    far as the equilibrium allows (the LP's τ* ≈ 215 N), and with the margin (0.5 N at 86 N, 29 N
    here) they rest at least at t_min + 29 N, the weight still balanced exactly."""
    from cdpr_model import Scene
    from cdpr_model.dynamics import distribute_tensions, max_min_tension
    from cdpr_controller_sim import distribute
    from cdpr_controller_sim.tension import distribute_with_margin, gravity_wrenches, raw_wrench_matrices
    robot = load_robot("cogiro")
    start = Scene.load("cogiro_empty", robot).start
    w_mat, w = raw_wrench_matrices(robot, start[None]), gravity_wrenches(robot, start[None])
    centred = distribute_tensions(w_mat, w, robot.t_min, robot.t_max)
    assert centred.feasible[0] and centred.tensions.min() == pytest.approx(robot.t_min, abs=1e-9)
    bare = distribute(w_mat, w, robot.t_min, robot.t_max)
    tau = float(max_min_tension(w_mat, w, robot.t_max)[0])
    assert bare.feasible[0] and tau > robot.t_min + 50.0
    assert bare.tensions.min() >= robot.t_min + 0.95 * (tau - robot.t_min) - 1e-6
    sim = ControllerSimulation(robot, None, config)
    margin = sim.config.pid.feedforward_tension_margin
    assert margin == pytest.approx(0.5 * 5000 / 86)
    sim.hold(start)
    t = sim.proto.tensions
    assert t.min() >= robot.t_min + margin - 1e-6 and t.max() <= robot.t_max - margin + 1e-6
    np.testing.assert_allclose(w_mat[0] @ t, w[0], atol=1e-6 * robot.t_max)
    sim.advance(0.5)                                   # and it stays there
    assert sim.proto.tensions.min() >= robot.t_min + margin - 0.01 * margin
    # where the band has no solution the full bounds are used (feasible there)
    huge = distribute_with_margin(w_mat, w, robot.t_min, robot.t_max, 0.2 * robot.t_max)
    assert huge.feasible[0] and huge.tensions.min() < robot.t_min + 0.2 * robot.t_max
