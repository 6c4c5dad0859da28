"""viz_node: the Foxglove view of a running suite, checked with an independent protocol client.

The client (helpers/foxglove_client.py) speaks the Foxglove WebSocket protocol over loopback
(``websockets``, subprotocol ``foxglove.sdk.v1``) and decodes messages as the Foxglove app does
(protobuf from the advertised descriptor set, JSON). The oracle is the ROS side: the
``/cdpr/platform_pose`` and ``/cdpr/margins`` messages this test receives over DDS, matched by
their stamps to what the view served.
"""
from __future__ import annotations

import math
import re
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from geometry_msgs.msg import PoseStamped
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from cdpr_interfaces.msg import ControllerStatus, Margins
from cdpr_interfaces.srv import PlanPath

sys.path.insert(0, str(Path(__file__).resolve().parent / "helpers"))
from foxglove_client import FoxgloveClient  # noqa: E402

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                     history=HistoryPolicy.KEEP_LAST)
PORT_RE = re.compile(r"viz_node ready: serving ws://(127\.0\.0\.1):(\d+)")


def _url(proc) -> str:
    m = PORT_RE.search(proc.log_text())
    assert m, proc.log_text()[-3000:]
    return f"ws://{m.group(1)}:{m.group(2)}"


def _key(stamp) -> tuple[int, int]:
    return (int(stamp.sec), int(stamp.nanosec))


def _platform(rec):
    """(stamp key, [x y z qx qy qz qw]) of the platform entity of a scene message, else None."""
    for e in rec.decoded.entities:
        if e.id == "platform":
            p = e.cubes[0].pose
            return ((e.timestamp.seconds, e.timestamp.nanos),
                    [p.position.x, p.position.y, p.position.z, p.orientation.x, p.orientation.y, p.orientation.z,
                     p.orientation.w])
    return None


