"""planner_node's response builders (issue 24: one tolist() per array, fields set on
default-constructed messages): every number of the plan reaches its message field unchanged."""
from __future__ import annotations

import numpy as np
import pytest

from cdpr_model import RobotModel, Scene
from cdpr_planner import AfgRrtStar, PlannerConfig

pn = pytest.importorskip("cdpr_planner.planner_node")


@pytest.fixture(scope="module")
def plan():
    robot = RobotModel.default()
    scene = Scene.load("icra2021", robot)
    res = AfgRrtStar(robot, scene, PlannerConfig(time_limit=10.0)).plan(scene.start, scene.goal, seed=2)
    assert res.success
    return res


def test_pose_list_carries_every_pose_exactly(plan):
    from std_msgs.msg import Header
    header = Header(frame_id="cdpr_base")
    msgs = pn._pose_stamped_list(plan.smoothed_path, header)
    assert len(msgs) == plan.smoothed_path.shape[0]
    got = np.array([[m.pose.position.x, m.pose.position.y, m.pose.position.z, m.pose.orientation.x,
                     m.pose.orientation.y, m.pose.orientation.z, m.pose.orientation.w] for m in msgs])
    np.testing.assert_array_equal(got, plan.smoothed_path)
    assert all(m.header.frame_id == "cdpr_base" for m in msgs)


def test_trajectory_message_carries_every_sample_exactly(plan):
    from std_msgs.msg import Header
    traj = plan.trajectory
    jt = pn._trajectory_msg(traj, Header(frame_id="cdpr_base"))
    assert list(jt.joint_names) == list(traj.joint_names) and len(jt.points) == len(traj.times)
    for field, ref in (("positions", traj.positions), ("velocities", traj.velocities),
                       ("accelerations", traj.accelerations), ("effort", traj.efforts)):
        np.testing.assert_array_equal(np.array([list(getattr(p, field)) for p in jt.points]), ref)
    t = np.array([p.time_from_start.sec + 1e-9 * p.time_from_start.nanosec for p in jt.points])
    np.testing.assert_allclose(t, traj.times, rtol=0, atol=1e-9)
    assert all(0 <= p.time_from_start.nanosec < 1_000_000_000 for p in jt.points)


def test_margins_list_carries_every_margin_exactly(plan):
    m = plan.margins
    msgs = pn._margins_list(m)
    assert len(msgs) == len(m.capacity)
    for field in ("capacity", "capacity_raw", "dexterity", "global_index"):
        np.testing.assert_array_equal([getattr(x, field) for x in msgs], np.asarray(getattr(m, field)))
    assert [x.wrench_feasible for x in msgs] == np.asarray(m.wrench_feasible, dtype=bool).tolist()
    assert {x.wrench_space for x in msgs} == {str(getattr(m, "wrench_space", "full"))}
