"""Checked reading of a bag: every message that can be read, and an account of what could not.

:func:`read_bag` reads every MCAP file of a bag directory (or one ``.mcap`` file) and returns the
messages with a :class:`FileCheck` per file: how many messages the file's own summary (its
``Statistics`` record; for a file without one, ``metadata.yaml``) says it holds, how many were
read, and what was found damaged. ``cdpr-review`` and ``cdpr-replay`` read bags only through it
and treat a bag that is not :attr:`BagRead.intact` as corrupt (exit code 2, docs/recording.md).

How a file is read:

* **With a summary** (a finalized file whose footer and summary section are intact, summary CRC
  checked): through the summary's chunk index. Each chunk is read at the offset and length the
  index gives, whatever its own length field says (a chunk length of 2^62 costs nothing), its CRC
  is checked, and a chunk that fails is skipped: the message index records after it say how many
  messages it held, so the loss is counted exactly. The start of the file (magic, header) and the
  data-section CRC (when the writer recorded one, as :class:`~cdpr_bringup.bagdir.BagWriter` does)
  are checked too, so damage outside the chunks is reported even when no message was lost.
* **Without one** (a recorder killed before it closed the file, or a damaged footer/summary): the
  records in file order, chunk CRCs checked. At a damaged region the reader searches forward for
  the next whole chunk (a chunk record whose fields agree and whose CRC matches) and goes on from
  there. A record cut by the end of the file is the normal tail of a killed writer
  (:attr:`FileCheck.truncated`), not damage. The expected count is ``metadata.yaml``'s, which the
  recorder refreshes only after a chunk is on disk.

A file with neither a readable start nor a readable summary (0 bytes, random bytes) is not an
MCAP file: :class:`~cdpr_bringup.bagdir.BagError` with code ``CORRUPT_BAG``.
"""
from __future__ import annotations

import io
import struct
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable

from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import Channel, ChunkIndex, Footer, Message, MessageIndex, Schema, Statistics
from mcap.records import Chunk
from mcap.stream_reader import StreamReader, breakup_chunk

from .bagdir import BagError, RawMessage, mcap_files, read_metadata

#: Error code of a bag that cannot be read whole (review and replay exit with 2).
CORRUPT_BAG = "CORRUPT_BAG"
MAGIC = b"\x89MCAP0\r\n"
_FOOTER_LEN = 1 + 8 + 8 + 8 + 4          # opcode, length, summary_start, summary_offset_start, crc
_KNOWN_OPCODES = frozenset(int(o) for o in Opcode)
_COMPRESSIONS = ("", "lz4", "zstd")
_CHUNK_FIXED = 8 + 8 + 8 + 4 + 4          # start/end time, uncompressed size, crc, compression length


class _Bad(Exception):
    """A record that does not parse or fails its CRC (the reason is the message)."""


@dataclass
class FileCheck:
    """What reading one MCAP file found. Counts are messages; ``expected`` is None when neither
    the file's summary nor ``metadata.yaml`` says how many it should hold."""

    path: Path
    size: int
    finalized: bool
    via_index: bool = False
    read: int = 0
    read_by_topic: dict[str, int] = field(default_factory=dict)
    expected: int | None = None
    expected_by_topic: dict[str, int] = field(default_factory=dict)
    expected_source: str = ""
    damage: list[str] = field(default_factory=list)
    truncated: bool = False

    @property
    def lost(self) -> int | None:
        """Messages the file should hold but that could not be read (None: unknown)."""
        return None if self.expected is None else max(0, self.expected - self.read)

    @property
    def lost_by_topic(self) -> dict[str, int]:
        return {t: n - self.read_by_topic.get(t, 0) for t, n in sorted(self.expected_by_topic.items())
                if n > self.read_by_topic.get(t, 0)}

    @property
    def intact(self) -> bool:
        """Nothing damaged and nothing missing."""
        return not self.damage and not self.lost

    def describe(self) -> str:
        """One line: what is wrong with the file (empty when it is intact)."""
        if self.intact:
            return ""
        if self.expected is None:
            count = f"{self.read} messages read, an unknown number lost (no summary, no metadata.yaml count)"
        elif self.lost:
            count = (f"{self.lost} of {self.expected} messages (per {self.expected_source}) lost, "
                     f"{self.read} read")
        else:
            count = f"all {self.expected} messages (per {self.expected_source}) read"
        by_topic = self.lost_by_topic
        if by_topic:
            count += " (lost: " + ", ".join(f"{t} {n}" for t, n in by_topic.items()) + ")"
        found = list(self.damage)
        if self.truncated:
            found.append("the file ends inside a record (cut short, or its writer was killed)")
        what = "; ".join(found) if found else "the file holds fewer messages than it should (short)"
        return f"{self.path}: {count}: {what}"

    def as_dict(self) -> dict[str, Any]:
        return {"file": str(self.path), "bytes": self.size, "finalized": self.finalized,
                "read_via": "index" if self.via_index else "records", "read_messages": self.read,
                "expected_messages": self.expected, "expected_source": self.expected_source or None,
                "lost_messages": self.lost, "lost_by_topic": self.lost_by_topic, "damage": list(self.damage),
                "truncated_tail": self.truncated, "intact": self.intact, "problem": self.describe() or None}


