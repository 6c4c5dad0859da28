"""BagWriter: bags read back by independent readers (mcap + mcap_ros2, rosbags), crash safety."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from mcap.reader import NonSeekingReader, make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from cdpr_bringup.bagdir import (BagError, BagWriter, is_finalized, iter_raw_messages, qos_profile,
                                 read_metadata, reindex)

REPO = Path(__file__).resolve().parents[3]
T0 = 1_700_000_000_000_000_000  # ns since epoch


@pytest.fixture(scope="module")
def ts():
    store = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    for name in ("Margins", "ControllerStatus"):
        text = (REPO / "src" / "cdpr_interfaces" / "msg" / f"{name}.msg").read_text()
        types.update(get_types_from_msg(text, f"cdpr_interfaces/msg/{name}"))
    store.register(types)
    return store


def joint_state(ts, i: int):
    T = ts.types
    return T["sensor_msgs/msg/JointState"](
        header=T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=i, nanosec=7 * i),
                                        frame_id="cdpr_base"),
        name=[f"cable_{k + 1}" for k in range(8)],
        position=np.array([1.0 + 0.01 * i + k for k in range(8)]),
        velocity=np.array([0.1 * k for k in range(8)]),
        effort=np.array([10.0 + i + k for k in range(8)]))


def clock(ts, i: int):
    T = ts.types
    return T["rosgraph_msgs/msg/Clock"](clock=T["builtin_interfaces/msg/Time"](sec=i // 100, nanosec=(i % 100) * 10_000_000))


def string(ts, text: str):
    return ts.types["std_msgs/msg/String"](data=text)


def write_demo_bag(ts, bag: Path, n_js: int = 60, n_clock: int = 120, chunk_size: int = 4096):
    """Writes a small bag; returns {topic: [(t_ns, bytes)]} of what went in."""
    written: dict[str, list[tuple[int, bytes]]] = {"/cdpr/joint_states": [], "/clock": [],
                                                   "/cdpr/plan_events": [], "/cdpr/controller_status": []}
    with BagWriter(bag, chunk_size=chunk_size, chunk_interval=10.0) as w:
        w.add_topic("/cdpr/joint_states", "sensor_msgs/msg/JointState", offered_qos=[qos_profile(depth=10)])
        w.add_topic("/clock", "rosgraph_msgs/msg/Clock", offered_qos=[qos_profile(reliability="best_effort", depth=1)])
        w.add_topic("/cdpr/plan_events", "std_msgs/msg/String",
                    offered_qos=[qos_profile(durability="transient_local", depth=5)])
        w.add_topic("/cdpr/controller_status", "cdpr_interfaces/msg/ControllerStatus",
                    offered_qos=[qos_profile()])
        t = T0
        ev = bytes(ts.serialize_cdr(string(ts, '{"event": "request"}'), "std_msgs/msg/String"))
        w.write("/cdpr/plan_events", ev, t)
        written["/cdpr/plan_events"].append((t, ev))
        for i in range(n_clock):
            t = T0 + 1_000_000 * (i + 1)
            data = bytes(ts.serialize_cdr(clock(ts, i), "rosgraph_msgs/msg/Clock"))
            w.write("/clock", data, t)
            written["/clock"].append((t, data))
            if i % 2 == 0 and len(written["/cdpr/joint_states"]) < n_js:
                data = bytes(ts.serialize_cdr(joint_state(ts, i // 2), "sensor_msgs/msg/JointState"))
                w.write("/cdpr/joint_states", data, t + 10, publish_time_ns=t)
                written["/cdpr/joint_states"].append((t + 10, data))
        CS = ts.types["cdpr_interfaces/msg/ControllerStatus"]
        status = CS(header=ts.types["std_msgs/msg/Header"](stamp=ts.types["builtin_interfaces/msg/Time"](sec=1, nanosec=2),
                                                           frame_id=""),
                    state=2, state_name="SUCCEEDED", progress=1.0, sim_time=12.5, tracking_error_rms=0.001,
                    tracking_error_max=0.004, min_tension=3.0, max_tension=70.0, active_faults=[],
                    trajectories_refused=0, last_refusal="", scene_version=0, last_scene_stop="",
                    comparison_valid=True, planned_mean_capacity=0.3, executed_mean_capacity=0.29,
                    planned_mean_dexterity=0.1, executed_mean_dexterity=0.1,
                    planned_min_cable_obstacle_clearance=0.05, executed_min_cable_obstacle_clearance=0.04,
                    planned_min_platform_obstacle_clearance=0.2, executed_min_platform_obstacle_clearance=0.19)
        data = bytes(ts.serialize_cdr(status, "cdpr_interfaces/msg/ControllerStatus"))
        t += 5
        w.write("/cdpr/controller_status", data, t)
        written["/cdpr/controller_status"].append((t, data))
    return written


def test_bag_reads_back_with_mcap_reader(ts, tmp_path):
    bag = tmp_path / "run1"
    written = write_demo_bag(ts, bag)
    files = list(bag.iterdir())
    assert sorted(p.name for p in files) == ["metadata.yaml", "run1_0.mcap"]
    with open(bag / "run1_0.mcap", "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        assert header.profile == "ros2"
        summary = reader.get_summary()
        assert summary is not None
        assert all(s.encoding == "ros2msg" for s in summary.schemas.values())
        assert all(c.message_encoding == "cdr" for c in summary.channels.values())
        by_topic = {c.topic: c for c in summary.channels.values()}
        assert set(by_topic) == set(written)
        assert summary.statistics.message_count == sum(len(v) for v in written.values())
        for topic, msgs in written.items():
            assert summary.statistics.channel_message_counts[by_topic[topic].id] == len(msgs)
        assert summary.statistics.chunk_count >= 3  # 4 KiB chunks: chunked and indexed
        assert len(summary.chunk_indexes) == summary.statistics.chunk_count
        qos = yaml.safe_load(by_topic["/cdpr/plan_events"].metadata["offered_qos_profiles"])
        assert qos[0]["durability"] == "transient_local"
        # Raw bytes stored unchanged; decoding with the schema text gives back the fields.
        got: dict[str, list] = {t: [] for t in written}
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            got[channel.topic].append((message.log_time, bytes(message.data), decoded))
        for topic, msgs in written.items():
            assert [(t, d) for t, d, _ in got[topic]] == msgs
        js_first, js_last = got["/cdpr/joint_states"][0][2], got["/cdpr/joint_states"][-1][2]
        assert list(js_first.name) == [f"cable_{k + 1}" for k in range(8)]
        assert js_first.header.stamp.sec == 0 and js_last.header.stamp.sec == 59
        assert js_last.position[3] == pytest.approx(1.0 + 0.59 + 3)
        assert js_last.effort[7] == pytest.approx(10.0 + 59 + 7)
        status = got["/cdpr/controller_status"][0][2]
        assert status.state_name == "SUCCEEDED" and status.executed_min_cable_obstacle_clearance == 0.04
        metas = list(reader.iter_metadata())
        assert [m.name for m in metas] == ["rosbag2"]
        assert "serialized_metadata" in metas[0].metadata


def test_bag_reads_back_with_rosbags(ts, tmp_path):
    bag = tmp_path / "run2"
    written = write_demo_bag(ts, bag)
    with Reader(bag) as reader:
        topics = {c.topic: c for c in reader.connections}
        assert set(topics) == set(written)
        assert topics["/cdpr/joint_states"].msgtype == "sensor_msgs/msg/JointState"
        assert topics["/cdpr/controller_status"].msgtype == "cdpr_interfaces/msg/ControllerStatus"
        for topic, msgs in written.items():
            assert topics[topic].msgcount == len(msgs)
        assert reader.message_count == sum(len(v) for v in written.values())
        all_t = sorted(t for v in written.values() for t, _ in v)
        assert reader.start_time == all_t[0]
        assert reader.end_time == all_t[-1] + 1  # rosbags reports end exclusive
        q = topics["/cdpr/plan_events"].ext.offered_qos_profiles[0]
        assert q.durability.name == "TRANSIENT_LOCAL" and q.depth == 5
        assert topics["/clock"].ext.offered_qos_profiles[0].reliability.name == "BEST_EFFORT"
        seen = {t: [] for t in written}
        for conn, t, raw in reader.messages():
            seen[conn.topic].append((t, bytes(raw)))
        for topic in written:
            assert seen[topic] == written[topic]
        first = ts.deserialize_cdr(seen["/clock"][0][1], "rosgraph_msgs/msg/Clock")
        last = ts.deserialize_cdr(seen["/clock"][-1][1], "rosgraph_msgs/msg/Clock")
        assert (first.clock.sec, first.clock.nanosec) == (0, 0)
        assert (last.clock.sec, last.clock.nanosec) == (1, 190_000_000)


def test_metadata_is_rosbag2_v9(ts, tmp_path):
    bag = tmp_path / "run3"
    written = write_demo_bag(ts, bag)
    meta = read_metadata(bag)
    assert meta["version"] == 9 and meta["storage_identifier"] == "mcap"
    assert meta["relative_file_paths"] == ["run3_0.mcap"]
    all_t = sorted(t for v in written.values() for t, _ in v)
    assert meta["starting_time"]["nanoseconds_since_epoch"] == all_t[0]
    assert meta["duration"]["nanoseconds"] == all_t[-1] - all_t[0]
    assert meta["message_count"] == len(all_t)
    for entry in meta["topics_with_message_count"]:
        tm = entry["topic_metadata"]
        assert tm["serialization_format"] == "cdr"
        assert isinstance(tm["offered_qos_profiles"], list)
        assert entry["message_count"] == len(written[tm["name"]])
    hashes = {e["topic_metadata"]["name"]: e["topic_metadata"]["type_description_hash"]
              for e in meta["topics_with_message_count"]}
    assert hashes["/clock"] == ts.hash_rihs01("rosgraph_msgs/msg/Clock")


def test_time_bounded_chunks(tmp_path, ts):
    data = bytes(ts.serialize_cdr(string(ts, "x"), "std_msgs/msg/String"))
    with BagWriter(tmp_path / "b", chunk_size=10 ** 7, chunk_interval=0.02) as w:
        w.add_topic("/cdpr/x", "std_msgs/msg/String")
        for i in range(5):
            w.write("/cdpr/x", data, T0 + i)
            time.sleep(0.03)
            w.tick()
    with open(tmp_path / "b" / "b_0.mcap", "rb") as f:
        assert make_reader(f).get_summary().statistics.chunk_count == 5


def test_bad_use_raises_clear_errors(tmp_path):
    with BagWriter(tmp_path / "c") as w:
        with pytest.raises(BagError) as err:
            w.write("/cdpr/nope", b"\x00\x01\x00\x00", T0)
        assert err.value.code == "UNKNOWN_TOPIC"
        with pytest.raises(BagError):
            w.add_topic("relative", "std_msgs/msg/String")
        w.add_topic("/cdpr/a", "std_msgs/msg/String")
        with pytest.raises(BagError) as err:
            w.add_topic("/cdpr/a", "std_msgs/msg/Bool")
        assert err.value.code == "TYPE_CONFLICT"
    with pytest.raises(BagError) as err:
        BagWriter(tmp_path / "c")
    assert err.value.code == "BAG_EXISTS"
    with pytest.raises(BagError):
        qos_profile(reliability="sometimes")
    with pytest.raises(BagError):
        BagWriter(tmp_path / "d", compression="zip")


CHILD = textwrap.dedent("""
    import sys, time
    sys.path[:0] = {paths!r}
    from cdpr_bringup.bagdir import BagWriter, qos_profile
    w = BagWriter({bag!r}, chunk_size=10**7, chunk_interval=0.05)
    w.add_topic('/cdpr/counter', 'std_msgs/msg/UInt32', offered_qos=[qos_profile()])
    i = 0
    while True:
        # CDR: 4-byte encapsulation header (little endian) + uint32
        w.write('/cdpr/counter', b'\\x00\\x01\\x00\\x00' + i.to_bytes(4, 'little'), {t0} + i * 1000)
        i += 1
        if i == 40:
            w.flush()
            print('flushed', i, flush=True)
        time.sleep(0.005)
