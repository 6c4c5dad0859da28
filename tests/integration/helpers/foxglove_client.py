"""A minimal Foxglove WebSocket protocol client for tests and benches (loopback only).

Independent of the server code: it speaks the protocol with the ``websockets`` package
(subprotocol ``foxglove.sdk.v1``), subscribes to the advertised channels whose topic it is
asked for, and decodes each message as the Foxglove app does — protobuf with the advertised
``FileDescriptorSet`` (``google.protobuf``), JSON with ``json``.

    with FoxgloveClient("ws://127.0.0.1:8765", ["/viz/scene"]) as client:
        client.wait_for(lambda msgs: len(msgs) >= 10, timeout=10)
    client.messages  # [Received(topic, log_time_ns, decoded, size)]

Every loop is bounded: ``max_messages`` and ``timeout`` (seconds, whole session).
"""
from __future__ import annotations

import asyncio
import base64
import json
import struct
import threading
import time
from dataclasses import dataclass
from typing import Any, Callable
from urllib.parse import urlparse

SUBPROTOCOL = "foxglove.sdk.v1"
MESSAGE_DATA = 1


@dataclass
class Received:
    topic: str
    log_time_ns: int
    decoded: Any
    size: int


def _check_loopback(url: str) -> None:
    host = urlparse(url).hostname or ""
    if not (host == "localhost" or host.startswith("127.") or host == "::1"):
        raise ValueError(f"test clients only connect to loopback addresses, not {host!r}")


def protobuf_class(schema_name: str, schema_b64: str) -> Any:
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
    fds = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(schema_b64))
    pool = descriptor_pool.DescriptorPool()
    for f in fds.file:
        pool.Add(f)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(schema_name))


class FoxgloveClient:
    """Runs one connection in a background thread; ``messages`` fills as they arrive."""

    def __init__(self, url: str, topics: list[str], *, max_messages: int = 20000, timeout: float = 120.0,
                 keep: bool = True, abort: bool = False) -> None:
        _check_loopback(url)
        self.url, self.topics, self.max_messages, self.timeout, self.keep = url, set(topics), max_messages, timeout, keep
        self.abort = abort   # leave by dropping the TCP connection (no close handshake)
        self.messages: list[Received] = []
        self.count = 0
        self.counts: dict[str, int] = {}      # per topic
        self.channels: dict[int, dict] = {}
        self.server_info: dict | None = None
        self.subprotocol: str | None = None
        self.error: BaseException | None = None
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._subscribed = threading.Event()
        self._thread: threading.Thread | None = None

    # ------------------------------------------------------------------ thread side
    async def _run(self) -> None:
        import websockets
        deadline = time.monotonic() + self.timeout
        decoders: dict[int, Callable[[bytes], Any]] = {}
        sub_of: dict[int, int] = {}        # subscription id -> channel id
        async with websockets.connect(self.url, subprotocols=[SUBPROTOCOL], open_timeout=10,
                                      max_size=2 ** 24) as ws:
            self.subprotocol = ws.subprotocol
            while not self._stop.is_set() and time.monotonic() < deadline and self.count < self.max_messages:
                try:
                    raw = await asyncio.wait_for(ws.recv(), timeout=0.1)
                except asyncio.TimeoutError:
                    continue
                if isinstance(raw, str):
                    msg = json.loads(raw)
                    if msg.get("op") == "serverInfo":
                        self.server_info = msg
                    elif msg.get("op") == "advertise":
                        subs = []
                        for ch in msg["channels"]:
                            self.channels[ch["id"]] = ch
                            if ch["topic"] in self.topics:
                                sid = len(sub_of) + 1
                                sub_of[sid] = ch["id"]
                                if ch["encoding"] == "protobuf":
                                    cls = protobuf_class(ch["schemaName"], ch["schema"])
                                    decoders[sid] = cls.FromString
                                elif ch["encoding"] == "json":
                                    decoders[sid] = json.loads
                                else:
                                    raise ValueError(f"channel {ch['topic']}: unexpected encoding {ch['encoding']}")
                                subs.append({"id": sid, "channelId": ch["id"]})
                        if subs:
                            await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
                            if {self.channels[c]["topic"] for c in sub_of.values()} >= self.topics:
                                self._subscribed.set()
                    continue
                if raw[0] != MESSAGE_DATA:
                    continue
                sid, log_time = struct.unpack_from("<IQ", raw, 1)
                decoded = decoders[sid](raw[13:])
                rec = Received(self.channels[sub_of[sid]]["topic"], log_time, decoded, len(raw))
                with self._lock:
                    self.count += 1
                    self.counts[rec.topic] = self.counts.get(rec.topic, 0) + 1
                    if self.keep:
                        self.messages.append(rec)
            if self.abort:
                ws.transport.abort()

    def _main(self) -> None:
        try:
            asyncio.run(self._run())
        except BaseException as exc:  # noqa: BLE001 - reported to the test thread
            self.error = exc

    # ------------------------------------------------------------------ test side
    def start(self) -> "FoxgloveClient":
        self._thread = threading.Thread(target=self._main, name="foxglove-client", daemon=True)
        self._thread.start()
        return self

    def wait_subscribed(self, timeout: float = 10.0) -> bool:
        return self._subscribed.wait(timeout)

    def wait_for(self, predicate: Callable[[list[Received]], bool], timeout: float = 10.0) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            with self._lock:
                if predicate(self.messages):
                    return True
            if self._thread is not None and not self._thread.is_alive():
                break
            time.sleep(0.02)
        with self._lock:
            return predicate(self.messages)

    def of(self, topic: str) -> list[Received]:
        with self._lock:
            return [m for m in self.messages if m.topic == topic]

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)

    def __enter__(self) -> "FoxgloveClient":
        return self.start()

    def __exit__(self, *exc: Any) -> None:
        self.stop()
