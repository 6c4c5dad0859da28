"""ROS-free writer (and repair tool) for rosbag2-style bag directories with MCAP storage.

A bag directory ``<dir>/`` holds ``metadata.yaml`` (rosbag2 format version 9, the Jazzy one)
and ``<dir-name>_0.mcap`` (profile ``ros2``, ``ros2msg`` schemas, ``cdr`` messages, chunked and
indexed, summary at close) — what ``ros2 bag record -s mcap`` writes, so ``ros2 bag info`` /
``ros2 bag play``, ``rosbags`` and the ``mcap`` tools read it.

Messages are stored exactly as given (already CDR-serialized bytes); nothing is re-serialized.

Crash safety: a chunk is closed when it exceeds ``chunk_size`` bytes *or* when it is older than
``chunk_interval`` seconds (call :meth:`BagWriter.tick` from a timer so idle periods flush too),
and each closed chunk is flushed to the OS. After a SIGKILL, every closed chunk stays readable
by a streaming MCAP reader; :func:`reindex` then rewrites the file with a summary and footer and
refreshes ``metadata.yaml`` so indexed readers (``rosbags``, ``ros2 bag``) accept it again.
``metadata.yaml`` is written when the bag is opened and refreshed after chunk flushes with the
counts of the messages already on disk, so it never claims more than the file holds.
"""
from __future__ import annotations

import io
import os
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator, Mapping, Sequence

import yaml
from mcap.records import Channel, Footer, Message, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, IndexType, Writer

from cdpr_model.errors import CdprError

from .msgdefs import MessageDefinitionSource, normalize_type_name

METADATA_VERSION = 9
"""rosbag2 metadata format version written (Jazzy's)."""

# rosbag2 spells an infinite QoS duration as the largest int64 nanoseconds split into sec/nsec.
_INFINITE = {"sec": 9223372036, "nsec": 854775807}

_HISTORY = {"system_default", "keep_last", "keep_all", "unknown"}
_RELIABILITY = {"system_default", "reliable", "best_effort", "unknown", "best_available"}
_DURABILITY = {"system_default", "transient_local", "volatile", "unknown", "best_available"}
_LIVELINESS = {"system_default", "automatic", "manual_by_topic", "unknown", "best_available"}


class BagError(CdprError):
    """A bag directory cannot be written or read as asked."""

    code = "BAG_ERROR"


def qos_profile(history: str = "keep_last", depth: int = 10, reliability: str = "reliable",
                durability: str = "volatile", liveliness: str = "automatic",
                deadline: Mapping[str, int] | None = None, lifespan: Mapping[str, int] | None = None,
                liveliness_lease_duration: Mapping[str, int] | None = None,
                avoid_ros_namespace_conventions: bool = False) -> dict[str, Any]:
    """One offered QoS profile as rosbag2 v9 metadata stores it (policy names in lower case;
    durations ``{sec, nsec}``, default infinite)."""
    for value, allowed, what in ((history, _HISTORY, "history"), (reliability, _RELIABILITY, "reliability"),
                                 (durability, _DURABILITY, "durability"), (liveliness, _LIVELINESS, "liveliness")):
        if value not in allowed:
            raise BagError(f"QoS {what} {value!r} is not one of {sorted(allowed)}", code="BAD_QOS")
    if not isinstance(depth, int) or depth < 0:
        raise BagError(f"QoS depth must be a non-negative int, got {depth!r}", code="BAD_QOS")

    def dur(d: Mapping[str, int] | None) -> dict[str, int]:
        if d is None:
            return dict(_INFINITE)
        return {"sec": int(d["sec"]), "nsec": int(d["nsec"])}

    return {
        "history": history, "depth": depth, "reliability": reliability, "durability": durability,
        "deadline": dur(deadline), "lifespan": dur(lifespan), "liveliness": liveliness,
        "liveliness_lease_duration": dur(liveliness_lease_duration),
        "avoid_ros_namespace_conventions": bool(avoid_ros_namespace_conventions),
    }


