"""TOPP-RA timing under cable and tension limits (cdpr_planner.timing), checked independently:
the LP "some t in [t_min + margin, t_max − margin] gives W t = w_g − M ν̇ − C ν" (scipy linprog)
with ν, ν̇ from finite differences of the trajectory's own poses, the planned efforts against
the equilibrium, and the error code of a path that cannot be timed."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import linprog
from scipy.spatial.transform import Rotation

from cdpr_model import Scene, yaw_quaternion
from cdpr_model.dynamics import cable_wrench_demand
from cdpr_model import RobotModel
from cdpr_model.paths import config_path
from cdpr_model.robot_files import load_robot
from cdpr_planner import AfgRrtStar, PlanErrorCode, PlannerConfig, time_parameterize
from cdpr_planner.timing import TimingInfeasibleError
from cdpr_planner.transition import interpolate

MARGIN = PlannerConfig().tension_margin


def _fd_demand(robot, tr):
    """Cable wrench demand from the trajectory's poses alone: twists by finite differences."""
    t, x = tr.times, tr.poses
    v = np.gradient(x[:, :3], t, axis=0)
    rot = Rotation.from_quat(x[:, 3:])
    w = np.zeros((t.size, 3))
    w[1:-1] = (rot[2:] * rot[:-2].inv()).as_rotvec() / (t[2:] - t[:-2])[:, None]
    nu = np.hstack([v, w])
    nudot = np.gradient(nu, t, axis=0)
    return cable_wrench_demand(robot, x, nu, nudot)


def _lp_feasible(w_mat, wrench, lo, hi):
    res = linprog(np.zeros(w_mat.shape[1]), A_eq=w_mat, b_eq=wrench, bounds=[(lo, hi)] * w_mat.shape[1],
                  method="highs")
    return res.status == 0


@pytest.mark.parametrize("which", ["robot", "fast_robot"])
def test_lp_finds_tensions_within_the_margins_at_200_points(request, plan_default, which):
    robot = request.getfixturevalue(which)
    tr = plan_default(robot, 1).trajectory
    lo, hi = robot.t_min + MARGIN, robot.t_max - MARGIN
    demand = _fd_demand(robot, tr)
    idx = np.unique(np.linspace(2, tr.times.size - 3, 200).round().astype(int))    # finite differences valid
    assert idx.size == 200
    w_mats = robot.wrench_matrix(tr.poses[idx], homogenized=False)
    bad = [k for k, i in enumerate(idx) if not _lp_feasible(w_mats[k], demand[i], lo, hi)]
    assert bad == [], f"{len(bad)} of 200 points have no tensions in [{lo}, {hi}] N, e.g. t = {tr.times[idx[bad[0]]]:.3f} s"
    # the trajectory's planned tensions (efforts) balance that same demand, inside the margins
    eff = tr.efforts[idx]
    assert np.all(eff >= lo - 1e-9) and np.all(eff <= hi + 1e-9)
    # (finite differences of 100 Hz poses smear the few curvature jumps of the path: percentile)
    resid = np.einsum("nij,nj->ni", w_mats, eff) - demand[idx]
    assert np.percentile(np.linalg.norm(resid[:, :3], axis=1), 95) < 0.02 * robot.mass * robot.gravity   # N
    assert np.percentile(np.linalg.norm(resid[:, 3:], axis=1), 95) < 0.005 * robot.mass * robot.gravity  # N m


def test_trajectory_carries_efforts_and_respects_the_cable_limits(fast_robot, plan_default):
    tr = plan_default(fast_robot, 2).trajectory
    assert tr.efforts.shape == tr.positions.shape
    np.testing.assert_allclose(tr.positions, fast_robot.cable_lengths(tr.poses), atol=1e-12)
    vmax, amax = fast_robot.cable_max_speed, fast_robot.cable_max_acceleration
    dt = np.diff(tr.times)
    v_fd = np.diff(tr.positions, axis=0) / dt[:, None]
    assert np.all(np.abs(v_fd) <= 1.01 * vmax)
    assert np.all(np.abs(np.diff(v_fd, axis=0) / dt[1:, None]) <= 1.05 * amax)
    assert np.all(tr.velocities[0] == 0) and np.all(tr.velocities[-1] == 0)


