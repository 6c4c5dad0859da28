"""Swivelling exit pulleys (cdpr_model.pulleys) against independent computations."""
from __future__ import annotations

import numpy as np
import pytest

from cdpr_model import CdprError
from cdpr_model.pulleys import Pulleys
from cdpr_model.robot_files import load_robot
from cdpr_model.rotations import rotation_matrices


def _brute_length(d, e, rho, b, samples=50_001):
    """Shortest cable from the entry line through D (travelling along e) over the pulley to B:
    min over the leaving angle of arc + straight span that does not enter the disk, on a fine
    grid (no closed form)."""
    rel = b - d
    w = rel - (rel @ e) * e
    w /= np.linalg.norm(w)
    m = d + rho * w
    phi = np.linspace(-np.pi, np.pi, samples)                    # leaving angle in the pulley plane
    pts = m + rho * (np.cos(phi)[:, None] * w + np.sin(phi)[:, None] * e)
    arc = rho * (np.pi - phi)                                    # wrapped from D (phi = pi), direction of travel
    total = arc + np.linalg.norm(b - pts, axis=1)
    # a taut cable never cuts through the pulley: the span must not point into the disk
    total[np.einsum("ij,ij->i", b - pts, pts - m) < -1e-12] = np.inf
    k = int(np.argmin(total))
    return total[k], pts[k]


def _caroca_pulleys(robot, radius=0.045):
    return Pulleys.build(robot.exit_points, [0.0, 0.0, 1.0], radius)


def test_length_and_leaving_point_equal_the_shortest_wrapped_path():
    robot = load_robot("caroca")
    pul = _caroca_pulleys(robot)
    rng = np.random.default_rng(5)
    pos = rng.uniform([-1.0, -2.5, 0.3], [1.0, 2.5, 2.5], (10, 3))
    anchors = pos[:, None, :] + robot.anchor_points[None]
    geo = pul.geometry(anchors)
    for n in range(pos.shape[0]):
        for i in range(robot.num_cables):
            length, point = _brute_length(pul.entry_points[i], pul.axes[i], pul.radii[i], anchors[n, i])
            assert geo.lengths[n, i] == pytest.approx(length, abs=1e-8)
            np.testing.assert_allclose(geo.leave_points[n, i], point, atol=2e-5)   # grid resolution
    # the span leaves the pulley tangentially: (C - M) ⊥ (B - C); cables from the top wrap > 90°
    assert np.all(geo.wraps > np.pi / 2) and np.all(geo.wraps < 3 * np.pi / 2)
    np.testing.assert_allclose(np.linalg.norm(geo.vectors, axis=-1), geo.spans, rtol=1e-12)


def test_pulley_lengths_exceed_the_point_model_by_a_bounded_amount():
    robot = load_robot("caroca")
    pul = _caroca_pulleys(robot)
    pose = np.array([0.2, 0.5, 1.2, 0, 0, 0, 1.0])
    b = robot.anchor_positions(pose)
    point = robot.cable_lengths(pose)[0]
    geo = pul.geometry(b)
    # the wrapped path from D is longer than the straight line D-B, but by less than half a turn
    assert np.all(geo.lengths[0] > point) and np.all(geo.lengths[0] - point < np.pi * 0.045)


def test_length_derivative_is_the_pulley_wrench_direction():
    """dl/dp = u and dl/dθ = R b × u with u from the moving leaving point C (finite differences)."""
    robot = load_robot("caroca")
    pul = _caroca_pulleys(robot, radius=0.08)
    rng = np.random.default_rng(9)
    h = 1e-6
    for _ in range(10):
        p = rng.uniform([-0.8, -2.0, 0.4], [0.8, 2.0, 2.2])
        ax = rng.normal(size=3)
        ax /= np.linalg.norm(ax)
        th = rng.uniform(-0.4, 0.4)
        q = np.array([*(ax * np.sin(th / 2)), np.cos(th / 2)])
        rot = rotation_matrices(q[None])[0]
        rb = robot.anchor_points @ rot.T

        def lengths(dp, dw):
            dr = np.eye(3) + np.array([[0, -dw[2], dw[1]], [dw[2], 0, -dw[0]], [-dw[1], dw[0], 0]])
            return pul.geometry((p + dp + rb @ dr.T)[None]).lengths[0]

        geo = pul.geometry((p + rb)[None])
        u = geo.vectors[0] / geo.spans[0][:, None]
        for k in range(3):
            e = np.zeros(3)
            e[k] = h
            fd_t = (lengths(e, np.zeros(3)) - lengths(-e, np.zeros(3))) / (2 * h)
            fd_r = (lengths(np.zeros(3), e) - lengths(np.zeros(3), -e)) / (2 * h)
            np.testing.assert_allclose(fd_t, u[:, k], atol=1e-7)
            np.testing.assert_allclose(fd_r, np.cross(rb, u)[:, k], atol=1e-7)


