"""Issue 26 items 1-2: every loop of the path optimizer is bounded by the request's
post-processing budget, whatever its parameters.

The assertions are on the optimizer's own report of *why* it stopped (``stopped_by``), on
counts and on the answer's code, never on a measured time; the only clocks are deadlines handed
to the code under test and generous timeouts against a hang.
"""
from __future__ import annotations

import time

import numpy as np
import pytest

from cdpr_model import RobotModel
from cdpr_model.errors import ConfigError
from cdpr_model.scene import Scene
from cdpr_planner import AfgRrtStar, PlannerConfig, make_objective
from cdpr_planner.optimize import (MAX_DENSE_PROBES, MAX_PROBES, MAX_WAYPOINTS, ClearanceProxy, _initial_waypoints,
                                   _probe_count, optimize_path)


@pytest.fixture(scope="module")
def base():
    """icra2021, seed 1, the paper pipeline's smoothed path (the optimizer's input)."""
    robot = RobotModel.default()
    scene = Scene.default(robot)
    planner = AfgRrtStar(robot, scene, PlannerConfig(time_limit=30.0, optimize=False))
    res = planner.plan(scene.start, scene.goal, seed=1)
    assert res.success, res.message
    return robot, scene, planner.validity_model(), res


def test_initial_waypoints_count_is_bounded_and_absurd_counts_are_refused(base):
    _, _, _, res = base
    path = res.smoothed_path
    for n in (1, 3, 17, MAX_WAYPOINTS):
        wp = _initial_waypoints(path, res.knots, n, "yaw")
        assert n <= wp.shape[0] <= max(n, min(2 * n, MAX_WAYPOINTS))
        # the waypoints lie on the path (lerp between its samples): within a chord of it
        d = np.min(np.linalg.norm(path[None, :, :3] - wp[:, None, :3], axis=2), axis=1)
        assert float(d.max()) < float(np.max(np.linalg.norm(np.diff(path[:, :3], axis=0), axis=1)))
    for n in (0, MAX_WAYPOINTS + 1, 1_000_000_000):
        with pytest.raises(ValueError, match="optimize_waypoints must be in"):
            _initial_waypoints(path, res.knots, n, "yaw")


def test_probe_count_is_finite_and_capped_for_any_step():
    assert _probe_count(2.0, 0.1, 10, MAX_PROBES) == 21              # ceil(2 / 0.1) + 1
    assert _probe_count(2.0, 1e-4, 10, MAX_PROBES) == MAX_PROBES
    assert _probe_count(2.0, 1e-300, 10, MAX_DENSE_PROBES) == MAX_DENSE_PROBES
    assert _probe_count(2.0, 0.0, 10, MAX_PROBES) == MAX_PROBES
    assert _probe_count(2.0, float("nan"), 10, MAX_PROBES) == MAX_PROBES
    assert _probe_count(2.0, 10.0, 10, MAX_PROBES) == 10             # at least
    assert _probe_count(2.0, 1e-4, 500, MAX_PROBES) == 500           # at least wins over the cap


def test_absurd_waypoint_count_is_a_clear_error_not_a_spin(base):
    robot, scene, vm, res = base
    with pytest.raises(ValueError, match=rf"optimize_waypoints must be in \[1, {MAX_WAYPOINTS}\], got 1000000000"):
        optimize_path(res.smoothed_path, vm, make_objective("combined"), knots=res.knots, n_waypoints=1_000_000_000)


@pytest.mark.parametrize("settings", [{"probe_step": 1e-4}, {"n_waypoints": 200}, {"probe_step": 1e-300}])
def test_optimizer_stops_at_its_deadline_with_a_feasible_answer(base, settings):
    """A deadline already near when the optimizer starts: it stops because of it (its own
    report), evaluates nothing after it but the bounded candidate checks, and what it returns
    is at most one candidate, the best feasible iterate, never a half-done step."""
    robot, scene, vm, res = base
    deadline = time.perf_counter() + 0.02
    out = optimize_path(res.smoothed_path, vm, make_objective("combined"), knots=res.knots,
                        clearance=ClearanceProxy(robot, scene), deadline=deadline, **settings)
    assert out.stopped_by == "deadline", (out.stopped_by, out.message)
    assert "deadline" in out.message
    assert len(out.candidates) <= 1
    for cand in out.candidates:                                   # start and goal kept
        np.testing.assert_array_equal(cand[0], res.smoothed_path[0])
        np.testing.assert_array_equal(cand[-1], res.smoothed_path[-1])


