"""Physics of the virtual prototype against independent oracles (kinematics of cdpr_model,
closed-form free fall, energy conservation, finite differences)."""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from cdpr_model import pose_from_xyz_yaw
from cdpr_model.errors import CdprError, ConfigError
from cdpr_controller_sim import PrototypeParams, VirtualPrototype, feasible_tensions


def test_lengths_match_model_kinematics(robot, random_state):
    proto = VirtualPrototype(robot)
    pose = pose_from_xyz_yaw(np.array([1.2, 2.5, 1.3]), 0.7)
    random_state(proto, pose, 1)
    np.testing.assert_allclose(proto.cable_lengths, robot.cable_lengths(proto.pose)[0], atol=1e-12)


def test_length_rates_match_finite_differences(robot, random_state):
    proto = VirtualPrototype(robot)
    x = random_state(proto, pose_from_xyz_yaw(np.array([2.0, 1.0, 0.9]), -0.4), 2)
    xd = proto.derivative()
    h = 1e-7
    plus, minus = x + h * xd, x - h * xd
    proto.set_state(plus)
    lp = robot.cable_lengths(proto.pose)[0]
    proto.set_state(minus)
    lm = robot.cable_lengths(proto.pose)[0]
    proto.set_state(x)
    # l̇ enters the tension through C (l̇ − λ̇)/λ: recover it from two tensions at different C.
    p0 = replace(proto.params, cable_specific_damping=0.0)
    p1 = replace(proto.params, cable_specific_damping=1.0)
    t0 = VirtualPrototype(robot, p0); t0.set_state(x)
    t1 = VirtualPrototype(robot, p1); t1.set_state(x)
    lam, lamd = x[13:21], x[21:]
    ldot_model = (t1.tensions - t0.tensions) * lam + lamd
    np.testing.assert_allclose(ldot_model, (lp - lm) / (2 * h), atol=1e-6)


def test_static_distribution_gives_zero_net_wrench(robot):
    pose = pose_from_xyz_yaw(np.array([1.5, 2.8, 1.0]), 0.3)
    tens = feasible_tensions(robot, pose).tensions[0]
    # oracle: raw wrench matrix of the model balances the weight
    w_raw = robot.wrench_matrix(pose, homogenized=False)[0]
    np.testing.assert_allclose(w_raw @ tens, [0, 0, -robot.mass * robot.gravity, 0, 0, 0], atol=1e-9)
    proto = VirtualPrototype(robot)
    proto.reset(pose, tens)
    np.testing.assert_allclose(proto.tensions, tens, rtol=1e-9)
    xd = proto.derivative()
    assert np.max(np.abs(xd[:13])) < 1e-9          # no linear or angular acceleration
    assert np.max(np.abs(xd[13:])) < 1e-7          # winches held by τ = ρ t


def test_free_fall_at_g_when_cables_slack(robot):
    proto = VirtualPrototype(robot)
    pose = pose_from_xyz_yaw(np.array([1.8, 2.0, 1.5]), 0.2)
    proto.reset(pose, np.full(robot.num_cables, 5.0))
    x = proto.x.copy()
    x[13:21] += 0.5                                # 50 cm of extra cable: every cable slack
    proto.set_state(x)
    zero = np.zeros(robot.num_cables)
    t_end = 0.3
    for _ in range(int(round(t_end / proto.params.dt))):
        tens = proto.step(zero)
        assert np.all(tens == 0.0)
    p = proto.pose
    assert p[2] == pytest.approx(1.5 - 0.5 * robot.gravity * t_end ** 2, abs=1e-9)
    np.testing.assert_allclose(p[:2], [1.8, 2.0], atol=1e-12)
    np.testing.assert_allclose(p[3:], pose[3:], atol=1e-12)
    assert proto.x[9] == pytest.approx(-robot.gravity * t_end, abs=1e-9)


def test_energy_conserved_without_dissipation(robot, energy_drift):
    """Locked winches (huge rotor inertia), no damping: KE + gravity + spring energy is constant."""
    drift, ke0 = energy_drift(robot)
    # RK4 drift is O(dt^4): far below the kinetic energy that is exchanged with the springs
    assert drift < 1e-4 * ke0

def test_rk4_converges_at_fourth_order(robot, random_state):
    pose = pose_from_xyz_yaw(np.array([1.8, 1.5, 1.0]), 0.0)

    def run(dt: float) -> np.ndarray:
        proto = VirtualPrototype(robot, PrototypeParams(dt=dt))
        random_state(proto, pose, 5, speed=0.05)   # stays taut: the tension law is smooth there
        tau = proto.motor_torque.copy()
        for _ in range(int(round(0.064 / dt))):
            assert np.all(proto.step(tau) > 0)
        return proto.x.copy()

    ref = run(1e-4)
    e1 = np.max(np.abs(run(1e-3) - ref))
    e2 = np.max(np.abs(run(5e-4) - ref))
    assert e1 / e2 > 10.0        # 2^4 = 16 for RK4; a low-order scheme gives 2 or 4


def test_determinism(robot, random_state):
    pose = pose_from_xyz_yaw(np.array([1.8, 1.5, 1.0]), 0.0)
    out = []
    for _ in range(2):
        proto = VirtualPrototype(robot)
        random_state(proto, pose, 9)
        for _ in range(200):
            proto.step()
        out.append(proto.x.copy())
    assert np.array_equal(out[0], out[1])


def test_bad_parameters_and_tensions_raise(robot):
    with pytest.raises(ConfigError):
        VirtualPrototype(robot, PrototypeParams(drum_radius=0.0))
    proto = VirtualPrototype(robot)
    with pytest.raises(CdprError):
        proto.reset(pose_from_xyz_yaw(np.array([1.8, 1.5, 1.0])), [1.0, 2.0])
    with pytest.raises(CdprError):
        proto.reset(pose_from_xyz_yaw(np.array([1.8, 1.5, 1.0])), np.full(8, np.nan))


@pytest.mark.parametrize("tilted_inertia", [False, True])
def test_accelerations_match_newton_euler_with_the_model_wrench_matrix(robot, tilted_inertia, random_state):
    """v̇ and ω̇ against Newton–Euler written with the model's raw wrench matrix (force on the
    platform −W t about its centre, = the CoM here), for the box inertia (diagonal: the fast
    path) and for the same inertia expressed in tilted axes (full 3×3: the general path)."""
    from cdpr_model import rotation_matrices
    if tilted_inertia:
        rot = rotation_matrices(np.array([[0.3, -0.2, 0.1, 0.9]]) / np.linalg.norm([0.3, -0.2, 0.1, 0.9]))[0]
        robot = replace(robot, inertia=rot @ np.asarray(robot.inertia) @ rot.T)
        assert abs(robot.inertia[0, 1]) > 1e-4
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
    # quaternion rate ½ q ⊗ (ω, 0) with ω in F_p (Hamilton product, x y z w order)
    qv, qw = x[3:6], x[6]
    np.testing.assert_allclose(xd[3:6], 0.5 * (qw * omega + np.cross(qv, omega)), atol=1e-12)
    assert xd[6] == pytest.approx(-0.5 * qv @ omega, abs=1e-12)
