"""Motion checks: whole-motion guarantees (grazing cases, rotations) and soundness vs dense sampling."""
from __future__ import annotations

import numpy as np
import pytest

from cdpr_model import Obstacle, Scene, pose_from_xyz_yaw
from cdpr_model.geometry import interpolate_poses

YAW = 0.0


def dense_states_valid(scene, a, b, n=4001):
    return scene.state_valid(interpolate_poses(a, b, np.linspace(0.0, 1.0, n)))


def test_cable_grazing_between_end_poses_is_rejected(robot):
    """A small sphere sits between the positions of cable 7 at the two end poses."""
    a = pose_from_xyz_yaw([1.6, 2.0, 0.8], YAW)
    b = pose_from_xyz_yaw([1.9, 2.0, 0.8], YAW)
    # centre of cable 7 at the middle of the motion, 40 % of the way from its anchor
    mid = interpolate_poses(a, b, [0.5])[0]
    B7 = robot.anchor_positions(mid)[0, 6]
    centre = B7 + 0.4 * (robot.exit_points[6] - B7)
    scene = Scene(robot, [Obstacle("pebble", "sphere", [0.01], [*centre, 0, 0, 0, 1])])
    assert scene.state_valid(np.stack([a, b])).all()
    # a dense check finds the contact ...
    assert not dense_states_valid(scene, a, b).all()
    assert scene.collisions(mid)[0].label == "cable_7/pebble"
    # ... and by motion_valid, which covers the whole triangle swept by the cable
    assert not scene.motion_valid(a, b)
    assert scene.motion_valid(a, pose_from_xyz_yaw([1.6, 2.0, 0.85], YAW))


def test_cable_grazing_that_samples_miss(robot):
    """Sphere of 3 mm placed so that no state in a 10-sample check touches the cable."""
    a = pose_from_xyz_yaw([1.2, 1.5, 0.6], YAW)
    b = pose_from_xyz_yaw([1.6, 1.5, 0.6], YAW)
    t_hit = 0.5                                    # midway between the samples 4/9 and 5/9
    pose = interpolate_poses(a, b, [t_hit])[0]
    B1 = robot.anchor_positions(pose)[0, 0]
    centre = B1 + 0.5 * (robot.exit_points[0] - B1)
    scene = Scene(robot, [Obstacle("grain", "sphere", [0.003], [*centre, 0, 0, 0, 1])], safety_clearance=0.0)
    samples = interpolate_poses(a, b, np.linspace(0, 1, 10))
    assert scene.state_valid(samples).all()
    assert not dense_states_valid(scene, a, b).all()
    assert not scene.motion_valid(a, b)


def test_platform_grazing_between_end_poses_is_rejected(robot):
    """The platform passes over a low box whose edge reaches 1 cm into the swept volume."""
    z = 0.30                                        # platform bottom at 0.20
    a = pose_from_xyz_yaw([1.2, 1.5, z], YAW)
    b = pose_from_xyz_yaw([1.9, 1.5, z], YAW)
    box = Obstacle("low_box", "box", [0.1, 0.1, 0.21], [1.55, 1.5, 0.105, 0, 0, 0, 1])
    scene = Scene(robot, [box])
    assert scene.state_valid(np.stack([a, b])).all()
    assert not dense_states_valid(scene, a, b).all()
    assert not scene.motion_valid(a, b)
    # 2 cm higher the box is cleared (top 0.21, bottom of platform 0.22 -> 1 cm > clearance)
    a2, b2 = a.copy(), b.copy()
    a2[2] = b2[2] = z + 0.02
    assert scene.motion_valid(a2, b2)


def test_rotation_sweeps_cable_through_obstacle(robot):
    """A pure yaw rotation swings cable 5 through a thin post; the end poses are free."""
    a = pose_from_xyz_yaw([1.8, 2.1, 0.9], -0.35)
    b = pose_from_xyz_yaw([1.8, 2.1, 0.9], 0.35)
    mid = interpolate_poses(a, b, [0.5])[0]
    B5 = robot.anchor_positions(mid)[0, 4]
    c5 = B5 + 0.05 * (robot.exit_points[4] - B5)
    scene = Scene(robot, [Obstacle("rod", "cylinder", [0.05, 0.004], [*c5, 0, 0, 0, 1])])
    assert scene.state_valid(np.stack([a, b])).all()
    assert not dense_states_valid(scene, a, b).all()
    assert not scene.motion_valid(a, b)