def test_should_stop_ends_the_iterations(base):
    robot, scene, vm, res = base
    out = optimize_path(res.smoothed_path, vm, make_objective("combined"), knots=res.knots,
                        should_stop=lambda: True)
    assert out.stopped_by == "deadline" and out.candidates == []


def test_without_a_deadline_the_solver_ends_it(base):
    robot, scene, vm, res = base
    out = optimize_path(res.smoothed_path, vm, make_objective("combined"), knots=res.knots,
                        clearance=ClearanceProxy(robot, scene))
    assert out.stopped_by in ("solver", "evaluations")
    assert out.candidates


#: flat name -> the OptimizeConfig field it sets
_OPT_FIELDS = {"optimize_probe_step": "probe_step", "optimize_waypoints": "n_waypoints"}


def _past_the_ranges(**fields) -> PlannerConfig:
    """A config with optimizer settings its ranges refuse (issue 26 item 3: the YAML check and
    the node's descriptors stop them first), set past the check as a library caller could: the
    optimizer's own bound must hold without the ranges (defence in depth)."""
    with pytest.raises(ConfigError, match="out of range"):
        PlannerConfig(time_limit=30.0, **fields)
    cfg = PlannerConfig(time_limit=30.0)
    for flat, value in fields.items():
        object.__setattr__(cfg.optimize, _OPT_FIELDS[flat], value)
    return cfg


@pytest.mark.parametrize("fields", [{"optimize_probe_step": 1e-4}, {"optimize_waypoints": 200},
                                    {"optimize_probe_step": 1e-4, "optimize_waypoints": 200}])
def test_plan_with_extreme_optimizer_settings_stops_at_the_budget(base, fields, monkeypatch):
    """issue 26 items 1-2 end to end: the optimize stage hands the post-processing budget to the
    optimizer. Its share is set to 0 here (the deadline is the stage's start: deterministic on
    a loaded machine), so settings that would take minutes stop at the first evaluation: the
    answer is SUCCESS, the path the unoptimized one, the stat says "deadline". A generous
    timeout guards against a hang only."""
    import cdpr_planner.stages.optimize as stage
    robot, scene, _, ref = base
    monkeypatch.setattr(stage, "OPTIMIZER_SHARE", 0.0)
    t0 = time.perf_counter()
    res = AfgRrtStar(robot, scene, _past_the_ranges(**fields)).plan(scene.start, scene.goal, seed=1)
    assert time.perf_counter() - t0 < 300.0                       # a hang guard, not a speed check
    assert res.success, res.message
    assert res.stats.optimizer_stopped_by == "deadline", res.stats
    assert not res.stats.optimized
    np.testing.assert_array_equal(res.smoothed_path, ref.smoothed_path)


def test_the_optimizer_gets_a_share_of_the_budget_not_all_of_it():
    import cdpr_planner.stages.optimize as stage
    assert 0.0 < stage.OPTIMIZER_SHARE < 1.0


def test_huge_waypoint_setting_in_a_plan_keeps_the_path_and_says_why(base):
    robot, scene, _, ref = base
    cfg = _past_the_ranges(optimize_waypoints=MAX_WAYPOINTS + 1)
    res = AfgRrtStar(robot, scene, cfg).plan(scene.start, scene.goal, seed=1)
    assert res.success, res.message
    assert not res.stats.optimized
    np.testing.assert_array_equal(res.smoothed_path, ref.smoothed_path)   # the unoptimized path