def duration_from_ns(ns: int) -> dict[str, int]:
    """``{sec, nsec}`` of a duration in nanoseconds (rosbag2's split)."""
    ns = int(ns)
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


@dataclass
class _Topic:
    name: str
    msgtype: str
    channel_id: int
    offered_qos: list[dict[str, Any]]
    type_hash: str
    count: int = 0
    flushed_count: int = 0


@dataclass
class BagStats:
    """Counts and time range of the messages written [ns since the Unix epoch]."""

    message_count: int = 0
    start_ns: int | None = None
    end_ns: int | None = None
    topic_counts: dict[str, int] = field(default_factory=dict)


class BagWriter:
    """Writes one rosbag2 bag directory with a single MCAP file.

    Args:
        bag_dir: directory to create (must not exist, or be empty).
        chunk_size: a chunk is closed once it holds more than this many bytes.
        chunk_interval: ... or once its first message is older than this [s] (see :meth:`tick`).
        compression: ``"none"`` or ``"lz4"`` chunk compression.
        ros_distro: written to metadata (``ros_distro``).
        msgdefs: where message definitions come from (default search path).
        custom_data: string key/values stored in ``metadata.yaml`` ``custom_data``.
    """

    def __init__(self, bag_dir: str | Path, *, chunk_size: int = 256 * 1024, chunk_interval: float = 1.0,
                 compression: str = "none", ros_distro: str = "jazzy",
                 msgdefs: MessageDefinitionSource | None = None,
                 custom_data: Mapping[str, str] | None = None) -> None:
        self.path = Path(bag_dir)
        if self.path.exists() and (not self.path.is_dir() or any(self.path.iterdir())):
            raise BagError(f"bag directory {self.path} already exists and is not empty", code="BAG_EXISTS")
        if chunk_size <= 0 or not chunk_interval > 0:
            raise BagError("chunk_size and chunk_interval must be positive", code="BAD_PARAMETER")
        comp = {"none": CompressionType.NONE, "lz4": CompressionType.LZ4}.get(compression)
        if comp is None:
            raise BagError(f"compression must be 'none' or 'lz4', got {compression!r}", code="BAD_PARAMETER")
        self.path.mkdir(parents=True, exist_ok=True)
        self.mcap_path = self.path / f"{self.path.name}_0.mcap"
        self.chunk_interval = float(chunk_interval)
        self.ros_distro = ros_distro
        self.custom_data = dict(custom_data or {})
        self._msgdefs = msgdefs or MessageDefinitionSource()
        self._lock = threading.RLock()
        self._file = open(self.mcap_path, "wb")
        # data-section CRC on: a reader can tell damage outside the chunks too (bagread)
        self._writer = Writer(self._file, chunk_size=chunk_size, compression=comp,
                              index_types=IndexType.ALL, use_chunking=True, enable_data_crcs=True)
        self._writer.start(profile="ros2", library="cdpr_bringup")
        self._file.flush()
        self._schemas: dict[str, int] = {}
        self._topics: dict[str, _Topic] = {}
        self._start_ns: int | None = None
        self._end_ns: int | None = None
        self._flushed_start_ns: int | None = None
        self._flushed_end_ns: int | None = None
        self._count = 0
        self._unflushed = 0
        self._chunk_opened_at: float | None = None
        self._closed = False
        self.write_metadata(final=False)

    # -- writing -------------------------------------------------------------------------
    def add_topic(self, topic: str, msgtype: str, *, offered_qos: Sequence[Mapping[str, Any]] = (),
                  msgdef: str | None = None, type_hash: str | None = None) -> None:
        """Declare a topic before its first message.

        Args:
            topic: full topic name, e.g. ``/cdpr/joint_states``.
            msgtype: ``pkg/msg/Name``.
            offered_qos: the publishers' offered QoS profiles (see :func:`qos_profile`).
            msgdef: full ros2msg schema text; default: built from the installed ``.msg`` files.
            type_hash: ``RIHS01_...``; default: from the installed type description.
        """
        msgtype = normalize_type_name(msgtype)
        if type_hash is not None and not isinstance(type_hash, str):
            raise BagError(f"type_hash must be a string, got {type(type_hash).__name__}", code="BAD_TYPE_HASH")
        if not topic.startswith("/"):
            raise BagError(f"topic name must be absolute, got {topic!r}", code="BAD_TOPIC")
        with self._lock:
            self._check_open()
            if topic in self._topics:
                if self._topics[topic].msgtype != msgtype:
                    raise BagError(f"topic {topic} already recorded as {self._topics[topic].msgtype}, not {msgtype}",
                                   code="TYPE_CONFLICT")
                return
            if msgtype not in self._schemas:
                if msgdef is None:
                    definition = self._msgdefs.definition(msgtype)
                    msgdef = definition.text
                    if type_hash is None:
                        type_hash = definition.type_hash
                self._schemas[msgtype] = self._writer.register_schema(
                    name=msgtype, encoding="ros2msg", data=msgdef.encode("utf-8"))
            if type_hash is None:
                try:
                    type_hash = self._msgdefs.type_hash(msgtype)
                except CdprError:
                    type_hash = ""
            qos = [dict(q) for q in offered_qos]
            channel_id = self._writer.register_channel(
                topic=topic, message_encoding="cdr", schema_id=self._schemas[msgtype],
                metadata={"offered_qos_profiles": _dump_yaml(qos) if qos else "",
                          "topic_type_hash": type_hash})
            self._topics[topic] = _Topic(topic, msgtype, channel_id, qos, type_hash)

    def has_topic(self, topic: str) -> bool:
        return topic in self._topics

    def write(self, topic: str, data: bytes | bytearray | memoryview, log_time_ns: int,
              publish_time_ns: int | None = None) -> None:
        """Append one CDR-serialized message.

        Args:
            topic: a topic declared with :meth:`add_topic`.
            data: the serialized message, stored byte for byte.
            log_time_ns: receive time [ns since epoch] (rosbag2's ``recv_timestamp``).
            publish_time_ns: send time [ns]; default ``log_time_ns``.
        """
        with self._lock:
            self._check_open()
            t = self._topics.get(topic)
            if t is None:
                raise BagError(f"topic {topic} was not added to the bag", code="UNKNOWN_TOPIC")
            log_time_ns = int(log_time_ns)
            if log_time_ns < 0:
                raise BagError(f"log time must be >= 0 ns, got {log_time_ns}", code="BAD_TIME")
            pub = log_time_ns if publish_time_ns is None else int(publish_time_ns)
            if self._chunk_opened_at is None:
                self._chunk_opened_at = time.monotonic()
            chunks_before = self._chunk_count()
            self._writer.add_message(channel_id=t.channel_id, log_time=log_time_ns,
                                     data=bytes(data), publish_time=pub, sequence=t.count)
            t.count += 1
            self._count += 1
            self._unflushed += 1
            self._start_ns = log_time_ns if self._start_ns is None else min(self._start_ns, log_time_ns)
            self._end_ns = log_time_ns if self._end_ns is None else max(self._end_ns, log_time_ns)
            if self._chunk_count() != chunks_before:
                # The writer closed a chunk by size (this message included): push it to the OS.
                self._after_chunk_flush()
            elif time.monotonic() - self._chunk_opened_at >= self.chunk_interval:
                self.flush()

    def _chunk_count(self) -> int:
        # The mcap Writer keeps its statistics privately; reading them avoids a second counter
        # that could drift from what was actually written.
        return self._writer._Writer__statistics.chunk_count  # type: ignore[attr-defined]

    def tick(self) -> None:
        """Close the open chunk if it is older than ``chunk_interval`` (call from a timer)."""
        with self._lock:
            if self._closed or self._chunk_opened_at is None:
                return
            if time.monotonic() - self._chunk_opened_at >= self.chunk_interval:
                self.flush()

    def flush(self) -> None:
        """Close the open chunk, flush it to the OS and refresh ``metadata.yaml``."""
        with self._lock:
            self._check_open()
            self._writer.flush()
            self._after_chunk_flush()

    def _after_chunk_flush(self) -> None:
        self._file.flush()
        for t in self._topics.values():
            t.flushed_count = t.count
        self._flushed_start_ns, self._flushed_end_ns = self._start_ns, self._end_ns
        self._unflushed = 0
        self._chunk_opened_at = None
        self.write_metadata(final=False)

    def close(self) -> None:
        """Finish the MCAP file (last chunk, indexes, summary, footer) and write final metadata."""
        with self._lock:
            if self._closed:
                return
            self._writer.add_metadata("rosbag2", {"ROS_DISTRO": self.ros_distro,
                                                  "serialized_metadata": _dump_yaml(self._metadata_body(True))})
            self._writer.finish()
            self._file.flush()
            os.fsync(self._file.fileno())
            self._file.close()
            self._closed = True
            for t in self._topics.values():
                t.flushed_count = t.count
            self.write_metadata(final=True)

    def __enter__(self) -> "BagWriter":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def closed(self) -> bool:
        return self._closed

    def stats(self) -> BagStats:
        with self._lock:
            return BagStats(self._count, self._start_ns, self._end_ns,
                            {name: t.count for name, t in self._topics.items()})

    def _check_open(self) -> None:
        if self._closed:
            raise BagError(f"bag {self.path} is closed", code="BAG_CLOSED")

    # -- metadata ------------------------------------------------------------------------
    def _metadata_body(self, final: bool) -> dict[str, Any]:
        topics = list(self._topics.values())
        counts = [t.count if final else t.flushed_count for t in topics]
        start = self._start_ns if final else self._flushed_start_ns
        end = self._end_ns if final else self._flushed_end_ns
        total = sum(counts)
        if total == 0 or start is None or end is None:
            start_ns, duration = 0, 0
        else:
            start_ns, duration = start, end - start
        return build_metadata(
            file_name=self.mcap_path.name,
            topics=[(t.name, t.msgtype, t.offered_qos, t.type_hash, c) for t, c in zip(topics, counts)],
            start_ns=start_ns, duration_ns=duration, ros_distro=self.ros_distro,
            custom_data=self.custom_data)

    def write_metadata(self, final: bool) -> None:
        """(Re)write ``metadata.yaml`` atomically (``final``: counts include the last chunk)."""
        write_metadata_file(self.path, self._metadata_body(final))


