"""Motion checks with exit pulleys: the cables start at the moving leaving points C(t).

Oracle: the motion sampled densely (lerp + slerp, ``interpolate_poses``), every sample checked
by the per-pose exact check with the leaving points (``Scene.state_valid`` on the pulley robot,
itself pinned to a brute force in test_pulley_exits.py). The fast check must never accept a
motion that the oracle rejects; it may reject motions within about ``motion_tolerance`` of a
contact, and rarely others (the rate is asserted loosely here and reported in docs/collision.md).
"""
from __future__ import annotations

import numpy as np
import pytest

from cdpr_model import Obstacle, Scene
from cdpr_model.collision.motion import exit_speed_factors, motion_valid_one, motions_valid
from cdpr_model.pulleys import Pulleys
from cdpr_model.robot_files import load_robot
from cdpr_model.rotations import interpolate_poses

from test_twins import bisect_motion_ends, random_motions, shared_scene  # noqa: F401 (fixture)


def _pulley_scene(robot, obstacles, rho, **kw):
    return Scene(robot.with_pulleys(Pulleys.build(robot.exit_points, [0.0, 0.0, 1.0], rho)), obstacles, **kw)


def _oracle(scene, a, b, n):
    """Every one of ``n`` poses along each motion passes the per-pose exact check."""
    ts = np.linspace(0.0, 1.0, n)
    return np.array([bool(scene.state_valid(interpolate_poses(x, y, ts)).all()) for x, y in zip(a, b)])


def _margin_scene(scene, d):
    """The same scene with every clearance demand raised by ``d`` [m]: an oracle "accepts by margin"."""
    return Scene(scene.robot, scene.obstacles, safety_clearance=scene.safety_clearance + d,
                 floor_z=scene.floor_z + d, contact_tolerance=scene.contact_tolerance,
                 cable_platform_clearance=scene.cable_platform_clearance + d,
                 motion_tolerance=scene.motion_tolerance)


def _valid_motions(scene, n, seed):
    """Random motions of test_twins with the translations 2.5x longer (up to 0.6 m), both ends valid."""
    a, b = random_motions(scene, n, np.random.default_rng(seed))
    b[:, :3] = np.clip(a[:, :3] + 2.5 * (b[:, :3] - a[:, :3]), [0.2, 0.2, 0.09], [3.47, 4.04, 2.3])
    ok = scene.state_valid(a) & scene.state_valid(b)
    return a[ok], b[ok]


def _near_contact(scene, a, b, ok, n_max):
    """Motions shortened by bisection on the fast check to within 1/1024 of its decision: the
    last accepted end and the first rejected one."""
    sel = np.nonzero(~ok)[0][:n_max]
    return (a[sel], *bisect_motion_ends(scene, a[sel], b[sel]))


def test_exit_speed_factor_bounds_the_leaving_point_speed(robot):
    """|dC| <= k |dB| along straight anchor moves, by finite differences on dense samples."""
    rng = np.random.default_rng(4)
    pul = Pulleys.build(robot.exit_points, rng.normal(size=(robot.num_cables, 3)), 0.04)
    B0 = rng.uniform([0.3, 0.3, 0.1], [3.4, 3.9, 2.2], (200, robot.num_cables, 3))
    B1 = B0 + rng.normal(0.0, 0.3, B0.shape)
    k = exit_speed_factors(pul, B0, B1, np.zeros(B0.shape[:2]))
    assert np.isfinite(k).mean() > 0.9
    s = np.linspace(0.0, 1.0, 2001)
    worst = 0.0
    for n in range(B0.shape[0]):
        if not np.isfinite(k[n]).all():
            continue
        B = B0[n] + s[:, None, None] * (B1[n] - B0[n])
        C = pul.geometry(B).leave_points
        speed = np.linalg.norm(np.diff(C, axis=0), axis=2) / np.linalg.norm(np.diff(B, axis=0), axis=2)
        ratio = speed.max(axis=0) / k[n]
        worst = max(worst, float(ratio.max()))
    assert 0.2 < worst <= 1.0 + 1e-3       # a bound, and not a loose one everywhere