def test_view_of_a_planned_execution_matches_the_platform_pose(launch, node_cmd, ros_node):
    """bringup --viz: plan over DDS, execute, and watch it through the view (default parameters:
    the scene at <= 60 Hz wall, the plot channels at the controller's full rate)."""
    suite = launch(node_cmd("cdpr_bringup", "bringup") + ["--no-record", "--viz", "-p", "viz_node:port:=0"],
                   "bringup", ready_line="bringup ready", timeout=120)
    url = _url(suite)
    poses = ros_node.collect(PoseStamped, "/cdpr/platform_pose", 1000)
    margins = ros_node.collect(Margins, "/cdpr/margins", 1000)
    statuses = ros_node.collect(ControllerStatus, "/cdpr/controller_status", LATCHED)
    client = FoxgloveClient(url, ["/viz/scene", "/cdpr/margins", "/cdpr/joint_states", "/viz/tracking_error"],
                            timeout=240, max_messages=200_000).start()
    try:
        assert client.wait_subscribed(20), f"channels advertised: {client.channels}, error {client.error!r}"
        assert client.subprotocol == "foxglove.sdk.v1"
        # static entities arrive on subscription: frame, exit points and the scenario's 18 boxes
        assert client.wait_for(lambda ms: any(e.id == "obstacle/box_18" for m in ms if m.topic == "/viz/scene"
                                              for e in m.decoded.entities), timeout=15), client.error
        req = PlanPath.Request()
        req.seed = 1
        res = ros_node.call_service(ros_node.create_client(PlanPath, "/cdpr/plan_path"), req, timeout=150)
        assert res.error_code == PlanPath.Response.SUCCESS, res.message
        done = ros_node.spin_until(lambda: any(s.state == ControllerStatus.STATE_SUCCEEDED for s in statuses),
                                   timeout=150)
        assert done, f"execution did not finish; last status {statuses[-1] if statuses else None}"
        # the view lags behind on a loaded machine: wait (generously) until it has served the held
        # goal pose, instead of a fixed settle time
        at_goal = client.wait_for(lambda ms: any(p is not None and p[1][1] > 3.5 for p in
                                                 (_platform(m) for m in ms if m.topic == "/viz/scene")), timeout=60)
        assert at_goal, "the view never served the pose at the goal"
        ros_node.spin_for(0.5)
    finally:
        client.stop()
    assert client.error is None, repr(client.error)

    # 1. every platform pose the view served equals the /cdpr/platform_pose of the same stamp
    ros_poses = {_key(m.header.stamp): [m.pose.position.x, m.pose.position.y, m.pose.position.z,
                                        m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z,
                                        m.pose.orientation.w] for m in poses}
    served = [p for p in (_platform(r) for r in client.of("/viz/scene")) if p is not None]
    matched = [(ros_poses[k], v) for k, v in served if k in ros_poses]
    # the scene is rate-limited (<= 60 Hz wall): the count depends on the load, the equality does not
    assert len(matched) >= 5, f"{len(served)} scene poses served, {len(matched)} matched to ROS poses"
    diff = np.array([np.subtract(a, b) for a, b in matched])
    assert np.max(np.linalg.norm(diff[:, :3], axis=1)) <= 1e-3
    assert np.max(np.abs(diff[:, 3:])) <= 1e-6
    ys = [v[1] for _, v in served]
    assert min(ys) < 0.5 and max(ys) > 3.5, "the served poses cover the motion from start to goal"
    stamps = sorted({k[0] + 1e-9 * k[1] for k, _ in served})
    gaps = np.diff(stamps)
    print(f"served {len(stamps)} scene poses, largest gap {gaps.max():.3f} s (sim); viz_node: "
          + "; ".join(ln.split("stats: ")[1] for ln in suite.log_text().splitlines() if "stats: " in ln))

    # 2. cables, planned path and trail are there and consistent
    cables = [e for m in client.of("/viz/scene") for e in m.decoded.entities if e.id == "cables"][-1].lines[0]
    assert len(cables.points) == 16 and len(cables.colors) == 16
    assert all(c.b > 0.5 and c.r < 0.6 for c in cables.colors)     # taut, inside [t_min, t_max]: shades of blue
    chunks = {int(e.id.split("/")[1]): e.lines[0].points for m in client.of("/viz/scene") for e in m.decoded.entities
              if e.id.startswith("executed_trail/")}
    trail = [p for k in sorted(chunks) for p in chunks[k]]
    assert len(trail) > 100 and trail[0].y < 0.5 and trail[-1].y > 3.5
    paths = [e for m in client.of("/viz/scene") for e in m.decoded.entities if e.id == "planned_path"]
    assert paths, "no planned path entity"
    path = paths[-1].lines[0].points
    goal = res.smoothed_path.poses[-1].pose.position
    assert len(path) == len(res.smoothed_path.poses)
    assert (path[-1].x, path[-1].y, path[-1].z) == pytest.approx((goal.x, goal.y, goal.z), abs=1e-9)

    # 3. the margins channel: decodable JSON equal to /cdpr/margins of the same stamp
    ros_margins = {_key(m.header.stamp): m for m in margins}
    served_m = [r.decoded for r in client.of("/cdpr/margins")]
    assert len(served_m) >= 100
    pairs = [(ros_margins[(d["header"]["stamp"]["sec"], d["header"]["stamp"]["nanosec"])], d) for d in served_m
             if (d["header"]["stamp"]["sec"], d["header"]["stamp"]["nanosec"]) in ros_margins]
    assert len(pairs) >= 50
    for m, d in pairs:
        assert (d["capacity"], d["capacity_raw"], d["dexterity"], d["global_index"], d["wrench_feasible"],
                d["wrench_space"]) == (m.capacity, m.capacity_raw, m.dexterity, m.global_index, m.wrench_feasible,
                                       m.wrench_space)
    assert all(d["wrench_feasible"] and 0 < d["dexterity"] <= 1 for d in served_m)

    # 4. tensions and the tracking error are plottable and plausible
    efforts = [r.decoded["effort"] for r in client.of("/cdpr/joint_states")]
    assert efforts and all(len(e) == 8 and all(1.0 <= t <= 86.0 for t in e) for e in efforts)
    errs = [r.decoded for r in client.of("/viz/tracking_error")]
    assert len(errs) >= 20 and all(len(e["cables"]) == 8 for e in errs)
    print(f"viz tracking error: max {max(e['max'] for e in errs) * 1e3:.3f} mm over {len(errs)} messages")
    assert max(e["max"] for e in errs) < 0.02          # the controller's fault limit (config/controller.yaml)
    assert all(math.isclose(e["max"], max(abs(c) for c in e["cables"])) for e in errs)