def test_fast_winches_the_tension_bounds_cost_time(fast_robot, plan_default):
    """Same paths, kinematic-only vs TOPP-RA timing: the dynamics make the fast robot slower,
    while on the slow default robot the cable limits dominate (durations within 2 %, + smoothing)."""
    for seed in (1, 2, 3):
        res = plan_default(fast_robot, seed)
        kin = time_parameterize(fast_robot, res.smoothed_path, method="kinematic")
        assert res.trajectory.duration > kin.duration + 0.05
        assert res.trajectory.duration < 1.5 * kin.duration
        # the kinematic law asks for tensions no cable can give: its best distribution misses the equilibrium
        demand = _fd_demand(fast_robot, kin)
        w = fast_robot.wrench_matrix(kin.poses, homogenized=False)
        resid = np.linalg.norm(np.einsum("nij,nj->ni", w, kin.efforts) - demand, axis=1)
        assert resid.max() > 1.0


def test_margin_no_distribution_can_meet_is_timing_infeasible(robot):
    scene = Scene.default(robot)
    # at the start pose on the floor the best possible minimum tension is ≈ 2.07 N (docs/controller.md)
    path = interpolate(scene.start, np.array([1.8, 0.8, 0.4, *yaw_quaternion(0.0)]), np.linspace(0, 1, 60))
    with pytest.raises(TimingInfeasibleError, match="at rest at s = 0.000"):
        time_parameterize(robot, path, tension_margin=1.5)
    assert time_parameterize(robot, path, tension_margin=1.0).duration > 0
    # the planner refuses the start up front (a rest-to-rest trajectory must hold it in the band)
    res = AfgRrtStar(robot, scene, PlannerConfig(tension_margin=1.5)).plan(scene.start, scene.goal, seed=1)
    assert not res.success and res.error_code == PlanErrorCode.START_NOT_WRENCH_FEASIBLE
    assert "at rest with tensions in [2.5, 84.5] N" in res.message and res.trajectory is None
    assert res.stats.iterations == 0
    # the planner's end-point check is the timing's own rest check: margin 1.0 holds both ends
    from cdpr_planner.timing import rest_excess
    assert rest_excess(robot, np.stack([scene.start, scene.goal]), 1.0).max() <= 0 < rest_excess(robot, scene.start, 1.5)[0]


def test_kinematic_method_keeps_the_old_timing(robot):
    path = interpolate(np.array([1.0, 1.0, 0.5, *yaw_quaternion(0.0)]), np.array([2.5, 3.0, 1.5, *yaw_quaternion(0.3)]),
                       np.linspace(0, 1, 300))
    kin = time_parameterize(robot, path, method="kinematic")
    new = time_parameterize(robot, path)
    # the slow winches dominate: same duration up to the smoothing window and the grid
    assert abs(new.duration - (kin.duration + PlannerConfig().timing_smoothing)) < 0.02 * kin.duration
    with pytest.raises(Exception, match="method"):
        time_parameterize(robot, path, method="magic")


def test_fast_robot_is_picked_by_name_with_only_the_winches_changed(robot):
    fast = load_robot("icra2021_8cable_fast")        # what robot_file:=icra2021_8cable_fast loads
    assert fast.name == "icra2021_8cable_fast"
    np.testing.assert_array_equal(fast.cable_max_speed, 2.0)
    np.testing.assert_array_equal(fast.cable_max_acceleration, 8.0)
    for name in ("exit_points", "anchor_points", "inertia", "center_of_mass"):
        np.testing.assert_array_equal(getattr(fast, name), getattr(robot, name))
    assert (fast.mass, fast.t_min, fast.t_max) == (robot.mass, robot.t_min, robot.t_max)


def test_robot_with_exit_pulleys_gets_consistent_speeds():
    """CAROCA has swivelling exit pulleys: lengths come from the model, speeds match them."""
    import yaml
    doc = yaml.safe_load(config_path("robot", "caroca.yaml").read_text())
    doc["pulleys"]["enabled"] = True
    robot = RobotModel.from_dict(doc, source="caroca with pulleys")
    assert robot.pulleys is not None
    c = 0.5 * (robot.frame_min + robot.frame_max)
    a = np.array([c[0] - 0.4, c[1] - 0.8, c[2] - 0.3, *yaw_quaternion(0.0)])
    b = np.array([c[0] + 0.4, c[1] + 0.8, c[2] + 0.2, *yaw_quaternion(0.2)])
    tr = time_parameterize(robot, interpolate(a, b, np.linspace(0, 1, 200)))
    np.testing.assert_allclose(tr.positions, robot.cable_lengths(tr.poses), atol=1e-12)
    v_fd = np.diff(tr.positions, axis=0) / np.diff(tr.times)[:, None]
    mid = 0.5 * (tr.velocities[:-1] + tr.velocities[1:])
    assert np.max(np.abs(mid - v_fd)) < 0.02 * np.max(robot.cable_max_speed)
    assert np.all(np.abs(v_fd) <= 1.01 * robot.cable_max_speed)
