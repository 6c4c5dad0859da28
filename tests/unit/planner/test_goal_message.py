"""Messages print what was sent (issue 26, item 8): a goal at x = 1e308 used to read
"[inf, 3.6, 0.1]" (np.round scales by 10^4 and overflows)."""
from __future__ import annotations

import warnings

import pytest

from cdpr_model import RobotModel
from cdpr_model.poses import rounded
from cdpr_model.scene import Scene
from cdpr_planner.errors import PlanErrorCode
from cdpr_planner.rrt_star import AfgRrtStar


def test_rounded_keeps_large_numbers():
    assert rounded([1e308, 3.6, 0.1]) == [1e308, 3.6, 0.1]
    assert rounded([-1.7976931348623157e308, 12.34567891]) == [-1.7976931348623157e308, 12.3457]
    assert str(rounded([1e308])) == "[1e+308]"


@pytest.mark.parametrize("x", [1e308, -1e308, 1e200])
def test_an_absurd_goal_is_printed_as_sent(x):
    robot = RobotModel.default()
    scene = Scene.load("icra2021", robot)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)       # no overflow on the way
        res = AfgRrtStar(robot, scene).plan(scene.start, [x, 3.6, 0.1, 0, 0, 0, 1], seed=1, time_limit=1.0)
    assert res.error_code == PlanErrorCode.GOAL_OUTSIDE_FRAME
    assert f"goal position [{x!r}, 3.6, 0.1] is outside the frame" in res.message, res.message
    assert "inf" not in res.message
