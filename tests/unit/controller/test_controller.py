"""Closed-loop behaviour: static hold, tracking, faults, malformed trajectories, determinism."""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import pytest

from cdpr_model import pose_from_xyz_yaw
from cdpr_controller_sim.stopping import MIN_STOP_TIME
from cdpr_controller_sim import (COLLISION, MALFORMED_TRAJECTORY, OVER_TENSION, SLACK_CABLE, TRACKING_ERROR,
                                 CablePid, ControllerConfig, ControllerSimulation, PidGains, SimpleTrajectory,
                                 TrajectoryError, pose_trajectory, run_trajectory)


@pytest.fixture(scope="module")
def free_result(robot, free_trajectory, config):
    return run_trajectory(robot, None, free_trajectory, config)


# ----------------------------------------------------------------------------- static hold
def test_static_hold_settles_after_a_disturbance(robot, start_pose, config):
    sim = ControllerSimulation(robot, None, config)
    sim.hold(start_pose)
    nominal_ref = sim._hold_ref.copy()
    x = sim.proto.x.copy()
    x[2] -= 0.001                   # platform pushed 1 mm down: every cable stretched more
    x[7:10] = [0.01, -0.01, 0.0]    # and moving
    sim.proto.set_state(x)
    sim.advance(2.0)
    lam = sim.proto.free_lengths
    assert np.max(np.abs(nominal_ref - lam)) <= 0.5e-3
    # the platform is back where it was: geometric cable lengths within 0.5 mm, at rest
    np.testing.assert_allclose(sim.proto.cable_lengths, robot.cable_lengths(start_pose)[0], atol=0.5e-3)
    twist_2s = np.linalg.norm(sim.proto.x[7:13])
    sim.advance(1.0)
    assert np.linalg.norm(sim.proto.x[7:13]) < 0.5 * twist_2s    # the residual sway keeps decaying
    t = sim.proto.tensions
    assert np.all((t >= robot.t_min) & (t <= robot.t_max))


def test_static_hold_without_gravity_feedforward_integrator_takes_the_weight(robot, start_pose, config):
    cfg = replace(config, pid=replace(config.pid, gravity_feedforward=False, stretch_compensation=False))
    sim = ControllerSimulation(robot, None, cfg)
    sim.hold(start_pose)
    sim.advance(3.0)
    lam = sim.proto.free_lengths
    target = robot.cable_lengths(start_pose)[0]
    assert np.max(np.abs(target - lam)) <= 0.5e-3         # encoder error
    # integral action now carries the weight: torque ≈ ρ t for the actual tensions
    tens = sim.proto.tensions
    np.testing.assert_allclose(-sim.pid.gains.ki * sim.pid.integral, cfg.prototype.drum_radius * tens, atol=2e-3)


# ----------------------------------------------------------------------------- tracking
def test_free_trajectory_tracked_within_limits(robot, free_trajectory, free_result):
    res = free_result
    assert res.success, [f.label for f in res.faults]
    assert res.state_name == "SUCCEEDED"
    assert res.tracking_error_rms <= 2e-3
    assert res.tracking_error_max <= 5e-3
    assert res.length_error_rms <= 2e-3 and res.length_error_max <= 5e-3
    assert robot.t_min <= res.min_tension and res.max_tension <= robot.t_max
    assert np.all((res.log_tensions >= robot.t_min) & (res.log_tensions <= robot.t_max))
    # independent check of the executed path: final pose near the last waypoint (model kinematics)
    final = res.log_poses[-1]
    np.testing.assert_allclose(final[:3], free_trajectory.poses[-1, :3], atol=2e-3)
    assert res.sim_time == pytest.approx(free_trajectory.times[-1] + 0.5, abs=2e-3)


def test_comparison_of_executed_and_planned_paths(robot, free_trajectory, free_result):
    c = free_result.comparison
    assert c is not None and c.valid
    assert c.max_position_deviation < 5e-3
    planned = robot.margins(free_trajectory.poses)
    # planned means = margins of the trajectory's poses; the executed path (< 5 mm away) is close
    assert c.planned_mean_capacity == pytest.approx(float(np.mean(planned.capacity)), abs=2e-3)
    assert c.planned_mean_dexterity == pytest.approx(float(np.mean(planned.dexterity)), abs=2e-3)
    assert c.executed_mean_capacity == pytest.approx(c.planned_mean_capacity, abs=0.01)
    assert c.executed_mean_dexterity == pytest.approx(c.planned_mean_dexterity, abs=0.01)
    assert np.isnan(c.executed_min_cable_obstacle_clearance)      # no scene given


