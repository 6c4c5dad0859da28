"""model_node owns the planning scene, over real DDS: /cdpr/apply_scene round trips with versions,
every refusal code with the scene unchanged, /cdpr/planning_scene and /cdpr/scene (latched),
/cdpr/check_path on paths and trajectories, EvaluatePose in the current scene, the bag."""
from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("rclpy")  # collected only in the ROS environment (make test)

from geometry_msgs.msg import Point, PoseStamped  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from shape_msgs.msg import Mesh, MeshTriangle, SolidPrimitive  # noqa: E402
from trajectory_msgs.msg import JointTrajectoryPoint  # noqa: E402
from visualization_msgs.msg import Marker, MarkerArray  # noqa: E402

from cdpr_interfaces.msg import Obstacle, PlanningScene, SceneOperation  # noqa: E402
from cdpr_interfaces.srv import ApplyScene, CheckPath, EvaluatePose  # noqa: E402
from cdpr_model import RobotModel, Scene, pose_from_xyz_yaw  # noqa: E402
from cdpr_model.rotations import interpolate_poses  # noqa: E402

PARAMS = ["--ros-args", "--params-file", "config/model.yaml"]
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
R = ApplyScene.Response
TET_V = [(0, 0, 0), (0.2, 0, 0), (0, 0.2, 0), (0, 0, 0.2)]
TET_T = [(0, 2, 1), (0, 1, 3), (1, 2, 3), (0, 3, 2)]
OVER_THE_WALL = [[1.8, 0.4, 0.1], [1.8, 0.4, 0.85], [1.3, 1.6, 0.85], [1.3, 2.6, 0.85], [1.8, 3.6, 0.85],
                 [1.8, 3.6, 0.1]]


@pytest.fixture
def model_node(launch, node_cmd):
    return launch(node_cmd("cdpr_model", "model_node") + PARAMS, "model_node", ready_line="model_node ready",
                  timeout=60)


def box(oid, pos, size=0.2, quat=(0.0, 0.0, 0.0, 1.0)):
    ob = Obstacle()
    ob.id = oid
    ob.shape.type = SolidPrimitive.BOX
    ob.shape.dimensions = [float(size)] * 3
    ob.pose.position.x, ob.pose.position.y, ob.pose.position.z = (float(v) for v in pos)
    ob.pose.orientation.x, ob.pose.orientation.y, ob.pose.orientation.z, ob.pose.orientation.w = quat
    return ob


def mesh_obstacle(oid, pos, vertices=TET_V, triangles=TET_T):
    ob = Obstacle()
    ob.id = oid
    ob.mesh = Mesh(vertices=[Point(x=float(x), y=float(y), z=float(z)) for x, y, z in vertices],
                   triangles=[MeshTriangle(vertex_indices=np.array(t, dtype=np.uint32)) for t in triangles])
    ob.pose.position.x, ob.pose.position.y, ob.pose.position.z = (float(v) for v in pos)
    ob.pose.orientation.w = 1.0
    return ob


def op(kind, obstacle):
    return SceneOperation(operation=kind, obstacle=obstacle)


def by_id(oid):
    ob = Obstacle()
    ob.id = oid
    return ob