def build_metadata(file_name: str, topics: Sequence[tuple[str, str, Sequence[Mapping[str, Any]], str, int]],
                   start_ns: int, duration_ns: int, ros_distro: str = "jazzy",
                   custom_data: Mapping[str, str] | None = None) -> dict[str, Any]:
    """The ``rosbag2_bagfile_information`` mapping (version 9) for one MCAP file.

    ``topics``: ``(name, type, offered_qos_profiles, type_description_hash, message_count)``.
    """
    total = int(sum(t[4] for t in topics))
    return {
        "version": METADATA_VERSION,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": int(duration_ns)},
        "starting_time": {"nanoseconds_since_epoch": int(start_ns)},
        "message_count": total,
        "topics_with_message_count": [
            {"topic_metadata": {"name": name, "type": msgtype, "serialization_format": "cdr",
                                # v9 stores the QoS list as YAML, not as an embedded string
                                "offered_qos_profiles": [dict(q) for q in qos],
                                "type_description_hash": type_hash},
             "message_count": int(count)}
            for name, msgtype, qos, type_hash, count in topics],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [file_name],
        "files": [{"path": file_name, "starting_time": {"nanoseconds_since_epoch": int(start_ns)},
                   "duration": {"nanoseconds": int(duration_ns)}, "message_count": total}],
        "custom_data": dict(custom_data) if custom_data else {},
        "ros_distro": ros_distro,
    }