def test_frame_and_floor_along_motion(robot):
    scene = Scene(robot, [])
    a = pose_from_xyz_yaw([1.8, 1.0, 0.1], YAW)          # resting on the floor
    assert scene.motion_valid(a, pose_from_xyz_yaw([1.8, 1.3, 0.1], YAW))
    assert scene.motion_valid(a, pose_from_xyz_yaw([1.8, 1.0, 0.1], -0.4))  # yaw on the floor is fine
    assert not scene.motion_valid(a, pose_from_xyz_yaw([1.8, 1.3, 0.095], YAW))  # 5 mm into the floor
    tilted = np.array([1.8, 1.0, 0.1, np.sin(0.05), 0, 0, np.cos(0.05)])          # tilting digs a corner in
    assert not scene.motion_valid(a, tilted)


def test_motion_valid_is_sound_and_not_overly_conservative(mixed_scene):
    """Random 0.15 m motions with yaw changes: never valid when a dense sampling collides, and
    valid whenever the dense sampling keeps a margin well above the documented tolerances."""
    rng = np.random.default_rng(7)
    n = 300
    centres = np.array([o.pose[:3] for o in mixed_scene.obstacles])
    p0 = centres[rng.integers(0, len(centres), n)] + rng.normal(0, 0.35, (n, 3))
    p0 = np.clip(p0, [0.3, 0.3, 0.12], [3.3, 3.9, 2.0])
    d = rng.normal(size=(n, 3))
    d *= 0.15 / np.linalg.norm(d, axis=1, keepdims=True)
    yaw0 = rng.uniform(-0.5, 0.0, n)
    a = pose_from_xyz_yaw(p0, yaw0)
    b = pose_from_xyz_yaw(np.clip(p0 + d, [0.3, 0.3, 0.12], [3.3, 3.9, 2.0]), yaw0 + rng.uniform(-0.15, 0.15, n))
    got = mixed_scene.motion_valid_batch(a, b)
    single = np.array([mixed_scene.motion_valid(x, y) for x, y in zip(a, b)])   # one-motion path
    np.testing.assert_array_equal(single[:40], got[:40])
    np.testing.assert_array_equal(single, got)
    ts = np.linspace(0, 1, 301)
    dense_ok = np.array([mixed_scene.state_valid(interpolate_poses(x, y, ts)).all() for x, y in zip(a, b)])
    assert not np.any(got & ~dense_ok), "motion_valid accepted a motion with a colliding state"
    assert 0.2 < got.mean() < 0.9
    # margin check: min clearance along the dense sampling vs the scene's thresholds
    clear = np.array([np.min(mixed_scene.clearances(interpolate_poses(x, y, ts[::10])).minimum - mixed_scene.safety_clearance)
                      for x, y in zip(a[:200], b[:200])])
    frame = np.array([np.min(mixed_scene.clearances(interpolate_poses(x, y, ts[::10])).platform_frame)
                      for x, y in zip(a[:200], b[:200])])
    # (the 31-sample clearance overestimates the true minimum by at most ~5 mm for these motions;
    # the motion check adds at most motion_tolerance = 2 mm to each threshold)
    roomy = (clear > 0.012) & (frame > 0.012)
    assert roomy.sum() >= 10
    assert np.all(got[:200][roomy])