class Client:
    def __init__(self, ros_node):
        self.n = ros_node
        self.apply_cli = ros_node.create_client(ApplyScene, "/cdpr/apply_scene")
        self.check_cli = ros_node.create_client(CheckPath, "/cdpr/check_path")
        self.eval_cli = ros_node.create_client(EvaluatePose, "/cdpr/evaluate_pose")
        self.scenes = ros_node.collect(PlanningScene, "/cdpr/planning_scene", LATCHED)
        self.markers = ros_node.collect(MarkerArray, "/cdpr/scene", LATCHED)

    def apply(self, *ops, timeout=60):
        return self.n.call_service(self.apply_cli, ApplyScene.Request(operations=list(ops)), timeout=timeout)

    def latest_scene(self, version, timeout=20):
        assert self.n.spin_until(lambda: self.scenes and self.scenes[-1].version == version, timeout), \
            [s.version for s in self.scenes]
        return self.scenes[-1]

    def latest_markers(self, version, timeout=20):
        def has():
            return self.markers and any(m.ns == "scene_version" and m.text == f"scene v{version}"
                                        for m in self.markers[-1].markers)
        assert self.n.spin_until(has, timeout)
        return self.markers[-1]

    def check(self, poses=None, lengths=None, names=None, frame="cdpr_base", threshold=0.0):
        req = CheckPath.Request()
        req.capacity_threshold = float(threshold)
        if poses is not None:
            req.path.header.frame_id = frame
            for p in poses:
                ps = PoseStamped()
                ps.pose.position.x, ps.pose.position.y, ps.pose.position.z = (float(v) for v in p[:3])
                ps.pose.orientation.x, ps.pose.orientation.y, ps.pose.orientation.z, ps.pose.orientation.w = (
                    float(v) for v in p[3:])
                req.path.poses.append(ps)
        if lengths is not None:
            req.trajectory.header.frame_id = frame
            req.trajectory.joint_names = list(names)
            for k, row in enumerate(lengths):
                pt = JointTrajectoryPoint(positions=[float(v) for v in row])
                pt.time_from_start.sec, pt.time_from_start.nanosec = divmod(k * 50_000_000, 1_000_000_000)
                req.trajectory.points.append(pt)
        return self.n.call_service(self.check_cli, req, timeout=60)


def dense(points, n=40):
    wps = pose_from_xyz_yaw(np.array(points, dtype=float), 0.0)
    return np.concatenate([interpolate_poses(a, b, np.linspace(0, 1, n))[:-1] for a, b in zip(wps[:-1], wps[1:])]
                          + [wps[-1:]])


def test_add_move_remove_round_trip_with_versions(model_node, ros_node):
    c = Client(ros_node)
    first = c.latest_scene(1)
    assert first.scenario == "icra2021" and len(first.obstacles) == 18 and first.header.frame_id == "cdpr_base"
    c.latest_markers(1)

    res = c.apply(op(SceneOperation.ADD, box("crate", [0.6, 3.6, 1.8])))
    assert list(res.codes) == [R.APPLIED] and res.version == 2, res.messages
    ps = c.latest_scene(2)
    assert [o.id for o in ps.obstacles][-1] == "crate" and len(ps.obstacles) == 19
    crate = ps.obstacles[-1]
    assert crate.shape.type == SolidPrimitive.BOX and list(crate.shape.dimensions) == [0.2, 0.2, 0.2]
    mk = c.latest_markers(2)
    assert any(m.ns == "obstacles" and m.text == "crate" and m.type == Marker.CUBE for m in mk.markers)

    moved = box("crate", [0.7, 3.5, 1.9])
    res = c.apply(op(SceneOperation.MOVE, moved))
    assert list(res.codes) == [R.APPLIED] and res.version == 3
    crate = c.latest_scene(3).obstacles[-1]
    assert (crate.pose.position.x, crate.pose.position.y, crate.pose.position.z) == (0.7, 3.5, 1.9)

    res = c.apply(op(SceneOperation.REMOVE, by_id("crate")), op(SceneOperation.REMOVE, by_id("box_01")))
    assert list(res.codes) == [R.APPLIED, R.APPLIED] and res.version == 4
    ids = [o.id for o in c.latest_scene(4).obstacles]
    assert "crate" not in ids and "box_01" not in ids and len(ids) == 17

    # a mesh obstacle: in the planning scene as a shape_msgs/Mesh, on /cdpr/scene as a TRIANGLE_LIST
    res = c.apply(op(SceneOperation.ADD, mesh_obstacle("tet", [0.5, 3.5, 1.5])))
    assert list(res.codes) == [R.APPLIED] and res.version == 5, res.messages
    tet = c.latest_scene(5).obstacles[-1]
    assert tet.id == "tet" and len(tet.mesh.triangles) == 4 and len(tet.mesh.vertices) == 4
    mk = c.latest_markers(5)
    tri = [m for m in mk.markers if m.ns == "obstacle_meshes"]
    assert len(tri) == 1 and tri[0].type == Marker.TRIANGLE_LIST and len(tri[0].points) == 12 and tri[0].text == "tet"

    # EvaluatePose uses the current scene: the added tetrahedron is hit, the removed box is not
    ev = EvaluatePose.Request()
    ev.pose.position.x, ev.pose.position.y, ev.pose.position.z = 0.55, 3.55, 1.55
    ev.pose.orientation.w = 1.0
    got = ros_node.call_service(c.eval_cli, ev)
    assert got.error_code == EvaluatePose.Response.SUCCESS and "platform/tet" in list(got.collisions)
    b1 = Scene.load("icra2021", RobotModel.default()).obstacle("box_01")
    ev.pose.position.x, ev.pose.position.y, ev.pose.position.z = (float(v) for v in b1.pose[:3])
    got = ros_node.call_service(c.eval_cli, ev)
    assert not any("box_01" in lab for lab in got.collisions)

    # REPLACE_ALL empties the scene (and adds its obstacle when it has an id)
    res = c.apply(op(SceneOperation.REPLACE_ALL, box("only", [0.6, 3.6, 1.8])))
    assert list(res.codes) == [R.APPLIED] and res.version == 6
    assert [o.id for o in c.latest_scene(6).obstacles] == ["only"]
    assert model_node.poll() is None


