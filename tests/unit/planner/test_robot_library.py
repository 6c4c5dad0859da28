"""Every robot of the library (config/robot/) plans on its own empty scenario, the smoothed
path passes the dense independent re-check (path_recheck: 5 mm, production collision model,
γC >= 0, frame box; the brute-force oracle on a stride of the samples), and the planned
trajectory executes on the virtual prototype (cdpr_controller_sim.run_trajectory, the controller
scaled to the robot) with real bounds: no fault, tensions inside [t_min, t_max] and near the
plan, tracking error, executed path vs planned path (margins, clearances, deviation)."""
from __future__ import annotations

import numpy as np
import pytest

from cdpr_model import Scene
from cdpr_model.robot_files import available_robots, load_robot

import path_recheck as pr

LIBRARY = {"cogiro": "cogiro_empty", "ipanema1": "ipanema1_empty", "caroca": "caroca_empty",
           "icra2021_8cable": "empty", "icra2021_8cable_fast": "empty",
           "nist_robocrane": "nist_robocrane_empty", "fast": "fast_empty"}
#: Planner settings per robot: the 1 kg RoboCrane's cables carry 2..5 N of t_max = 1000 N, under
#: the default band scaled by t_max (5.8 N): absolute margins (config/robot/nist_robocrane.yaml).
CONFIG = {"nist_robocrane": {"tension_margin_reference": 0.0, "tension_margin": 0.3, "tension_speed_margin": 0.0}}


def test_the_library_table_covers_every_robot_file():
    # planar robots (margins and workspace maps only) are not planned
    assert sorted(LIBRARY) == sorted(r for r in available_robots() if not load_robot(r).planar)


@pytest.fixture(scope="module")
def planned():
    """One plan per robot (seed 1), shared by the planning and the execution tests."""
    from cdpr_planner import AfgRrtStar, PlannerConfig
    cache: dict[str, tuple] = {}

    def plan(name: str):
        if name not in cache:
            robot = load_robot(name)
            scene = Scene.load(LIBRARY[name], robot)
            cfg = PlannerConfig().with_changes(**CONFIG.get(name, {}))
            res = AfgRrtStar(robot, scene, cfg).plan(scene.start, scene.goal, seed=1, time_limit=60.0)
            cache[name] = (robot, scene, cfg, res)
        return cache[name]
    return plan


@pytest.mark.parametrize("name", sorted(LIBRARY))
def test_library_robot_plans_on_its_empty_scenario(name, planned):
    robot, scene, _, res = planned(name)
    dense = pr.assert_plan_rechecks(robot, scene, res)
    oracle = pr.recheck_path(robot, scene, dense[::25], step=1.0)
    assert oracle.oracle_invalid == 0, oracle
    # the trajectory reproduces the path's cable lengths (loop closure of the same robot)
    traj = res.trajectory
    np.testing.assert_allclose(traj.positions, robot.cable_lengths(traj.poses), atol=1e-9)


@pytest.mark.parametrize("name", sorted(LIBRARY))
def test_library_robot_executes_its_plan_in_simulation(name, planned):
    from cdpr_controller_sim import ControllerConfig, run_trajectory
    from cdpr_controller_sim.results import clearance_metric
    robot, scene, cfg, res = planned(name)
    assert res.success, res.message
    traj = res.trajectory
    out = run_trajectory(robot, scene, traj, ControllerConfig.default())
    assert out.success and not out.faults, [f.label for f in out.faults]
    assert out.feedforward_infeasible_points == 0
    # Bounds: measured values (docs/results.md "Library robots in simulation") with headroom.
    # The fast-winch robot moves 4x faster (2 m/s, 8 m/s²): errors grow with the tension rates.
    fast = float(np.max(robot.cable_max_speed)) > 0.5
    rms_max, err_max, dev_max, follow = (3e-4, 1.5e-3, 2.5e-3, 0.05) if fast else (3e-5, 1.5e-4, 3e-4, 0.006)
    # FAST (30 t on 270 m cables, the controller scaled by t_max only): 0.88 / 6.3 mm RMS / max,
    # 2.6 mm deviation, tensions within 0.56 % of t_max of the plan (measured, seed 1)
    rms_max, err_max, dev_max, follow = {"fast": (1.5e-3, 1e-2, 5e-3, 0.01)}.get(name, (rms_max, err_max, dev_max, follow))
    assert out.tracking_error_rms <= rms_max and out.tracking_error_max <= err_max
    # tensions: inside the robot's bounds, above half the planning margin, close to the plan
    margin, _ = cfg.tension_margins(robot)
    assert robot.t_min + 0.5 * margin <= out.min_tension <= out.max_tension <= robot.t_max
    k = np.clip(np.searchsorted(traj.times, out.log_times), 0, traj.times.size - 1)
    ran = out.log_times <= traj.times[-1]
    gap = np.abs(out.log_tensions[ran] - traj.efforts[k[ran]]).max()
    assert gap <= follow * robot.t_max, f"executed tensions {gap:.2f} N from the plan"
    # executed vs planned path: the same margins and clearances up to the sub-mm deviation
    cmp_ = out.comparison
    assert cmp_ is not None and cmp_.valid and cmp_.max_position_deviation <= dev_max
    executed = robot.margins(out.log_poses).capacity
    planned_cap = robot.margins(traj.poses).capacity
    assert executed.min() >= 0.0 and abs(executed.min() - planned_cap.min()) <= 1e-3
    assert clearance_metric(scene, out.log_poses).min() >= clearance_metric(scene, traj.poses).min() - 1e-3


def test_a_library_scenario_refuses_another_robot():
    from cdpr_model import ConfigError
    with pytest.raises(ConfigError) as err:
        Scene.load("cogiro_empty", load_robot(""))
    assert err.value.code == "SCENARIO_ROBOT_MISMATCH" and "robot_file: cogiro" in str(err.value)


def test_tension_margins_scale_with_the_robots_t_max():
    from cdpr_model import ConfigError
    from cdpr_planner import PlannerConfig
    cfg = PlannerConfig()
    assert cfg.tension_margins(load_robot("")) == (cfg.tension_margin, cfg.tension_speed_margin)   # 86 N
    s = 5000.0 / cfg.tension_margin_reference
    margin, beta = cfg.tension_margins(load_robot("cogiro"))
    assert margin == pytest.approx(s * cfg.tension_margin) and beta == pytest.approx(s * cfg.tension_speed_margin)
    absolute = cfg.with_changes(tension_margin_reference=0.0)
    assert absolute.tension_margins(load_robot("cogiro")) == (cfg.tension_margin, cfg.tension_speed_margin)
    with pytest.raises(ConfigError):
        cfg.with_changes(tension_margin_reference=-1.0)
    # the plan's tensions keep the scaled band on CoGiRo (t_min + 29 N at rest)
    robot = load_robot("cogiro")
    scene = Scene.load("cogiro_empty", robot)
    from cdpr_planner.timing import time_parameterize
    tr = time_parameterize(robot, np.vstack([scene.start, scene.start + [0.3, 0.2, 0.1, 0, 0, 0, 0]]),
                           tension_margin=margin, speed_margin=beta)
    assert tr.efforts.min() >= robot.t_min + margin - 1e-6 and tr.efforts.max() <= robot.t_max - margin + 1e-6