def test_determinism_same_input_same_output(robot, free_trajectory, config, free_result):
    again = run_trajectory(robot, None, free_trajectory, config, compare=False)
    assert np.array_equal(again.log_poses, free_result.log_poses)
    assert np.array_equal(again.log_tensions, free_result.log_tensions)
    assert again.tracking_error_rms == free_result.tracking_error_rms


# ----------------------------------------------------------------------------- faults
@pytest.fixture(scope="module")
def loose_config(config) -> ControllerConfig:
    # The fault trajectories change one cable but not the pose: accept the inconsistency.
    return replace(config, faults=replace(config.faults, trajectory_consistency_tolerance=0.2))


def test_commanding_a_cable_longer_raises_slack_and_stops(robot, start_pose, loose_config, cable_ramp):
    tr = cable_ramp(robot, start_pose, cable=4, delta=0.03)
    res = run_trajectory(robot, None, tr, loose_config, compare=False)
    assert not res.success and res.state_name == "FAULTED"
    assert res.faults[0].code == SLACK_CABLE
    assert res.faults[0].subject == "cable_5"
    assert res.faults[0].time < 1.0               # before the ramp ends
    # stopped safely: the reference was frozen, cable_5 stopped paying out at the fault
    fault_t = res.faults[0].time
    after = res.log_times > fault_t + 0.1
    paid = res.log_lengths[after, 4]
    assert np.ptp(paid) < 1e-3
    assert res.sim_time < tr.times[-1]


def test_violent_lift_raises_over_tension(robot, start_pose, config):
    """10 cm up in 0.1 s (peak 58 m/s²): the four near cables, carrying most of the weight, exceed t_max."""
    lift = pose_from_xyz_yaw(np.array([[1.8, 0.4, 0.1], [1.8, 0.4, 0.2]]))
    tr = pose_trajectory(robot, lift, 0.1, rate=1000.0)
    with pytest.raises(TrajectoryError, match="acceleration|speed"):     # the validator refuses it ...
        run_trajectory(robot, None, tr, config, compare=False)
    # ... so the fault monitor is tested with the robot's speed/acceleration checks off
    unlimited = replace(config, faults=replace(config.faults, limit_tolerance=float("inf")))
    res = run_trajectory(robot, None, tr, unlimited, compare=False)
    assert res.state_name == "FAULTED"
    assert res.faults[0].code == OVER_TENSION
    assert res.faults[0].subject in {"cable_1", "cable_2", "cable_3", "cable_4"}
    assert res.faults[0].value > robot.t_max
    assert res.faults[0].time < 0.05                  # during the acceleration phase


def test_commanding_a_cable_shorter_raises_over_tension(robot, loose_config, cable_ramp):
    """Shortening cable_3 of this suspended robot with the platform held still can only change
    the tensions along the null space of W (the weight does not change), and that null space
    pairs cable_3 with its crossed partner: the pull on 3 *and* 7 rises while 1 and 5 slacken
    by about as much. At t_max = 86 N cables 1 and 5 go slack long before (≈ 14 N rest
    tensions); with t_max lowered to 25 N the rising pair is over-tensioned first.

    Oracle, independent of the simulator: the quasi-static tension change Δt = N α with
    N α = K (J Δx − Δλ) (W Δt = 0, K = diag(EA/λ)), solved for (α, Δx) from the *measured*
    encoder changes Δλ with the model's Jacobian and the null space of its wrench matrix."""
    low = replace(robot, t_max=25.0)
    # The same prototype (winches, cables, gains) with a lower limit: no scaling to the robot's t_max.
    loose_config = replace(loose_config, scale_to_robot=False)
    pose = pose_from_xyz_yaw(np.array([1.8, 2.1, 1.2]))
    tr = cable_ramp(low, pose, cable=2, delta=-0.01)
    res = run_trajectory(low, None, tr, loose_config, compare=False)
    assert res.faults[0].code == OVER_TENSION
    assert res.faults[0].value > 25.0
    fault_t = res.faults[0].time
    # oracle: null space of W at the pose, cable stiffness EA/λ at the logged rest state
    w = robot.wrench_matrix(pose)[0]
    null = np.linalg.svd(w)[2][6:].T                          # (8, 2)
    ea = loose_config.prototype.cable_ea
    stiff = np.diag(ea / res.log_lengths[0])
    a = np.hstack([null, -stiff @ robot.jacobian(pose)[0]])   # unknowns (α, Δx)
    before = np.flatnonzero(res.log_times < fault_t - 0.005)
    for k in before[10::10]:
        dlam = res.log_lengths[k] - res.log_lengths[0]
        sol = np.linalg.lstsq(a, -stiff @ dlam, rcond=None)[0]
        predicted = null @ sol[:2]
        np.testing.assert_allclose(res.log_tensions[k] - res.log_tensions[0], predicted, atol=0.5)
    # per mm of shortening of cable_3 alone: which cables rise (the pair 3/7) and which fall (1/5)
    unit = np.zeros(8)
    unit[2] = -1e-3
    per_mm = null @ np.linalg.lstsq(a, -stiff @ unit, rcond=None)[0][:2]
    rising = {f"cable_{i + 1}" for i in np.flatnonzero(per_mm > 1.0)}
    assert "cable_3" in rising and len(rising) == 2             # the shortened cable and its partner
    assert res.faults[0].subject in rising
    last = res.log_tensions[before[-1]]
    assert all(last[int(c.split("_")[1]) - 1] > 23.0 for c in rising)   # both near the limit
    falling = np.flatnonzero(per_mm < -1.0)
    assert falling.size == 2 and np.all(last[falling] < res.log_tensions[0][falling] - 8.0)
    # motion stopped: the commanded shortening was frozen before its full 1 cm
    assert res.log_lengths[-1, 2] > res.log_lengths[0, 2] - 0.0095


