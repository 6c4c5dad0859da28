"""Property-based (hypothesis) tests of the core entry points behind controller_node and
model_node (issue 10): whatever the input, the answer is a result that respects the robot's
limits or a documented error code — never another exception — and the next good input is
served.

Bounded: a fixed number of examples per property, no example database, deterministic seed
(``derandomize``), so the suite's run time does not drift.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cdpr_model import RobotModel
from cdpr_model.errors import CdprError
from cdpr_model.robot import MAX_POSE_OFFSET
from cdpr_controller_sim import (MALFORMED_TRAJECTORY, ControllerConfig, ControllerSimulation, SimpleTrajectory,
                                 TrajectoryError, pose_trajectory)

ROBOT = RobotModel.default()
CONFIG = ControllerConfig.default()
START = np.array([1.8, 0.4, 0.1, 0.0, 0.0, 0.0, 1.0])
START_LENGTHS = ROBOT.cable_lengths(START)[0]
#: Every ``TrajectoryError.reason`` the validator may give (docs/controller.md lists them).
REASONS = {
    "missing joint_names", "wrong joint names", "empty", "single point", "positions shape", "velocities shape",
    "accelerations shape", "NaN in times", "NaN in positions", "NaN in velocities", "NaN in accelerations",
    "non-monotonic time", "non-positive length", "poses shape", "bad pose", "duration over the cap",
    "length out of range", "speed over the limit", "acceleration over the limit", "positions inconsistent with poses",
    "does not start at current pose", "missing times", "missing positions", "missing velocities",
    "missing accelerations", "missing poses", "non-numeric times", "non-numeric positions",
    "non-numeric velocities", "non-numeric accelerations", "non-numeric poses",
}
for _n in range(20):
    REASONS.add(f"wrong joint count {_n} != 8")

PROPS = settings(max_examples=150, deadline=None, derandomize=True, database=None,
                 suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

wild = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                 st.sampled_from([0.0, -0.0, 1e-300, 1e154, 1e200, 1e308, -1e308, 2.0 ** 31 - 1]))
near = st.floats(-0.05, 0.05)


@st.composite
def trajectories(draw):
    """Mostly almost-valid trajectories from the start pose with one or two things broken."""
    n = draw(st.integers(0, 6))
    dt = draw(st.one_of(st.floats(1e-4, 5.0), st.sampled_from([0.0, -1.0, 1e9, 2.0 ** 31 - 1])))
    times = np.arange(n) * dt
    if n and draw(st.booleans()):
        times[draw(st.integers(0, n - 1))] = draw(wild)
    pos = START_LENGTHS[None, :] + np.array([[draw(near) * (k > 0) for _ in range(8)] for k in range(n)]).reshape(n, 8)
    if n and draw(st.booleans()):
        pos[draw(st.integers(0, n - 1)), draw(st.integers(0, 7))] = draw(wild)
    vel = np.zeros((n, 8)) if draw(st.booleans()) else np.zeros((0, 8))
    if vel.size and draw(st.booleans()):
        vel[draw(st.integers(0, n - 1)), draw(st.integers(0, 7))] = draw(wild)
    acc = np.zeros((n, 8))
    if n and draw(st.booleans()):
        acc[draw(st.integers(0, n - 1)), draw(st.integers(0, 7))] = draw(wild)
    names = draw(st.sampled_from([list(ROBOT.cable_names), list(reversed(ROBOT.cable_names)),
                                  list(ROBOT.cable_names)[:7], [f"winch_{i}" for i in range(8)],
                                  list(ROBOT.cable_names)[:7] + ["cable_1"]]))
    poses = np.repeat(START[None], n, axis=0)
    if n and draw(st.booleans()):
        poses[draw(st.integers(0, n - 1)), draw(st.integers(0, 6))] = draw(wild)
    return SimpleTrajectory(times=times, positions=pos, velocities=vel, accelerations=acc, poses=poses,
                            joint_names=names)


@pytest.fixture(scope="module")
def good():
    from cdpr_model import pose_from_xyz_yaw
    return pose_trajectory(ROBOT, np.vstack([START, pose_from_xyz_yaw(np.array([1.8, 0.6, 0.4]))]), 2.0, rate=50.0)


def test_controller_load_answers_a_checked_trajectory_or_a_documented_refusal(good):
    sim = ControllerSimulation(ROBOT, None, CONFIG)
    sim.hold(START)
    tried = {"accepted": 0, "refused": 0}

    @PROPS
    @given(tr=trajectories())
    def check(tr):
        sim.hold(START)
        x0 = sim.proto.x.copy()
        try:
            checked = sim.load(tr)
        except TrajectoryError as exc:
            assert exc.code == MALFORMED_TRAJECTORY and exc.reason in REASONS, (exc.reason, str(exc))
            assert sim.state == 0 and np.array_equal(sim.proto.x, x0)            # nothing moved
            tried["refused"] += 1
            return
        tried["accepted"] += 1
        # accepted: finite, within the duration cap and the robot's limits
        f = CONFIG.faults
        assert checked.duration <= f.max_trajectory_duration
        assert np.all(np.isfinite(checked.positions)) and np.all(np.isfinite(checked.velocities))
        assert np.all(np.abs(checked.velocities) <= ROBOT.cable_max_speed * (1 + f.limit_tolerance))
        assert np.all(np.abs(checked.accelerations) <= ROBOT.cable_max_acceleration * (1 + f.limit_tolerance))
        sim.advance(0.05, stop_when_finished=False)
        assert np.all(np.isfinite(sim.proto.x))

    check()
    assert tried["refused"] > 50 and tried["accepted"] > 0, tried
    # the next good trajectory is served
    sim.hold(START)
    sim.load(good)
    sim.advance(good.times[-1] + 1.0)
    assert sim.state == 2 and not sim.faults


@st.composite
def poses(draw):
    xyz = [draw(st.one_of(st.floats(-3.0, 8.0), wild, st.floats(-1e4, 1e4))) for _ in range(3)]
    q = draw(st.one_of(st.just([0.0, 0.0, 0.0, 1.0]),
                       st.lists(st.floats(-1, 1), min_size=4, max_size=4),
                       st.lists(wild, min_size=4, max_size=4)))
    return np.array(xyz + list(q), dtype=np.float64)


def test_model_evaluate_answers_finite_numbers_or_a_documented_error():
    """What model_node does for a pose (EvaluatePose, /cdpr/platform_pose): validate, lengths, margins."""
    counts = {"ok": 0, "error": 0}
    diag = float(np.linalg.norm(ROBOT.frame_max - ROBOT.frame_min))

    @PROPS
    @given(p=poses())
    def check(p):
        try:
            batch = ROBOT.checked_poses(p)
            lengths = ROBOT.cable_lengths(batch)
            ms = ROBOT.margins(batch[0])
        except CdprError as exc:
            assert exc.code in {"BAD_POSE", "SINGULAR_POSE"}, (exc.code, str(exc))
            counts["error"] += 1
            return
        counts["ok"] += 1
        outside = np.max(np.maximum(ROBOT.frame_min - batch[0, :3], batch[0, :3] - ROBOT.frame_max))
        assert outside <= MAX_POSE_OFFSET * diag
        assert np.all(np.isfinite(lengths)) and np.all(lengths >= 0)
        for v in (ms.capacity, ms.dexterity, ms.global_index):
            assert np.all(np.isfinite(v))

    check()
    assert counts["ok"] > 10 and counts["error"] > 10, counts
    np.testing.assert_allclose(ROBOT.cable_lengths(ROBOT.checked_poses(START))[0], START_LENGTHS)


def test_limits_of_a_config_with_checks_off_still_refuse_non_finite_numbers(good):
    off = replace(CONFIG, faults=replace(CONFIG.faults, limit_tolerance=float("inf")))
    sim = ControllerSimulation(ROBOT, None, off)
    sim.hold(START)
    vel = good.velocities.copy()
    vel[3, 3] = np.inf
    with pytest.raises(TrajectoryError) as info:
        sim.load(replace(good, velocities=vel))
    assert info.value.reason == "NaN in velocities"