def test_view_survives_clients_that_connect_and_disconnect_repeatedly(launch, node_cmd):
    launch(node_cmd("cdpr_controller_sim", "controller_node"), "controller", ready_line="controller_node ready",
           timeout=60)
    viz = launch(node_cmd("cdpr_bringup", "viz_node") + ["--ros-args", "-p", "port:=0"], "viz",
                 ready_line="viz_node ready", timeout=60)
    url = _url(viz)
    for k in range(12):          # a fixed count of rounds; the timeouts only guard against a hang
        mode = k % 3     # 0: clean close after data, 1: TCP dropped after data, 2: gone before any data
        client = FoxgloveClient(url, ["/viz/scene", "/cdpr/joint_states"], timeout=60, abort=(mode == 1)).start()
        if mode != 2:
            assert client.wait_for(lambda ms: any(m.topic == "/viz/scene" for m in ms), timeout=60), \
                f"round {k}: no scene message ({client.error!r})"
        client.stop()
        if mode == 0:
            assert client.error is None, f"round {k}: {client.error!r}"
        assert viz.poll() is None, f"viz_node exited in round {k}:\n{viz.log_text()[-3000:]}"
    # a new client still gets the whole view: static entities and the held start pose
    with FoxgloveClient(url, ["/viz/scene"], timeout=20) as client:
        assert client.wait_for(lambda ms: {"frame", "platform"} <= {e.id for m in ms for e in m.decoded.entities},
                               timeout=10), client.error
        held = next(p for p in (_platform(r) for r in reversed(client.of("/viz/scene"))) if p is not None)[1]
    np.testing.assert_allclose(held[:3], [1.8, 0.4, 0.1], atol=3e-3)   # scenario start (controller holds it)
    assert "Traceback" not in viz.log_text()


def test_bad_port_is_a_clear_error(launch, node_cmd):
    first = launch(node_cmd("cdpr_bringup", "viz_node") + ["--ros-args", "-p", "port:=0"], "viz1",
                   ready_line="viz_node ready", timeout=60)
    port = _url(first).rsplit(":", 1)[1]
    second = launch(node_cmd("cdpr_bringup", "viz_node") + ["--ros-args", "-p", f"port:={port}"], "viz2")
    assert second.wait(timeout=60) == 2
    out = second.log_text()
    assert "error [VIZ_SERVER_FAILED]" in out and f"127.0.0.1:{port}" in out and "Traceback" not in out, out
    third = launch(node_cmd("cdpr_bringup", "viz_node") + ["--ros-args", "-p", "port:=70000"], "viz3")
    assert third.wait(timeout=60) == 2
    # a port beyond 65535 is out of the parameter's range (issue 26): refused before any server starts
    assert "error [BAD_PARAMETER]" in third.log_text() and "port" in third.log_text(), third.log_text()
    assert "Traceback" not in third.log_text(), third.log_text()


