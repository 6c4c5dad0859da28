"""Degenerate input: a defined result or a clear CdprError, never a numpy error or a silent NaN."""
from __future__ import annotations

import numpy as np
import pytest

from cdpr_model import CdprError, PoseError, RobotModel, SingularPoseError
from cdpr_model import margins as mg
from cdpr_model.poses import pose_from_xyz_yaw

from model_testlib import qhull_capacity, random_poses


@pytest.fixture(scope="module")
def regular_batch(robot):
    return random_poses(np.random.default_rng(9), 20, robot.frame_min + 0.5, robot.frame_max - 0.8, max_tilt=0.2)


BAD_POSES = {
    "nan": [1.8, 2.0, np.nan, 0, 0, 0, 1],
    "inf": [np.inf, 2.0, 1.0, 0, 0, 0, 1],
    "zero_quaternion": [1.8, 2.0, 1.0, 0, 0, 0, 0],
    "non_unit_quaternion": [1.8, 2.0, 1.0, 0, 0, 0, 2],
    "short": [1.8, 2.0, 1.0],
}


@pytest.mark.parametrize("name", list(BAD_POSES))
@pytest.mark.parametrize("api", ["margins", "capacity_margin", "dexterity_margin", "cable_lengths", "wrench_matrix"])
def test_bad_pose_raises_pose_error(robot, regular_batch, name, api):
    bad = np.asarray(BAD_POSES[name], dtype=float)
    for poses in ([bad] if bad.size != 7 else [bad, np.vstack([regular_batch, bad])]):
        with pytest.raises(PoseError) as err:
            getattr(robot, api)(poses)
        assert err.value.code == "BAD_POSE" and isinstance(err.value, CdprError)


def test_anchor_on_exit_point_raises_singular_pose(robot, regular_batch):
    pose = np.array([*(robot.exit_points[2] - robot.anchor_points[2]), 0, 0, 0, 1])
    for poses in (pose, np.vstack([regular_batch, pose])):
        for api in ("margins", "cable_lengths", "dexterity_margin"):
            with pytest.raises(SingularPoseError) as err:
                getattr(robot, api)(poses)
            assert err.value.code == "SINGULAR_POSE" and "B_3" in str(err.value)


@pytest.fixture(scope="module")
def top_anchored(robot):
    """The default robot with every anchor on the platform's top face (z = +0.10)."""
    anchors = robot.anchor_points.copy()
    anchors[:, 2] = 0.10
    return RobotModel.from_dict({
        "exit_points": robot.exit_points.tolist(), "anchor_points": anchors.tolist(),
        "frame": {"min": robot.frame_min.tolist(), "max": robot.frame_max.tolist()},
        "platform": {"size": robot.platform_size.tolist(), "mass": robot.mass},
        "tension": {"min": robot.t_min, "max": robot.t_max}})


def test_rank_deficient_wrench_matrix_at_ceiling(top_anchored, regular_batch):
    """Top face at the exit points' height: all cables horizontal, no vertical force and no
    moment about x or y (W has rank 3). γD = 0, γC = −dist(weight, affine hull of Z) = −m g."""
    robot = top_anchored
    top = robot.exit_points[0, 2] - robot.anchor_points[0, 2]
    pose = pose_from_xyz_yaw([1.8, 2.0, top])
    W = robot.wrench_matrix(pose)[0]
    assert np.linalg.matrix_rank(W) == 3
    for poses in (pose, np.vstack([regular_batch, pose])):
        ms = robot.margins(poses)
        assert all(np.all(np.isfinite(getattr(ms, f))) for f in ("capacity", "capacity_raw", "dexterity"))
        assert ms.dexterity[-1] == 0.0 and not ms.wrench_feasible[-1]
        assert ms.capacity_raw[-1] == pytest.approx(-robot.mass * robot.gravity, rel=1e-9)
        assert ms.wrench_feasible[:-1].all()
    assert robot.dexterity_margin(pose)[0] == 0.0


