"""The virtual prototype with swivelling exit pulleys (and homed encoders) against independent
oracles: RobotModel-with-pulleys lengths, finite differences of those lengths, its wrench
matrix (statics and Newton–Euler), energy conservation, and the optimized point-exit stage."""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from cdpr_model import pose_from_xyz_yaw, rotation_matrices
from cdpr_model.pulleys import Pulleys
from cdpr_controller_sim import PrototypeParams, VirtualPrototype, feasible_tensions


@pytest.fixture(scope="module")
def pulley_robot(robot):
    return robot.with_pulleys(Pulleys.build(robot.exit_points, [0.0, 0.0, 1.0], 0.04))


POSES = [(np.array([1.2, 2.5, 1.3]), 0.7), (np.array([2.6, 0.9, 0.4]), -0.3), (np.array([1.8, 3.6, 2.0]), 0.1)]


def test_general_stage_equals_the_optimized_point_exit_stage(robot, random_state):
    """With an encoder model equal to the robot the general stage runs with δ = 0: it must give
    the feature-matrix stage's derivative (an independent implementation of the same model)."""
    fast, gen = VirtualPrototype(robot), VirtualPrototype(robot, encoder_model=robot)
    assert gen._stage.__name__ == "_stage_general" and "_stage" not in vars(fast)
    for seed, (xyz, yaw) in enumerate(POSES):
        x = random_state(fast, pose_from_xyz_yaw(xyz, yaw), seed, speed=2.0)
        gen.set_state(x)
        gen.motor_torque = fast.motor_torque.copy()
        ref = fast.derivative()
        np.testing.assert_allclose(gen.derivative(), ref, rtol=1e-10, atol=1e-10 * np.max(np.abs(ref)))
        np.testing.assert_allclose(gen.tensions, fast.tensions, rtol=1e-10, atol=1e-9)   # fast: l from l²
    np.testing.assert_array_equal(gen.encoder_offsets, 0.0)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_lengths_are_the_models_wrapped_lengths(pulley_robot, robot, seed, random_state):
    proto = VirtualPrototype(pulley_robot)
    xyz, yaw = POSES[seed]
    random_state(proto, pose_from_xyz_yaw(xyz, yaw), seed)
    np.testing.assert_allclose(proto.cable_lengths, pulley_robot.cable_lengths(proto.pose)[0], atol=1e-12)
    # and they are not the point-exit lengths (the wrap adds centimetres)
    assert np.all(proto.cable_lengths - robot.cable_lengths(proto.pose)[0] > 0.01)


def test_length_rates_match_finite_differences_of_the_wrapped_lengths(pulley_robot, random_state):
    proto = VirtualPrototype(pulley_robot)
    x = random_state(proto, pose_from_xyz_yaw(*POSES[0]), 2)
    xd = proto.derivative()
    h = 1e-7
    proto.set_state(x + h * xd)
    lp = pulley_robot.cable_lengths(proto.pose)[0]
    proto.set_state(x - h * xd)
    lm = pulley_robot.cable_lengths(proto.pose)[0]
    # l̇ enters the tension through C (l̇ − λ̇)/λ: recover it from two tensions at different C.
    t0 = VirtualPrototype(pulley_robot, replace(proto.params, cable_specific_damping=0.0))
    t1 = VirtualPrototype(pulley_robot, replace(proto.params, cable_specific_damping=1.0))
    t0.set_state(x)
    t1.set_state(x)
    m = proto.m
    ldot = (t1.tensions - t0.tensions) * x[13:13 + m] + x[13 + m:]
    np.testing.assert_allclose(ldot, (lp - lm) / (2 * h), atol=1e-6)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_rest_with_the_pulley_models_distribution_is_static(pulley_robot, robot, seed):
    """W·t = −w_g with the pulley model's W: at rest the plant does not accelerate; the point
    model's distribution at the same pose does not balance the pulley plant."""
    pose = pose_from_xyz_yaw(*POSES[seed])
    tens = feasible_tensions(pulley_robot, pose).tensions[0]
    w_raw = pulley_robot.wrench_matrix(pose, homogenized=False)[0]
    np.testing.assert_allclose(w_raw @ tens, [0, 0, -pulley_robot.mass * pulley_robot.gravity, 0, 0, 0], atol=1e-9)
    proto = VirtualPrototype(pulley_robot)
    proto.reset(pose, tens)
    np.testing.assert_allclose(proto.tensions, tens, rtol=1e-9)
    xd = proto.derivative()
    assert np.max(np.abs(xd[:13])) < 1e-9
    assert np.max(np.abs(xd[13:])) < 1e-7
    proto.reset(pose, feasible_tensions(robot, pose).tensions[0])
    assert np.max(np.abs(proto.derivative()[7:13])) > 1e-3


