"""The controller's intake, ROS-free (issue 26 items 4, 8, 10): one FIFO that never drops
silently, the refusal reasons in the documented order (docs/controller.md), and the point count
read from a serialized JointTrajectory's header (CDR written here by hand, both endiannesses)."""
from __future__ import annotations

import struct
import threading
from types import SimpleNamespace

import numpy as np
import pytest

from cdpr_controller_sim.faults import TrajectoryError, check_limits
from cdpr_controller_sim.intake import (BUSY, Intake, IntakeItem, build_trajectory, cdr_point_count,
                                        trajectory_arrays)

NAMES = [f"cable_{i + 1}" for i in range(8)]


def test_intake_is_a_bounded_fifo_that_answers_every_item():
    q = Intake(limit=3)
    items = [IntakeItem("topic", k) for k in range(5)]
    assert [q.put(i) for i in items[:3]] == ["", "", ""]
    assert q.put(items[3]).startswith(f"{BUSY}: 3 trajectories are already waiting")     # refused, not dropped
    assert [q.get(0.1).message for _ in range(2)] == [0, 1]                              # arrival order
    assert q.put(items[4]) == ""
    left = q.close()
    assert [i.message for i in left] == [2, 4] and q.get(0.01) is None
    assert q.put(items[0]).startswith(BUSY)


def test_intake_get_wakes_on_put():
    q = Intake()
    got = []
    t = threading.Thread(target=lambda: got.append(q.get(5.0)))
    t.start()
    q.put(IntakeItem("action", "goal"))
    t.join(5.0)
    assert got and got[0].message == "goal"


def _cdr(names, n_points, *, little=True, frame="cdpr_base") -> bytes:
    """Header + joint_names + points count of a JointTrajectory, then junk (never read)."""
    e = "<" if little else ">"
    body = bytearray(struct.pack(e + "iI", 12, 34))

    def string(s: str) -> None:
        while len(body) % 4:
            body.append(0)
        raw = s.encode() + b"\x00"
        body.extend(struct.pack(e + "I", len(raw)) + raw)
    string(frame)
    while len(body) % 4:
        body.append(0)
    body.extend(struct.pack(e + "I", len(names)))
    for s in names:
        string(s)
    while len(body) % 4:
        body.append(0)
    body.extend(struct.pack(e + "I", n_points))
    return bytes([0, 1 if little else 0, 0, 0]) + bytes(body) + b"\xaa" * 64


def test_cdr_point_count():
    assert cdr_point_count(_cdr(NAMES, 1_000_000)) == 1_000_000
    assert cdr_point_count(_cdr(NAMES, 7, little=False)) == 7
    assert cdr_point_count(_cdr([], 3, frame="")) == 3
    assert cdr_point_count(b"") is None and cdr_point_count(b"\x00\x07\x00\x00" + bytes(64)) is None
    assert cdr_point_count(_cdr(NAMES, 5)[:40]) is None                                 # truncated
    huge = bytearray(_cdr(["a"], 1))
    at = 4 + 24            # encapsulation + stamp (8) + "cdpr_base" (4 + 10, padded to 24): the name count
    assert struct.unpack_from("<I", huge, at)[0] == 1
    huge[at:at + 4] = struct.pack("<I", 2 ** 31)                                         # absurd name count
    assert cdr_point_count(bytes(huge)) is None


def _pt(pos=(1.0,) * 8, vel=(), acc=(), eff=(), t=(0, 0)):
    return SimpleNamespace(positions=list(pos), velocities=list(vel), accelerations=list(acc), effort=list(eff),
                           time_from_start=SimpleNamespace(sec=t[0], nanosec=t[1]))


def _reason(names, points, **kw) -> str:
    with pytest.raises(TrajectoryError) as info:
        trajectory_arrays(names, points, NAMES, **kw)
    return info.value.reason


def test_refusal_reasons_in_order():
    two = [_pt(t=(0, 0)), _pt(t=(1, 0))]
    # issue 26 item 8: no joint names said "ragged points"
    assert _reason([], two) == "missing joint_names"
    assert _reason(NAMES[:7], two) == "wrong joint count 7 != 8"
    assert _reason(NAMES[:7] + ["cable_1"], two) == "wrong joint names"
    assert _reason(NAMES[:7] + ["winch"], two) == "wrong joint names"
    assert _reason(NAMES, []) == "empty"
    assert _reason(NAMES, two[:1]) == "single point"
    assert _reason(NAMES, two * 3, max_points=5) == "too many points"
    assert _reason(NAMES, [_pt(), _pt(pos=(1.0,) * 7, t=(1, 0))]) == "ragged points"
    assert _reason(NAMES, [_pt(), _pt(vel=(0.0,) * 3, t=(1, 0))]) == "ragged points"
    assert _reason(NAMES, [_pt(pos=()), _pt(pos=(), t=(1, 0))]) == "missing positions"
    # time_from_start -100 s used to run as a 101 s hold
    assert _reason(NAMES, [_pt(t=(-100, 0)), _pt(t=(1, 0))]) == "negative time"
    ok = trajectory_arrays(list(reversed(NAMES)), [_pt(t=(0, 5)), _pt(t=(2, 0), eff=(3.0,) * 8)][:1] + [_pt(t=(2, 0))],
                           NAMES)
    assert ok.names == list(reversed(NAMES)) and ok.times.tolist() == [5e-9, 2.0] and ok.velocities.shape == (0, 8)


def test_non_positive_length_is_its_own_reason_before_the_speed(robot):
    # issue 26 item 8: a length of -1 said "speed over the limit"
    pos = np.repeat(robot.cable_lengths(np.array([1.8, 1.5, 1.0, 0, 0, 0, 1.0])), 2, axis=0)
    pos[0, 2] = -1.0
    with pytest.raises(TrajectoryError) as info:
        check_limits(robot, np.array([0.0, 1.0]), pos, np.zeros((0, 8)), np.zeros((0, 8)))
    assert info.value.reason == "non-positive length" and "cable_3" in str(info.value)


def test_build_trajectory_checks_the_limits_then_recovers_the_poses(robot, start_pose):
    from cdpr_controller_sim import pose_trajectory
    from cdpr_model import pose_from_xyz_yaw
    tr = pose_trajectory(robot, np.vstack([start_pose, pose_from_xyz_yaw(np.array([1.8, 0.9, 0.8]))]), 4.0, rate=50.0)
    points = [_pt(pos=tr.positions[k], vel=tr.velocities[k], t=(int(t), int(round((t % 1) * 1e9))))
              for k, t in enumerate(tr.times)]
    arrays = trajectory_arrays(NAMES, points, NAMES)
    out = build_trajectory(robot, arrays, start_pose, max_duration=600.0, limit_tolerance=0.1)
    np.testing.assert_allclose(out.poses, tr.poses, atol=1e-6)
    with pytest.raises(TrajectoryError) as info:
        build_trajectory(robot, arrays, start_pose, max_duration=1.0, limit_tolerance=0.1)
    assert info.value.reason == "duration over the cap"
