"""Finite but absurd poses (issue 10, item 1): a clear PoseError, never ZeroDivisionError, overflow or inf.

On the former main, margins at |x| ≳ 1.34e154 raised ZeroDivisionError (W all zeros after the
squares overflowed) and cable_lengths at (1e308, 1e308, 1e308) returned inf.
"""
from __future__ import annotations

import warnings

import numpy as np
import pytest

from cdpr_model import PoseError, PoseOutOfRangeError
from cdpr_model.robot import MAX_POSE_OFFSET

ABSURD = [
    [1e308, 2.0, 1.0, 0, 0, 0, 1],
    [1e308, 1e308, 1e308, 0, 0, 0, 1],
    [1.8, -1e200, 1.0, 0, 0, 0, 1],
    [1.8, 2.0, 1.4e154, 0, 0, 0, 1],
    [1e10, 2.0, 1.0, 0, 0, 0, 1],
]
APIS = ["margins", "capacity_margin", "dexterity_margin", "cable_lengths", "cable_directions",
        "wrench_matrix", "anchor_positions"]


@pytest.mark.parametrize("pose", ABSURD, ids=[f"{p[0]:.0e},{p[1]:.0e},{p[2]:.0e}" for p in ABSURD])
@pytest.mark.parametrize("api", APIS)
def test_absurd_pose_raises_pose_error(robot, pose, api):
    regular = np.vstack([robot.reference_pose] * 20)
    for poses in (np.array(pose), np.vstack([regular, pose]), np.vstack([regular[:3], pose])):
        with warnings.catch_warnings():
            warnings.simplefilter("error")                    # no overflow warning on the way
            with pytest.raises(PoseOutOfRangeError, match="far outside the frame") as err:
                getattr(robot, api)(poses)
        assert isinstance(err.value, PoseError) and err.value.code == "BAD_POSE"
    for ws in ("full", "task"):
        with pytest.raises(PoseOutOfRangeError):
            robot.margins(np.array(pose), wrench_space=ws)


def test_far_but_sane_poses_get_finite_margins(robot):
    """Up to the limit (1e3 frame diagonals) the margins are finite numbers, not errors."""
    diag = float(np.linalg.norm(robot.frame_max - robot.frame_min))
    xs = robot.frame_max[0] + np.array([1.0, 10.0, 100.0, 0.99 * MAX_POSE_OFFSET * diag])
    poses = np.column_stack([xs, np.full(4, 2.0), np.full(4, 1.0), np.zeros((4, 3)), np.ones(4)])
    for batch in (poses, poses[-1]):
        ms = robot.margins(batch)
        for field in ("capacity", "capacity_raw", "dexterity"):
            assert np.all(np.isfinite(getattr(ms, field)))
        assert not ms.wrench_feasible.any()
    assert np.all(np.isfinite(robot.cable_lengths(poses)))
