"""The compiled 1 kHz step (stepjit.py) against the numpy loop (the oracle), whole runs.

Each scenario runs twice, ``step_backend="numpy"`` and ``"numba"``, from the same input; the
runs must take the same decisions at the same steps (end state, step count, faults with their
times and subjects, the log instants, the PID's saturation flags) and give the same states:
positions, quaternions and free lengths to ``TOL`` = 1e-12 (m; measured ≤ 2e-13), velocities and
free-length rates to ``TOL_RATE`` = 1e-11 (m/s, rad/s; measured ≤ 6e-12, 1.3e-13 in the runs
without a fault), tensions to the tension of a ``TOL`` length difference, ``EA·TOL/λ_min``
(≈ 4e-8 N; measured ≤ 7e-10 N), torques to ρ times that.

Why not the rates and tensions to 1e-12 as well: the two loops sum the same terms in another
order (numpy's BLAS products against per-cable code), so a cable length differs by an ulp
(4e-16 m at 3 m) now and then, and the stiff cable turns one ulp of length into EA·ulp/λ ≈
1e-11 N of tension and that, through the winch's 0.3 kg, into ~1e-13 m/s of λ̇ per step. The
differences stay at that level over whole runs (they do not grow), and faults, their steps and
every decision are identical. The scenarios cover the normal run, a slack
cable, an over-tension, the tracking-error limit, a collision and its stop, a commanded
stop, torque saturation, a robot with a full inertia matrix, and the node's chunked
``advance`` with holds between trajectories.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import pytest

from cdpr_model import pose_from_xyz_yaw
from cdpr_model.pulleys import Pulleys
from cdpr_controller_sim import ControllerConfig, ControllerSimulation, SimpleTrajectory, pose_trajectory, run_trajectory
from cdpr_controller_sim import stepjit

pytestmark = pytest.mark.skipif(not stepjit.AVAILABLE, reason="numba not installed or CDPR_SIM_JIT=0")

TOL = 1e-12          # m (and quaternion components)
TOL_RATE = 1e-11     # m/s, rad/s


@dataclass
class _Hit:
    label: str


class _Ceiling:
    """Everything above z = 0.35 m collides (state_valid + labelled collisions)."""

    def state_valid(self, poses):
        return np.asarray(poses)[:, 2] <= 0.35

    def collisions(self, pose):
        return [_Hit("platform/box_01")] if pose[2] > 0.35 else []


def _assert_twins(a, b, robot, config) -> None:
    assert (a.step_backend, b.step_backend) == ("numpy", "numba")
    assert a.state_name == b.state_name and a.steps == b.steps and a.sim_time == b.sim_time
    assert [(f.code, f.subject, f.time, f.detail) for f in a.faults] == \
        [(f.code, f.subject, f.time, f.detail) for f in b.faults]
    np.testing.assert_allclose([f.value for f in b.faults], [f.value for f in a.faults], rtol=1e-9, atol=TOL)
    np.testing.assert_array_equal(a.log_times, b.log_times)
    for name in ("log_poses", "log_lengths"):
        np.testing.assert_allclose(getattr(b, name), getattr(a, name), rtol=0, atol=TOL, err_msg=name)
    np.testing.assert_allclose(b.log_speeds, a.log_speeds, rtol=0, atol=TOL_RATE)
    cfg = ControllerConfig.default().for_robot(robot) if config is None else config.for_robot(robot)
    t_tol = cfg.prototype.cable_ea * TOL / float(np.min(a.log_lengths))
    np.testing.assert_allclose(b.log_tensions, a.log_tensions, rtol=0, atol=t_tol)
    np.testing.assert_allclose(b.log_torques, a.log_torques, rtol=0, atol=cfg.prototype.drum_radius * t_tol)
    np.testing.assert_allclose([b.min_tension, b.max_tension], [a.min_tension, a.max_tension], rtol=0, atol=t_tol)
    np.testing.assert_allclose([b.tracking_error_rms, b.tracking_error_max],
                               [a.tracking_error_rms, a.tracking_error_max], rtol=1e-9, atol=TOL)
    assert a.log_times.size > 10


def _both(robot, scene, tr, cfg, **kw):
    out = [run_trajectory(robot, scene, tr, cfg, compare=False, step_backend=b, **kw) for b in ("numpy", "numba")]
    _assert_twins(*out, robot, cfg)
    return out


def test_kernel_is_used_and_a_free_run_is_the_numpy_run(robot, free_trajectory, config):
    before = stepjit.calls["blocks"]
    a, b = _both(robot, None, free_trajectory, config)
    assert a.success and b.success
    assert stepjit.calls["blocks"] > before
    # the free run's own figures (not only agreement): tracked to sub-µm, tensions in the band
    assert b.tracking_error_rms < 1e-5 and robot.t_min <= b.min_tension <= b.max_tension <= robot.t_max


def test_slack_cable_fault_and_stop(robot, start_pose, config, cable_ramp):
    loose = replace(config, faults=replace(config.faults, trajectory_consistency_tolerance=0.2))
    a, b = _both(robot, None, cable_ramp(robot, start_pose, cable=4, delta=0.03), loose)
    assert b.faults[0].code == "SLACK_CABLE" and b.faults[0].subject == "cable_5"


def test_over_tension_with_saturation(robot, config):
    """10 cm up in 0.1 s with the torque limit at 1.2 N m: the PID saturates, the tracking error grows."""
    lift = pose_from_xyz_yaw(np.array([[1.8, 0.4, 0.1], [1.8, 0.4, 0.2]]))
    tr = pose_trajectory(robot, lift, 0.1, rate=1000.0)
    unlimited = replace(config, faults=replace(config.faults, limit_tolerance=float("inf")),
                        prototype=replace(config.prototype, torque_limit=1.2))
    sims = []
    for backend in ("numpy", "numba"):
        sim = ControllerSimulation(robot, None, unlimited, step_backend=backend)
        sim.hold(tr.poses[0])
        sim.load(tr)
        saturated = 0
        for _ in range(60):                                   # 1 ms at a time: the PID's flags each step
            sim.advance(sim.dt, stop_when_finished=False)
            saturated += int(sim.pid.saturated.sum())
        sim.advance(1.0)
        sims.append((sim.result(compare=False), saturated, sim.pid.integral))
    (a, sat_a, int_a), (b, sat_b, int_b) = sims
    _assert_twins(a, b, robot, unlimited)
    assert b.faults[0].code == "TRACKING_ERROR"
    assert sat_a == sat_b > 0                               # the torque limit was reached, the same steps
    np.testing.assert_allclose(int_b, int_a, rtol=0, atol=TOL)


def test_tracking_error_limit(robot, free_trajectory, config):
    cfg = replace(config, faults=replace(config.faults, tracking_error_limit=1e-6))
    a, b = _both(robot, None, free_trajectory, cfg)
    assert b.faults[0].code == "TRACKING_ERROR"


def test_collision_and_collision_stop(robot, free_trajectory, config):
    a, b = _both(robot, _Ceiling(), free_trajectory, config)
    assert b.faults[0].label == "COLLISION platform/box_01"
    assert a.collision_checks == b.collision_checks > 0


def test_full_inertia_robot(robot, free_trajectory, config):
    inertia = np.asarray(robot.inertia, dtype=np.float64) + np.array([[0, 0.01, 0.005], [0.01, 0, -0.004],
                                                                       [0.005, -0.004, 0]])
    tilted = replace(robot, inertia=inertia)
    a, b = _both(tilted, None, free_trajectory, config)
    assert b.success


def test_commanded_stop_holds_and_node_like_chunks(robot, free_trajectory, config):
    """The node's use: advance in 10 ms chunks, a stop half-way, hold, then a second trajectory."""
    runs = []
    for backend in ("numpy", "numba"):
        sim = ControllerSimulation(robot, _Ceiling(), config, step_backend=backend)
        sim.hold(free_trajectory.poses[0])
        sim.load(free_trajectory)
        for _ in range(150):
            sim.advance(0.01, stop_when_finished=False)
        sim.stop()
        for _ in range(150):
            sim.advance(0.01, stop_when_finished=False)
        first = sim.result(compare=False)
        x_first = sim.proto.x.copy()
        sim.hold(free_trajectory.poses[0])
        sim.load(free_trajectory)
        sim.advance(20.0)
        runs.append((first, x_first, sim.result(compare=False), sim.proto.x.copy(), sim.proto.time))
    (a1, xa1, a2, xa2, ta), (b1, xb1, b2, xb2, tb) = runs
    assert a1.state_name == "STOPPED"
    _assert_twins(a1, b1, robot, config)
    _assert_twins(a2, b2, robot, config)
    for xa, xb in ((xa1, xb1), (xa2, xb2)):
        pos = np.r_[0:7, 13:21]
        np.testing.assert_allclose(xb[pos], xa[pos], rtol=0, atol=TOL)
        np.testing.assert_allclose(xb, xa, rtol=0, atol=TOL_RATE)
    assert ta == tb