def _dump_yaml(obj: Any) -> str:
    return yaml.safe_dump(obj, default_flow_style=False, sort_keys=False).strip()


def write_metadata_file(bag_dir: Path, body: Mapping[str, Any]) -> None:
    """Write ``metadata.yaml`` via a temporary file + rename, so a reader never sees half of it."""
    tmp = bag_dir / ".metadata.yaml.tmp"
    tmp.write_text(yaml.safe_dump({"rosbag2_bagfile_information": dict(body)},
                                  default_flow_style=False, sort_keys=False), encoding="utf-8")
    os.replace(tmp, bag_dir / "metadata.yaml")


# -- reading / repair -----------------------------------------------------------------------
def read_metadata(bag_dir: str | Path) -> dict[str, Any]:
    """The ``rosbag2_bagfile_information`` mapping of a bag directory."""
    path = Path(bag_dir) / "metadata.yaml"
    if not path.is_file():
        raise BagError(f"{bag_dir} is not a bag directory (no metadata.yaml)", code="NOT_A_BAG")
    try:
        doc = yaml.safe_load(path.read_text(encoding="utf-8"))
        return dict(doc["rosbag2_bagfile_information"])
    except (yaml.YAMLError, KeyError, TypeError) as exc:
        raise BagError(f"{path}: not rosbag2 metadata ({exc})", code="BAD_METADATA") from exc


