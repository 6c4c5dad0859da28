"""Goals of the controller, ROS-free (issue 20): result codes against the .action file, tolerance
resolution with FollowJointTrajectory's meaning (0 = default, > 0 = bound, < 0 = not checked),
and the supervisor's verdicts on synthetic samples."""
from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

from cdpr_controller_sim.execution import (GoalRefused, GoalTolerances, JointTolerance, ResultCode, Supervisor,
                                           Tolerances, refusal_code, resolve_tolerances)

NAMES = [f"cable_{i + 1}" for i in range(8)]
REPO = Path(__file__).resolve().parents[3]


def _defaults() -> GoalTolerances:
    return GoalTolerances(path=Tolerances.uniform(8, 0.01, 0.0, 0.0), goal=Tolerances.uniform(8, 0.005, 0.01, 0.0),
                          goal_time=0.5)


def test_result_codes_are_the_action_files_constants():
    text = (REPO / "src/cdpr_interfaces/action/FollowCableTrajectory.action").read_text()
    result = text.split("---")[1]
    consts = {m.group(1): int(m.group(2)) for m in re.finditer(r"^int32 ([A-Z_]+)=(-?\d+)", result, re.M)}
    assert consts == {c.name: int(c) for c in ResultCode}


def test_refusal_codes():
    assert refusal_code("wrong joint names") == ResultCode.INVALID_JOINTS
    assert refusal_code("wrong joint count 7 != 8") == ResultCode.INVALID_JOINTS
    assert refusal_code("missing joint_names") == ResultCode.INVALID_JOINTS
    for reason in ("ragged points", "negative time", "too many points", "speed over the limit", ""):
        assert refusal_code(reason) == ResultCode.INVALID_GOAL


def test_parameter_semantics_zero_is_not_checked():
    t = Tolerances.uniform(8, 0.01, 0.0, -1.0)
    assert np.all(t.position == 0.01) and np.all(np.isinf(t.velocity)) and np.all(np.isinf(t.acceleration))


def test_goal_tolerances_over_the_defaults():
    d = _defaults()
    out = resolve_tolerances(d, NAMES, [JointTolerance("cable_3", position=0.002, velocity=-1.0),
                                        JointTolerance("cable_5", position=0.0, acceleration=0.3)],
                             [JointTolerance("cable_1", position=-1.0)], 2.0)
    assert out.path.position[2] == 0.002 and out.path.position[4] == 0.01 and out.path.position[0] == 0.01
    assert math.isinf(out.path.velocity[2]) and out.path.acceleration[4] == 0.3
    assert math.isinf(out.goal.position[0]) and out.goal.position[1] == 0.005 and out.goal.velocity[0] == 0.01
    assert out.goal_time == 2.0
    same = resolve_tolerances(d, NAMES, [], [], 0.0)
    assert same.goal_time == 0.5 and np.array_equal(same.path.position, d.path.position)


@pytest.mark.parametrize("path, goal, gt, code, says", [
    ([JointTolerance("winch_1", 0.1)], [], 0.0, ResultCode.INVALID_JOINTS, "winch_1"),
    ([], [JointTolerance("cable_2", 0.1), JointTolerance("cable_2", 0.2)], 0.0, ResultCode.INVALID_JOINTS, "twice"),
    ([JointTolerance("cable_2", math.nan)], [], 0.0, ResultCode.INVALID_GOAL, "finite"),
    ([], [JointTolerance("cable_2", velocity=math.inf)], 0.0, ResultCode.INVALID_GOAL, "finite"),
    ([], [], -1.0, ResultCode.INVALID_GOAL, "goal_time_tolerance"),
    ([], [], 1e9, ResultCode.INVALID_GOAL, "goal_time_tolerance"),
    ([], [], math.nan, ResultCode.INVALID_GOAL, "goal_time_tolerance"),
])
def test_bad_tolerances_are_refused_with_a_code(path, goal, gt, code, says):
    with pytest.raises(GoalRefused) as info:
        resolve_tolerances(_defaults(), NAMES, path, goal, gt)
    assert info.value.code == code and says in info.value.text


def test_violation_names_the_cable_and_the_quantity():
    t = Tolerances.uniform(8, 0.01, 0.1, 0.0)
    err = np.zeros(8)
    assert t.violation(NAMES, err, err, None) == ""
    e = err.copy()
    e[6] = -0.02
    assert t.violation(NAMES, e, err, None).startswith("cable_7 position error 0.02 m > tolerance 0.01 m")
    v = err.copy()
    v[1] = np.nan
    assert t.violation(NAMES, err, v, None).startswith("cable_2 velocity")            # NaN violates a checked bound
    assert t.violation(NAMES, err, err, np.full(8, np.nan)) == ""                     # unchecked: ignored


def test_supervisor_path_then_goal_tolerance():
    d = _defaults()
    zero = (np.zeros(8), np.zeros(8), np.zeros(8))
    sup = Supervisor(d, 2.0, NAMES)
    assert sup.sample(0.5, zero, zero) is None
    off = (np.full(8, 0.02), np.zeros(8), None)
    verdict = sup.sample(1.0, zero, off)
    assert verdict.code == ResultCode.PATH_TOLERANCE_VIOLATED and verdict.stop and "t = 1.000 s" in verdict.text
    # after the end: within the goal tolerance -> reached (the node reports SUCCESSFUL)
    sup = Supervisor(d, 2.0, NAMES)
    near = (np.full(8, 0.004), np.full(8, 0.005), None)
    assert sup.sample(2.0, zero, near) is None and sup.goal_reached and sup.goal_reached_at == 2.0
    # never inside: GOAL_TOLERANCE_VIOLATED once goal_time_tolerance has passed, no stop needed
    sup = Supervisor(d, 2.0, NAMES)
    far = (np.full(8, 0.006), np.zeros(8), None)
    assert sup.sample(2.2, zero, far) is None and not sup.goal_reached
    verdict = sup.sample(2.51, zero, far)
    assert verdict.code == ResultCode.GOAL_TOLERANCE_VIOLATED and not verdict.stop
    assert "0.5 s after the trajectory's end" in verdict.text
