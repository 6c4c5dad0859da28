"""Loop closure, wrench matrix by finite differences of the cable lengths, and γD vs numpy."""
from __future__ import annotations

import numpy as np
import pytest

from cdpr_model import RobotModel
from cdpr_model.poses import rotation_matrices

from model_testlib import perturbed_default, random_poses, random_robot


def test_loop_closure(robot):
    """a_i + l_i u_i − R b_i − p = 0 (eq. 1) to 1e-12, at tilted poses in and out of the frame."""
    rng = np.random.default_rng(11)
    poses = random_poses(rng, 300, robot.frame_min - 0.5, robot.frame_max + 0.5, max_tilt=2.0)
    lengths = robot.cable_lengths(poses)
    u = robot.cable_directions(poses)
    rot = rotation_matrices(poses[:, 3:])
    rb = np.einsum("nij,mj->nmi", rot, robot.anchor_points)
    resid = robot.exit_points[None] + lengths[..., None] * u - rb - poses[:, None, :3]
    assert np.abs(resid).max() <= 1e-12
    np.testing.assert_allclose(np.linalg.norm(u, axis=2), 1.0, rtol=0, atol=1e-14)
    np.testing.assert_allclose(robot.anchor_positions(poses), rb + poses[:, None, :3], rtol=0, atol=1e-14)


def _rotvec_quat(v):
    ang = np.linalg.norm(v)
    if ang == 0:
        return np.array([0, 0, 0, 1.0])
    ax = v / ang
    return np.array([*(ax * np.sin(ang / 2)), np.cos(ang / 2)])


def _quat_mul(a, b):
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.array([aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz])


def test_wrench_matrix_is_gradient_of_cable_lengths(robot):
    """J = Wᵀ maps the twist (v, r ω) to cable rates: central differences of l(p, R) along
    translations and small rotations about base axes (independent of the cross-product formula)."""
    rng = np.random.default_rng(5)
    r = robot.characteristic_length
    h = 1e-6
    for pose in random_poses(rng, 10, robot.frame_min + 0.3, robot.frame_max - 0.3, max_tilt=0.8):
        J = robot.jacobian(pose)[0]
        num = np.empty((robot.num_cables, 6))
        for k in range(3):
            d = np.zeros(7)
            d[k] = h
            num[:, k] = (robot.cable_lengths(pose + d)[0] - robot.cable_lengths(pose - d)[0]) / (2 * h)
            w = np.zeros(3)
            w[k] = h
            qp = _quat_mul(_rotvec_quat(w), pose[3:])    # rotation about a base-frame axis
            qm = _quat_mul(_rotvec_quat(-w), pose[3:])
            lp = robot.cable_lengths(np.concatenate([pose[:3], qp]))[0]
            lm = robot.cable_lengths(np.concatenate([pose[:3], qm]))[0]
            num[:, 3 + k] = (lp - lm) / (2 * h) / r    # d l / d(r θ)
        np.testing.assert_allclose(J, num, rtol=0, atol=1e-8)
        np.testing.assert_allclose(robot.wrench_matrix(pose)[0], J.T, rtol=0, atol=0)
        raw = robot.wrench_matrix(pose, homogenized=False)[0]
        np.testing.assert_allclose(raw[3:] / r, J.T[3:], rtol=1e-14, atol=1e-15)


@pytest.mark.parametrize("m", [7, 8, 9])
def test_dexterity_equals_inverse_condition_number(m):
    rng = np.random.default_rng(100 + m)
    for robot in (perturbed_default(rng, m), random_robot(rng, m)):
        poses = random_poses(rng, 300, robot.frame_min - 0.3, robot.frame_max + 0.3, max_tilt=1.0)
        W = robot.wrench_matrix(poses)
        oracle = 1.0 / np.linalg.cond(W.transpose(0, 2, 1))
        np.testing.assert_allclose(robot.dexterity_margin(poses), oracle, rtol=1e-9, atol=1e-15)
        np.testing.assert_allclose(robot.margins(poses).dexterity, oracle, rtol=1e-9, atol=1e-15)
        np.testing.assert_allclose([robot.margins(p).dexterity[0] for p in poses[:5]], oracle[:5], rtol=1e-9)
        assert np.all((oracle > 0) & (oracle <= 1))


def test_characteristic_length_is_isotropy_optimum(robot):
    """r minimizes ‖W Wᵀ/s − I‖_F at the reference pose: perturbing r either way increases it,
    and the closed-form trace balance (force and moment blocks of equal trace) is close."""
    pose = robot.reference_pose

    def dist(r):
        Wr = robot.wrench_matrix(pose, homogenized=False)[0]
        Wr[3:] /= r
        G = Wr @ Wr.T
        return np.linalg.norm(G / (np.trace(G) / 6) - np.eye(6))

    r = robot.characteristic_length
    assert dist(r) < dist(r * 1.01) and dist(r) < dist(r * 0.99)
    Wr = robot.wrench_matrix(pose, homogenized=False)[0]
    r_trace = np.sqrt((Wr[3:] ** 2).sum() / robot.num_cables)
    assert 0.5 < r / r_trace < 2.0
    # A property of the robot: the same at every pose, and an explicit YAML value wins.
    fixed = RobotModel.from_dict({**_doc(robot), "characteristic_length": 0.3})
    assert fixed.characteristic_length == 0.3


def _doc(robot):
    return {"exit_points": robot.exit_points.tolist(), "anchor_points": robot.anchor_points.tolist(),
            "frame": {"min": robot.frame_min.tolist(), "max": robot.frame_max.tolist()},
            "platform": {"size": robot.platform_size.tolist(), "mass": robot.mass},
            "tension": {"min": robot.t_min, "max": robot.t_max}}


def test_off_centre_mass_moment_turns_with_platform(robot):
    """With the centre of mass off P the weight's moment is (R c) × f: the γC computed by the
    library equals the HSM value with that wrench built here by hand."""
    from cdpr_model import margins as mg
    doc = _doc(robot)
    doc["platform"]["center_of_mass"] = [0.03, -0.02, -0.05]
    off = RobotModel.from_dict(doc)
    rng = np.random.default_rng(2)
    poses = random_poses(rng, 30, off.frame_min + 0.5, off.frame_max - 0.6, max_tilt=0.6)
    W = off.wrench_matrix(poses)
    rot = rotation_matrices(poses[:, 3:])
    f = np.array([0, 0, -off.mass * off.gravity])
    tau = np.cross(rot @ np.array([0.03, -0.02, -0.05]), f) / off.characteristic_length
    tasks = np.concatenate([np.tile(f, (30, 1)), tau], axis=1)[:, None, :]
    expect = mg.hsm_capacity(W, tasks, off.t_min, off.t_max)
    np.testing.assert_allclose(off.margins(poses).capacity_raw, expect, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose([off.margins(p).capacity_raw[0] for p in poses[:3]], expect[:3], rtol=1e-10)