def test_degenerate_anchor_positions_are_clear_errors():
    pul = Pulleys.build(np.zeros((8, 3)), [0.0, 0.0, 1.0], 0.05)
    with pytest.raises(CdprError, match="swivel axis"):
        pul.geometry(np.tile([0.0, 0.0, -1.0], (1, 8, 1)))
    with pytest.raises(CdprError, match="inside pulley"):
        pul.geometry(np.tile([0.05, 0.0, 0.01], (1, 8, 1)))
    with pytest.raises(CdprError):
        Pulleys.build(np.zeros((8, 3)), [0.0, 0.0, 0.0], 0.05)
    with pytest.raises(CdprError):
        Pulleys.build(np.zeros((8, 3)), [0.0, 0.0, 1.0], -0.05)


def _robot_with_pulleys(radius=0.045):
    robot = load_robot("caroca")
    return robot.with_pulleys(Pulleys.build(robot.exit_points, [0.0, 0.0, 1.0], radius))


def test_robot_model_with_pulleys_uses_the_wrapped_lengths_and_moving_exits():
    robot = _robot_with_pulleys()
    point = load_robot("caroca")
    assert point.pulleys is None and robot.pulleys is not None
    rng = np.random.default_rng(2)
    poses = np.zeros((30, 7))
    poses[:, :3] = rng.uniform([-0.8, -2.0, 0.4], [0.8, 2.0, 2.2], (30, 3))
    yaw = rng.uniform(-0.3, 0.3, 30)
    poses[:, 5], poses[:, 6] = np.sin(yaw / 2), np.cos(yaw / 2)
    geo = robot.pulleys.geometry(point.anchor_positions(poses))
    np.testing.assert_allclose(robot.cable_lengths(poses), geo.lengths, atol=1e-12)
    u = robot.cable_directions(poses)
    np.testing.assert_allclose(u, geo.vectors / geo.spans[..., None], atol=1e-12)
    # Jacobian rows are the derivatives of the (wrapped) lengths: J = W^T, raw units
    J = robot.wrench_matrix(poses, homogenized=False).transpose(0, 2, 1)
    h = 1e-6
    for k in range(3):
        dp = np.zeros(7)
        dp[k] = h
        fd = (robot.cable_lengths(poses + dp) - robot.cable_lengths(poses - dp)) / (2 * h)
        np.testing.assert_allclose(fd, J[:, :, k], atol=1e-7)
    # a rotation about z by ±h
    def yawed(s):
        out = poses.copy()
        out[:, 5], out[:, 6] = np.sin((yaw + s) / 2), np.cos((yaw + s) / 2)
        return out
    fd = (robot.cable_lengths(yawed(h)) - robot.cable_lengths(yawed(-h))) / (2 * h)
    np.testing.assert_allclose(fd, J[:, :, 5], atol=1e-7)
    # the margins use the pulley W (the fast 8-cable kernel is bypassed): HSM on W from the model
    from cdpr_model.margins import hsm_capacity
    W = robot.wrench_matrix(poses[:5])
    direct = hsm_capacity(W, robot.homogenized_task_wrenches(), robot.t_min, robot.t_max)
    np.testing.assert_allclose(robot.margins(poses[:5]).capacity_raw, direct, rtol=1e-9, atol=1e-9)
    assert not np.allclose(point.margins(poses[:5]).capacity_raw, direct, rtol=1e-6)


def test_pulley_section_of_a_robot_file(tmp_path):
    import yaml
    from cdpr_model import ConfigError, RobotModel
    from cdpr_model.paths import config_path
    doc = yaml.safe_load(config_path("robot", "caroca.yaml").read_text())
    assert doc["pulleys"]["enabled"] is False and RobotModel.from_dict(doc).pulleys is None
    doc["pulleys"]["enabled"] = True
    robot = RobotModel.from_dict(doc)
    np.testing.assert_allclose(robot.pulleys.radii, 0.045)
    np.testing.assert_allclose(robot.pulleys.axes, np.tile([0.0, 0.0, 1.0], (8, 1)))
    doc["pulleys"]["radius"] = [0.05] * 7
    with pytest.raises(ConfigError, match="pulleys"):
        RobotModel.from_dict(doc)
    doc["pulleys"] = {"radius": 0.05, "colour": "red"}
    with pytest.raises(ConfigError, match="pulleys"):
        RobotModel.from_dict(doc)


