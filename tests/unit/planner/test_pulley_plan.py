"""With exit pulleys on, the planner plans on the pulley model (issue 15): its collision checks
(states and motions) start the cables at the moving leaving points, and the smoothed path passes
the dense re-check (path_recheck: 5 mm samples, each the per-pose exact check with the leaving
points, γC >= 0, frame box)."""
from __future__ import annotations

import numpy as np

from cdpr_model import RobotModel, Scene
from cdpr_model.pulleys import Pulleys

import path_recheck as pr


def test_plan_with_pulleys_passes_the_dense_pulley_recheck():
    from cdpr_planner import AfgRrtStar, PlannerConfig
    base = RobotModel.default()
    robot = base.with_pulleys(Pulleys.build(base.exit_points, [0.0, 0.0, 1.0], 0.03))
    scene = Scene.load("icra2021", robot)
    assert scene.model.robot.pulleys is not None
    res = AfgRrtStar(robot, scene, PlannerConfig()).plan(scene.start, scene.goal, seed=1, time_limit=90.0)
    pr.assert_plan_rechecks(robot, scene, res)
    path = res.smoothed_path
    # every segment is certified by the pulley motion check (whole motion, moving exits)
    assert scene.motion_valid_batch(path[:-1], path[1:]).all()
    # and the trajectory's cable lengths are the pulley model's (wrapped arc included)
    traj = res.trajectory
    np.testing.assert_allclose(traj.positions, robot.cable_lengths(traj.poses), atol=1e-9)