@dataclass
class BagRead:
    """The readable messages of a bag (file order) and one :class:`FileCheck` per file."""

    path: Path
    messages: list[RawMessage]
    files: list[FileCheck]

    @property
    def intact(self) -> bool:
        return all(f.intact for f in self.files)

    @property
    def read(self) -> int:
        return sum(f.read for f in self.files)

    @property
    def expected(self) -> int | None:
        counts = [f.expected for f in self.files]
        return None if any(c is None for c in counts) else sum(c for c in counts if c is not None)

    @property
    def lost(self) -> int | None:
        counts = [f.lost for f in self.files]
        known = [c for c in counts if c is not None]
        if any(c is None for c in counts):
            return sum(known) if known and sum(known) > 0 else None
        return sum(known)

    @property
    def finalized(self) -> bool:
        return all(f.finalized for f in self.files)

    def problems(self) -> list[str]:
        return [f.describe() for f in self.files if not f.intact]

    def as_dict(self) -> dict[str, Any]:
        return {"intact": self.intact, "read_messages": self.read, "expected_messages": self.expected,
                "lost_messages": self.lost, "files": [f.as_dict() for f in self.files]}


def read_bag(bag: str | Path) -> BagRead:
    """Every readable message of a bag directory or ``.mcap`` file, with the checks of each file
    (see the module docstring). Raises :class:`BagError`: ``NOT_A_BAG`` (no such path, no .mcap
    file), ``CORRUPT_BAG`` (a file that is not MCAP at all: empty, random bytes)."""
    bag = Path(bag)
    if not bag.exists():
        raise BagError(f"{bag} does not exist", code="NOT_A_BAG")
    files = mcap_files(bag)
    counts = _metadata_counts(bag, files)
    repaired = _reindex_loss(bag)
    messages: list[RawMessage] = []
    checks = []
    for f in files:
        msgs, check = read_mcap(f, counts.get(f.name))
        if repaired is not None:
            lost, expected = repaired
            check.damage.append(f"repaired by reindex from a damaged file: {lost} of the {expected} messages its "
                                "metadata.yaml listed were lost before the repair")
        messages.extend(msgs)
        checks.append(check)
    return BagRead(bag if bag.is_dir() else bag.parent, messages, checks)


def _reindex_loss(bag: Path) -> tuple[int, int] | None:
    """(lost, expected) that :func:`~cdpr_bringup.bagdir.reindex` recorded, None if it lost nothing."""
    if not bag.is_dir():
        return None
    try:
        custom = read_metadata(bag).get("custom_data") or {}
        return (int(custom["reindex_lost"]), int(custom["reindex_expected"])) if "reindex_lost" in custom else None
    except (BagError, KeyError, TypeError, ValueError, AttributeError):
        return None


def _metadata_counts(bag: Path, files: list[Path]) -> dict[str, tuple[int, dict[str, int]]]:
    """{file name: (message count, {topic: count})} from ``metadata.yaml`` (topics only for a
    single-file bag); {} without usable metadata."""
    if not bag.is_dir():
        return {}
    try:
        meta = read_metadata(bag)
    except BagError:
        return {}
    out: dict[str, tuple[int, dict[str, int]]] = {}
    try:
        by_topic = {str(t["topic_metadata"]["name"]): int(t["message_count"])
                    for t in meta.get("topics_with_message_count") or []}
        for entry in meta.get("files") or []:
            out[Path(str(entry["path"])).name] = (int(entry["message_count"]), by_topic if len(files) == 1 else {})
        if not out and len(files) == 1 and "message_count" in meta:
            out[files[0].name] = (int(meta["message_count"]), by_topic)
    except (KeyError, TypeError, ValueError):
        return {}
    return out


