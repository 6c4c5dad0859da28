"""The `make demo` path end to end: bringup, plan over DDS, execute, record, stop, review.

The bag is then checked with two independent readers: rosbags (the rosbag2 directory) and the
mcap library's reader with the mcap_ros2 decoder (the MCAP file).
"""
from __future__ import annotations

import json
import subprocess
import time
from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

# topic -> (type, minimum count) of a successful demo run
EXPECTED = {
    "/cdpr/plan_events": ("std_msgs/msg/String", 2),           # request + response
    "/cdpr/planned_path": ("nav_msgs/msg/Path", 1),
    "/cdpr/cable_trajectory": ("trajectory_msgs/msg/JointTrajectory", 1),
    "/cdpr/joint_states": ("sensor_msgs/msg/JointState", 20),
    "/cdpr/platform_pose": ("geometry_msgs/msg/PoseStamped", 20),
    "/cdpr/controller_status": ("cdpr_interfaces/msg/ControllerStatus", 2),
    "/cdpr/margins": ("cdpr_interfaces/msg/Margins", 1),
    "/cdpr/scene": ("visualization_msgs/msg/MarkerArray", 1),
    "/clock": ("rosgraph_msgs/msg/Clock", 20),
    "/diagnostics": ("diagnostic_msgs/msg/DiagnosticArray", 1),
}


def _split_msgdef(text: str, msgtype: str) -> dict:
    """rosbags types from a ros2msg schema (main type + every `MSG:` section)."""
    types: dict = {}
    sections = text.split("=" * 80 + "\n")
    types.update(get_types_from_msg(sections[0], msgtype))
    for sec in sections[1:]:
        first, _, body = sec.partition("\n")
        name = first.removeprefix("MSG: ").strip()
        pkg, _, short = name.partition("/")
        types.update(get_types_from_msg(body, f"{pkg}/msg/{short.split('/')[-1]}"))
    return types


def test_demo_end_to_end(ros_env, node_cmd, tmp_path):
    runs = tmp_path / "runs"
    t_begin = time.time_ns()
    proc = subprocess.run(node_cmd("cdpr_bringup", "demo") + ["--runs-dir", str(runs), "--name", "demo_test"],
                          env=ros_env, capture_output=True, text=True, timeout=540, cwd=str(tmp_path))
    out = proc.stdout + proc.stderr              # the 540 s only guard against a hang (no speed asserted)
    assert proc.returncode == 0, out[-6000:]
    bag = runs / "demo_test"
    assert f"bag: {bag}" in out
    assert "[demo" in out and "suite ready" in out and "execution SUCCEEDED" in out
    # through the actions, with their progress bars (issue 20)
    assert "/cdpr/compute_path" in out and "planning: path of" in out and "executing [" in out
    t_end = time.time_ns()

    summary = json.loads((bag / "summary.json").read_text())
    assert summary["success"] is True
    assert summary["planning"]["error_code"] == 0
    assert summary["controller"]["final_state"] == "SUCCEEDED"
    for png in ("scene_3d.png", "margins.png", "cable_lengths.png", "tensions.png"):
        assert (bag / png).read_bytes()[:4] == b"\x89PNG"

    # 1. rosbags on the rosbag2 directory
    store = get_typestore(Stores.ROS2_JAZZY)
    with Reader(bag) as reader:
        conns = {c.topic: c for c in reader.connections}
        for topic, (msgtype, minimum) in EXPECTED.items():
            assert topic in conns, f"{topic} missing from the bag; topics: {sorted(conns)}"
            assert conns[topic].msgtype == msgtype
            assert conns[topic].msgcount >= minimum, f"{topic}: {conns[topic].msgcount} messages"
            store.register(_split_msgdef(conns[topic].msgdef.data, msgtype))
        assert t_begin <= reader.start_time <= reader.end_time <= t_end + 1
        first: dict = {}
        last: dict = {}
        prev = 0
        for conn, t, raw in reader.messages():
            assert t >= prev
            prev = t
            if conn.topic in EXPECTED:
                msg = store.deserialize_cdr(raw, conn.msgtype)
                first.setdefault(conn.topic, msg)
                last[conn.topic] = msg
    assert set(first) == set(EXPECTED)
    assert last["/cdpr/controller_status"].state_name == "SUCCEEDED"
    assert len(last["/cdpr/cable_trajectory"].joint_names) == 8
    assert len(last["/cdpr/joint_states"].position) == 8
    events = [json.loads(m.data) for m in (first["/cdpr/plan_events"], last["/cdpr/plan_events"])]
    assert all(isinstance(e, dict) for e in events)
    goal = last["/cdpr/planned_path"].poses[-1].pose.position
    assert (goal.x, goal.y, goal.z) == pytest.approx((1.8, 3.6, 0.1), abs=1e-6)

    # 2. the mcap library's reader on the MCAP file
    with open(bag / "demo_test_0.mcap", "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary_rec = reader.get_summary()
        assert reader.get_header().profile == "ros2"
        channels = {c.topic: c for c in summary_rec.channels.values()}
        for topic, (msgtype, minimum) in EXPECTED.items():
            ch = channels[topic]
            assert summary_rec.schemas[ch.schema_id].name == msgtype
            assert summary_rec.schemas[ch.schema_id].encoding == "ros2msg" and ch.message_encoding == "cdr"
            assert summary_rec.statistics.channel_message_counts[ch.id] >= minimum
        seen: dict = {}
        for schema, channel, message, decoded in reader.iter_decoded_messages(topics=list(EXPECTED)):
            seen.setdefault(channel.topic, []).append(decoded)
    assert seen["/cdpr/controller_status"][-1].state_name == "SUCCEEDED"
    assert seen["/cdpr/joint_states"][0].name[0] == "cable_1"
