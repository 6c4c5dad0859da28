"""A bag cut anywhere (the recorder SIGKILLed mid-write, a disk filled up) is read by our readers
up to its last whole message (issue 10, item 10). The docs once said mcap's streaming
``NonSeekingReader`` reads such a file as is; it raises ``EndOfFile`` at the cut, which is why
cdpr-review and cdpr-replay read through :func:`cdpr_bringup.bagdir.iter_raw_messages`."""
from __future__ import annotations

import io
import shutil
from pathlib import Path

import pytest
from mcap.exceptions import EndOfFile
from mcap.reader import NonSeekingReader

from cdpr_bringup import review as rv
from cdpr_bringup.bagdir import iter_raw_messages, mcap_files

DOC = Path(__file__).resolve().parents[3] / "docs" / "recording.md"


@pytest.fixture
def full_bag(synthetic, tmp_path):
    bag = tmp_path / "full"
    synthetic.write_run(bag)
    return bag


def _cut_copy(src: Path, dst: Path, size: int) -> Path:
    shutil.copytree(src, dst)
    f = mcap_files(dst)[0]
    data = f.read_bytes()
    f.write_bytes(data[:size])
    return dst


def test_every_cut_reads_as_a_prefix(full_bag, tmp_path):
    f = mcap_files(full_bag)[0]
    data = f.read_bytes()
    whole = [(m.topic, m.log_time_ns, m.data) for m in iter_raw_messages(f)]
    assert len(whole) > 1000
    counts = []
    for size in list(range(0, len(data), 1499)) + [len(data) - 1]:
        cut = tmp_path / "cut.mcap"
        cut.write_bytes(data[:size])
        got = [(m.topic, m.log_time_ns, m.data) for m in iter_raw_messages(cut)]
        assert got == whole[:len(got)], size
        counts.append(len(got))
    assert counts == sorted(counts) and counts[0] == 0 and counts[-1] == len(whole)


def test_review_and_replay_read_a_cut_bag(full_bag, tmp_path):
    from cdpr_bringup.replay import load_schedule
    size = mcap_files(full_bag)[0].stat().st_size
    bag = _cut_copy(full_bag, tmp_path / "half", size // 2)
    s = rv.review(bag, plots=False)
    assert not s["bag"]["finalized"] and 0 < s["bag"]["message_count"]
    assert any("not finalized" in n for n in s["notes"])
    schedule, info = load_schedule(bag, None)
    assert len(schedule) == s["bag"]["message_count"]
    assert [t for t, _, _ in schedule] == sorted(t for t, _, _ in schedule)


def test_nonseeking_reader_raises_at_the_cut_and_the_docs_say_so(full_bag):
    data = mcap_files(full_bag)[0].read_bytes()
    with pytest.raises(EndOfFile):
        for _ in NonSeekingReader(io.BytesIO(data[: len(data) // 2])).iter_messages():
            pass
    text = DOC.read_text()
    assert "Streaming readers (`mcap`'s `NonSeekingReader`" not in text      # the old, wrong claim
    assert "EndOfFile" in text