def read_mcap(path: str | Path, expected: tuple[int, dict[str, int]] | None = None
              ) -> tuple[list[RawMessage], FileCheck]:
    """The readable messages of one MCAP file and what reading it found. ``expected``: the
    (count, {topic: count}) that ``metadata.yaml`` lists, used when the file has no summary."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise BagError(f"{path}: cannot be read: {exc}", code="NOT_A_BAG") from exc
    finalized = len(data) >= 8 + _FOOTER_LEN + 8 and data.endswith(MAGIC) and data[-8 - _FOOTER_LEN] == Opcode.FOOTER
    check = FileCheck(path, len(data), finalized)
    listed = "" if expected is None else f"; metadata.yaml lists {expected[0]} messages"
    if not data:
        raise BagError(f"{path}: empty file (0 bytes), not an MCAP file{listed}", code=CORRUPT_BAG)
    start_ok = data[:8] == MAGIC
    summary, why = _summary(data) if finalized else (None, "")
    if not start_ok and summary is None:
        raise BagError(f"{path}: not an MCAP file: no MCAP magic at its start"
                       f"{' and ' + why if why else ' and no summary at its end'} ({len(data)} bytes){listed}",
                       code=CORRUPT_BAG)
    if why:
        check.damage.append(why)
    out: list[RawMessage] = []
    if summary is not None and summary.chunk_indexes:
        _read_by_index(data, summary, check, out, start_ok)
        if check.lost and not _chunks_damaged(check) and start_ok:
            # more messages than the chunks hold: some lie outside chunks; read the records instead
            rec_out: list[RawMessage] = []
            rec_check = FileCheck(path, len(data), finalized, expected=check.expected,
                                  expected_by_topic=check.expected_by_topic, expected_source=check.expected_source)
            _walk(data, rec_check, rec_out, summary.schemas, summary.channels)
            if rec_check.read > check.read:
                out, check = rec_out, rec_check
    else:
        schemas: dict[int, Schema] = dict(summary.schemas) if summary is not None else {}
        channels: dict[int, Channel] = dict(summary.channels) if summary is not None else {}
        if summary is not None and summary.statistics is not None:
            _expect_from_statistics(check, summary.statistics, channels)
        elif expected is not None:
            check.expected, check.expected_by_topic, check.expected_source = expected[0], dict(expected[1]), \
                "metadata.yaml"
        if not start_ok:
            check.damage.append("the file's start (MCAP magic) is damaged")
        _walk(data, check, out, schemas, channels, start=8 if start_ok else 0)
    return out, check


def _chunks_damaged(check: FileCheck) -> bool:
    return any(d.startswith("chunk ") for d in check.damage)


# ---------------------------------------------------------------------------- summary
def _summary(data: bytes) -> tuple[Any, str]:
    """(mcap Summary or None, why it is unusable — "" when there is simply none)."""
    from mcap.summary import Summary

    n = len(data)
    fpos = n - 8 - _FOOTER_LEN
    if int.from_bytes(data[fpos + 1:fpos + 9], "little") != 20:
        return None, "the footer is damaged"
    summary_start, _offsets, crc = struct.unpack_from("<QQI", data, fpos + 9)
    if summary_start == 0:
        return None, ""
    if not 8 <= summary_start <= fpos:
        return None, f"the footer is damaged (summary offset {summary_start} outside the file)"
    if crc != 0 and zlib.crc32(data[summary_start:fpos + 1 + 8 + 8 + 8]) != crc:
        return None, "the summary section is damaged (CRC mismatch); read record by record instead"
    summary = Summary()
    try:
        reader = StreamReader(io.BytesIO(data[summary_start:]), skip_magic=True, record_size_limit=n)
        for record in reader.records:
            if isinstance(record, Statistics):
                summary.statistics = record
            elif isinstance(record, Schema):
                summary.schemas[record.id] = record
            elif isinstance(record, Channel):
                summary.channels[record.id] = record
            elif isinstance(record, ChunkIndex):
                summary.chunk_indexes.append(record)
            elif isinstance(record, Footer):
                break
    except Exception as exc:  # noqa: BLE001 - any parse failure means: do not trust the summary
        return None, f"the summary section is unreadable ({type(exc).__name__}); read record by record instead"
    return summary, ""


def _expect_from_statistics(check: FileCheck, stats: Statistics, channels: dict[int, Channel]) -> None:
    check.expected = int(stats.message_count)
    check.expected_source = "the file's summary"
    by_topic: dict[str, int] = {}
    for cid, count in stats.channel_message_counts.items():
        topic = channels[cid].topic if cid in channels else f"<channel {cid}>"
        by_topic[topic] = by_topic.get(topic, 0) + int(count)
    check.expected_by_topic = by_topic


# ---------------------------------------------------------------------------- records
def _u64(data: bytes, pos: int) -> int:
    return int.from_bytes(data[pos:pos + 8], "little")


def _chunk_records(body: bytes) -> list[Any]:
    """The records inside the chunk record ``body`` (the record without opcode and length),
    its fields and CRC checked; raises _Bad."""
    if len(body) < _CHUNK_FIXED + 8:
        raise _Bad("too short for a chunk")
    clen = int.from_bytes(body[28:32], "little")
    if clen > 16:
        raise _Bad("its compression field is damaged")
    compression = body[32:32 + clen].decode("utf-8", "replace")
    if compression not in _COMPRESSIONS:
        raise _Bad(f"unknown compression {compression!r} (damaged)")
    dlen = _u64(body, 32 + clen)
    start = 40 + clen
    if start + dlen != len(body):
        raise _Bad(f"its data length field ({dlen} bytes) disagrees with the record ({len(body) - start} bytes)")
    start_time, end_time, usize, crc = struct.unpack_from("<QQQI", body, 0)
    chunk = Chunk(compression=compression, data=bytes(body[start:]), message_end_time=end_time,
                  message_start_time=start_time, uncompressed_crc=crc, uncompressed_size=usize)
    try:
        records = breakup_chunk(chunk, validate_crc=True)
    except Exception as exc:  # noqa: BLE001 - CRC mismatch, bad compression, a record cut short
        raise _Bad(f"{type(exc).__name__}: {exc}".rstrip(": ")) from None
    if crc == 0 and not records:
        raise _Bad("no records")
    return records


def _message_index_count(data: bytes, index: ChunkIndex) -> int | None:
    """Messages in a chunk by its message index records (None when they are unreadable)."""
    total = 0
    for offset in index.message_index_offsets.values():
        try:
            if data[offset] != Opcode.MESSAGE_INDEX:
                return None
            length = _u64(data, offset + 1)
            rec = MessageIndex.read(ReadDataStream(io.BytesIO(data[offset + 9:offset + 9 + length])))
        except Exception:  # noqa: BLE001
            return None
        total += len(rec.records)
    return total


class _Out:
    """Turns Message records into RawMessages (per-channel strings decoded once)."""

    def __init__(self, check: FileCheck, out: list[RawMessage], schemas: dict[int, Schema],
                 channels: dict[int, Channel]) -> None:
        self.check, self.out, self.schemas, self.channels = check, out, schemas, channels
        self._cache: dict[int, tuple[str, str, dict[str, str], str]] = {}
        self.orphans: dict[int, int] = {}

    def records(self, records: Iterable[Any]) -> None:
        for record in records:
            if isinstance(record, Schema):
                self.schemas.setdefault(record.id, record)
            elif isinstance(record, Channel):
                self.channels.setdefault(record.id, record)
            elif isinstance(record, Message):
                self.message(record)

    def message(self, record: Message) -> None:
        info = self._cache.get(record.channel_id)
        if info is None:
            ch = self.channels.get(record.channel_id)
            if ch is None:
                self.orphans[record.channel_id] = self.orphans.get(record.channel_id, 0) + 1
                return
            sch = self.schemas.get(ch.schema_id)
            info = (ch.topic, sch.name if sch else "", dict(ch.metadata), sch.data.decode("utf-8", "replace") if sch else "")
            self._cache[record.channel_id] = info
        topic, msgtype, meta, schema_text = info
        self.out.append(RawMessage(topic, msgtype, bytes(record.data), record.log_time, record.publish_time,
                                   meta, schema_text))
        self.check.read += 1
        self.check.read_by_topic[topic] = self.check.read_by_topic.get(topic, 0) + 1

    def finish(self) -> None:
        if self.orphans:
            n = sum(self.orphans.values())
            self.check.damage.append(f"{n} messages of channel(s) {sorted(self.orphans)} whose channel record "
                                     "was lost cannot be attributed to a topic")


def _read_by_index(data: bytes, summary: Any, check: FileCheck, out: list[RawMessage], start_ok: bool) -> None:
    check.via_index = True
    channels: dict[int, Channel] = dict(summary.channels)
    if summary.statistics is not None:
        _expect_from_statistics(check, summary.statistics, channels)
    if not start_ok:
        check.damage.append("the file's start (MCAP magic) is damaged")
    elif data[8] != Opcode.HEADER or _u64(data, 9) > len(data):
        check.damage.append("the header record at the start of the file is damaged")
    sink = _Out(check, out, dict(summary.schemas), channels)
    n = len(data)
    for k, index in enumerate(sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)):
        s, length = index.chunk_start_offset, index.chunk_length
        where = f"chunk {k + 1} of {len(summary.chunk_indexes)} (bytes {s}-{s + length})"
        try:
            if s + length > n or length < 9:
                raise _Bad("it lies beyond the end of the file")
            if data[s] != Opcode.CHUNK:
                raise _Bad("its record type byte is damaged")
            records = _chunk_records(data[s + 9:s + length])
        except _Bad as exc:
            held = _message_index_count(data, index)
            check.damage.append(f"{where}: {exc}; its {held if held is not None else 'unknown number of'} "
                                "messages are lost")
            continue
        declared = _u64(data, s + 1)
        if declared != length - 9:
            check.damage.append(f"{where}: its length field says {declared} bytes, the index {length - 9}; "
                                "read through the index")
        sink.records(records)
    sink.finish()
    crc_at = _data_end(data, summary)
    if crc_at is not None and not check.damage:         # damage found already explains a mismatch
        pos, crc = crc_at
        if crc != 0 and zlib.crc32(data[:pos]) != crc:
            check.damage.append("the data section fails its CRC outside the chunks (message indexes or "
                                "metadata damaged; no message lost)")


def _data_end(data: bytes, summary: Any) -> tuple[int, int] | None:
    """(offset of the DataEnd record, its data-section CRC), None when it is not where expected."""
    n = len(data)
    fpos = n - 8 - _FOOTER_LEN
    summary_start = struct.unpack_from("<Q", data, fpos + 9)[0] or fpos
    pos = summary_start - 13
    if pos < 8 or data[pos] != Opcode.DATA_END or _u64(data, pos + 1) != 4:
        return None
    return pos, int.from_bytes(data[pos + 9:pos + 13], "little")


def _walk(data: bytes, check: FileCheck, out: list[RawMessage], schemas: dict[int, Schema],
          channels: dict[int, Channel], start: int = 8) -> None:
    """Read records in file order from ``start``; resynchronize on the next whole chunk after
    damage; a record cut by the end of the file sets ``check.truncated``."""
    sink = _Out(check, out, dict(schemas), dict(channels))
    n = len(data)
    pos = start
    first = True
    while pos < n:
        if pos + 9 > n:
            check.truncated = True
            break
        op = data[pos]
        length = _u64(data, pos + 1)
        end = pos + 9 + length
        reason = ""
        nxt: int | None = -1                  # -1: not searched yet
        if op not in _KNOWN_OPCODES:
            reason = f"unknown record type 0x{op:02x}"
        elif first and op != Opcode.HEADER:
            check.damage.append("the header record at the start of the file is damaged")
        first = False
        if not reason and end > n:
            nxt = _next_chunk(data, pos + 1)
            if nxt is None:
                check.truncated = True       # the tail of a writer that was killed mid-record
                break
            reason = f"a record length of {length} bytes runs past the end of the file"
        if not reason:
            body = data[pos + 9:end]
            try:
                if op == Opcode.CHUNK:
                    sink.records(_chunk_records(body))
                elif op in (Opcode.SCHEMA, Opcode.CHANNEL, Opcode.MESSAGE):
                    stream = ReadDataStream(io.BytesIO(body))
                    rec = Message.read(stream, length) if op == Opcode.MESSAGE else \
                        (Schema.read(stream) if op == Opcode.SCHEMA else Channel.read(stream))
                    sink.records([rec])
                elif op in (Opcode.FOOTER, Opcode.DATA_END):
                    break
            except _Bad as exc:
                reason = f"chunk: {exc}"
            except Exception as exc:  # noqa: BLE001 - a record that does not parse
                reason = f"{Opcode(op).name.lower()} record unreadable ({type(exc).__name__})"
            if not reason:
                pos = end
                continue
        if nxt == -1:
            nxt = _next_chunk(data, pos + 1)
        resume = n if nxt is None else nxt
        check.damage.append(f"bytes {pos}-{resume} unreadable ({reason})"
                            + ("; read on from the next whole chunk" if nxt is not None else "; nothing readable after"))
        pos = resume
    sink.finish()


def _next_chunk(data: bytes, pos: int) -> int | None:
    """Offset of the next whole chunk record at or after ``pos`` (fields agree, CRC matches)."""
    n = len(data)
    q = data.find(b"\x06", pos)
    while q != -1:
        length = _u64(data, q + 1)
        if q + 9 + _CHUNK_FIXED + 8 <= q + 9 + length <= n:
            clen = int.from_bytes(data[q + 9 + 28:q + 9 + 32], "little")
            if clen <= 16 and _u64(data, q + 9 + 32 + clen) == length - _CHUNK_FIXED - 8 - clen:
                try:
                    _chunk_records(data[q + 9:q + 9 + length])
                    return q
                except _Bad:
                    pass
        q = data.find(b"\x06", q + 1)
    return None
