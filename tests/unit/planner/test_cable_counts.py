"""Cable counts other than 8 (issue 15: any m >= n + 1): the default robot with one cable removed
(m = 7) and with two added at the middle of the long top edges (m = 10) plan on the `empty`
scenario — the path passes the dense re-check — and the plans execute on the virtual prototype
without a fault, tensions inside [t_min, t_max], tracking at the library robots' bounds.
(The margins of m = 7, 8, 9 are checked against the Qhull oracle in tests/unit/model.)"""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from cdpr_model import RobotModel, Scene

import path_recheck as pr


def _variant(m: int) -> RobotModel:
    base = RobotModel.default()
    E, A = base.exit_points, base.anchor_points
    if m == 7:
        E, A = E[:7], A[:7]
    else:   # m = 10: exits at the middle of the two long top edges, anchors on the platform's +y side
        E = np.vstack([E, [[1.835, 0.0, 2.76], [1.835, 4.24, 2.76]]])
        A = np.vstack([A, [[0.0, 0.14, 0.1], [0.0, 0.14, 0.0]]])
    per_cable = {f.name: np.full(m, np.asarray(getattr(base, f.name)).ravel()[0]) for f in dataclasses.fields(base)
                 if f.name.startswith("cable_") and np.size(getattr(base, f.name)) == base.num_cables}
    return dataclasses.replace(base, exit_points=E, anchor_points=A, source=f"default robot, m = {m}", **per_cable)


#: m -> goal: m = 7 has a smaller wrench-feasible workspace than the scenario's goal needs
#: (γC = -0.32 there), so a far corner pose with γC > 0 is used
GOALS = {7: np.array([3.31, 3.5, 1.5, 0.0, 0.0, 0.0, 1.0]), 10: None}


@pytest.mark.parametrize("m", sorted(GOALS))
def test_other_cable_counts_plan_and_execute(m):
    from cdpr_controller_sim import ControllerConfig, run_trajectory
    from cdpr_planner import AfgRrtStar, PlannerConfig
    robot = _variant(m)
    assert robot.num_cables == m
    scene = Scene.load("empty", robot)
    goal = scene.goal if GOALS[m] is None else GOALS[m]
    ends = np.vstack([scene.start, goal])
    assert scene.state_valid(ends).all() and (robot.margins(ends).capacity > 0).all()
    res = AfgRrtStar(robot, scene, PlannerConfig()).plan(scene.start, goal, seed=1, time_limit=60.0)
    assert res.success, res.message
    check = pr.recheck_path(robot, scene, pr.dense_samples(res.smoothed_path, 0.005), step=1.0, use_oracle=False)
    assert check.passed, check
    traj = res.trajectory
    assert traj.positions.shape[1] == m
    np.testing.assert_allclose(traj.positions, robot.cable_lengths(traj.poses), atol=1e-9)
    out = run_trajectory(robot, scene, traj, ControllerConfig.default())
    assert out.success and not out.faults, [f.label for f in out.faults]
    assert robot.t_min <= out.min_tension <= out.max_tension <= robot.t_max
    assert out.tracking_error_rms <= 3e-5 and out.tracking_error_max <= 1.5e-4
    assert out.comparison is not None and out.comparison.max_position_deviation <= 3e-4