@pytest.mark.parametrize("which,rho", [("default", 0.02), ("default", 0.04), ("shared", 0.03)])
def test_fast_check_never_accepts_what_the_dense_oracle_rejects(robot, mixed_scene, shared_scene, which, rho):
    """The default robot (Gram-form cable/cable without pulleys) and one whose cables share
    anchors (the truncated pairs' Lipschitz term), in the mixed scene."""
    base = robot if which == "default" else shared_scene.robot
    scene = _pulley_scene(base, mixed_scene.obstacles, rho)
    assert which == "default" or scene.model.shared_b.any()
    a, b = _valid_motions(scene, 400, seed=int(rho * 1000))
    fast = motions_valid(scene.model, a, b)
    assert 0.5 < fast.mean() < 0.97
    orc = _oracle(scene, a[fast], b[fast], 300)
    assert orc.all()
    # by margin: free with every clearance 2 motion tolerances larger -> rarely rejected
    rej = ~fast
    roomy = _oracle(_margin_scene(scene, 2 * scene.motion_tolerance), a[rej], b[rej], 300)
    assert np.count_nonzero(roomy) <= max(2, 0.03 * len(a))
    # near-contact motions (at the fast check's own decisions), 2000 samples each
    s, lo, hi = _near_contact(scene, a, b, fast, 10)
    assert motions_valid(scene.model, s, lo).all() and not motions_valid(scene.model, s, hi).any()
    assert _oracle(scene, s, lo, 2000).all()
    # the single path gives the same answers (it is the batch path on one motion)
    both = np.concatenate([a, s, s]), np.concatenate([b, lo, hi])
    single = np.array([motion_valid_one(scene.model, x, y) for x, y in zip(*both)])
    np.testing.assert_array_equal(single, motions_valid(scene.model, *both))
    assert [scene.motion_valid(x, y) for x, y in zip(s, hi)] == [False] * len(s)


def test_point_exits_would_accept_motions_the_pulley_oracle_rejects(robot):
    """Why the pulley path exists: a small ball on a 10 cm pulley's cable mid-motion, near the
    exit: the fixed-exit check (cables from D) accepts the motion, the pulley oracle and the
    pulley check reject it (both end poses are free)."""
    pr = robot.with_pulleys(Pulleys.build(robot.exit_points, [0.0, 0.0, 1.0], 0.1))
    a = np.array([1.2, 1.5, 1.0, 0, 0, 0, 1.0])
    b = np.array([2.4, 2.5, 1.0, 0, 0, 0, 1.0])
    B = pr.anchor_positions(interpolate_poses(a, b, [0.5]))[0]
    C = pr.pulleys.geometry(B[None]).leave_points[0]
    shown = 0
    for i in range(robot.num_cables):
        ball = Obstacle("ball", "sphere", [0.02], [*(C[i] + 0.1 * (B[i] - C[i])), 0, 0, 0, 1])
        scene, point = Scene(pr, [ball]), Scene(robot, [ball])
        assert scene.state_valid(np.stack([a, b])).all()
        assert not _oracle(scene, a[None], b[None], 400)[0]
        assert not scene.motion_valid(a, b) and not motions_valid(scene.model, a[None], b[None])[0]
        shown += bool(point.motion_valid(a, b))
    assert shown >= 6


def test_caroca_with_its_pulleys(robot):
    """CAROCA (45 mm pulleys as in CASPR's rotating-pulley set), empty frame: cable/cable,
    cable/platform, frame and floor along motions against the oracle."""
    car = load_robot("caroca")
    scene0 = Scene.load("caroca_empty", car)
    pul = Pulleys.build(car.exit_points, [0.0, 0.0, 1.0], 0.045)
    scene = Scene(car.with_pulleys(pul), [], safety_clearance=scene0.safety_clearance, floor_z=scene0.floor_z,
                  contact_tolerance=scene0.contact_tolerance)
    rng = np.random.default_rng(12)
    n = 160
    lo, hi = np.asarray(car.frame_min), np.asarray(car.frame_max)
    a = np.zeros((n, 7))
    a[:, :3] = rng.uniform(lo, hi, (n, 3))
    yaw = rng.uniform(-0.5, 0.5, n)
    a[:, 5], a[:, 6] = np.sin(yaw / 2), np.cos(yaw / 2)
    b = a.copy()
    b[:, :3] += rng.normal(0.0, 0.4, (n, 3))
    yaw2 = yaw + rng.uniform(-0.4, 0.4, n)
    b[:, 5], b[:, 6] = np.sin(yaw2 / 2), np.cos(yaw2 / 2)
    ok = scene.state_valid(a) & scene.state_valid(b)
    a, b = a[ok], b[ok]
    fast = motions_valid(scene.model, a, b)
    orc = _oracle(scene, a[fast], b[fast], 300)
    assert 0.7 < fast.mean() < 0.97
    assert orc.all()
    rej = ~fast
    roomy = _oracle(_margin_scene(scene, 2 * scene.motion_tolerance), a[rej], b[rej], 300)
    assert np.count_nonzero(roomy) <= max(2, 0.03 * len(a))
    s, l1, h1 = _near_contact(scene, a, b, fast, 8)
    assert len(s) >= 3 and _oracle(scene, s, l1, 2000).all()