def test_accelerations_match_newton_euler_with_the_pulley_wrench_matrix(pulley_robot, random_state):
    rot = rotation_matrices(np.array([[0.3, -0.2, 0.1, 0.9]]) / np.linalg.norm([0.3, -0.2, 0.1, 0.9]))[0]
    robot = replace(pulley_robot, inertia=rot @ np.asarray(pulley_robot.inertia) @ rot.T)
    proto = VirtualPrototype(robot)
    x = random_state(proto, pose_from_xyz_yaw(np.array([1.7, 2.3, 1.1]), 0.4), 11, speed=2.0)
    xd = proto.derivative()
    pose = proto.pose
    t = proto.tensions
    assert np.all(t > 0)
    wrench = -robot.wrench_matrix(pose, homogenized=False)[0] @ t
    r = rotation_matrices(pose[None, 3:])[0]
    inertia = np.asarray(robot.inertia)
    omega = x[10:13]
    np.testing.assert_allclose(xd[7:10], wrench[:3] / robot.mass + [0.0, 0.0, -robot.gravity], atol=1e-9)
    expected = np.linalg.solve(inertia, r.T @ wrench[3:] - np.cross(omega, inertia @ omega))
    np.testing.assert_allclose(xd[10:13], expected, rtol=1e-9, atol=1e-9)


def test_energy_conserved_with_pulleys_without_dissipation(pulley_robot, energy_drift):
    """Locked winches, no damping: KE + gravity + spring energy (stretch of the wrapped length)
    is constant — the pulley force direction is the gradient of the wrapped length."""
    drift, ke0 = energy_drift(pulley_robot)
    # RK4 drift is O(dt^4): far below the kinetic energy that is exchanged with the springs
    assert drift < 1e-4 * ke0

def test_encoders_homed_against_the_planners_model(pulley_robot, robot):
    """A pulley plant with the point-exit model as encoder model: at the reset pose the encoders
    read the model's free lengths, the physics (tensions, statics) is the pulley plant's."""
    pose = pose_from_xyz_yaw(*POSES[1])
    tens = feasible_tensions(pulley_robot, pose).tensions[0]
    proto = VirtualPrototype(pulley_robot, encoder_model=robot)
    proto.reset(pose, tens)
    ea = proto.params.cable_ea
    np.testing.assert_allclose(proto.free_lengths, robot.cable_lengths(pose)[0] / (1 + tens / ea), rtol=1e-14)
    np.testing.assert_allclose(proto.measured_cable_lengths, robot.cable_lengths(pose)[0], atol=1e-12)
    np.testing.assert_allclose(proto.cable_lengths, pulley_robot.cable_lengths(pose)[0], atol=1e-12)
    np.testing.assert_allclose(proto.tensions, tens, rtol=1e-9)
    assert np.all(proto.encoder_offsets > 0.01)               # the wrap: centimetres of cable
    assert np.max(np.abs(proto.derivative()[:13])) < 1e-9
    # paying out 1 mm on the encoder pays out 1 mm of true free length (constant offset)
    x = proto.x.copy()
    x[13:21] += 1e-3
    proto.set_state(x)
    lam_true = proto.free_lengths + proto.encoder_offsets
    np.testing.assert_allclose(proto.tensions, np.maximum(ea * (proto.cable_lengths - lam_true) / lam_true, 0.0),
                               rtol=1e-9)
