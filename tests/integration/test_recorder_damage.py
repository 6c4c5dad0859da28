"""cdpr-review and cdpr-replay on damaged copies of a bag recorded here by recorder_node (issue 26,
item 7): each kind of damage the issue found exits with code 2 and a clear message that counts the
lost messages where the file's summary allows it. The oracle is the intact bag read by rosbags (an
independent rosbag2 reader) and its chunk layout read by the ``mcap`` library."""
from __future__ import annotations

import io
import os
import shutil
import struct
import subprocess
from pathlib import Path

import pytest

pytest.importorskip("rclpy")  # collected only in the ROS environment (make test)

from mcap.data_stream import ReadDataStream  # noqa: E402
from mcap.reader import make_reader  # noqa: E402
from mcap.records import Chunk, Message  # noqa: E402
from mcap.stream_reader import breakup_chunk  # noqa: E402
from rosbags.rosbag2 import Reader  # noqa: E402

N_STATES = 400


def _record(launch, node_cmd, ros_node, out: Path) -> Path:
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String

    rec = launch(node_cmd("cdpr_bringup", "recorder_node") +
                 ["--ros-args", "-p", "bag_name:=run", "-p", f"output_dir:={out}", "-p", "chunk_size:=8192"],
                 "recorder", ready_line="recorder_node ready", timeout=60)
    latched = ros_node.create_publisher(String, "/cdpr/plan_events", QoSProfile(
        depth=5, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    js = ros_node.create_publisher(JointState, "/cdpr/joint_states", QoSProfile(
        depth=N_STATES, reliability=ReliabilityPolicy.RELIABLE))
    assert ros_node.spin_until(lambda: latched.get_subscription_count() >= 1 and js.get_subscription_count() >= 1,
                               60), "the recorder did not subscribe"
    latched.publish(String(data='{"event": "request", "request": 1}'))
    for i in range(N_STATES):
        m = JointState(name=[f"cable_{k + 1}" for k in range(8)], position=[1.0 + 0.001 * i] * 8,
                       effort=[10.0 + k for k in range(8)])
        m.header.stamp.sec, m.header.stamp.nanosec = 100 + i // 100, (i % 100) * 10_000_000
        js.publish(m)
        if i % 50 == 0:
            ros_node.spin_for(0.01)
    bag = out / "run"
    # every message on disk (the recorder rewrites metadata.yaml after each chunk), then a clean stop
    assert ros_node.spin_until(lambda: _recorded(bag) >= N_STATES + 1, 120), _recorded(bag)
    assert launch.stop(rec) == 0
    return bag


def _recorded(bag: Path) -> int:
    import yaml
    try:
        return int(yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]["message_count"])
    except (OSError, KeyError, TypeError, ValueError):
        return 0


def _chunks(data: bytes) -> list[tuple[int, int, int]]:
    """(start, end, messages) of each chunk of an intact file, by the mcap library."""
    reader = make_reader(io.BytesIO(data))
    summary = reader.get_summary()
    out = []
    for ci in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
        chunk = Chunk.read(ReadDataStream(io.BytesIO(data[ci.chunk_start_offset + 9:
                                                          ci.chunk_start_offset + ci.chunk_length])))
        n = sum(isinstance(r, Message) for r in breakup_chunk(chunk, validate_crc=True))
        out.append((ci.chunk_start_offset, ci.chunk_start_offset + ci.chunk_length, n))
    return out


def test_review_and_replay_report_each_kind_of_damage(launch, node_cmd, ros_node, ros_env, tmp_path):
    bag = _record(launch, node_cmd, ros_node, tmp_path)
    with Reader(bag) as reader:
        total = reader.message_count
    assert total == N_STATES + 1
    mcap = next(bag.glob("*.mcap"))
    data = mcap.read_bytes()
    chunks = _chunks(data)
    assert len(chunks) >= 4 and sum(n for _, _, n in chunks) == total
    mid = len(data) // 2
    first = chunks[0]

    def lost_line(lo: int, hi: int) -> str:
        """What the tools must say when bytes [lo, hi) are damaged: the messages of the chunks
        that overlap them are lost (a chunk is skipped whole when its CRC fails)."""
        lost = sum(n for a, b, n in chunks if not (b <= lo or a >= hi))
        if not lost:
            return f"all {total} messages (per the file's summary) read"
        return f"{lost} of {total} messages (per the file's summary) lost, {total - lost} read"

    kinds = {   # name: (file bytes, text every tool prints)
        "empty": (b"", "empty file (0 bytes)"),
        "random": (os.urandom(len(data)), "not an MCAP file"),
        "header_flipped": (bytes(b ^ 0xFF for b in data[:64]) + data[64:], lost_line(0, 64)),
        "zeroed_4k": (data[:mid] + b"\0" * 4096 + data[mid + 4096:], lost_line(mid, mid + 4096)),
        "ff_4k": (data[:mid] + b"\xff" * 4096 + data[mid + 4096:], lost_line(mid, mid + 4096)),
        "chunk_length_2_62": (data[:first[0] + 1] + struct.pack("<Q", 2 ** 62) + data[first[0] + 9:],
                              f"all {total} messages (per the file's summary) read"),
    }
    for name, (content, text) in kinds.items():
        copy = tmp_path / name
        shutil.copytree(bag, copy)
        (copy / mcap.name).write_bytes(content)
        for tool, args in (("cdpr-review", ["--no-plots"]), ("cdpr-replay", ["--start-delay", "0"])):
            proc = subprocess.run(node_cmd("cdpr_bringup", tool) + [str(copy), *args], env=ros_env,
                                  capture_output=True, text=True, timeout=120)
            assert proc.returncode == 2, (name, tool, proc.stdout[-2000:], proc.stderr[-2000:])
            assert "error [CORRUPT_BAG]" in proc.stderr and text in proc.stderr, (name, tool, proc.stderr)
            assert "Traceback" not in proc.stderr, (name, tool, proc.stderr)
    # and the intact bag: a clean review (exit 1: this is no planned run) and no error
    proc = subprocess.run(node_cmd("cdpr_bringup", "cdpr-review") + [str(bag), "--no-plots"], env=ros_env,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1 and "CORRUPT_BAG" not in proc.stderr, proc.stderr
    assert f"bag              : {total} messages" in proc.stdout