def test_wrench_matrix_columns_are_finite_differences_of_the_wrapped_lengths_all_six_axes():
    """RobotModel with pulleys of per-cable axes and radii, general orientations: every column of
    J = Wᵀ (raw: v and ω in F_b) is the central difference of the wrapped lengths along that
    axis (translations; rotations exp(±h e_k) q about the world axes), and the homogenized W
    divides the moment rows by r."""
    from cdpr_model.rotations import rotate_quaternions
    point = load_robot("caroca")
    rng = np.random.default_rng(21)
    axes = np.tile([0.0, 0.0, 1.0], (8, 1)) + rng.normal(scale=0.3, size=(8, 3))
    robot = point.with_pulleys(Pulleys.build(point.exit_points, axes, rng.uniform(0.03, 0.09, 8)))
    n = 20
    poses = np.zeros((n, 7))
    poses[:, :3] = rng.uniform([-0.8, -2.0, 0.4], [0.8, 2.0, 2.2], (n, 3))
    q = rng.normal(size=(n, 4)) * [0.15, 0.15, 0.4, 1.0]
    poses[:, 3:] = q / np.linalg.norm(q, axis=1, keepdims=True)
    J = robot.wrench_matrix(poses, homogenized=False).transpose(0, 2, 1)
    h = 1e-6
    for k in range(3):
        dp = np.zeros(7)
        dp[k] = h
        fd = (robot.cable_lengths(poses + dp) - robot.cable_lengths(poses - dp)) / (2 * h)
        np.testing.assert_allclose(fd, J[:, :, k], atol=2e-8)
        axis = np.eye(3)[k]
        turned = [poses.copy(), poses.copy()]
        for s, out in zip((h, -h), turned):
            out[:, 3:] = rotate_quaternions(poses[:, 3:], axis, np.full(n, s))
        fd = (robot.cable_lengths(turned[0]) - robot.cable_lengths(turned[1])) / (2 * h)
        np.testing.assert_allclose(fd, J[:, :, 3 + k], atol=2e-8)
    # the point-exit W is measurably different (the test would see a model that ignored pulleys)
    assert np.max(np.abs(point.wrench_matrix(poses, homogenized=False).transpose(0, 2, 1) - J)) > 1e-3
    Wh = robot.wrench_matrix(poses)
    np.testing.assert_allclose(Wh[:, :3], J.transpose(0, 2, 1)[:, :3], rtol=0, atol=0)
    np.testing.assert_allclose(Wh[:, 3:] * robot.characteristic_length, J.transpose(0, 2, 1)[:, 3:], rtol=1e-14,
                               atol=1e-15)


def test_wrapped_length_changes_are_the_integral_of_the_cable_rate():
    """Length (not only its derivative): along a finite motion the change of the wrapped length
    equals ∫ J ẋ dt (Simpson, fine steps) — the arc, the span and the moving leaving point
    together, checked over centimetres instead of at one point."""
    from cdpr_model.rotations import interpolate_poses, relative_rotation
    robot = _robot_with_pulleys(0.06)
    a = np.array([0.5, -1.5, 0.6, 0.0, 0.0, 0.0, 1.0])
    q = np.array([0.1, -0.05, 0.3, 1.0])
    b = np.array([-0.4, 1.2, 1.9, *(q / np.linalg.norm(q))])
    ts = np.linspace(0.0, 1.0, 2001)
    path = interpolate_poses(a, b, ts)
    angle, axis = relative_rotation(a[3:], b[3:])
    twist = np.concatenate([b[:3] - a[:3], angle * axis])          # lerp + slerp: constant world twist
    rates = robot.wrench_matrix(path, homogenized=False).transpose(0, 2, 1) @ twist
    dt = ts[1] - ts[0]
    integral = dt / 3 * (rates[0] + rates[-1] + 4 * rates[1:-1:2].sum(0) + 2 * rates[2:-1:2].sum(0))
    change = robot.cable_lengths(b) - robot.cable_lengths(a)
    np.testing.assert_allclose(integral, change[0], atol=1e-9)
    assert np.max(np.abs(change[0])) > 0.5
