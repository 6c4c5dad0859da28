"""cdpr_bringup.viz: the scene content (ROS-free) and its conversion to the SDK's typed messages.

Oracles: anchor positions from an explicit rotation about z (poses with yaw only), frame edges
from the robot file's box, the protobuf decoding of the encoded SceneUpdate with the schema the
SDK advertises (what the Foxglove app does).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from cdpr_model import RobotModel
from cdpr_bringup.viz.scene import (HIGH_TENSION_COLOR, LINE_LIST, LINE_STRIP, LOW_TENSION_COLOR,
                                    OVER_TENSION_COLOR, SLACK_COLOR, UNKNOWN_TENSION_COLOR, ObstacleShape,
                                    SceneBuilder, TrackingError, VizError, as_pose, obstacle_from_marker,
                                    stamp, tension_color, tracking_payload)


@pytest.fixture(scope="module")
def robot():
    return RobotModel.default()


def yaw_pose(x, y, z, beta):
    return np.array([x, y, z, 0.0, 0.0, math.sin(beta / 2), math.cos(beta / 2)])


def anchors_oracle(robot, x, y, z, beta):
    c, s = math.cos(beta), math.sin(beta)
    rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return np.array([x, y, z]) + np.asarray(robot.anchor_points) @ rz.T


def xyz(d):
    return [d["x"], d["y"], d["z"]]


def by_id(update):
    return {e["id"]: e for e in update["entities"]}


# ------------------------------------------------------------------------------ static part
def test_static_scene_has_the_frame_box_exit_points_and_obstacles(robot):
    b = SceneBuilder(robot)
    obstacles = [ObstacleShape.from_primitive("b1", "box", [0.4, 0.5, 0.6], [1, 2, 0.3, 0, 0, 0, 1]),
                 ObstacleShape.from_primitive("s1", "sphere", [0.25], [2, 2, 1, 0, 0, 0, 1]),
                 ObstacleShape.from_primitive("c1", "cylinder", [1.2, 0.1], [3, 1, 0.6, 0, 0, 0, 1])]
    ents = by_id(b.static_update(obstacles, 5.25))
    frame = ents["frame"]["lines"][0]
    assert frame["type"] == LINE_LIST and len(frame["points"]) == 24
    lengths = sorted(round(math.dist(xyz(frame["points"][2 * k]), xyz(frame["points"][2 * k + 1])), 9)
                     for k in range(12))
    assert lengths == sorted([3.67] * 4 + [4.24] * 4 + [2.76] * 4)
    for k in range(12):       # each edge runs along one axis, between corners of the box
        a, c = np.array(xyz(frame["points"][2 * k])), np.array(xyz(frame["points"][2 * k + 1]))
        assert np.count_nonzero(a != c) == 1
        for p in (a, c):
            assert all(v in (lo, hi) for v, lo, hi in zip(p, (0.0, 0.0, 0.0), (3.67, 4.24, 2.76)))
    spheres = ents["exit_points"]["spheres"]
    assert np.allclose([xyz(s["pose"]["position"]) for s in spheres], robot.exit_points)
    assert xyz(ents["obstacle/b1"]["cubes"][0]["size"]) == [0.4, 0.5, 0.6]
    assert xyz(ents["obstacle/b1"]["cubes"][0]["pose"]["position"]) == [1, 2, 0.3]
    assert xyz(ents["obstacle/s1"]["spheres"][0]["size"]) == [0.5, 0.5, 0.5]
    assert xyz(ents["obstacle/c1"]["cylinders"][0]["size"]) == [0.2, 0.2, 1.2]   # diameter, diameter, height
    assert all(e["frame_id"] == "cdpr_base" and e["timestamp"] == {"sec": 5, "nsec": 250_000_000}
               for e in ents.values())


def test_removed_obstacles_are_deleted(robot):
    b = SceneBuilder(robot)
    two = [ObstacleShape.from_primitive(i, "box", [0.1, 0.1, 0.1], [1, 1, 1, 0, 0, 0, 1]) for i in ("a", "b")]
    assert b.static_update(two, 0.0)["deletions"] == []
    up = b.static_update(two[:1], 1.0)
    assert [d["id"] for d in up["deletions"]] == ["obstacle/b"]
    assert "obstacle/a" in by_id(up) and "obstacle/b" not in by_id(up)


def test_obstacle_markers_of_model_node_become_shapes():
    box = obstacle_from_marker("box_01", 1, (0.445, 0.445, 0.445), [0.7, 2.1, 0.22, 0, 0, 0, 0])
    assert box.kind == "box" and box.size == (0.445, 0.445, 0.445) and box.pose[3:] == (0.0, 0.0, 0.0, 1.0)
    assert obstacle_from_marker("c", 3, (0.2, 0.2, 1.0), [1, 1, 0.5, 0, 0, 0, 1]).kind == "cylinder"
    with pytest.raises(VizError, match="not CUBE"):
        obstacle_from_marker("x", 9, (1, 1, 1), [0, 0, 0, 0, 0, 0, 1])
    with pytest.raises(VizError, match="positive"):
        obstacle_from_marker("x", 1, (1, 0, 1), [0, 0, 0, 0, 0, 0, 1])
    with pytest.raises(VizError, match="unknown shape"):
        ObstacleShape.from_primitive("x", "cone", [1], [0, 0, 0, 0, 0, 0, 1])


# ------------------------------------------------------------------------------ per pose
@pytest.mark.parametrize("beta", [0.0, 0.7, -2.0])
def test_platform_and_cables_at_a_pose(robot, beta):
    b = SceneBuilder(robot)
    x, y, z = 1.7, 2.3, 0.9
    tensions = [0.5, 1.0, 20.0, 86.0, 90.0, 43.5, float("nan"), 10.0]   # slack, t_min, ..., t_max, over, ...
    ents = by_id(b.pose_update(yaw_pose(x, y, z, beta), 12.5, tensions))
    cube = ents["platform"]["cubes"][0]
    assert xyz(cube["pose"]["position"]) == [x, y, z]
    o = cube["pose"]["orientation"]
    assert [o["x"], o["y"], o["z"], o["w"]] == pytest.approx([0, 0, math.sin(beta / 2), math.cos(beta / 2)], abs=1e-15)
    assert xyz(cube["size"]) == [0.28, 0.28, 0.20]
    cables = ents["cables"]["lines"][0]
    assert cables["type"] == LINE_LIST and len(cables["points"]) == 16 and len(cables["colors"]) == 16
    pts = np.array([xyz(p) for p in cables["points"]])
    assert np.allclose(pts[0::2], robot.exit_points, atol=1e-12)
    assert np.allclose(pts[1::2], anchors_oracle(robot, x, y, z, beta), atol=1e-12)
    cols = [tuple(c[k] for k in "rgba") for c in cables["colors"]]
    assert cols[0::2] == cols[1::2]                       # one colour per cable
    assert cols[0] == SLACK_COLOR and cols[8] == OVER_TENSION_COLOR and cols[12] == UNKNOWN_TENSION_COLOR
    assert cols[2] == pytest.approx(LOW_TENSION_COLOR) and cols[6] == pytest.approx(HIGH_TENSION_COLOR)
    assert cols[10] == pytest.approx(tuple((a + c) / 2 for a, c in zip(LOW_TENSION_COLOR, HIGH_TENSION_COLOR)))
    meta = dict((m["key"], m["value"]) for m in ents["platform"]["metadata"])
    assert meta["cable_3"] == "20.00 N"


def test_cables_are_grey_without_tensions(robot):
    ents = by_id(SceneBuilder(robot).pose_update(yaw_pose(1.8, 2, 1, 0), 0.0, None))
    assert {tuple(c[k] for k in "rgba") for c in ents["cables"]["lines"][0]["colors"]} == {UNKNOWN_TENSION_COLOR}
    ents = by_id(SceneBuilder(robot).pose_update(yaw_pose(1.8, 2, 1, 0), 0.0, [10.0] * 3))   # wrong length
    assert {tuple(c[k] for k in "rgba") for c in ents["cables"]["lines"][0]["colors"]} == {UNKNOWN_TENSION_COLOR}


def test_tension_colour_scale():
    assert tension_color(0.99, 1.0, 86.0) == SLACK_COLOR
    assert tension_color(86.01, 1.0, 86.0) == OVER_TENSION_COLOR
    blues = [tension_color(t, 1.0, 86.0)[2] for t in np.linspace(1.0, 86.0, 9)]
    assert all(a > b for a, b in zip(blues, blues[1:]))     # darker with tension
    assert tension_color(float("inf"), 1.0, 86.0) == UNKNOWN_TENSION_COLOR


def test_trail_keeps_steps_in_chunks_drops_the_oldest_and_restarts_when_time_goes_back(robot):
    b = SceneBuilder(robot, trail_max_points=8, trail_min_step=0.01, trail_chunk=4)
    ups = []
    for k in range(20):                       # 20 poses 4 mm apart: every third makes a 12 mm step
        ups.append(b.pose_update(yaw_pose(1.0 + 0.004 * k, 2.0, 1.0, 0.0), 0.01 * (k + 1)))
    xs = [p[0] for p in b.trail]
    assert xs == pytest.approx([1.0 + 0.004 * k for k in range(0, 19, 3)])          # k = 0, 3, ..., 18
    trails = [e for u in ups for e in u["entities"] if e["id"].startswith("executed_trail/")]
    assert len(trails) == 6                   # one per added point, from the second on
    last = by_id(ups[18])["executed_trail/1"]["lines"][0]      # k = 18 added the last point
    assert last["type"] == LINE_STRIP       # chunk 1 starts at the last point of chunk 0: one line
    assert [p["x"] for p in last["points"]] == pytest.approx([1.0 + 0.004 * k for k in (9, 12, 15, 18)])
    assert not any(u["deletions"] for u in ups)
    for k in range(20, 30):                   # k = 21 opens chunk 2: chunk 0 is dropped
        ups.append(b.pose_update(yaw_pose(1.0 + 0.004 * k, 2.0, 1.0, 0.0), 0.01 * (k + 1)))
    assert [d["id"] for u in ups for d in u["deletions"]] == ["executed_trail/0"]
    assert b.trail[0][0] == pytest.approx(1.036) and b.trail[-1][0] == pytest.approx(1.108)
    full = b.trail_update(1.0)
    assert [e["id"] for e in full["entities"]] == ["executed_trail/1", "executed_trail/2"]
    up = b.pose_update(yaw_pose(3.0, 3.0, 1.0, 0.0), 0.0)      # replay loop: time went back
    assert sorted(d["id"] for d in up["deletions"]) == ["executed_trail/1", "executed_trail/2"]
    assert not any(e["id"].startswith("executed_trail/") for e in up["entities"]) and b.trail == [(3.0, 3.0, 1.0)]
    up = b.pose_update(yaw_pose(3.1, 3.0, 1.0, 0.0), 0.1)      # ids keep increasing: no stale entity is reused
    assert [e["id"] for e in up["entities"] if e["id"].startswith("executed_trail/")] == ["executed_trail/3"]


def test_poses_observed_between_updates_reach_the_next_update(robot):
    b = SceneBuilder(robot, trail_max_points=8, trail_min_step=0.01, trail_chunk=4)
    b.pose_update(yaw_pose(1.0, 2.0, 1.0, 0.0), 0.0)
    for k in range(1, 5):                     # 4 more points 2 cm apart, not sent: chunk 0 fills, chunk 1 opens
        b.observe(yaw_pose(1.0 + 0.02 * k, 2.0, 1.0, 0.0), 0.1 * k)
    ents = by_id(b.pose_update(yaw_pose(1.0 + 0.02 * 4, 2.0, 1.0, 0.0), 0.5))   # no new point
    assert [p["x"] for p in ents["executed_trail/0"]["lines"][0]["points"]] == pytest.approx([1.0, 1.02, 1.04, 1.06])
    assert [p["x"] for p in ents["executed_trail/1"]["lines"][0]["points"]] == pytest.approx([1.06, 1.08])
    ents = by_id(b.pose_update(yaw_pose(1.08, 2.0, 1.0, 0.0), 0.6))             # nothing changed since
    assert not any(i.startswith("executed_trail/") for i in ents)


def test_bad_poses_are_clear_errors(robot):
    b = SceneBuilder(robot)
    with pytest.raises(VizError, match="7 finite"):
        b.pose_update([1, 2, float("nan"), 0, 0, 0, 1], 0.0)
    with pytest.raises(VizError, match="7 finite"):
        b.pose_update([1, 2, 3], 0.0)
    with pytest.raises(VizError, match="finite"):
        stamp(float("inf"))
    assert as_pose([1, 2, 3, 0, 0, 0, 0]).tolist() == [1, 2, 3, 0, 0, 0, 1]
    assert as_pose([1, 2, 3, 0, 0, 0, 2]).tolist() == [1, 2, 3, 0, 0, 0, 1]


def test_planned_path_line_and_its_deletion(robot):
    b = SceneBuilder(robot)
    pts = np.array([[1.8, 0.4 + 0.1 * k, 0.1] for k in range(33)])
    ent = by_id(b.path_update(pts, 3.0))["planned_path"]["lines"][0]
    assert ent["type"] == LINE_STRIP and np.allclose([xyz(p) for p in ent["points"]], pts)
    up = b.path_update(np.zeros((0, 3)), 4.0)
    assert up["entities"] == [] and up["deletions"][0]["id"] == "planned_path"


# ------------------------------------------------------------------------------ tracking error
def test_tracking_error_is_planned_minus_executed_cable_length(robot):
    poses = np.array([yaw_pose(1.8, 0.5 + 0.1 * k, 1.0, 0.0) for k in range(11)])
    times = np.linspace(0.0, 2.0, 11)
    lengths = robot.cable_lengths(poses)
    te = TrackingError(robot)
    assert te.error(poses[0], 0.0) is None                       # no trajectory yet
    te.set_trajectory(times, lengths)
    assert te.error(poses[0], 0.0) is None                       # not started yet
    te.start_time = 100.0
    assert np.allclose(te.error(poses[4], 100.0 + times[4]), 0.0, atol=1e-12)
    # halfway between two points: the planned lengths are the mean of theirs
    mid = te.planned_lengths(100.0 + 0.5 * (times[4] + times[5]))
    assert np.allclose(mid, 0.5 * (lengths[4] + lengths[5]), atol=1e-12)
    # executed 1 cm higher: error = planned lengths - straight-line lengths of the raised pose
    raised = poses[4] + np.array([0, 0, 0.01, 0, 0, 0, 0])
    oracle = np.linalg.norm(anchors_oracle(robot, 1.8, 0.9, 1.01, 0.0) - robot.exit_points, axis=1)
    err = te.error(raised, 100.0 + times[4])
    assert np.allclose(err, lengths[4] - oracle, atol=1e-12)
    assert np.all(err > 0)                                       # raised platform: shorter cables
    assert np.allclose(te.error(poses[-1], 500.0), 0.0, atol=1e-12)   # holds the last point
    pay = tracking_payload(err, 7.5, "cdpr_base")
    assert pay["max"] == pytest.approx(np.max(np.abs(err))) and pay["rms"] == pytest.approx(np.sqrt(np.mean(err ** 2)))
    assert pay["header"]["stamp"] == {"sec": 7, "nanosec": 500_000_000}
    with pytest.raises(VizError, match="non-decreasing"):
        te.set_trajectory(times[::-1], lengths)
    with pytest.raises(VizError):
        te.set_trajectory(times, lengths[:, :3])


# ------------------------------------------------------------------------------ typed messages
def _decoder(schema):
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
    fds = descriptor_pb2.FileDescriptorSet.FromString(schema.data)
    pool = descriptor_pool.DescriptorPool()
    for f in fds.file:
        pool.Add(f)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(schema.name))


def test_typed_scene_update_decodes_with_the_advertised_schema(robot):
    from foxglove.messages import SceneUpdate
    from cdpr_bringup.viz.convert import scene_update

    b = SceneBuilder(robot)
    obstacles = [ObstacleShape.from_primitive("b1", "box", [0.4, 0.5, 0.6], [1, 2, 0.3, 0, 0, 0, 1]),
                 ObstacleShape.from_primitive("c1", "cylinder", [1.2, 0.1], [3, 1, 0.6, 0, 0, 0, 1])]
    b.static_update(obstacles + [ObstacleShape.from_primitive("gone", "sphere", [0.1], [1, 1, 1, 0, 0, 0, 1])], 0.0)
    static = b.static_update(obstacles, 1.0)
    pose = yaw_pose(1.2, 2.2, 0.8, 0.3)
    b.pose_update(yaw_pose(1.0, 2.0, 0.8, 0.3), 1.5)
    dyn = b.pose_update(pose, 2.000000001, [30.0] * 8)
    cls = _decoder(SceneUpdate.get_schema())
    assert SceneUpdate.get_schema().encoding == "protobuf"
    for d in (static, dyn):
        msg = cls.FromString(scene_update(d).encode())
        assert [e.id for e in msg.entities] == [e["id"] for e in d["entities"]]
        assert [x.id for x in msg.deletions] == [x["id"] for x in d["deletions"]]
    msg = cls.FromString(scene_update(dyn).encode())
    ents = {e.id: e for e in msg.entities}
    p = ents["platform"].cubes[0].pose
    assert [p.position.x, p.position.y, p.position.z, p.orientation.x, p.orientation.y, p.orientation.z,
            p.orientation.w] == pose.tolist()                    # doubles, exact
    assert (ents["platform"].timestamp.seconds, ents["platform"].timestamp.nanos) == (2, 1)
    cab = ents["cables"].lines[0]
    assert cab.type == LINE_LIST and len(cab.points) == 16
    assert np.allclose([[q.x, q.y, q.z] for q in cab.points][1::2], anchors_oracle(robot, 1.2, 2.2, 0.8, 0.3))
    assert ents["executed_trail/0"].lines[0].type == LINE_STRIP and len(ents["executed_trail/0"].lines[0].points) == 2
    msg = cls.FromString(scene_update(static).encode())
    ents = {e.id: e for e in msg.entities}
    assert [ents["obstacle/c1"].cylinders[0].size.x, ents["obstacle/c1"].cylinders[0].size.z] == [0.2, 1.2]
    assert ents["obstacle/c1"].cylinders[0].top_scale == 1.0
    assert msg.deletions[0].id == "obstacle/gone" and msg.deletions[0].type == 0   # MATCHING_ID
    assert ents["frame"].lines[0].type == LINE_LIST and len(ents["frame"].lines[0].points) == 24


def test_workspace_mesh_is_one_triangle_list(robot, tmp_path):
    """A workspace_map --3d STL, loaded and sent as entity 'workspace' (decoded like the app does)."""
    from foxglove.messages import SceneUpdate
    from cdpr_bringup.viz.convert import scene_update
    from cdpr_bringup.viz.scene import WORKSPACE_COLOR, load_mesh
    from cdpr_model.workspace_map import main

    assert main(["--3d", "--resolution", "0.4", "--no-png", "--out", str(tmp_path)]) == 0
    verts, faces = load_mesh(str(tmp_path / "workspace.stl"))
    b = SceneBuilder(robot)
    d = b.workspace_update(verts, faces, 3.0)
    tri = d["entities"][0]["triangles"][0]
    assert d["entities"][0]["id"] == "workspace" and len(tri["indices"]) == 3 * faces.shape[0]
    msg = _decoder(SceneUpdate.get_schema()).FromString(scene_update(d).encode())
    got = msg.entities[0].triangles[0]
    pts = np.array([[q.x, q.y, q.z] for q in got.points])
    assert np.array_equal(pts, verts) and list(got.indices) == faces.ravel().tolist()
    assert got.color.a == pytest.approx(WORKSPACE_COLOR[3])
    assert b.workspace_update(verts, np.zeros((0, 3), dtype=int), 4.0)["deletions"][0]["id"] == "workspace"
    with pytest.raises(VizError, match="indices into the"):
        b.workspace_update(verts, faces + verts.shape[0], 4.0)
    with pytest.raises(VizError, match="cannot read the workspace mesh"):
        load_mesh(str(tmp_path / "nope.stl"))
