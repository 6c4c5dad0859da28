"""γC in the task wrench space (fx, fy, fz, mz: the planner's yaw-mode DoF) against a Qhull oracle.

The available wrench set there is the projection of the 6-D zonotope onto those rows: the
convex hull of the 2^m vertices W_task t, t ∈ {t_min, t_max}^m, computed here by Qhull in 4-D.
"""
from __future__ import annotations

import numpy as np
import pytest

from cdpr_model import CdprError, RobotModel
from cdpr_model import margins as mg

from model_testlib import perturbed_default, qhull_capacity, random_poses, random_robot

REL = 1e-9
ROWS = list(mg.TASK_ROWS)


def test_task_rows_are_fx_fy_fz_mz():
    assert mg.TASK_ROWS == (0, 1, 2, 5)
    assert mg.facet_count(8, 4) == 56 and mg.facet_count(8) == 56 and mg.facet_count(7, 4) == 35


@pytest.fixture(scope="module")
def task_cases():
    rng = np.random.default_rng(411)
    rows = []
    for m, kind, n in ((8, "default", 24), (8, "perturbed", 24), (8, "random", 12), (7, "perturbed", 24),
                       (9, "perturbed", 6)):
        robot = (RobotModel.default() if kind == "default" else
                 perturbed_default(rng, m) if kind == "perturbed" else random_robot(rng, m))
        lo, hi = robot.frame_min, robot.frame_max
        poses = np.vstack([random_poses(rng, n - n // 4, lo + [0.2, 0.2, 0.1], hi - [0.2, 0.2, 0.3], max_tilt=0.5),
                           random_poses(rng, n // 4, lo - 1.0, hi + 1.0, max_tilt=1.5)])
        W = robot.wrench_matrix(poses)[:, ROWS]
        tasks = robot.homogenized_task_wrenches()[:, ROWS]
        oracle = np.array([qhull_capacity(w, tasks, robot.t_min, robot.t_max) for w in W])
        rows.append((m, kind, robot, poses, W, tasks, oracle))
    return rows


def _close(got, want, rel=REL):
    err = np.abs(got - want) / np.maximum(np.abs(want), 1.0)
    assert err.max() <= rel, (int(err.argmax()), got[err.argmax()], want[err.argmax()], err.max())


def test_task_space_capacity_equals_qhull(task_cases):
    signs = np.concatenate([np.sign(c[6]) for c in task_cases])
    assert (signs > 0).sum() >= 20 and (signs < 0).sum() >= 10          # both sides are exercised
    for m, kind, robot, poses, W, tasks, oracle in task_cases:
        ms = robot.margins(poses, wrench_space="task")
        _close(ms.capacity_raw, oracle)
        _close(np.array([robot.margins(p, wrench_space="task").capacity_raw[0] for p in poses]), oracle)
        _close(robot.capacity_margin(poses, normalized=False, wrench_space="task"), oracle)
        _close(mg.hsm_capacity(W, tasks, robot.t_min, robot.t_max), oracle)
        np.testing.assert_allclose(ms.capacity * robot.capacity_normalization, ms.capacity_raw, rtol=1e-14)
        np.testing.assert_array_equal(ms.wrench_feasible, oracle >= 0)
        assert ms.wrench_space == "task"
        # γD is that of the full 6-D wrench matrix in both spaces.
        np.testing.assert_allclose(ms.dexterity, robot.margins(poses).dexterity, rtol=1e-12, atol=1e-15)


def test_task_space_margin_is_at_least_the_full_one(task_cases):
    """Projection: a ball around w_e inside Z projects onto a ball inside the projected set, so
    where the full margin is positive the task margin is at least as large."""
    checked = 0
    for m, kind, robot, poses, W, tasks, oracle in task_cases:
        full = robot.margins(poses).capacity_raw
        inside = full > 0
        assert np.all(oracle[inside] >= full[inside] * (1 - 1e-9))
        checked += int(inside.sum())
    assert checked >= 20


def test_task_space_batches_and_small_batches_agree(robot):
    rng = np.random.default_rng(3)
    poses = random_poses(rng, 300, robot.frame_min + 0.3, robot.frame_max - [0.3, 0.3, 0.4], max_tilt=0.4)
    full = robot.margins(poses, wrench_space="task")
    for lo, n in ((0, 1), (1, 16), (17, 40), (57, 243)):
        part = robot.margins(poses[lo:lo + n], wrench_space="task")
        np.testing.assert_allclose(part.capacity_raw, full.capacity_raw[lo:lo + n], rtol=1e-11, atol=1e-11)


def test_unknown_wrench_space_is_a_clear_error(robot):
    with pytest.raises(CdprError, match="wrench_space must be one of full, task") as err:
        robot.margins(robot.reference_pose, wrench_space="4dof")
    assert err.value.code == "BAD_WRENCH_SPACE"
    with pytest.raises(CdprError, match="wrench_space"):
        robot.capacity_margin(robot.reference_pose, wrench_space="")


def test_marginset_keeps_its_wrench_space(robot):
    ms = robot.margins(np.vstack([robot.reference_pose] * 3), wrench_space="task")
    assert ms[1:].wrench_space == "task" and len(ms[1:]) == 2
    assert robot.margins(robot.reference_pose).wrench_space == "full"


def test_normalized_capacity_is_not_a_bound(robot):
    """The paper's 2 r t_max does not bound γC on this layout: the measured 1.00005 at (1.89, 2.12, 2.30)."""
    from cdpr_model.poses import pose_from_xyz_yaw
    ms = robot.margins(pose_from_xyz_yaw([1.89, 2.12, 2.30]))
    assert ms.capacity[0] > 1.0
    assert ms.capacity_raw[0] == pytest.approx(ms.capacity[0] * 2 * robot.characteristic_length * robot.t_max)