def test_tracking_error_limit(robot, free_trajectory, config):
    cfg = replace(config, faults=replace(config.faults, tracking_error_limit=1e-6))
    res = run_trajectory(robot, None, free_trajectory, cfg, compare=False)
    assert res.faults[0].code == TRACKING_ERROR
    assert res.faults[0].value > 1e-6


@dataclass
class _Hit:
    label: str


class _CeilingScene:
    """A stand-in scene whose 'obstacle' is everything above z = 0.35 m."""

    def __init__(self):
        self.calls = 0

    def collisions(self, pose):
        self.calls += 1
        return [_Hit("platform/box_01")] if pose[2] > 0.35 else []


def test_collision_at_executed_pose_stops_motion(robot, free_trajectory, config):
    scene = _CeilingScene()
    res = run_trajectory(robot, scene, free_trajectory, config, compare=False)
    assert res.faults[0].code == COLLISION
    assert res.faults[0].label == "COLLISION platform/box_01"
    # first crossing of z = 0.35 m in the executed log; the 50 Hz check catches it within 20 ms
    crossing = res.log_times[np.argmax(res.log_poses[:, 2] > 0.35)]
    assert crossing - 0.011 <= res.faults[0].time <= crossing + 0.021
    assert scene.calls < res.steps / 10       # checked at ~50 Hz, not every step


class _CeilingSceneWithQuickCheck(_CeilingScene):
    """The same ceiling, plus the batched ``state_valid`` of cdpr_model.Scene."""

    def __init__(self, list_hits: bool = True):
        super().__init__()
        self.quick_calls = 0
        self.list_hits = list_hits

    def state_valid(self, poses):
        self.quick_calls += len(poses)        # poses checked (the compiled step batches a block's checks)
        return np.asarray(poses)[:, 2] <= 0.35

    def collisions(self, pose):
        return super().collisions(pose) if self.list_hits else []


def test_collision_check_uses_state_valid_and_lists_only_on_a_hit(robot, free_trajectory, config):
    scene = _CeilingSceneWithQuickCheck()
    res = run_trajectory(robot, scene, free_trajectory, config, compare=False)
    assert res.faults[0].code == COLLISION and res.faults[0].label == "COLLISION platform/box_01"
    crossing = res.log_times[np.argmax(res.log_poses[:, 2] > 0.35)]
    assert crossing - 0.011 <= res.faults[0].time <= crossing + 0.021
    assert scene.calls == 1                                  # the labelled query only once, at the hit
    # 50 Hz while running and, since the safe stop keeps monitoring, during the hold after it
    assert res.collision_checks == pytest.approx(res.sim_time * 50, abs=2)
    # the compiled step batches a block's checks and re-runs the block up to a hit: the poses
    # after the hit were checked too, not counted as checks
    assert scene.quick_calls >= res.collision_checks
    # the collision stop (at most collision_stop_time, at least MIN_STOP_TIME), then the hold
    stop = res.sim_time - res.faults[0].time - config.fault_hold_time
    assert MIN_STOP_TIME - 0.01 <= stop <= config.collision_stop_time + 0.01
    # if the two queries disagree the controller still stops (the safe side)
    res = run_trajectory(robot, _CeilingSceneWithQuickCheck(list_hits=False), free_trajectory, config, compare=False)
    assert res.faults[0].code == COLLISION and res.faults[0].subject == "scene"
    assert res.state_name == "FAULTED"