def test_pulley_plant_falls_back_to_numpy(robot, config):
    sim = ControllerSimulation(robot, None, config, plant=robot.with_pulleys(Pulleys.build(robot.exit_points, [0.0, 0.0, 1.0], 0.01)),
                              step_backend="numba")
    assert sim.step_backend == "numpy"


def test_unknown_backend_is_a_clear_error(robot, config):
    with pytest.raises(ValueError, match="unknown simulator step backend"):
        ControllerSimulation(robot, None, config, step_backend="fortran")


def test_recorded_check_poses_are_the_prototype_poses(robot, free_trajectory, config):
    """The poses the compiled step records for the batched collision checks are the prototype's
    own pose (VirtualPrototype.pose_of) of the state at those steps, to rounding."""
    seen = []

    class _Recorder(_Ceiling):
        def state_valid(self, poses):
            seen.append(np.array(poses))
            return super().state_valid(poses)

    sim = ControllerSimulation(robot, _Recorder(), config, step_backend="numba")
    sim.hold(free_trajectory.poses[0])
    sim.load(free_trajectory)                      # (its recovery check asks state_valid too)
    seen.clear()
    sim.advance(0.2)                               # one block: checks at steps 0, 20, ..., 180
    assert len(seen) == 1 and seen[0].shape == (10, 7)
    ref = ControllerSimulation(robot, None, config, step_backend="numpy")
    ref.hold(free_trajectory.poses[0])
    ref.load(free_trajectory)
    expected = []
    for _ in range(10):
        ref.advance(sim.dt, stop_when_finished=False)        # the state after step 20 j
        expected.append(ref.proto.pose_of(ref.proto.x))
        ref.advance(19 * sim.dt, stop_when_finished=False)
    np.testing.assert_allclose(seen[0], np.array(expected), rtol=0, atol=1e-14)


def test_log_halving_is_the_same(robot, free_trajectory, config, monkeypatch):
    """With the log capped at 150 rows the recording rate halves (twice) during the run, at the
    same rows in both loops (the compiled blocks stop at the cap; no batched checks near it)."""
    from cdpr_controller_sim import experiment
    monkeypatch.setattr(experiment, "MAX_LOG_SAMPLES", 150)

    class _Free(_Ceiling):
        def state_valid(self, poses):
            return np.ones(len(poses), dtype=bool)

    a, b = _both(robot, _Free(), free_trajectory, config)
    assert b.success and 75 <= b.log_times.size < 150
    # 8.5 s: 150 rows at 100 Hz, 75 more at 50 Hz, 75 at 25 Hz, the rest at 12.5 Hz
    assert np.diff(b.log_times).max() == pytest.approx(0.08)
