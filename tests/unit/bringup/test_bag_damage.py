"""Damaged and short bags (issue 26, item 7): cdpr-review and cdpr-replay read what can be read,
count what was lost against the file's own summary (or metadata.yaml), and exit 2.

The bags are written by the recorder's writer (conftest's synthetic run) and damaged as the issue
found them: 0 bytes, random bytes, the header flipped, 4 KB zeroed or 0xFF in the middle of a
finalized bag, a chunk length of 2^62, a finalized bag cut short, and a killed recorder's file with
a hole. The oracle is the intact file read by the ``mcap`` library itself: its summary's statistics
and chunk index, and the messages of each chunk as ``mcap`` parses them."""
from __future__ import annotations

import io
import os
import shutil
import struct
import zlib
from pathlib import Path

import pytest
from mcap.data_stream import ReadDataStream
from mcap.reader import make_reader
from mcap.records import Chunk, Message
from mcap.stream_reader import breakup_chunk

from cdpr_bringup import replay
from cdpr_bringup import review as rv
from cdpr_bringup.bagdir import BagError, mcap_files
from cdpr_bringup.bagread import CORRUPT_BAG, read_bag


@pytest.fixture(scope="module")
def recorded(tmp_path_factory, typestore):
    """One intact finalized bag and the mcap library's view of it."""
    import importlib.util           # conftest is not importable under importlib mode
    spec = importlib.util.spec_from_file_location("bringup_conftest", Path(__file__).with_name("conftest.py"))
    conf = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(conf)
    bag = tmp_path_factory.mktemp("bags") / "intact"
    conf.write_run(typestore, bag)
    f = mcap_files(bag)[0]
    data = f.read_bytes()
    with f.open("rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        fh.seek(0)
        messages = [(c.topic, m.log_time, bytes(m.data)) for _, c, m in reader.iter_messages(log_time_order=False)]
    chunks = []                     # (start, end, [(topic, log_time, data)]) per chunk, by mcap
    for ci in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
        chunk = Chunk.read(ReadDataStream(io.BytesIO(data[ci.chunk_start_offset + 9:
                                                          ci.chunk_start_offset + ci.chunk_length])))
        msgs = [(summary.channels[r.channel_id].topic, r.log_time, bytes(r.data))
                for r in breakup_chunk(chunk, validate_crc=True) if isinstance(r, Message)]
        chunks.append((ci.chunk_start_offset, ci.chunk_start_offset + ci.chunk_length, msgs))
    assert summary.statistics.message_count == len(messages) == sum(len(c[2]) for c in chunks) > 1000
    assert len(chunks) >= 10
    return {"bag": bag, "data": data, "messages": messages, "chunks": chunks,
            "total": summary.statistics.message_count}


def _damaged(recorded, tmp_path: Path, name: str, data: bytes) -> Path:
    bag = tmp_path / name
    shutil.copytree(recorded["bag"], bag)
    mcap_files(bag)[0].write_bytes(data)
    return bag


def _surviving(recorded, lo: int, hi: int) -> list:
    """The messages of every chunk that does not overlap the byte range [lo, hi)."""
    return [m for a, b, msgs in recorded["chunks"] if b <= lo or a >= hi for m in msgs]


def _read(bag: Path):
    r = read_bag(bag)
    return r, [(m.topic, m.log_time_ns, m.data) for m in r.messages]


def _review_exit(bag: Path, capsys) -> tuple[int, str, str]:
    rc = rv.main([str(bag), "--no-plots"])
    out = capsys.readouterr()
    return rc, out.out, out.err


def _replay_exit(bag: Path, capsys) -> tuple[int, str]:
    rc = replay.main([str(bag), "--start-delay", "0"])      # refuses before any ROS set-up
    return rc, capsys.readouterr().err


def test_an_intact_bag_reads_whole_and_agrees_with_mcap(recorded, capsys):
    r, msgs = _read(recorded["bag"])
    assert r.intact and r.expected == r.read == recorded["total"] and r.lost == 0
    assert msgs == recorded["messages"]
    assert r.files[0].via_index and r.files[0].expected_source == "the file's summary"
    rc, out, err = _review_exit(recorded["bag"], capsys)
    assert rc == 0 and "DAMAGED" not in out and err == ""


def test_the_writer_records_a_data_section_crc(recorded):
    data = recorded["data"]
    summary_start = struct.unpack_from("<Q", data, len(data) - 8 - 29 + 9)[0]
    pos = summary_start - 13                                  # DataEnd: opcode, length 4, crc
    assert data[pos] == 0x0F
    crc = struct.unpack_from("<I", data, pos + 9)[0]
    assert crc != 0 and crc == zlib.crc32(data[:pos])


@pytest.mark.parametrize("fill", [b"\x00", b"\xff"], ids=["zeroed", "0xff"])
def test_4kb_overwritten_in_the_middle(recorded, tmp_path, capsys, fill):
    """Before: 5,686 of 8,612 read as "complete" (zeros), "no messages" (0xFF). Now: every chunk
    but the one hit is read through the index, and the loss is counted."""
    data = recorded["data"]
    lo = len(data) // 2
    hi = lo + 4096
    bag = _damaged(recorded, tmp_path, "hole", data[:lo] + fill * 4096 + data[hi:])
    want = _surviving(recorded, lo, hi)
    lost = recorded["total"] - len(want)
    assert 0 < lost < recorded["total"] // 4
    r, msgs = _read(bag)
    assert msgs == want
    assert not r.intact and r.read == len(want) and r.expected == recorded["total"] and r.lost == lost
    assert any("CRC" in d for d in r.files[0].damage)
    rc, out, err = _review_exit(bag, capsys)
    assert rc == 2
    assert "error [CORRUPT_BAG]" in err and f"{lost} of {recorded['total']} messages (per the file's summary) lost" in err
    assert f"DAMAGED: {lost} of {recorded['total']} messages lost" in out
    s = rv.review(bag, plots=False)
    assert s["success"] is False and s["recording"]["complete"] is False
    assert s["bag"]["integrity"]["lost_messages"] == lost and s["bag"]["message_count"] == len(want)
    by_topic = s["bag"]["integrity"]["files"][0]["lost_by_topic"]
    assert sum(by_topic.values()) == lost
    rc, err = _replay_exit(bag, capsys)
    assert rc == 2 and f"{lost} of {recorded['total']} messages" in err and "--salvage" in err


def test_a_chunk_length_of_2_62_is_read_through_the_index(recorded, tmp_path, capsys):
    """Before: "no messages" from both tools. Now: all of them, and the damage is reported."""
    data = recorded["data"]
    start = recorded["chunks"][3][0]
    assert data[start] == 0x06
    bag = _damaged(recorded, tmp_path, "len62", data[:start + 1] + struct.pack("<Q", 2 ** 62) + data[start + 9:])
    r, msgs = _read(bag)
    assert msgs == recorded["messages"] and r.lost == 0 and not r.intact
    assert any("length field says 4611686018427387904" in d for d in r.files[0].damage)
    rc, out, err = _review_exit(bag, capsys)
    assert rc == 2 and f"all {recorded['total']} messages (per the file's summary) read" in err
    s = rv.review(bag, plots=False)
    assert s["recording"]["complete"] is True and any("every message recovered" in n for n in s["notes"])
    rc, err = _replay_exit(bag, capsys)
    assert rc == 2 and "read through the index" in err


def test_a_flipped_header_loses_only_the_first_chunk(recorded, tmp_path, capsys):
    data = recorded["data"]
    bag = _damaged(recorded, tmp_path, "flip", bytes(b ^ 0xFF for b in data[:64]) + data[64:])
    want = _surviving(recorded, 0, 64)
    r, msgs = _read(bag)
    assert msgs == want and r.lost == recorded["total"] - len(want) > 0
    assert "the file's start (MCAP magic) is damaged" in r.files[0].damage
    assert _review_exit(bag, capsys)[0] == 2 and _replay_exit(bag, capsys)[0] == 2


@pytest.mark.parametrize("kind", ["empty", "random"])
def test_a_file_that_is_not_mcap(recorded, tmp_path, capsys, kind):
    """Before: exit 1, "0 messages ... recording: complete". Now: CORRUPT_BAG, exit 2."""
    data = b"" if kind == "empty" else os.urandom(len(recorded["data"]))
    bag = _damaged(recorded, tmp_path, kind, data)
    with pytest.raises(BagError) as err:
        read_bag(bag)
    assert err.value.code == CORRUPT_BAG
    assert f"metadata.yaml lists {recorded['total']} messages" in str(err.value)
    rc, out, err_text = _review_exit(bag, capsys)
    assert rc == 2 and out == "" and "error [CORRUPT_BAG]" in err_text
    assert ("empty file (0 bytes)" if kind == "empty" else "not an MCAP file") in err_text
    rc, err_text = _replay_exit(bag, capsys)
    assert rc == 2 and "error [CORRUPT_BAG]" in err_text


def test_a_finalized_bag_cut_short_is_short_against_its_metadata(recorded, tmp_path, capsys):
    data = recorded["data"]
    cut = len(data) // 2
    bag = _damaged(recorded, tmp_path, "cut", data[:cut])
    want = [m for a, b, msgs in recorded["chunks"] if b <= cut for m in msgs]
    r, msgs = _read(bag)
    assert msgs == want
    f = r.files[0]
    assert not f.finalized and f.truncated and f.expected_source == "metadata.yaml"
    assert f.lost == recorded["total"] - len(want) > 0
    rc, _, err = _review_exit(bag, capsys)
    assert rc == 2 and f"{f.lost} of {recorded['total']} messages (per metadata.yaml) lost" in err
    assert "cut short" in err


def test_a_killed_recorders_file_reads_on_after_a_hole(recorded, tmp_path):
    """No summary to go by: the reader finds the next whole chunk after the damage."""
    data = recorded["data"]
    end_of_chunks = recorded["chunks"][-1][1]
    unfinalized = data[:end_of_chunks]                 # as after a SIGKILL once the last chunk was out
    a, b, _ = recorded["chunks"][5]
    lo = a + (b - a) // 3
    holed = unfinalized[:lo] + b"\0" * 4096 + unfinalized[lo + 4096:]
    bag = _damaged(recorded, tmp_path, "killed", holed)
    want = _surviving(recorded, lo, lo + 4096)
    r, msgs = _read(bag)
    assert not r.files[0].via_index and not r.files[0].finalized
    assert msgs == want and r.lost == recorded["total"] - len(want) > 0
    assert any("read on from the next whole chunk" in d for d in r.files[0].damage)
    # the same file without the hole is a killed recorder's bag: nothing lost, not damaged
    bag2 = _damaged(recorded, tmp_path, "killed_clean", unfinalized)
    r2, msgs2 = _read(bag2)
    assert r2.intact and msgs2 == recorded["messages"]


def test_damage_outside_the_chunks_is_caught_by_the_data_crc(recorded, tmp_path, capsys):
    """A byte flipped in a message index record (between chunks) loses no message, but the bag
    is not intact: the data-section CRC says so."""
    data = bytearray(recorded["data"])
    a, b, _ = recorded["chunks"][2]
    assert data[b] == 0x07                              # the message index after the chunk
    data[b + 20] ^= 0x55
    bag = _damaged(recorded, tmp_path, "index", bytes(data))
    r, msgs = _read(bag)
    assert msgs == recorded["messages"] and r.lost == 0 and not r.intact
    assert any("fails its CRC outside the chunks" in d for d in r.files[0].damage)
    assert _review_exit(bag, capsys)[0] == 2


def test_replay_spacing(tmp_path):
    """cdpr-replay's schedule (no clock involved): messages in log-time order whatever the file
    order, each due at its recorded offset divided by the rate."""
    from cdpr_bringup.bagdir import BagWriter, qos_profile

    t0 = 1_700_000_000_000_000_000
    stamps = [t0 + 100_000_000 * k for k in (0, 3, 1, 2, 7, 4)]          # written out of order
    with BagWriter(tmp_path / "b") as w:
        w.add_topic("/cdpr/x", "std_msgs/msg/UInt32", offered_qos=[qos_profile()])
        for k, t in enumerate(stamps):
            w.write("/cdpr/x", bytes([0, 1, 0, 0, k, 0, 0, 0]), t)
    schedule, info = replay.load_schedule(tmp_path / "b", None)
    assert [t for t, _, _ in schedule] == sorted(stamps) and info["/cdpr/x"]["count"] == 6
    assert [d[4] for _, _, d in schedule] == [0, 2, 3, 1, 5, 4]
    for rate in (1.0, 2.0, 0.5):
        want = [(t - t0) * 1e-9 / rate for t in sorted(stamps)]
        assert replay.due_offsets([t for t, _, _ in schedule], rate) == pytest.approx(want, abs=1e-12)
    assert replay.due_offsets([], 2.0) == []


def test_a_repair_never_hides_a_loss(recorded, tmp_path, capsys):
    """reindex of a killed recorder's file with a hole: it keeps the prefix before the hole, and
    the bag stays reported as damaged, with the count, after the repair."""
    from cdpr_bringup.bagdir import is_finalized, reindex

    data = recorded["data"]
    unfinalized = data[:recorded["chunks"][-1][1]]
    a, b, _ = recorded["chunks"][5]
    bag = _damaged(recorded, tmp_path, "holed", unfinalized[:a + 100] + b"\0" * 4096 + unfinalized[a + 4196:])
    body = reindex(bag)
    assert is_finalized(mcap_files(bag)[0])
    prefix = sum(len(m) for _, _, m in recorded["chunks"][:5])        # the chunks before the hole
    assert body["message_count"] == prefix
    assert body["custom_data"]["reindex_lost"] == str(recorded["total"] - prefix)
    r, msgs = _read(bag)
    assert msgs == recorded["messages"][:prefix] and not r.intact
    assert any(f"{recorded['total'] - prefix} of the {recorded['total']} messages" in d for d in r.files[0].damage)
    assert _review_exit(bag, capsys)[0] == 2
    # a killed recorder's bag without damage: reindex loses nothing and the bag is intact
    clean = _damaged(recorded, tmp_path, "clean", unfinalized)
    assert "reindex_lost" not in reindex(clean)["custom_data"]
    assert read_bag(clean).intact