def test_single_motions_with_tilt_are_sound(mixed_scene):
    """One-motion path with tilting rotations (Rodrigues sub-motions): never accepts a motion
    whose dense sampling collides; accepts those with a margin above the tolerances."""
    rng = np.random.default_rng(11)
    n = 200
    centres = np.array([o.pose[:3] for o in mixed_scene.obstacles])
    p0 = np.clip(centres[rng.integers(0, len(centres), n)] + rng.normal(0, 0.35, (n, 3)), [0.3, 0.3, 0.15], [3.3, 3.9, 2.0])
    d = rng.normal(size=(n, 3))
    d *= rng.uniform(0.0, 0.2, (n, 1)) / np.linalg.norm(d, axis=1, keepdims=True)

    def tilted(yaw):
        axis = rng.normal(size=(n, 3))
        axis /= np.linalg.norm(axis, axis=1, keepdims=True)
        ang = rng.uniform(0.0, 0.25, n)
        q = np.concatenate([np.sin(ang / 2)[:, None] * axis, np.cos(ang / 2)[:, None]], 1)
        z = np.stack([np.zeros(n), np.zeros(n), np.sin(yaw / 2), np.cos(yaw / 2)], 1)
        x1, y1, z1, w1 = q.T                                  # q * z (Hamilton), written out
        x2, y2, z2, w2 = z.T
        return np.stack([w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2, w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
                         w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2, w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2], 1)

    yaw = rng.uniform(-0.5, 0.0, n)
    a = np.concatenate([p0, tilted(yaw)], 1)
    b = np.concatenate([np.clip(p0 + d, [0.3, 0.3, 0.15], [3.3, 3.9, 2.0]), tilted(yaw + rng.uniform(-0.2, 0.2, n))], 1)
    got = np.array([mixed_scene.motion_valid(x, y) for x, y in zip(a, b)])
    np.testing.assert_array_equal(got, mixed_scene.motion_valid_batch(a, b))
    ts = np.linspace(0, 1, 301)
    dense_ok = np.array([mixed_scene.state_valid(interpolate_poses(x, y, ts)).all() for x, y in zip(a, b)])
    assert not np.any(got & ~dense_ok), "motion_valid accepted a motion with a colliding state"
    assert 0.1 < got.mean() < 0.9
    # (61 samples overestimate the minimum by < 4 mm here; the checks add <= 2 mm to thresholds)
    roomy = np.zeros(n, dtype=bool)
    for j, (x, y) in enumerate(zip(a, b)):
        cl = mixed_scene.clearances(interpolate_poses(x, y, ts[::5]))
        body = np.minimum.reduce([cl.cable_obstacle, cl.platform_obstacle, cl.cable_cable]) - mixed_scene.safety_clearance
        roomy[j] = min(body.min(), cl.cable_platform.min(), cl.platform_frame.min()) > 0.008
    assert roomy.sum() >= 10
    assert np.all(got[roomy])


def test_single_calls_validate_poses(icra):
    from cdpr_model import PoseError
    good = pose_from_xyz_yaw([1.8, 1.0, 1.0], 0.2)
    for bad in ([1.8, 1.0, np.nan, 0, 0, 0, 1], [1.8, 1.0, 1.0, 0, 0, 0, 0.5], [1.8, 1.0, 1.0, 0, 0, 1], [[1.0] * 7] * 2):
        with pytest.raises(PoseError):
            if np.shape(bad) != (2, 7):
                icra.state_valid(bad)
            icra.motion_valid(good, bad)
    # a quaternion off unit by less than the tolerance is renormalized, as in batches
    scaled = good.copy()
    scaled[3:] *= 1.0005
    assert icra.state_valid(scaled)[0] == icra.state_valid(np.stack([good, good]))[0]
    far = pose_from_xyz_yaw([1.8, 1.15, 1.0], 0.1)
    assert icra.motion_valid(good, far) == icra.motion_valid(scaled, far) == icra.motion_valid_batch(good, far)[0]
    assert icra.state_valid([good.tolist()]).shape == (1,)


def test_shared_anchor_robot_single_calls(mixed_scene):
    """Two cables per anchor (the paper's arrangement): the shared-end code paths of the single
    calls agree with the batch calls and are sound against dense sampling."""
    import yaml
    from cdpr_model import RobotModel
    from cdpr_model.paths import config_path
    doc = yaml.safe_load(config_path("robot", "icra2021_8cable.yaml").read_text())
    doc["anchor_points"] = [doc["anchor_points"][j] for j in (0, 1, 1, 0, 4, 5, 5, 4)]   # cables of two corners share
    robot = RobotModel.from_dict(doc)
    scene = Scene(robot, mixed_scene.obstacles)
    assert scene.model.shared_b.sum() == 4
    rng = np.random.default_rng(5)
    n = 150
    p0 = rng.uniform([0.4, 0.4, 0.15], [3.2, 3.8, 1.8], (n, 3))
    d = rng.normal(size=(n, 3))
    d *= 0.15 / np.linalg.norm(d, axis=1, keepdims=True)
    yaw0 = rng.uniform(-0.5, 0.5, n)
    a = pose_from_xyz_yaw(p0, yaw0)
    b = pose_from_xyz_yaw(p0 + d, yaw0 + np.where(rng.random(n) < 0.5, rng.uniform(-0.3, 0.3, n), 0.0))
    np.testing.assert_array_equal([scene.state_valid(p)[0] for p in a], scene.state_valid(a))
    got = np.array([scene.motion_valid(x, y) for x, y in zip(a, b)])
    np.testing.assert_array_equal(got, scene.motion_valid_batch(a, b))
    ts = np.linspace(0, 1, 301)
    dense_ok = np.array([scene.state_valid(interpolate_poses(x, y, ts)).all() for x, y in zip(a, b)])
    assert not np.any(got & ~dense_ok)
    assert 0.2 < got.mean() < 0.95