def mcap_files(bag_dir: str | Path) -> list[Path]:
    """The storage files of a bag directory, from its metadata (or ``*.mcap`` when metadata is missing)."""
    bag_dir = Path(bag_dir)
    if bag_dir.is_file() and bag_dir.suffix == ".mcap":
        return [bag_dir]
    try:
        meta = read_metadata(bag_dir)
        files = [bag_dir / Path(p).name for p in meta.get("relative_file_paths", [])]
        if files and all(f.is_file() for f in files):
            return files
    except BagError:
        pass
    files = sorted(bag_dir.glob("*.mcap"))
    if not files:
        raise BagError(f"no .mcap file in {bag_dir}", code="NOT_A_BAG")
    return files


def is_finalized(mcap_path: str | Path) -> bool:
    """True when the file ends with a footer and the closing magic (the writer closed it)."""
    p = Path(mcap_path)
    size = p.stat().st_size
    if size < 8 + 37:
        return False
    with p.open("rb") as f:
        f.seek(-37, io.SEEK_END)
        tail = f.read(37)
    return tail[-8:] == b"\x89MCAP0\r\n" and tail[0] == 0x02


@dataclass
class RawMessage:
    """One message as stored: topic, type, CDR bytes, times [ns]."""

    topic: str
    msgtype: str
    data: bytes
    log_time_ns: int
    publish_time_ns: int
    channel_metadata: dict[str, str]
    schema_text: str


def iter_raw_messages(mcap_path: str | Path, tolerate_truncation: bool = True) -> Iterator[RawMessage]:
    """Stream every complete message of an MCAP file in file order (no index needed), chunk
    CRCs checked (a damaged chunk ends the stream: none of its records is yielded).

    With ``tolerate_truncation`` a file cut short (the writer was killed) yields everything up
    to the last complete record instead of raising. (``cdpr_bringup.bagread`` reads on after
    damage and counts the loss; this is the plain prefix.)
    """
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    with Path(mcap_path).open("rb") as f:
        reader = StreamReader(f, skip_magic=False, validate_crcs=True)
        records = reader.records
        while True:
            try:
                record = next(records)
            except StopIteration:
                return
            except Exception as exc:  # noqa: BLE001
                # A truncated tail shows up as EndOfFile or as a struct/short-read error anywhere
                # inside a record: the mcap library raises several types for it.
                if tolerate_truncation:
                    return
                raise BagError(f"{mcap_path}: unreadable record ({exc!r})", code="BAD_MCAP") from exc
            if isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                channels[record.id] = record
            elif isinstance(record, Message):
                ch = channels.get(record.channel_id)
                if ch is None:
                    continue
                sch = schemas.get(ch.schema_id)
                yield RawMessage(ch.topic, sch.name if sch else "", bytes(record.data), record.log_time,
                                 record.publish_time, dict(ch.metadata),
                                 sch.data.decode("utf-8") if sch else "")
            elif isinstance(record, Footer):
                return


