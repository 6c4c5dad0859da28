"""The controller's tension feed-forward uses a trajectory's planned tensions (efforts)."""
from __future__ import annotations

import numpy as np
import pytest

from cdpr_model import pose_from_xyz_yaw
from cdpr_model.dynamics import cable_wrench_demand, distribute_tensions
from cdpr_controller_sim import ControllerConfig, TrajectoryError, pose_trajectory, run_trajectory
from cdpr_model.trajectory import CableTrajectory


def _with_efforts(tr, efforts):
    return CableTrajectory(tr.times, tr.positions, tr.velocities, tr.accelerations, tr.poses,
                           list(tr.joint_names), efforts)


@pytest.fixture(scope="module")
def slow_move(robot):
    a = pose_from_xyz_yaw(np.array([1.7, 2.0, 1.2]), 0.0)
    b = pose_from_xyz_yaw(np.array([1.9, 2.2, 1.25]), 0.1)
    return pose_trajectory(robot, np.vstack([a, b]), 4.0)


def test_executed_tensions_follow_the_planned_ones_not_the_controllers_own(robot, slow_move):
    tr = slow_move
    w = robot.wrench_matrix(tr.poses, homogenized=False)
    # quasi-static move: the equilibrium moved 8 N along the wrench matrix's null space, away
    # from the controller's own distribution (closest to the middle of the bounds)
    base = distribute_tensions(w, cable_wrench_demand(robot, tr.poses), robot.t_min, robot.t_max)
    basis = np.linalg.svd(w)[2][:, 6:, :]                      # (T, 2, 8): the 2-D null space
    e = np.array([-0.5, 0.0, 0.5, 0.0, -0.5, 0.0, 0.5, 0.0])     # cables 3, 7 up, 1, 5 down (docs/controller.md)
    null = np.einsum("tki,tk->ti", basis, basis @ e)            # its projection: smooth along the path
    planned = distribute_tensions(w, cable_wrench_demand(robot, tr.poses), robot.t_min, robot.t_max,
                                  t_ref=base.tensions + 8.0 * null)
    assert planned.feasible.all() and np.abs(planned.tensions - base.tensions).max() > 3.0
    own = run_trajectory(robot, None, tr, ControllerConfig.default())
    ex = run_trajectory(robot, None, _with_efforts(tr, planned.tensions), ControllerConfig.default())
    assert own.success and ex.success
    at = np.column_stack([np.interp(ex.log_times, tr.times, planned.tensions[:, i]) for i in range(8)])
    inside = ex.log_times <= tr.duration
    gap = np.abs(ex.log_tensions[inside] - at[inside]).max()
    assert gap < 0.5
    # and the controller's own distribution is measurably different
    assert np.abs(own.log_tensions[inside] - at[inside]).max() > 5 * gap


@pytest.mark.parametrize("bad, reason", [(-1.0, "negative effort"), (np.nan, "NaN in efforts")])
def test_bad_efforts_are_a_malformed_trajectory(robot, slow_move, bad, reason):
    eff = np.full(slow_move.positions.shape, 10.0)
    eff[3, 2] = bad
    with pytest.raises(TrajectoryError) as info:
        run_trajectory(robot, None, _with_efforts(slow_move, eff), ControllerConfig.default())
    assert info.value.reason == reason


def test_wrong_effort_shape_is_rejected(robot, slow_move):
    with pytest.raises(TrajectoryError) as info:
        run_trajectory(robot, None, _with_efforts(slow_move, np.ones((3, 8))), ControllerConfig.default())
    assert info.value.reason == "efforts shape"


def test_joint_space_trajectory_keeps_its_efforts(robot, slow_move):
    """What controller_node builds from a JointTrajectory message (effort = planned tensions)."""
    from cdpr_controller_sim.trajectory import trajectory_from_lengths
    eff = np.full(slow_move.positions.shape, 12.0)
    tr = trajectory_from_lengths(robot, slow_move.times, slow_move.positions, slow_move.velocities,
                                 slow_move.accelerations, list(slow_move.joint_names), slow_move.poses[0],
                                 efforts=eff)
    np.testing.assert_array_equal(tr.efforts, eff)
    np.testing.assert_allclose(tr.poses[:, :3], slow_move.poses[:, :3], atol=1e-6)
    plain = trajectory_from_lengths(robot, slow_move.times, slow_move.positions, slow_move.velocities,
                                    slow_move.accelerations, list(slow_move.joint_names), slow_move.poses[0])
    assert plain.efforts is None
