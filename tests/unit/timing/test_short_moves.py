"""Short moves from the floor executed in simulation (issue 22): the repro start + (5, 0, 0) cm,
seed 4 (planned min 1.5007 N, executed 0.807 N and four SLACK_CABLE before), and the fast robot's
5 cm move with a 7° turn (slack cables and a floor contact before)."""
from __future__ import annotations

import numpy as np
import pytest

from cdpr_model import Scene
from cdpr_controller_sim import SLACK_CABLE, ControllerConfig, run_trajectory
from cdpr_planner import AfgRrtStar, PlannerConfig

MARGIN = PlannerConfig().tension_margin
GOAL_TURN = [1.8, 3.65, 0.1, 0.0, 0.0, -0.062449946849029894, 0.9980480971068245]   # from (1.8, 3.6, 0.1)


def _plan_and_run(robot, start, goal, seed):
    scene = Scene.default(robot)
    res = AfgRrtStar(robot, scene, PlannerConfig()).plan(np.asarray(start, float), np.asarray(goal, float), seed=seed)
    assert res.success, res.message
    return res, run_trajectory(robot, scene, res.trajectory, ControllerConfig.default())


def _gap(tr, ex):
    inside = ex.log_times <= tr.duration
    planned = np.column_stack([np.interp(ex.log_times[inside], tr.times, tr.efforts[:, i]) for i in range(8)])
    return float(np.abs(ex.log_tensions[inside] - planned).max())


def test_repro_five_cm_from_the_default_start(robot):
    start = Scene.default(robot).start
    goal = start.copy()
    goal[0] += 0.05
    res, ex = _plan_and_run(robot, start, goal, seed=4)
    tr = res.trajectory
    assert tr.efforts.min() >= robot.t_min + MARGIN - 1e-6
    assert ex.success and SLACK_CABLE not in ex.fault_codes, ex.fault_codes
    # every control step of the run (min_tension) and the log stay in the margin band, and the
    # executed tensions follow the planned ones (6.2 N apart before: the stretch's rate was missing)
    assert ex.min_tension >= robot.t_min + 0.5 * MARGIN and ex.max_tension <= robot.t_max - MARGIN
    assert _gap(tr, ex) < 0.15
    # the optimizer leaves the straight 5 cm path alone (it added a 1.5 mm wiggle for +0.1 %)
    p = res.smoothed_path
    assert res.stats.path_length == pytest.approx(0.05, abs=1e-9)
    assert np.abs(p[:, 1:3] - start[1:3]).max() < 1e-9


def test_fast_robot_short_turn_from_the_floor(fast_robot):
    start = Scene.default(fast_robot).start.copy()
    start[:3] = [1.8, 3.6, 0.1]
    res, ex = _plan_and_run(fast_robot, start, GOAL_TURN, seed=1)
    tr = res.trajectory
    assert tr.efforts.min() >= fast_robot.t_min + MARGIN - 1e-6          # was 1.0 N (the fallback band)
    assert ex.success, ex.fault_codes
    assert ex.min_tension >= fast_robot.t_min and ex.max_tension <= fast_robot.t_max
    assert _gap(tr, ex) < 0.4
