"""cdpr-go --replan's decisions without ROS (issue 23, Speed): reading the stop the controller
announces in its feedback, and whether the plan sent from the predicted rest pose may be executed
from the measured one. Oracles: quaternions built from known yaws, the robot model's cable lengths
and the controller's own trajectory start tolerance."""
from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from cdpr_bringup.go import (DEFAULT_REPLAN_PROFILE, REPLAN_PROFILES, REST_POSITION_TOLERANCE, REST_YAW_TOLERANCE,
                             parser, rest_mismatch, stop_notice, yaw_pose, yaw_pose_list)


def _q(yaw: float, tilt: float = 0.0) -> list[float]:
    """Quaternion [x, y, z, w] of a yaw about z after a tilt about x (R = Rz(yaw) Rx(tilt))."""
    cz, sz, cx, sx = math.cos(yaw / 2), math.sin(yaw / 2), math.cos(tilt / 2), math.sin(tilt / 2)
    return [cz * sx, sz * sx, sz * cx, cz * cx]


def _pose_msg(p: list[float]) -> SimpleNamespace:
    return SimpleNamespace(position=SimpleNamespace(x=p[0], y=p[1], z=p[2]),
                           orientation=SimpleNamespace(x=p[3], y=p[4], z=p[5], w=p[6]))


def test_yaw_projection_keeps_position_and_yaw():
    for yaw in (0.0, 0.3, -2.0, math.pi - 1e-3):
        p = yaw_pose(_pose_msg([1.0, 2.0, 0.5, *_q(yaw, tilt=0.02)]))
        assert p[:3] == [1.0, 2.0, 0.5] and p[3] == p[4] == 0.0
        assert math.atan2(p[5], p[6]) * 2 == pytest.approx(yaw, abs=1e-9)
        assert yaw_pose_list([1.0, 2.0, 0.5, *_q(yaw, tilt=0.02)]) == pytest.approx(p)


def test_the_rest_pose_check_and_its_tolerances():
    a = [1.8, 2.0, 1.0, *_q(0.1)]
    assert rest_mismatch(a, a) == ""
    near = [1.8 + 0.8 * REST_POSITION_TOLERANCE, 2.0, 1.0, *_q(0.1 + 0.8 * REST_YAW_TOLERANCE)]
    assert rest_mismatch(a, near) == ""
    far = [1.8, 2.0 + 1.5 * REST_POSITION_TOLERANCE, 1.0, *_q(0.1)]
    why = rest_mismatch(a, far)
    assert "3.0 mm" in why and "tolerance 2.0 mm" in why
    assert "10.0 mrad" in rest_mismatch(a, [*a[:3], *_q(0.1 + 2 * REST_YAW_TOLERANCE)])
    # yaw wraps: +π and -π are the same heading
    assert rest_mismatch([*a[:3], *_q(math.pi - 1e-4)], [*a[:3], *_q(-math.pi + 1e-4)]) == ""
    assert "not finite" in rest_mismatch(a, [math.nan, 2.0, 1.0, *_q(0.1)])


def test_the_rest_tolerance_keeps_the_new_trajectory_within_the_controllers_start_tolerance():
    """Moving the platform by the rest tolerances changes no cable by the controller's
    trajectory_start_tolerance (what it checks the new trajectory's first point against)."""
    from cdpr_controller_sim import ControllerConfig
    from cdpr_model import RobotModel, pose_from_xyz_yaw
    robot = RobotModel.default()
    limit = ControllerConfig.default().faults.trajectory_start_tolerance
    rng = np.random.default_rng(3)
    worst = 0.0
    for c in ([1.8, 2.0, 1.0], [0.5, 0.5, 0.3], [3.0, 3.5, 1.6]):
        base = pose_from_xyz_yaw(np.array(c), 0.2)
        for _ in range(50):
            d = rng.normal(size=3)
            moved = pose_from_xyz_yaw(np.array(c) + REST_POSITION_TOLERANCE * d / np.linalg.norm(d),
                                      0.2 + REST_YAW_TOLERANCE * rng.choice([-1.0, 1.0]))
            dl = np.abs(robot.cable_lengths(moved[None])[0] - robot.cable_lengths(base[None])[0])
            worst = max(worst, float(dl.max()))
    assert REST_POSITION_TOLERANCE <= worst < limit


def test_a_stop_is_read_from_the_feedback_only_when_announced():
    pose = _pose_msg([1.7, 1.8, 1.3, *_q(0.05, tilt=0.01)])
    fb = SimpleNamespace(state="STOPPING", stop_pose=pose, stop_remaining=0.42,
                         stop_reason="SCENE_CHANGED: scene changed: scene v3: obstacle 'box' ...", stop_scene_version=3)
    n = stop_notice(fb)
    assert n is not None and n.scene_changed and n.scene_version == 3 and n.remaining == 0.42
    assert n.rest_pose == pytest.approx(yaw_pose(pose))
    assert not stop_notice(SimpleNamespace(**{**fb.__dict__, "stop_reason": "CANCELED: canceled"})).scene_changed
    assert stop_notice(SimpleNamespace(**{**fb.__dict__, "state": "RUNNING"})) is None
    assert stop_notice(SimpleNamespace(**{**fb.__dict__, "stop_reason": ""})) is None
    assert stop_notice(SimpleNamespace(**{**fb.__dict__, "stop_pose": _pose_msg([0.0] * 7)})) is None
    assert stop_notice(SimpleNamespace(state="STOPPING")) is None       # a controller without the fields


def test_replan_profile_option():
    assert DEFAULT_REPLAN_PROFILE == "fast" and REPLAN_PROFILES["fast"]["objective"] == "length"
    assert REPLAN_PROFILES["same"] == {}
    assert parser().parse_args(["1", "2", "3", "--replan"]).replan_profile == "fast"
    assert parser().parse_args(["1", "2", "3", "--replan-profile", "same"]).replan_profile == "same"
    with pytest.raises(SystemExit):
        parser().parse_args(["1", "2", "3", "--replan-profile", "slow"])
