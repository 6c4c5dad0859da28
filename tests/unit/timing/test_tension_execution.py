"""Acceptance of issue 13 in simulation (cdpr_controller_sim.run_trajectory, the virtual
prototype with elastic cables and the cable-length PID): the executed tensions of planned
trajectories, against the robot's bounds, the planning margin and the planned tensions."""
from __future__ import annotations

import numpy as np
import pytest

from cdpr_model import Scene
from cdpr_controller_sim import SLACK_CABLE, ControllerConfig, run_trajectory
from cdpr_planner import PlannerConfig
from cdpr_planner.timing import time_parameterize

MARGIN = PlannerConfig().tension_margin


def _run(robot, trajectory):
    return run_trajectory(robot, Scene.default(robot), trajectory, ControllerConfig.default())


def _planned_at(tr, t):
    return np.column_stack([np.interp(t, tr.times, tr.efforts[:, i]) for i in range(tr.efforts.shape[1])])


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_default_robot_executes_within_the_margins_and_as_planned(robot, plan_default, seed):
    tr = plan_default(robot, seed).trajectory
    ex = _run(robot, tr)
    assert ex.success, ex.fault_codes
    lt = ex.log_tensions
    assert lt.shape[0] > 0.9 * 100 * tr.duration
    assert lt.min() >= robot.t_min + MARGIN and lt.max() <= robot.t_max - MARGIN
    assert ex.min_tension >= robot.t_min + MARGIN          # every 1 kHz step, not only the logged ones
    inside = ex.log_times <= tr.duration
    err = np.abs(lt[inside] - _planned_at(tr, ex.log_times[inside]))
    assert err.max() <= 0.10 * robot.t_max


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_fast_winches_kinematic_timing_goes_slack_the_new_one_does_not(fast_robot, plan_default, seed):
    res = plan_default(fast_robot, seed)
    old = time_parameterize(fast_robot, res.smoothed_path, method="kinematic")
    ex_old = _run(fast_robot, old)
    assert ex_old.min_tension < fast_robot.t_min and SLACK_CABLE in ex_old.fault_codes
    ex_new = _run(fast_robot, res.trajectory)
    assert ex_new.success, ex_new.fault_codes
    assert ex_new.min_tension >= fast_robot.t_min and ex_new.max_tension <= fast_robot.t_max
    inside = ex_new.log_times <= res.trajectory.duration
    err = np.abs(ex_new.log_tensions[inside] - _planned_at(res.trajectory, ex_new.log_times[inside]))
    assert err.max() <= 0.10 * fast_robot.t_max
    # the price of feasibility: a little longer than the kinematic-only law
    assert old.duration < res.trajectory.duration < 1.3 * old.duration
