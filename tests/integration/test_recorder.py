"""recorder_node and cdpr-replay over real DDS, checked with independent readers (mcap, rosbags)."""
from __future__ import annotations

import os
import signal
import time
from pathlib import Path

import pytest
import yaml
from mcap.reader import NonSeekingReader, make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore

from cdpr_bringup.bagdir import is_finalized, reindex

JAZZY = get_typestore(Stores.ROS2_JAZZY)


def _qos(reliable=True, latched=False, depth=10):
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    return QoSProfile(depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


def _recorder(launch, node_cmd, out: Path, name: str, *extra: str):
    return launch(node_cmd("cdpr_bringup", "recorder_node") +
                  ["--ros-args", "-p", f"bag_name:={name}", "-p", f"output_dir:={out}", *extra],
                  f"recorder_{name}", ready_line="recorder_node ready", timeout=30)


def _wait_matched(ros_node, pubs, timeout=10.0):
    assert ros_node.spin_until(lambda: all(p.get_subscription_count() >= 1 for p in pubs), timeout), \
        "recorder did not subscribe to every topic"


def test_recorder_records_topics_with_their_qos(launch, node_cmd, ros_node, tmp_path):
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String

    # A latched message published before the recorder exists must still be recorded.
    latched = ros_node.create_publisher(String, "/cdpr/plan_events", _qos(latched=True, depth=5))
    latched.publish(String(data='{"event": "request", "seed": 3}'))
    t_begin = time.time_ns()
    rec = _recorder(launch, node_cmd, tmp_path, "bag1")
    js = ros_node.create_publisher(JointState, "/cdpr/joint_states", _qos(depth=50))
    clock = ros_node.create_publisher(Clock, "/clock", _qos(depth=50))
    diag = ros_node.create_publisher(DiagnosticArray, "/diagnostics", _qos())
    fast = ros_node.create_publisher(String, "/cdpr/best_effort", _qos(reliable=False))
    other = ros_node.create_publisher(String, "/not_cdpr", _qos())
    _wait_matched(ros_node, [latched, js, clock, diag, fast])
    ros_node.spin_for(0.3)
    for i in range(50):
        m = JointState(name=[f"cable_{k + 1}" for k in range(8)], position=[1.0 + i + 0.1 * k for k in range(8)],
                       effort=[10.0 + k for k in range(8)])
        m.header.stamp.sec, m.header.frame_id = i, "cdpr_base"
        js.publish(m)
        c = Clock()
        c.clock.sec, c.clock.nanosec = 100 + i, 5
        clock.publish(c)
        fast.publish(String(data=str(i)))
        other.publish(String(data="ignored"))
        if i % 10 == 0:
            diag.publish(DiagnosticArray(status=[DiagnosticStatus(name="controller", message=f"tick {i}")]))
        ros_node.spin_for(0.01)
    latched.publish(String(data='{"event": "response", "error_code": 0}'))
    ros_node.spin_for(0.5)
    assert launch.stop(rec) == 0
    t_end = time.time_ns()
    assert "recorder_node stopped" in rec.log_text()

    bag = tmp_path / "bag1"
    assert sorted(p.name for p in bag.iterdir()) == ["bag1_0.mcap", "metadata.yaml"]
    assert is_finalized(bag / "bag1_0.mcap")
    expected = {"/cdpr/plan_events": ("std_msgs/msg/String", 2), "/cdpr/joint_states": ("sensor_msgs/msg/JointState", 50),
                "/clock": ("rosgraph_msgs/msg/Clock", 50), "/diagnostics": ("diagnostic_msgs/msg/DiagnosticArray", 5)}
    # rosbags (independent rosbag2 reader)
    with Reader(bag) as reader:
        conns = {c.topic: c for c in reader.connections}
        assert "/not_cdpr" not in conns
        assert set(conns) == set(expected) | {"/cdpr/best_effort"}
        for topic, (msgtype, count) in expected.items():
            assert conns[topic].msgtype == msgtype
            assert conns[topic].msgcount == count, topic
        assert 1 <= conns["/cdpr/best_effort"].msgcount <= 50
        assert conns["/cdpr/plan_events"].ext.offered_qos_profiles[0].durability.name == "TRANSIENT_LOCAL"
        assert conns["/cdpr/best_effort"].ext.offered_qos_profiles[0].reliability.name == "BEST_EFFORT"
        assert t_begin <= reader.start_time and reader.end_time <= t_end + 1
        by_topic: dict[str, list] = {}
        last_t = 0
        for conn, t, raw in reader.messages():
            assert t >= last_t
            last_t = t
            by_topic.setdefault(conn.topic, []).append(JAZZY.deserialize_cdr(raw, conn.msgtype))
    events = [m.data for m in by_topic["/cdpr/plan_events"]]
    assert events == ['{"event": "request", "seed": 3}', '{"event": "response", "error_code": 0}']
    assert list(by_topic["/cdpr/joint_states"][0].position)[:2] == [1.0, 1.1]
    assert by_topic["/cdpr/joint_states"][-1].header.stamp.sec == 49
    assert by_topic["/clock"][-1].clock.sec == 149
    assert by_topic["/diagnostics"][-1].status[0].message == "tick 40"
    # mcap (independent MCAP reader + ROS 2 decoder using the stored schemas)
    with open(bag / "bag1_0.mcap", "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert reader.get_header().profile == "ros2"
        assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
        decoded = {}
        for schema, channel, message, msg in reader.iter_decoded_messages(topics=["/cdpr/joint_states"]):
            decoded.setdefault(channel.topic, []).append(msg)
        assert len(decoded["/cdpr/joint_states"]) == 50
        assert decoded["/cdpr/joint_states"][-1].position[7] == pytest.approx(49 + 1.0 + 0.7)
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 9 and meta["storage_identifier"] == "mcap"


def test_recorder_sigkill_leaves_readable_bag(launch, node_cmd, ros_node, tmp_path):
    from std_msgs.msg import UInt32

    rec = _recorder(launch, node_cmd, tmp_path, "killed", "-p", "chunk_interval:=0.2")
    pub = ros_node.create_publisher(UInt32, "/cdpr/counter", _qos(depth=100))
    _wait_matched(ros_node, [pub])
    ros_node.spin_for(0.3)
    sent_before = 0
    for i in range(150):
        pub.publish(UInt32(data=i))
        ros_node.spin_for(0.01)
        if i == 99:
            ros_node.spin_for(0.8)   # > chunk_interval: messages 0..99 are in closed chunks
            sent_before = 100
    os.killpg(rec.pid, signal.SIGKILL)
    rec.wait(timeout=10)
    mcap_path = tmp_path / "killed" / "killed_0.mcap"
    assert not is_finalized(mcap_path)
    values = []
    with open(mcap_path, "rb") as f:
        try:
            for _, channel, message in NonSeekingReader(f).iter_messages(log_time_order=False):
                values.append(JAZZY.deserialize_cdr(message.data, "std_msgs/msg/UInt32").data)
        except Exception:  # the file ends inside its last, unfinished chunk
            pass
    assert values[:sent_before] == list(range(sent_before))
    reindex(tmp_path / "killed")
    with Reader(tmp_path / "killed") as reader:
        got = [JAZZY.deserialize_cdr(raw, c.msgtype).data for c, _, raw in reader.messages()]
    assert got == values


def test_replay_republishes_with_timing_and_qos(launch, node_cmd, ros_node, tmp_path):
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String, UInt32

    from cdpr_bringup.bagdir import BagWriter, qos_profile

    t0 = 1_700_000_000_000_000_000
    with BagWriter(tmp_path / "src") as w:
        w.add_topic("/cdpr/plan_events", "std_msgs/msg/String", offered_qos=[qos_profile(durability="transient_local")])
        w.add_topic("/cdpr/counter", "std_msgs/msg/UInt32", offered_qos=[qos_profile()])
        w.write("/cdpr/plan_events", serialize_message(String(data="latched")), t0)
        for i in range(20):
            w.write("/cdpr/counter", serialize_message(UInt32(data=i)), t0 + 100_000_000 * (i + 1))
    counter = []
    ros_node.create_subscription(UInt32, "/cdpr/counter", lambda m: counter.append((time.monotonic(), m.data)), _qos(depth=100))
    proc = launch(node_cmd("cdpr_bringup", "cdpr-replay") + [str(tmp_path / "src"), "--rate", "2", "--start-delay", "0.5",
                                                                "--wait-subscribers", "20"],
                  "replay")
    assert ros_node.spin_until(lambda: len(counter) >= 2, timeout=40)
    # a subscriber that joins after the latched message was replayed still gets it
    late = ros_node.collect(String, "/cdpr/plan_events", _qos(latched=True))
    ok = ros_node.spin_until(lambda: len(counter) == 20 and len(late) == 1, timeout=20)
    assert ok, f"counter {[v for _, v in counter]}, latched {len(late)}"
    assert late[0].data == "latched"
    assert [v for _, v in counter] == list(range(20))
    # the spacing (recorded / rate) is the schedule's, tested without a clock in
    # tests/unit/bringup/test_bag_damage.py::test_replay_spacing; wall-clock gaps measured here
    # would only measure the machine's load
    proc.wait(timeout=10)
    assert proc.returncode == 0
    assert "done, 21 messages published" in proc.log_text()
