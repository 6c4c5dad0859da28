"""Acceptance (issue 6): the default scenario's planned trajectory executed on the virtual
prototype by the cable-length PID, with the 50 Hz collision check of the scene running.

The trajectory is planned once per module (AFG-RRT*, fixed seed, first solution). Expected
values come from outside the simulator: the plan's own cable lengths and poses, the model's
kinematics (``robot.cable_lengths``), its margins, the scene's collision checker, and the
Kelvin–Voigt cable law applied to the logged state.
"""
from __future__ import annotations

import numpy as np
import pytest

from cdpr_model import Scene
from cdpr_controller_sim import COLLISION, ControllerConfig, run_trajectory

SEED = 1


@pytest.fixture(scope="module")
def scene(robot) -> Scene:
    return Scene.default(robot)


@pytest.fixture(scope="module")
def plan(robot, scene):
    from cdpr_planner import AfgRrtStar, PlannerConfig
    result = AfgRrtStar(robot, scene, PlannerConfig()).plan(scene.start, scene.goal, seed=SEED)
    assert result.success, f"the planner did not solve the default scenario (seed {SEED}): {result.message}"
    return result


@pytest.fixture(scope="module")
def config() -> ControllerConfig:
    cfg = ControllerConfig.default()
    assert cfg.faults.collision_check_rate > 0     # the run below must exercise the collision check
    return cfg


@pytest.fixture(scope="module")
def executed(robot, scene, plan, config):
    return run_trajectory(robot, scene, plan.trajectory, config)


def test_planned_trajectory_runs_to_the_goal_without_fault(scene, plan, executed):
    tr = plan.trajectory
    assert executed.success and executed.state_name == "SUCCEEDED", [f.label for f in executed.faults]
    assert executed.faults == []
    assert executed.sim_time == pytest.approx(tr.times[-1] - tr.times[0] + 0.5, abs=2e-3)
    final = executed.log_poses[-1]
    np.testing.assert_allclose(final[:3], tr.poses[-1, :3], atol=2e-3)
    assert np.linalg.norm(final[:3] - scene.goal[:3]) <= 0.15     # inside the planner's goal region


def test_cable_length_tracking_error_within_2mm_rms_5mm_max(robot, plan, executed):
    tr = plan.trajectory
    # encoder error as reported by the controller (λ_ref − λ at every 1 kHz step)
    assert executed.tracking_error_rms <= 2e-3
    assert executed.tracking_error_max <= 5e-3
    # geometric error recomputed here: the plan's cable lengths (linear in time between its
    # 100 Hz points) vs the model's lengths at the logged executed poses
    t = executed.log_times
    inside = t <= tr.times[-1] - tr.times[0]
    planned = np.column_stack([np.interp(t[inside], tr.times - tr.times[0], tr.positions[:, i])
                               for i in range(robot.num_cables)])
    err = planned - robot.cable_lengths(executed.log_poses[inside])
    assert inside.sum() > 500
    assert float(np.sqrt(np.mean(err ** 2))) <= 2e-3
    assert float(np.max(np.abs(err))) <= 5e-3
    assert executed.length_error_rms <= 2e-3 and executed.length_error_max <= 5e-3


def test_every_tension_inside_bounds(robot, config, executed):
    assert robot.t_min <= executed.min_tension <= executed.max_tension <= robot.t_max
    lt = executed.log_tensions
    assert np.all((lt >= robot.t_min) & (lt <= robot.t_max))
    # the logged tensions obey the cable law at the logged state: elastic part EA (l − λ)/λ
    # from the model's geometric lengths; the damping part C (l̇ − λ̇)/λ stays well below 0.5 N here
    lengths = robot.cable_lengths(executed.log_poses)
    lam = executed.log_lengths
    elastic = config.prototype.cable_ea * (lengths - lam) / lam
    np.testing.assert_allclose(lt, elastic, atol=0.5)


def test_no_collision_at_the_executed_poses(scene, executed):
    assert COLLISION not in executed.fault_codes
    poses = executed.log_poses
    assert poses.shape[0] > 800                              # 100 Hz over the whole run
    assert np.all(scene.state_valid(poses))
    # spot-check with the detailed query too (start, middle, end)
    for k in (0, poses.shape[0] // 2, poses.shape[0] - 1):
        assert scene.collisions(poses[k]) == []


def test_paper_comparison_executed_vs_planned(robot, scene, plan, executed):
    c = executed.comparison
    assert c is not None and c.valid and not c.notes
    assert c.max_position_deviation < 3e-3
    planned = robot.margins(plan.trajectory.poses)
    assert c.planned_mean_capacity == pytest.approx(float(np.mean(planned.capacity)), abs=3e-3)
    assert c.planned_mean_dexterity == pytest.approx(float(np.mean(planned.dexterity)), abs=3e-3)
    assert c.executed_mean_capacity == pytest.approx(c.planned_mean_capacity, abs=0.01)
    assert c.executed_mean_dexterity == pytest.approx(c.planned_mean_dexterity, abs=0.01)
    cl = scene.clearances(plan.trajectory.poses)
    assert c.planned_min_cable_obstacle_clearance == pytest.approx(float(np.min(cl.cable_obstacle)), abs=2e-3)
    assert c.planned_min_platform_obstacle_clearance == pytest.approx(float(np.min(cl.platform_obstacle)), abs=2e-3)
    for v in (c.executed_min_cable_obstacle_clearance, c.executed_min_platform_obstacle_clearance):
        assert 0.0 < v < 1.0
    assert abs(c.executed_min_cable_obstacle_clearance - c.planned_min_cable_obstacle_clearance) < 3e-3
    assert abs(c.executed_min_platform_obstacle_clearance - c.planned_min_platform_obstacle_clearance) < 3e-3
