"""Every TOPP-RA trajectory respects the cable limits between its samples and keeps its planned
tensions in the band (issue 22): checked densely, independently of cdpr_planner.timing, on a
wiggly 5 cm path whose smoothed time law exceeded them before the re-timing."""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from cdpr_model import Scene, pose_from_xyz_yaw
from cdpr_model.dynamics import cable_wrench_demand
from cdpr_controller_sim import ControllerConfig, run_trajectory
from cdpr_planner import timing as T
from cdpr_planner.timing import time_parameterize
from cdpr_planner.transition import pose_distance

MARGIN = 0.5


def _hermite_rates(tr, rate=5000.0):
    """Velocity and acceleration of the cubic Hermite interpolation of the samples (what the
    controller follows), at ``rate`` Hz, plus the sampled accelerations (own code)."""
    t = np.arange(0.0, tr.times[-1], 1.0 / rate)
    k = np.clip(np.searchsorted(tr.times, t, side="right") - 1, 0, tr.times.size - 2)
    h = (tr.times[k + 1] - tr.times[k])[:, None]
    x = (t - tr.times[k])[:, None] / h
    p0, p1 = tr.positions[k], tr.positions[k + 1]
    m0, m1 = tr.velocities[k] * h, tr.velocities[k + 1] * h
    v = (6 * x * (x - 1) * (p0 - p1) + (3 * x * x - 4 * x + 1) * m0 + (3 * x * x - 2 * x) * m1) / h
    a = ((12 * x - 6) * (p0 - p1) + (6 * x - 4) * m0 + (6 * x - 2) * m1) / h ** 2
    return v, np.vstack([a, tr.accelerations])


def _wiggle(bump=0.005):
    u = np.linspace(0.0, 1.0, 11)
    xyz = np.column_stack([1.8 + bump * np.sin(2 * np.pi * u), 3.6 + 0.05 * u, 0.101 + bump * np.sin(np.pi * u)])
    return pose_from_xyz_yaw(xyz, 0.0)


def _unchecked_law(robot, poses):
    """(path, s, ṡ, s̈ at 100 Hz) of the smoothed law before the dense check (the timing's internals)."""
    s = np.concatenate([[0.0], np.cumsum(pose_distance(poses[1:], poses[:-1], 0.25))])
    plat = T.PlatformPath(robot, s, poses)
    prof = T._Profile(robot, plat, np.asarray(robot.cable_max_speed) * 0.95,
                      np.asarray(robot.cable_max_acceleration) * 0.95, robot.t_min + MARGIN, robot.t_max - MARGIN,
                      0.01, 1.0)
    _, s_t, sd, sdd, _ = T._sample(prof.grid, prof.solve(), 100.0, 0.1)
    return plat, s_t, sd, sdd


def _first_pass(robot, poses):
    """Cable accelerations of the smoothed law before the dense check, max per cable."""
    plat, s_t, sd, sdd = _unchecked_law(robot, poses)
    _, dl, ddl = plat.cable_derivatives(s_t)
    return np.abs(ddl * (sd ** 2)[:, None] + dl * sdd[:, None]).max(axis=0)


@pytest.mark.parametrize("which", ["robot", "fast_robot"])
def test_trajectory_respects_the_limits_between_samples(request, which):
    robot = request.getfixturevalue(which)
    poses = _wiggle()
    tr = time_parameterize(robot, poses, tension_margin=MARGIN, speed_margin=1.0)
    v, a = _hermite_rates(tr)
    vmax, amax = np.asarray(robot.cable_max_speed), np.asarray(robot.cable_max_acceleration)
    assert np.all(np.abs(v) <= vmax * (1 + 1e-9)) and np.all(np.abs(a) <= amax * (1 + 1e-9))
    # planned tensions inside the margin band at every sample, balancing the dynamics demand
    assert tr.efforts.min() >= robot.t_min + MARGIN - 1e-6 and tr.efforts.max() <= robot.t_max - MARGIN + 1e-6
    # the controller accepts it with no tolerance on its limits, and executes it within [t_min, t_max]
    strict = ControllerConfig.default()
    strict = replace(strict, faults=replace(strict.faults, limit_tolerance=0.0))
    ex = run_trajectory(robot, Scene.default(robot), tr, strict)
    assert ex.success and ex.min_tension >= robot.t_min and ex.max_tension <= robot.t_max


def test_the_default_robot_case_needed_the_retiming(robot):
    """Without the dense check the smoothed law of this path exceeds 1 m/s² on some cable by > 5 %."""
    assert _first_pass(robot, _wiggle()).max() > 1.05 * float(np.max(robot.cable_max_acceleration))


def test_tension_stretch_is_exact(fast_robot):
    """The uniform stretch that tension_stretch returns makes the demand feasible in the band at
    those samples and one 1 % smaller does not (oracle: scipy's linprog at every sample)."""
    from scipy.optimize import linprog
    robot = fast_robot
    plat, s_t, sd, sdd = _unchecked_law(robot, _wiggle())
    k = T.tension_stretch(robot, plat, s_t, sd, sdd, robot.t_min + MARGIN, robot.t_max - MARGIN, 1.0)
    assert 1.0 < k < 2.0

    def feasible(scale):
        d1, d2 = plat.twist_derivatives(s_t)
        sd_k, sdd_k = sd / scale, sdd / scale ** 2
        pose = plat.pose(s_t)
        demand = cable_wrench_demand(robot, pose, d1 * sd_k[:, None], d1 * sdd_k[:, None] + d2 * (sd_k ** 2)[:, None])
        w = robot.wrench_matrix(pose, homogenized=False)
        ok = []
        for j in range(len(s_t)):
            band = (robot.t_min + MARGIN + sd_k[j] ** 2, robot.t_max - MARGIN - sd_k[j] ** 2)
            ok.append(linprog(np.zeros(8), A_eq=w[j], b_eq=demand[j], bounds=[band] * 8, method="highs").status == 0)
        return np.array(ok)
    assert not feasible(1.0).all()
    assert feasible(k * (1 + 1e-6)).all()
    assert not feasible(1.0 + 0.99 * (k - 1.0)).all()