def test_workspace_mesh_is_served_on_subscribe(launch, node_cmd, tmp_path):
    """workspace_mesh:=<workspace_map --3d STL>: the entity 'workspace' (a triangle list) reaches a
    subscribing client; a missing file is a clear error at start."""
    from cdpr_model.workspace_map import main
    assert main(["--3d", "--resolution", "0.4", "--no-png", "--out", str(tmp_path)]) == 0
    import trimesh
    mesh = trimesh.load(tmp_path / "workspace.stl", force="mesh")
    viz = launch(node_cmd("cdpr_bringup", "viz_node") + ["--ros-args", "-p", "port:=0", "-p",
                                                         f"workspace_mesh:={tmp_path / 'workspace.stl'}"],
                 "viz", ready_line="viz_node ready", timeout=60)
    with FoxgloveClient(_url(viz), ["/viz/scene"], timeout=20) as client:
        assert client.wait_for(lambda ms: any(e.id == "workspace" for m in ms for e in m.decoded.entities),
                               timeout=15), client.error
        ent = next(e for m in client.of("/viz/scene") for e in m.decoded.entities if e.id == "workspace")
    tri = ent.triangles[0]
    assert len(tri.indices) == 3 * len(mesh.faces) and len(tri.points) == len(mesh.vertices)
    bad = launch(node_cmd("cdpr_bringup", "viz_node") + ["--ros-args", "-p", "port:=0", "-p",
                                                         f"workspace_mesh:={tmp_path / 'nope.stl'}"], "viz_bad")
    assert bad.wait(timeout=60) == 2
    assert "cannot read the workspace mesh" in bad.log_text() and "Traceback" not in bad.log_text(), bad.log_text()


def test_replay_feeds_the_view_from_a_bag(launch, node_cmd, tmp_path):
    """cdpr-replay --viz: the poses of a bag come out of the view unchanged."""
    import rclpy.serialization
    from cdpr_bringup.bagdir import BagWriter, qos_profile
    bag = tmp_path / "bag"
    sent = []
    with BagWriter(bag) as w:
        w.add_topic("/cdpr/platform_pose", "geometry_msgs/msg/PoseStamped", offered_qos=[qos_profile()])
        t0 = time.time_ns()
        for k in range(150):                                    # 1.5 s of a straight motion at 100 Hz
            m = PoseStamped()
            m.header.frame_id = "cdpr_base"
            m.header.stamp.sec, m.header.stamp.nanosec = 50 + k // 100, (k % 100) * 10_000_000
            m.pose.position.x, m.pose.position.y, m.pose.position.z = 1.0 + 0.01 * k, 2.0, 1.0
            m.pose.orientation.z, m.pose.orientation.w = math.sin(0.05), math.cos(0.05)
            sent.append(m)
            w.write("/cdpr/platform_pose", rclpy.serialization.serialize_message(m), t0 + k * 10_000_000)
    rep = launch(node_cmd("cdpr_bringup", "cdpr-replay") + [str(bag), "--viz", "--viz-port", "0", "--start-delay", "4",
                                                            "--viz-linger", "2"], "replay", ready_line="viz_node ready",
                 timeout=60)
    with FoxgloveClient(_url(rep), ["/viz/scene"], timeout=40) as client:
        assert rep.wait(timeout=30) == 0, rep.log_text()[-2000:]          # the replay ended (after lingering)
    served = dict(p for p in (_platform(r) for r in client.of("/viz/scene")) if p is not None)
    # how many of the 150 poses make it into scene updates (<= 60 Hz wall) depends on the load;
    # that some do, each unchanged, is the property (below)
    assert len(served) >= 1, f"{len(served)} of 150 poses in scene updates (<= 60 Hz)"
    # the trail takes every pose: all 150 positions, in order
    chunks = {int(e.id.split("/")[1]): e.lines[0].points for m in client.of("/viz/scene") for e in m.decoded.entities
              if e.id.startswith("executed_trail/")}
    trail = [(q.x, q.y, q.z) for k in sorted(chunks) for i, q in enumerate(chunks[k]) if i > 0 or k == min(chunks)]
    assert trail == [(m.pose.position.x, m.pose.position.y, m.pose.position.z) for m in sent]
    for m in sent:
        k = _key(m.header.stamp)
        if k in served:
            assert served[k][:3] == [m.pose.position.x, m.pose.position.y, m.pose.position.z]
            assert served[k][5:] == pytest.approx([math.sin(0.05), math.cos(0.05)], abs=1e-12)
    assert "done, 150 messages published" in rep.log_text()
    assert "viz_node stats: 150 poses in" in rep.log_text()