def _refusals(start):
    nan_mesh = mesh_obstacle("m", [0.5, 3.5, 1.5], vertices=[(0, 0, math.nan)] + TET_V[1:])
    no_tris = mesh_obstacle("m", [0.5, 3.5, 1.5], triangles=[])
    out_of_range = mesh_obstacle("m", [0.5, 3.5, 1.5], triangles=[(0, 1, 7)])
    degenerate = mesh_obstacle("m", [0.5, 3.5, 1.5], triangles=[(0, 0, 1), (2, 2, 3)])
    bad_dims = box("x", [0.6, 3.6, 1.8], size=-0.2)
    unknown_shape = box("x", [0.6, 3.6, 1.8])
    unknown_shape.shape.type = 9
    bad_quat = box("x", [0.6, 3.6, 1.8], quat=(0.0, 0.0, 0.0, 0.5))
    return {
        "unknown id": ([op(SceneOperation.REMOVE, by_id("nope"))], [R.UNKNOWN_ID]),
        "unknown id (move)": ([op(SceneOperation.MOVE, box("nope", [1, 1, 1]))], [R.UNKNOWN_ID]),
        "duplicate id": ([op(SceneOperation.ADD, box("box_01", [0.6, 3.6, 1.8]))], [R.DUPLICATE_ID]),
        "malformed shape": ([op(SceneOperation.ADD, bad_dims), op(SceneOperation.ADD, unknown_shape),
                             op(SceneOperation.ADD, bad_quat)], [R.MALFORMED_SHAPE] * 3),
        "NaN vertices": ([op(SceneOperation.ADD, nan_mesh)], [R.MALFORMED_MESH]),
        "empty mesh": ([op(SceneOperation.ADD, no_tris)], [R.MALFORMED_MESH]),
        "index out of range": ([op(SceneOperation.ADD, out_of_range)], [R.MALFORMED_MESH]),
        "degenerate triangles": ([op(SceneOperation.ADD, degenerate)], [R.MALFORMED_MESH]),
        "overlaps the platform": ([op(SceneOperation.ADD, box("x", start[:3], size=0.1))], [R.OVERLAPS_PLATFORM]),
        "overlaps a cable": ([op(SceneOperation.ADD, box("x", [1.0, 0.2, 1.6], size=0.3))], [R.OVERLAPS_CABLE]),
        "unknown operation": ([op(9, box("x", [0.6, 3.6, 1.8]))], [R.UNKNOWN_OPERATION]),
        "empty id": ([op(SceneOperation.ADD, box("", [0.6, 3.6, 1.8]))], [R.UNKNOWN_OPERATION]),
        "one bad of two": ([op(SceneOperation.REMOVE, by_id("box_02")), op(SceneOperation.REMOVE, by_id("nope"))],
                           [R.NOT_APPLIED, R.UNKNOWN_ID]),
    }