def reindex(bag_dir: str | Path, ros_distro: str = "jazzy") -> dict[str, Any]:
    """Repair a bag whose writer was killed: rewrite its MCAP file with indexes, summary and
    footer from every complete message, and rewrite ``metadata.yaml`` to match.

    The original file is kept as ``<file>.unfinalized``. A finalized bag is left untouched.
    Returns the new metadata. When fewer messages are recovered than the old ``metadata.yaml``
    listed (damage before the end, not just the killed writer's last chunk), the new metadata
    says so in ``custom_data["reindex_lost"]`` (the count) and ``cdpr_bringup.bagread`` keeps
    reporting the bag as damaged: a repair never hides a loss.
    """
    bag_dir = Path(bag_dir)
    files = mcap_files(bag_dir)
    if len(files) != 1:
        raise BagError(f"reindex handles single-file bags, {bag_dir} has {len(files)}", code="BAD_MCAP")
    src = files[0]
    if is_finalized(src):
        return read_metadata(bag_dir)
    old_qos: dict[str, Any] = {}
    old_count: int | None = None
    try:
        old_meta = read_metadata(bag_dir)
        old_count = int(old_meta.get("message_count", 0))
        for t in old_meta.get("topics_with_message_count", []):
            old_qos[t["topic_metadata"]["name"]] = t["topic_metadata"]
    except (BagError, TypeError, ValueError):
        pass
    broken = src.with_name(src.name + ".unfinalized")
    os.replace(src, broken)
    dst = bag_dir / src.name
    topics: dict[str, tuple[str, str, list, str]] = {}
    counts: dict[str, int] = {}
    t0: int | None = None
    t1: int | None = None
    with open(dst, "wb") as out:
        writer = Writer(out, compression=CompressionType.NONE, enable_data_crcs=True)
        writer.start(profile="ros2", library="cdpr_bringup reindex")
        schema_ids: dict[str, int] = {}
        channel_ids: dict[str, int] = {}
        for m in iter_raw_messages(broken):
            if m.topic not in channel_ids:
                if m.msgtype not in schema_ids:
                    schema_ids[m.msgtype] = writer.register_schema(m.msgtype, "ros2msg", m.schema_text.encode())
                channel_ids[m.topic] = writer.register_channel(m.topic, "cdr", schema_ids[m.msgtype],
                                                               m.channel_metadata)
                qos_text = m.channel_metadata.get("offered_qos_profiles", "")
                qos = yaml.safe_load(qos_text) if qos_text else []
                topics[m.topic] = (m.topic, m.msgtype, qos or [], m.channel_metadata.get("topic_type_hash", ""))
                counts[m.topic] = 0
            writer.add_message(channel_ids[m.topic], m.log_time_ns, m.data, m.publish_time_ns)
            counts[m.topic] += 1
            t0 = m.log_time_ns if t0 is None else min(t0, m.log_time_ns)
            t1 = m.log_time_ns if t1 is None else max(t1, m.log_time_ns)
        custom = {"reindexed_from": broken.name}
        recovered = sum(counts.values())
        if old_count is not None and recovered < old_count:
            custom["reindex_lost"] = str(old_count - recovered)
            custom["reindex_expected"] = str(old_count)
        body = build_metadata(dst.name, [(*topics[k], counts[k]) for k in topics],
                              start_ns=t0 or 0, duration_ns=(t1 - t0) if t0 is not None and t1 is not None else 0,
                              ros_distro=ros_distro, custom_data=custom)
        writer.add_metadata("rosbag2", {"ROS_DISTRO": ros_distro, "serialized_metadata": _dump_yaml(body)})
        writer.finish()
    write_metadata_file(bag_dir, body)
    return body