""")


def test_sigkill_leaves_readable_file(tmp_path):
    bag = tmp_path / "killed"
    paths = [str(REPO / "src" / "cdpr_model"), str(REPO / "src" / "cdpr_bringup")]
    proc = subprocess.Popen([sys.executable, "-c", CHILD.format(paths=paths, bag=str(bag), t0=T0)],
                            stdout=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline()
        assert line.strip() == "flushed 40"
        time.sleep(0.4)  # several more time-bounded chunks, plus a partial one
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
    assert proc.returncode == -signal.SIGKILL
    mcap_path = bag / "killed_0.mcap"
    assert not is_finalized(mcap_path)
    # An independent streaming reader gets every message of the closed chunks, in order.
    values = []
    with open(mcap_path, "rb") as f:
        try:
            for _, channel, message in NonSeekingReader(f).iter_messages(log_time_order=False):
                values.append(int.from_bytes(message.data[4:8], "little"))
        except Exception:  # the truncated tail ends the stream
            pass
    assert len(values) >= 40
    assert values == list(range(len(values)))
    ours = [int.from_bytes(m.data[4:8], "little") for m in iter_raw_messages(mcap_path)]
    assert ours == values
    # metadata.yaml (written at start, refreshed per chunk) never claims more than the file holds
    meta = read_metadata(bag)
    assert 40 <= meta["message_count"] <= len(values)
    # reindex makes it a complete bag for indexed readers again
    body = reindex(bag)
    assert body["message_count"] == len(values)
    assert is_finalized(mcap_path)
    with Reader(bag) as reader:
        got = [int.from_bytes(raw[4:8], "little") for _, _, raw in reader.messages()]
    assert got == values
    assert (bag / "killed_0.mcap.unfinalized").is_file()