def test_every_refusal_code_leaves_the_scene_unchanged(model_node, ros_node):
    c = Client(ros_node)
    before = c.latest_scene(1)
    start = Scene.load("icra2021", RobotModel.default()).start
    for name, (ops, codes) in _refusals(start).items():
        res = c.apply(*ops)
        assert list(res.codes) == list(codes), (name, list(res.codes), list(res.messages))
        assert res.version == 1 and len(res.messages) == len(ops) and all(res.messages), name
    # a mesh over the triangle cap: refused without being copied, still the same code
    huge = Obstacle()
    huge.id = "huge"
    huge.pose.orientation.w = 1.0
    huge.mesh = Mesh(vertices=[Point(x=0.0, y=0.0, z=0.0)] * 3, triangles=[MeshTriangle()] * 10 ** 6)
    res = c.apply(op(SceneOperation.ADD, huge), timeout=180)
    assert list(res.codes) == [R.MALFORMED_MESH] and "cap" in res.messages[0] and res.version == 1
    # nothing was published for the refused requests and the scene is as before
    ros_node.spin_for(0.5)
    assert c.scenes[-1].version == 1 and [o.id for o in c.scenes[-1].obstacles] == [o.id for o in before.obstacles]
    good = c.apply(op(SceneOperation.ADD, box("crate", [0.6, 3.6, 1.8])))
    assert list(good.codes) == [R.APPLIED] and good.version == 2
    assert model_node.poll() is None


def test_check_path_valid_invalid_trajectory_and_malformed(model_node, ros_node):
    c = Client(ros_node)
    C = CheckPath.Response
    robot = RobotModel.default()
    path = dense(OVER_THE_WALL)
    res = c.check(poses=path)
    assert res.error_code == C.SUCCESS and res.valid and res.scene_version == 1, res.message
    straight = dense([[1.8, 0.4, 0.1], [1.8, 3.6, 0.1]], n=80)
    res = c.check(poses=straight)
    local = Scene.load("icra2021", robot)
    from cdpr_model.path_validity import check_path
    ref = check_path(local, straight)
    assert res.error_code == C.SUCCESS and not res.valid
    assert res.first_invalid_index == ref.first_invalid_index and res.reason == ref.reason
    assert res.first_invalid_arc_length == pytest.approx(ref.first_invalid_arc_length, abs=1e-12)
    assert "collision" in res.reason and "/" in res.reason
    # the same path as a cable-length trajectory (forward kinematics from the current pose)
    res = c.check(lengths=robot.cable_lengths(path), names=robot.cable_names)
    assert res.error_code == C.SUCCESS and res.valid, res.message
    # a box on the path: the same path becomes invalid, in the new scene version
    k = 120
    add = c.apply(op(SceneOperation.ADD, box("intruder", path[k, :3], size=0.3)))
    assert list(add.codes) == [R.APPLIED]
    res = c.check(poses=path)
    assert not res.valid and "intruder" in res.reason and res.scene_version == 2
    assert res.first_invalid_index < k
    # malformed requests
    for bad in (c.check(), c.check(poses=path, lengths=robot.cable_lengths(path), names=robot.cable_names),
                c.check(poses=path, frame="world"),
                c.check(poses=np.vstack([path[:3], [[1.8, math.nan, 0.5, 0, 0, 0, 1]]])),
                c.check(lengths=robot.cable_lengths(path), names=["a"] * 8),
                c.check(poses=path, threshold=math.inf)):
        assert bad.error_code == C.MALFORMED_REQUEST and bad.message, bad.message
    assert model_node.poll() is None


def test_the_planning_scene_reaches_the_bag(launch, node_cmd, model_node, ros_node, tmp_path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    c = Client(ros_node)
    c.latest_scene(1)
    rec = launch(node_cmd("cdpr_bringup", "recorder_node") +
                 ["--ros-args", "-p", "bag_name:=scene", "-p", f"output_dir:={tmp_path}",
                  "-p", "expected_topics:=['/cdpr/planning_scene']"],
                 "recorder", ready_line="recorder_node subscribed to every expected topic", timeout=60)
    res = c.apply(op(SceneOperation.ADD, mesh_obstacle("tet", [0.5, 3.5, 1.5])))
    assert list(res.codes) == [R.APPLIED]
    c.latest_scene(2)
    ros_node.spin_for(1.0)
    assert launch.stop(rec) == 0
    with open(tmp_path / "scene" / "scene_0.mcap", "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        got = [msg for _, _, _, msg in reader.iter_decoded_messages(topics=["/cdpr/planning_scene"])]
    assert [m.version for m in got] == [1, 2]
    assert len(got[0].obstacles) == 18 and got[1].obstacles[-1].id == "tet"
    assert len(got[1].obstacles[-1].mesh.triangles) == 4