# ----------------------------------------------------------------------------- malformed
def _malformed(robot, tr):
    bad_names = replace(tr, joint_names=[f"c{i}" for i in range(8)])
    wrong_count = replace(tr, positions=tr.positions[:, :7], joint_names=list(robot.cable_names)[:7])
    times = tr.times.copy()
    times[5] = times[4]
    non_mono = replace(tr, times=times)
    pos = tr.positions.copy()
    pos[3, 2] = np.nan
    with_nan = replace(tr, positions=pos)
    empty = replace(tr, times=np.zeros(0), positions=np.zeros((0, 8)), velocities=np.zeros((0, 8)),
                    accelerations=np.zeros((0, 8)), poses=np.zeros((0, 7)))
    far = replace(tr, positions=tr.positions + 0.05)
    return {"wrong joint names": bad_names, "wrong joint count": wrong_count, "non-monotonic time": non_mono,
            "NaN in positions": with_nan, "empty": empty, "positions inconsistent with poses": far}


def test_malformed_trajectories_rejected_before_motion(robot, free_trajectory, config, start_pose):
    for reason, tr in _malformed(robot, free_trajectory).items():
        sim = ControllerSimulation(robot, None, config)
        sim.hold(start_pose)
        x0 = sim.proto.x.copy()
        with pytest.raises(TrajectoryError) as info:
            sim.load(tr)
        assert info.value.code == MALFORMED_TRAJECTORY
        assert reason.split()[0].lower() in info.value.reason.lower(), (reason, info.value.reason)
        assert sim.state == 0 and np.array_equal(sim.proto.x, x0)   # nothing moved


def test_trajectory_not_starting_at_current_pose_rejected(robot, free_trajectory, config):
    sim = ControllerSimulation(robot, None, config)
    sim.hold(pose_from_xyz_yaw(np.array([1.8, 2.0, 1.0])))
    with pytest.raises(TrajectoryError) as info:
        sim.load(free_trajectory)
    assert "start" in info.value.reason


def test_run_trajectory_raises_for_malformed(robot, free_trajectory, config):
    with pytest.raises(TrajectoryError):
        run_trajectory(robot, None, replace(free_trajectory, joint_names=["x"] * 8), config)


# ----------------------------------------------------------------------------- PID unit
def test_pid_saturation_and_anti_windup():
    gains = PidGains(kp=100.0, ki=1000.0, kd=0.0)
    pid = CablePid(gains, 2, 1e-3, torque_limit=1.0)
    e = np.array([-0.1, 0.0])              # cable 1 far too long -> wants to reel in hard
    for _ in range(100):
        tau = pid.update(e, np.zeros(2), np.array([0.5, 0.5]))
    assert tau[0] == 1.0 and pid.saturated[0]
    assert pid.integral[0] == pytest.approx(0.0)        # no wind-up while saturated
    assert tau[1] == pytest.approx(0.5)                 # pure feed-forward
    # unsaturated: τ = ff − (kp e + ki ∫e) exactly
    pid.reset()
    t1 = pid.update(np.array([1e-3, -2e-3]), np.zeros(2), np.zeros(2))
    np.testing.assert_allclose(t1, [-(0.1 + 1000 * 1e-6), 0.2 + 1000 * 2e-6])


def test_pid_command_from_references_and_measurements_is_the_pid_law():
    """command() takes [τ_ff, λ_ref, λ̇_ref] and [λ, λ̇]; checked against the law written out."""
    rng = np.random.default_rng(3)
    m, dt = 8, 1e-3
    gains = PidGains(kp=150.0, ki=1500.0, kd=3.0)
    pid = CablePid(gains, m, dt, torque_limit=4.0)
    integral = np.zeros(m)
    for _ in range(5):
        ff, ref = rng.uniform(0.1, 1.0, m), rng.uniform(1.0, 4.0, m)
        refd, lam_d = rng.normal(0, 0.1, m), rng.normal(0, 0.1, m)
        lam = ref + rng.normal(0, 1e-3, m)
        tau, e, emax = pid.command(np.concatenate([ff, ref, refd]), np.concatenate([lam, lam_d]))
        err = ref - lam
        integral = integral + err * dt
        expected = ff - (gains.kp * err + gains.ki * integral + gains.kd * (refd - lam_d))
        np.testing.assert_allclose(e, err, atol=1e-15)
        assert emax == pytest.approx(np.max(np.abs(err)), abs=1e-15)
        np.testing.assert_allclose(tau, expected, atol=1e-12)
        np.testing.assert_allclose(pid.integral, integral, atol=1e-15)
    # saturated: clipped at the limit, and the integrator of a winding-up cable is frozen
    before = pid.integral
    tau, _, _ = pid.command(np.concatenate([np.full(m, 10.0), np.full(m, 2.0), np.zeros(m)]),
                            np.concatenate([np.full(m, 2.001), np.zeros(m)]))
    assert np.all(tau == 4.0) and np.all(pid.saturated)
    np.testing.assert_array_equal(pid.integral, before)
