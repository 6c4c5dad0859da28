"""Collision queries with exit pulleys: each cable's straight span starts at its pulley's leaving
(tangent) point C, against a brute-force distance of sampled points of the span C → B."""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from cdpr_model import Scene
from cdpr_model.collision import CollisionModel
from cdpr_model.pulleys import Pulleys

RADIUS = 0.1          # large pulleys: the leaving point is up to 0.2 m from D, clearances differ visibly


@pytest.fixture(scope="module")
def pulley_robot(robot):
    return robot.with_pulleys(Pulleys.build(robot.exit_points, [0.0, 0.0, 1.0], RADIUS))


def _poses(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    out = np.zeros((n, 7))
    out[:, :3] = rng.uniform([0.6, 0.6, 0.3], [3.1, 3.6, 1.8], (n, 3))
    yaw = rng.uniform(-0.4, 0.4, n)
    out[:, 5], out[:, 6] = np.sin(yaw / 2), np.cos(yaw / 2)
    return out


def _point_obstacle_distance(points: np.ndarray, obstacle) -> np.ndarray:
    """Exact distance of points (P, 3) to a box, sphere or z-cylinder obstacle (0 inside)."""
    local = (points - obstacle.pose[:3]) @ obstacle.rotation
    if obstacle.shape == "box":
        return np.linalg.norm(np.maximum(np.abs(local) - obstacle.half_extents, 0.0), axis=1)
    if obstacle.shape == "sphere":
        return np.maximum(np.linalg.norm(local, axis=1) - obstacle.dimensions[0], 0.0)
    height, radius = obstacle.dimensions
    radial = np.maximum(np.linalg.norm(local[:, :2], axis=1) - radius, 0.0)
    axial = np.maximum(np.abs(local[:, 2]) - height / 2, 0.0)
    return np.hypot(radial, axial)


def _brute_cable_obstacle(robot, scene, pose, samples=40_001) -> float:
    """min over cables and obstacles of the distance of the span C → B (dense samples) minus r."""
    b = robot.anchor_positions(pose[None])[0]
    start = robot.pulleys.geometry(b[None]).leave_points[0] if robot.pulleys is not None else robot.exit_points
    s = np.linspace(0.0, 1.0, samples)[:, None]
    best = np.inf
    for i in range(robot.num_cables):
        pts = start[i] + s * (b[i] - start[i])
        for ob in scene.obstacles:
            best = min(best, float(_point_obstacle_distance(pts, ob).min()) - robot.cable_radius)
    return best


def test_at_exits_is_the_model_of_a_robot_with_those_exit_points(pulley_robot, mixed_scene):
    """Every constant at_exits recomputes (and every one it shares) equals that of a model built
    from scratch on a point-exit robot whose exit points are the leaving points of one pose."""
    scene = Scene(pulley_robot, mixed_scene.obstacles)
    g = scene.model
    pose = _poses(1, 3)
    c = g.cable_exits(pose)[0]
    assert np.max(np.linalg.norm(c - pulley_robot.exit_points, axis=1)) > 0.05
    moved = g.at_exits(c)
    kw = dict(safety_clearance=g.safety_clearance, floor_z=g.floor_z, contact_tolerance=g.contact_tolerance,
              shared_end_exclusion=g.shared_end_exclusion, anchor_exclusion=g.anchor_exclusion,
              motion_tolerance=g.motion_tolerance, cable_platform_clearance=g.cable_platform_clearance)
    fresh = CollisionModel(replace(pulley_robot, exit_points=c, pulleys=None), g.obstacles, **kw)
    names = [k for k, v in vars(fresh).items() if isinstance(v, (np.ndarray, bool, int, float))]
    assert {"A", "A_loc", "OA", "OA2", "_cc_rr", "shared_a", "cc_lean"} <= set(names)
    for k in names:
        np.testing.assert_array_equal(getattr(moved, k), getattr(fresh, k), err_msg=k)
    assert g.cable_exits(pose) is not None and Scene(pulley_robot.with_pulleys(None)).model.cable_exits(pose) is None


def test_cable_obstacle_clearance_starts_at_the_leaving_point(pulley_robot, robot, mixed_scene):
    scene = Scene(pulley_robot, mixed_scene.obstacles)
    point = Scene(robot, mixed_scene.obstacles)
    poses = _poses(12, 7)
    got = scene.clearances(poses).cable_obstacle
    differs = 0
    for n, pose in enumerate(poses):
        brute = _brute_cable_obstacle(pulley_robot, scene, pose)
        if brute <= 0:
            assert got[n] == -1.0
            continue
        assert got[n] == pytest.approx(brute, abs=2e-4)           # sampling resolution of the span
        assert scene.clearance(pose).cable_obstacle == got[n]
        # the point-exit scene measures from D: the brute force of the point robot, not this one
        ref = _brute_cable_obstacle(robot, point, pose)
        assert point.clearance(pose).cable_obstacle == pytest.approx(ref, abs=2e-4)
        differs += abs(ref - brute) > 2e-3
    assert differs >= 3
    assert np.any(got < 0) and scene.min_clearances(poses)["cable_obstacle"] == -1.0
    free = poses[got >= 0]
    assert scene.min_clearances(free)["cable_obstacle"] == pytest.approx(got[got >= 0].min(), abs=1e-12)


def test_validity_and_collisions_agree_with_the_pulley_clearances(pulley_robot, mixed_scene):
    scene = Scene(pulley_robot, mixed_scene.obstacles)
    poses = _poses(40, 11)
    valid = scene.state_valid(poses)
    assert 0 < np.count_nonzero(valid) < poses.shape[0]        # both outcomes occur
    for n, pose in enumerate(poses):
        hits = scene.collisions(pose)
        assert valid[n] == (not hits)
        assert scene.state_valid(pose)[0] == valid[n]
        c = scene.clearance(pose)
        assert valid[n] == bool(min(c.cable_obstacle, c.platform_obstacle, c.cable_cable) >= scene.safety_clearance
                                and c.cable_platform >= scene.cable_platform_clearance
                                and c.platform_frame >= -scene.contact_tolerance)