def test_near_rank_deficient_matches_qhull(top_anchored):
    """Approaching the ceiling (γD down to 1e-10): still the Qhull value, no NaN, γD decreasing."""
    robot = top_anchored
    top = robot.exit_points[0, 2] - robot.anchor_points[0, 2]
    zs = top - np.array([1e-1, 1e-2, 1e-3, 1e-4, 1e-6, 1e-8, 1e-9])
    poses = pose_from_xyz_yaw(np.column_stack([np.full(zs.size, 1.8), np.full(zs.size, 2.0), zs]))
    for batch in (robot.margins(poses), robot.margins(np.vstack([poses, poses]))):
        assert np.all(np.isfinite(batch.capacity_raw[:7])) and np.all(np.diff(batch.dexterity[:7]) < 0)
        assert batch.dexterity[6] > 0
        W = robot.wrench_matrix(poses)
        oracle = [qhull_capacity(w, robot.homogenized_task_wrenches(), robot.t_min, robot.t_max) for w in W]
        np.testing.assert_allclose(batch.capacity_raw[:7], oracle, rtol=1e-6)


def test_dependent_generators_are_skipped():
    """Two identical cables: every 5-subset containing both spans no facet; γC still equals Qhull."""
    rng = np.random.default_rng(4)
    robot = RobotModel.default()
    W = robot.wrench_matrix(random_poses(rng, 6, [1, 1, 0.5], [2.5, 3, 1.5], max_tilt=0.2))
    W[:, :, 7] = W[:, :, 6]
    tasks = robot.homogenized_task_wrenches()
    got = mg.hsm_capacity(W, tasks, robot.t_min, robot.t_max)
    oracle = [qhull_capacity(w, tasks, robot.t_min, robot.t_max) for w in W]
    np.testing.assert_allclose(got, oracle, rtol=1e-9, atol=1e-9)


def test_flat_and_zero_wrench_matrices():
    tasks = np.array([[0, 0, -50.0, 0, 0, 0]])
    zero = np.zeros((6, 8))
    assert mg.hsm_capacity(zero, tasks, 1, 86)[0] == pytest.approx(-50.0)
    assert mg.dexterity_of(zero)[0] == 0.0
    W = np.random.default_rng(1).normal(size=(6, 8))
    W[2] = 0.0                                                   # no force along z
    assert mg.hsm_capacity(W, tasks, 1, 86)[0] == pytest.approx(-50.0, rel=1e-12)
    assert mg.dexterity_of(W)[0] == 0.0


def test_kernel_input_errors():
    with pytest.raises(CdprError, match="shape"):
        mg.hsm_capacity(np.zeros((5, 8)), np.zeros(6), 1, 86)
    with pytest.raises(CdprError, match="NaN"):
        mg.hsm_capacity(np.full((6, 8), np.nan), np.zeros(6), 1, 86)
    with pytest.raises(CdprError, match="task"):
        mg.hsm_capacity(np.ones((6, 8)), np.zeros(5), 1, 86)
    with pytest.raises(CdprError, match="t_min < t_max"):
        mg.hsm_capacity(np.ones((6, 8)), np.zeros(6), 86, 1)
    with pytest.raises(CdprError, match="NaN"):
        mg.hsm_capacity(np.ones((6, 8)), [0, 0, np.nan, 0, 0, 0], 1, 86)


def test_empty_batches_give_empty_results(robot):
    empty = np.zeros((0, 7))
    for ws in ("full", "task"):
        ms = robot.margins(empty, wrench_space=ws)
        assert len(ms) == 0 and ms.capacity.shape == ms.dexterity.shape == (0,)
    assert robot.capacity_margin(empty).shape == (0,) and robot.dexterity_margin(empty).shape == (0,)
    assert robot.cable_lengths(empty).shape == (0, robot.num_cables)
    assert robot.wrench_matrix(empty).shape == (0, 6, robot.num_cables)
