"""Shared fixtures of the controller tests: the default robot, its start pose, short trajectories."""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from cdpr_model import RobotModel, pose_from_xyz_yaw

START_XYZ = (1.8, 0.4, 0.1)


@pytest.fixture(scope="session")
def robot() -> RobotModel:
    return RobotModel.default()


@pytest.fixture(scope="session")
def start_pose() -> np.ndarray:
    return pose_from_xyz_yaw(np.array(START_XYZ), 0.0)


@pytest.fixture(scope="session")
def free_waypoints() -> np.ndarray:
    """Lift from the start pose, then up and across the empty frame with a yaw change."""
    xyz = np.array([START_XYZ, [1.8, 0.7, 0.6], [1.4, 1.6, 1.1]])
    return pose_from_xyz_yaw(xyz, np.array([0.0, 0.05, 0.2]))


@pytest.fixture(scope="module")
def config():
    from cdpr_controller_sim import ControllerConfig
    return ControllerConfig.default()


@pytest.fixture(scope="module")
def free_trajectory(robot, free_waypoints):
    """The free waypoints in 3.5 + 4.5 s, within the robot's limits (peak cable speed 0.47 m/s
    < 0.5, acceleration 0.32 m/s² < 1)."""
    from cdpr_controller_sim import pose_trajectory
    return pose_trajectory(robot, free_waypoints, [3.5, 4.5], rate=100.0)


def _random_state(proto, pose, seed: int, speed: float = 1.0) -> np.ndarray:
    """Reset ``proto`` at ``pose`` with 10 N and give it a random twist, stretch and winch rates."""
    rng = np.random.default_rng(seed)
    proto.reset(pose, np.full(proto.m, 10.0))
    x = proto.x.copy()
    x[7:10] = rng.normal(scale=0.2 * speed, size=3)
    x[10:13] = rng.normal(scale=0.5 * speed, size=3)
    x[13:13 + proto.m] *= 1.0 - 1e-3 * rng.random(proto.m)
    x[13 + proto.m:] = rng.normal(scale=0.05 * speed, size=proto.m)
    proto.set_state(x)
    return x


def _stationary(robot, pose, duration: float, rate: float = 100.0):
    """A trajectory holding ``pose`` for ``duration`` [s]."""
    from cdpr_controller_sim import SimpleTrajectory
    times = np.arange(0.0, duration + 1e-9, 1.0 / rate)
    poses = np.repeat(np.asarray(pose)[None], times.size, axis=0)
    lengths = robot.cable_lengths(poses)
    zeros = np.zeros_like(lengths)
    return SimpleTrajectory(times, lengths, zeros, zeros.copy(), poses, list(robot.cable_names))


def _with_cable_ramp(robot, pose, cable: int, delta: float, duration: float = 1.5):
    """Stationary platform, but cable ``cable`` (0-based) commanded ``delta`` [m] longer (smoothstep in 1 s)."""
    tr = _stationary(robot, pose, duration)
    s = np.clip(tr.times / 1.0, 0.0, 1.0)
    pos = tr.positions.copy()
    pos[:, cable] += delta * s ** 3 * (10 - 15 * s + 6 * s * s)
    return replace(tr, positions=pos, velocities=np.gradient(pos, tr.times, axis=0))


def _energy_drift_without_dissipation(robot, steps: int = 1000) -> tuple[float, float]:
    """Locked winches (huge rotor inertia), no damping, a moving platform: (|ΔE| over ``steps``
    RK4 steps of KE + gravity + spring energy, the initial translational KE) — the oracle is
    conservation of energy (the cable force direction must be the gradient of the cable length)."""
    from cdpr_controller_sim import PrototypeParams, VirtualPrototype, feasible_tensions
    params = PrototypeParams(rotor_inertia=1e9, viscous_friction=0.0, cable_specific_damping=0.0)
    proto = VirtualPrototype(robot, params)
    pose = pose_from_xyz_yaw(np.array([1.6, 2.2, 1.2]), 0.1)
    proto.reset(pose, feasible_tensions(robot, pose).tensions[0] + 5.0)
    x = proto.x.copy()
    x[7:10] = [0.02, -0.03, 0.01]
    x[10:13] = [0.05, -0.04, 0.08]
    proto.set_state(x)
    inertia = np.asarray(robot.inertia)
    ea = params.cable_ea
    m = proto.m

    def energy() -> float:
        s = proto.x
        lam = s[13:13 + m]
        stretch = np.maximum(proto.cable_lengths - lam, 0.0)
        return float(0.5 * robot.mass * s[7:10] @ s[7:10] + 0.5 * s[10:13] @ inertia @ s[10:13]
                     + robot.mass * robot.gravity * s[2] + np.sum(ea * stretch ** 2 / (2 * lam)))

    e0 = energy()
    tau = proto.motor_torque.copy()
    ke0 = float(0.5 * robot.mass * x[7:10] @ x[7:10])
    for _ in range(steps):
        proto.step(tau)
    return abs(energy() - e0), ke0


@pytest.fixture(scope="session")
def random_state():
    """:func:`_random_state` (a function fixture: the test modules are not a package)."""
    return _random_state


@pytest.fixture(scope="session")
def stationary():
    return _stationary


@pytest.fixture(scope="session")
def cable_ramp():
    return _with_cable_ramp


@pytest.fixture(scope="session")
def energy_drift():
    return _energy_drift_without_dissipation
