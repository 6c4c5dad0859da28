"""Path validity: the first invalid pose or motion, its arc length, time and reason, against
independent evaluations (per-pose collision lists, margins, hand-computed arc lengths)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from cdpr_model import PoseError, RobotModel, Scene, pose_from_xyz_yaw
from cdpr_model.errors import CdprError
from cdpr_model.path_validity import check_path, poses_from_lengths, remaining_valid
from cdpr_model.rotations import interpolate_poses
from cdpr_model.scene_ops import SceneOperation as Op, VersionedScene

OVER_THE_WALL = [[1.8, 0.4, 0.1], [1.8, 0.4, 0.85], [1.3, 1.6, 0.85], [1.3, 2.6, 0.85], [1.8, 3.6, 0.85],
                 [1.8, 3.6, 0.1]]


@pytest.fixture(scope="module")
def icra():
    return Scene.load("icra2021", RobotModel.default())


def dense(points, n=40):
    wps = pose_from_xyz_yaw(np.array(points, dtype=float), 0.0)
    return np.concatenate([interpolate_poses(a, b, np.linspace(0, 1, n))[:-1] for a, b in zip(wps[:-1], wps[1:])]
                          + [wps[-1:]])


def arc(poses, i):
    return float(np.sum(np.linalg.norm(np.diff(poses[: i + 1, :3], axis=0), axis=1)))


def test_a_valid_path_is_valid_everywhere(icra):
    path = dense(OVER_THE_WALL)
    got = check_path(icra, path)
    assert got.valid and got.reason == "" and got.first_invalid_index == 0
    assert got.poses_checked == len(path) and got.motions_checked == len(path) - 1
    # independently: every pose free and wrench feasible, every motion free
    assert icra.state_valid(path).all() and (icra.robot.capacity_margin(path) >= 0).all()
    assert icra.motion_valid_batch(path[:-1], path[1:]).all()


def test_first_colliding_pose_is_found_with_its_pair_and_arc_length(icra):
    path = dense([[1.8, 0.4, 0.1], [1.8, 0.4, 0.85], [1.8, 3.6, 0.85]], n=60)      # straight into the stacks
    free = icra.state_valid(path)
    k = int(np.argmin(free))
    assert not free[k] and free[:k].all()
    # the motions before k may already fail: the first invalid thing is what counts
    mot = icra.motion_valid_batch(path[:-1], path[1:])
    first_motion = int(np.argmin(mot)) if not mot.all() else len(path)
    got = check_path(icra, path)
    assert not got.valid and got.kind == "collision"
    if first_motion < k:
        assert got.at == "motion" and got.first_invalid_index == first_motion
    else:
        assert got.at == "pose" and got.first_invalid_index == k
        labels = {h.label for h in icra.collisions(path[k])}
        assert got.pair in labels and got.reason.startswith("collision ")
    i = got.first_invalid_index
    assert got.first_invalid_arc_length == pytest.approx(arc(path, i), abs=1e-12)


def test_an_invalid_motion_between_free_poses(icra):
    """Two free poses on each side of the wall: the motion between them crosses it."""
    a = pose_from_xyz_yaw([1.8, 1.2, 0.6], 0.0)
    b = pose_from_xyz_yaw([1.8, 2.9, 0.6], 0.0)
    path = np.array([pose_from_xyz_yaw([1.8, 0.8, 0.6], 0.0), a, b])
    assert icra.state_valid(path).all()
    got = check_path(icra, path, capacity_threshold=None)
    assert not got.valid and got.at == "motion" and got.first_invalid_index == 1
    assert got.first_invalid_arc_length == pytest.approx(0.4)
    # the contact point: the first of 65 samples along the motion that collides (independently)
    s = interpolate_poses(a, b, np.linspace(0, 1, 65))
    j = int(np.argmin(icra.state_valid(s)))
    assert 0 < j < 64
    assert got.contact_arc_length == pytest.approx(0.4 + 1.7 * j / 64, abs=1e-9)
    assert got.pair in {h.label for h in icra.collisions(s[j])} and "along the motion 1 -> 2" in got.reason
    t = np.array([0.0, 2.0, 5.0])
    assert check_path(icra, path, capacity_threshold=None, times=t).first_invalid_time == pytest.approx(
        2.0 + 3.0 * j / 64)


def test_outside_the_frame(icra):
    path = dense([[1.8, 0.4, 0.85], [1.8, -0.5, 0.85]], n=20)
    got = check_path(icra, path)
    inside = icra.robot.inside_frame(path)
    assert not got.valid and got.kind in ("frame", "collision")
    # the platform's walls are met before its centre leaves the frame: the collision comes first
    assert got.first_invalid_index <= int(np.argmin(inside))
    centre_only = check_path(icra.replace_obstacles([]), np.array([path[0], [1.8, -0.5, 0.85, 0, 0, 0, 1]]),
                             capacity_threshold=None, start_index=1)
    assert centre_only.kind == "frame" and centre_only.at == "pose" and "outside the frame" in centre_only.reason


def test_capacity_threshold_at_poses_and_along_motions(icra):
    robot = icra.robot
    path = dense(OVER_THE_WALL)
    cap = robot.capacity_margin(path)
    thr = float(np.quantile(cap, 0.5))
    got = check_path(icra, path, capacity_threshold=thr)
    k = int(np.argmax(cap < thr))
    assert not got.valid and got.kind == "capacity"
    assert got.first_invalid_index <= k and ("along the motion" in got.reason) == (got.at == "motion")
    if got.at == "pose":
        assert got.first_invalid_index == k and f"{cap[k]:.4g}" in got.reason
    # a motion whose ends pass but whose middle does not: found by the samples along it
    a, b = path[0], path[1]
    mid = interpolate_poses(a, b, np.linspace(0, 1, 101))
    cm = robot.capacity_margin(mid)
    if cm[1:-1].min() < min(cm[0], cm[-1]):
        thr2 = 0.5 * (cm[1:-1].min() + min(cm[0], cm[-1]))
        g2 = check_path(icra, np.array([a, b]), capacity_threshold=thr2)
        assert not g2.valid and g2.at == "motion" and g2.kind == "capacity"


def test_trajectory_of_cable_lengths_goes_through_forward_kinematics(icra):
    robot = icra.robot
    path = dense(OVER_THE_WALL, n=30)
    lengths = robot.cable_lengths(path)
    names = list(reversed(robot.cable_names))                 # any joint order
    poses = poses_from_lengths(icra, names, lengths[:, ::-1], icra.start)
    np.testing.assert_allclose(poses, path, atol=1e-7)
    assert check_path(icra, poses).valid
    with pytest.raises(CdprError, match="joint names"):
        poses_from_lengths(icra, names[:-1] + ["cable_x"], lengths, icra.start)
    bad = lengths.copy()
    bad[3, 2] = math.nan
    with pytest.raises(CdprError, match="NaN"):
        poses_from_lengths(icra, robot.cable_names, bad, icra.start)
    with pytest.raises(CdprError, match="shape"):
        poses_from_lengths(icra, robot.cable_names, lengths[:, :3], icra.start)


def test_remaining_trajectory_after_a_scene_change():
    live = VersionedScene(Scene.load("icra2021", RobotModel.default()))
    path = dense(OVER_THE_WALL)
    times = np.arange(len(path)) * 0.05
    assert check_path(live.scene, path).valid
    # a box appears on the path ahead (but away from the platform's current pose)
    k = 120
    r = live.apply([Op.add({"id": "intruder", "shape": "box", "dimensions": [0.3, 0.3, 0.3],
                            "position": path[k, :3].tolist()})], platform_pose=path[10])
    assert r.applied and r.changed == ("intruder",)
    got = remaining_valid(live.scene, path, r.changed, start_index=10, times=times)
    full = check_path(live.scene, path, start_index=10, times=times)
    assert not got.valid and (got.first_invalid_index, got.at) == (full.first_invalid_index, full.at)
    assert "intruder" in got.pair and got.first_invalid_index < k
    assert got.first_invalid_arc_length == pytest.approx(arc(path, got.first_invalid_index) - arc(path, 10))
    assert 10 * 0.05 < got.first_invalid_time <= k * 0.05
    # from any start on, the check against the changed obstacle alone agrees with the full one
    for s0 in (0, 60, k, k + 30, len(path) - 20):
        a_ = remaining_valid(live.scene, path, r.changed, start_index=s0)
        b_ = check_path(live.scene, path, start_index=s0)
        assert (a_.valid, a_.first_invalid_index, a_.at) == (b_.valid, b_.first_invalid_index, b_.at)
    # removing it makes everything valid again (a removal invalidates nothing)
    r2 = live.apply([Op.remove("intruder")])
    assert remaining_valid(live.scene, path, r2.changed, start_index=10).valid and r2.changed == ()


def test_malformed_input(icra):
    with pytest.raises(PoseError):
        check_path(icra, np.array([[1.8, 0.4, math.nan, 0, 0, 0, 1]]))
    with pytest.raises(ValueError, match="times"):
        check_path(icra, dense(OVER_THE_WALL), times=[0.0, 1.0])
    with pytest.raises(ValueError, match="start_index"):
        check_path(icra, dense(OVER_THE_WALL), start_index=10 ** 6)


def test_the_broad_phase_of_remaining_valid_only_skips_what_cannot_touch(icra):
    """Poses and motions _may_touch calls far are free of every obstacle pair (motion checks on the
    same scene), so skipping them cannot hide an invalid one; and it does skip most of a path."""
    from cdpr_model.path_validity import _may_touch
    rng = np.random.default_rng(4)
    sub = icra.subset(["box_07", "box_12", "box_15"])
    p = np.cumsum(rng.normal(scale=0.03, size=(3000, 3)), axis=0) + [1.8, 2.0, 0.9]
    p = np.clip(p, [0.3, 0.3, 0.15], [3.3, 3.9, 2.2])
    yaw = np.cumsum(rng.normal(scale=0.01, size=3000))
    poses = pose_from_xyz_yaw(p, yaw)
    near_pose, near_motion = _may_touch(sub, poses)
    assert 0.05 < near_motion.mean() < 0.95
    ids = {"box_07", "box_12", "box_15"}
    for k in np.flatnonzero(~near_motion)[::7][:300]:
        for q in interpolate_poses(poses[k], poses[k + 1], np.linspace(0, 1, 6)):
            assert not any(x.second in ids for x in sub.collisions(q)), k
    for k in np.flatnonzero(~near_pose)[::7][:300]:
        assert not any(x.second in ids for x in sub.collisions(poses[k]))
    # and the near ones contain every colliding one
    hit = np.array([any(x.second in ids for x in sub.collisions(q)) for q in poses[::5]])
    assert hit.any() and near_pose[::5][hit].all()
