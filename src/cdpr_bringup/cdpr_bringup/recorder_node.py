"""recorder_node: records every ``/cdpr/*`` topic, ``/clock`` and ``/diagnostics`` into a bag.

Topics are discovered periodically; each is subscribed with ``raw=True`` (the CDR bytes as they
came off the wire are stored, never re-serialized) and with a QoS compatible with all of its
publishers (reliable / transient-local when every publisher offers it, so latched topics such as
``/cdpr/cable_trajectory`` and ``/cdpr/plan_events`` are received even if published before the
recorder subscribed). The bag is ``<output_dir>/<bag_name>/`` (see :mod:`cdpr_bringup.bagdir`).

``expected_topics`` (parameter): once each of them has a subscription with at least one matched
publisher, the recorder prints :data:`ALL_SUBSCRIBED` (once) — ``demo`` and ``bringup --record``
wait for that line before anything is planned, so the bag holds the run from its start.

SIGINT / SIGTERM (the first; repeats do nothing, :func:`cdpr_model.node_main.install_stop_handlers`)
stop the recording: the recorder first takes what is still on its way — until no recorded topic
has a publisher left (the other nodes drain their publishers into it before they exit, so under
``ros2 launch``, where every node gets the signal at once, it waits for them) or nothing arrived
for ``DRAIN_QUIET`` s, ``DRAIN_MAX`` s at most — then closes the bag (last chunk, indexes,
summary, final ``metadata.yaml``) and exits with code 0. Prints ``recorder_node ready`` and
``recorder_node bag: <path>`` on stdout when recording.
"""
from __future__ import annotations

import importlib
import os
import sys
import time
from datetime import datetime
from pathlib import Path
from typing import Any, Callable, cast

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from cdpr_model.errors import CdprError
from cdpr_model.node_main import exit_now, install_stop_handlers, use_dds_profile
from cdpr_model.node_params import check_set, declare, refuse_at_start, start_problems
from cdpr_model.params import ParamSpec, spec
from cdpr_model.params import markdown_table as params_table

from .bagdir import BagWriter, duration_from_ns, qos_profile
from .bringup import ALL_SUBSCRIBED

#: At the stop, the recorder takes messages until no recorded topic has a publisher left, or
#: nothing arrived for DRAIN_QUIET [s], or DRAIN_MAX [s] passed (and at least DRAIN_MIN [s]).
DRAIN_MIN = 0.05
DRAIN_QUIET = 0.5
DRAIN_MAX = 2.5

_HISTORY = {HistoryPolicy.KEEP_LAST: "keep_last", HistoryPolicy.KEEP_ALL: "keep_all",
            HistoryPolicy.SYSTEM_DEFAULT: "system_default"}
_RELIABILITY = {ReliabilityPolicy.RELIABLE: "reliable", ReliabilityPolicy.BEST_EFFORT: "best_effort",
                ReliabilityPolicy.SYSTEM_DEFAULT: "system_default"}
_DURABILITY = {DurabilityPolicy.TRANSIENT_LOCAL: "transient_local", DurabilityPolicy.VOLATILE: "volatile",
               DurabilityPolicy.SYSTEM_DEFAULT: "system_default"}
_LIVELINESS = {LivelinessPolicy.AUTOMATIC: "automatic", LivelinessPolicy.MANUAL_BY_TOPIC: "manual_by_topic",
               LivelinessPolicy.SYSTEM_DEFAULT: "system_default"}


def offered_qos_dict(profile: QoSProfile) -> dict[str, Any]:
    """A publisher's offered QoS (as discovered) in rosbag2 v9 metadata form.

    DDS discovery does not carry history/depth, so those come back ``unknown``/0, exactly as
    ``ros2 bag record`` stores them.
    """
    def dur(d: Any) -> dict[str, int]:
        return duration_from_ns(d.nanoseconds)

    return qos_profile(
        history=_HISTORY.get(profile.history, "unknown"), depth=int(profile.depth),
        reliability=_RELIABILITY.get(profile.reliability, "unknown"),
        durability=_DURABILITY.get(profile.durability, "unknown"),
        liveliness=_LIVELINESS.get(profile.liveliness, "unknown"),
        deadline=dur(profile.deadline), lifespan=dur(profile.lifespan),
        liveliness_lease_duration=dur(profile.liveliness_lease_duration),
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions))


def subscription_qos(offered: list[QoSProfile], depth: int) -> QoSProfile:
    """The strongest QoS every publisher can serve: reliable only if all publishers are reliable,
    transient-local only if all are (a stronger request than an offer would match nobody)."""
    reliable = bool(offered) and all(p.reliability == ReliabilityPolicy.RELIABLE for p in offered)
    latched = bool(offered) and all(p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in offered)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


def message_class(type_name: str) -> type:
    """Python class of ``pkg/msg/Name`` (imports ``pkg.msg``)."""
    pkg, kind, name = type_name.split("/")
    module = importlib.import_module(f"{pkg}.{kind}")
    return getattr(module, name)


def default_output_dir() -> Path:
    return Path(os.environ.get("CDPR_RUNS_DIR") or (Path.cwd() / "runs"))


#: Every parameter of recorder_node (all read at start: read-only; docs/interfaces.md's table is
#: generated from these).
SPECS: tuple[ParamSpec, ...] = (
    spec("bag_name", str, "bag directory name; '' = run_<YYYYmmdd_HHMMSS>", live=False),
    spec("output_dir", str, "parent directory of bags; '' = $CDPR_RUNS_DIR or ./runs", live=False),
    spec("topic_prefixes", list, "record every topic starting with one of these", live=False, max_len=1000),
    spec("extra_topics", list, "also record these exact topics", live=False, max_len=10_000),
    spec("exclude_topics", list, "never record these topics", live=False, max_len=10_000),
    spec("discovery_period", float, "topic discovery period [s]", 0.01, 60.0, live=False),
    spec("subscription_depth", int, "keep-last depth of the recorder's subscriptions (20 s of a 100 Hz topic: room "
         "while the recorder is starved of CPU)", 1, 1_000_000, live=False),
    spec("chunk_size", int, "MCAP chunk size limit [bytes]", 1024, 1 << 30, live=False),
    spec("chunk_interval", float, "close a chunk at the latest after this [s]", 0.01, 3600.0, live=False),
    spec("compression", str, "MCAP chunk compression", live=False, choices=("none", "lz4")),
    spec("expected_topics", list, f"print '{ALL_SUBSCRIBED}' once each of these has a matched publisher ('' = none)",
         live=False, max_len=10_000),
)
DEFAULTS: dict[str, Any] = {"bag_name": "", "output_dir": "", "topic_prefixes": ["/cdpr/"],
                            "extra_topics": ["/clock", "/diagnostics"], "exclude_topics": [""],
                            "discovery_period": 0.2, "subscription_depth": 2000, "chunk_size": 262144,
                            "chunk_interval": 0.5, "compression": "none", "expected_topics": [""]}


def markdown_table() -> str:
    """The parameter table of docs/interfaces.md (recorder_node)."""
    return params_table(SPECS, DEFAULTS)


class RecorderNode(Node):
    """Subscribes raw to the selected topics and writes them to a :class:`BagWriter`."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("recorder_node", **kwargs)
        p = declare(self, SPECS, DEFAULTS)
        refuse_at_start("recorder_node", start_problems(SPECS, p))     # error [BAD_PARAMETER], exit 2
        self.add_on_set_parameters_callback(lambda params: check_set(self, SPECS, params))
        name = self.get_parameter("bag_name").value or datetime.now().strftime("run_%Y%m%d_%H%M%S")
        out = Path(self.get_parameter("output_dir").value or default_output_dir())
        self.prefixes = [p for p in self.get_parameter("topic_prefixes").value if p]
        self.extra = set(t for t in self.get_parameter("extra_topics").value if t)
        self.exclude = set(t for t in self.get_parameter("exclude_topics").value if t)
        self.depth = int(self.get_parameter("subscription_depth").value)
        self.bag = BagWriter(out / name, chunk_size=int(self.get_parameter("chunk_size").value),
                             chunk_interval=float(self.get_parameter("chunk_interval").value),
                             compression=str(self.get_parameter("compression").value),
                             custom_data={"recorder": "cdpr_bringup.recorder_node"})
        self._subs: dict[str, Any] = {}
        self.last_message = time.monotonic()     # when a message last arrived
        self._skipped: set[str] = set()
        self.expected = [t for t in self.get_parameter("expected_topics").value if t]
        self.all_subscribed = False
        self.discover()
        self.create_timer(float(self.get_parameter("discovery_period").value), self.discover)
        self.create_timer(0.1, self.bag.tick)

    def wanted(self, topic: str) -> bool:
        if topic in self.exclude:
            return False
        return topic in self.extra or any(topic.startswith(p) for p in self.prefixes)

    def discover(self) -> None:
        """Subscribe to every wanted topic that now has a publisher."""
        if self.bag.closed:
            return
        for topic, types in self.get_topic_names_and_types():
            if topic in self._subs or topic in self._skipped or not self.wanted(topic):
                continue
            msgtype = types[0]
            if "/msg/" not in msgtype:
                self._skip(topic, f"type {msgtype} is not a message type")
                continue
            pubs = [p for p in self.get_publishers_info_by_topic(topic) if p.topic_type == msgtype]
            if not pubs:
                continue  # only subscribers so far: wait for a publisher to learn its QoS
            try:
                cls = message_class(msgtype)
                self.bag.add_topic(topic, msgtype, offered_qos=[offered_qos_dict(p.qos_profile) for p in pubs],
                                   type_hash=_hash_string(pubs[0].topic_type_hash))
            except Exception as exc:  # noqa: BLE001 - one bad topic must not stop the recording
                self._skip(topic, f"cannot record {msgtype}: {exc}")
                continue
            qos = subscription_qos([p.qos_profile for p in pubs], self.depth)
            # rclpy passes (data, info) to a 2-argument callback; its stubs know only (data)
            self._subs[topic] = self.create_subscription(cls, topic, cast(Any, self._callback_for(topic)), qos, raw=True)
            self.get_logger().info(
                f"recording {topic} [{msgtype}] reliability={qos.reliability.name.lower()} "
                f"durability={qos.durability.name.lower()}")

        self._check_expected()

    def missing_expected(self) -> list[str]:
        """Expected topics without a subscription that has a matched publisher yet."""
        return [t for t in self.expected if t not in self._subs or self._subs[t].get_publisher_count() == 0]

    def _check_expected(self) -> None:
        if self.all_subscribed or not self.expected:
            return
        if not self.missing_expected():
            self.all_subscribed = True
            print(f"{ALL_SUBSCRIBED} ({len(self.expected)} topics)", flush=True)
            self.get_logger().info(f"every expected topic is subscribed: {', '.join(self.expected)}")

    def _skip(self, topic: str, why: str) -> None:
        self._skipped.add(topic)
        self.get_logger().warning(f"not recording {topic}: {why}")

    def _callback_for(self, topic: str) -> Callable[[bytes, dict], None]:
        def callback(data: bytes, info: dict) -> None:
            if self.bag.closed:
                return
            now = time.time_ns()
            self.last_message = time.monotonic()
            sent = info.get("source_timestamp", 0) if isinstance(info, dict) else 0
            self.bag.write(topic, data, now, publish_time_ns=sent if sent and sent > 0 else now)
        return callback

    def publishers_left(self) -> int:
        """Matched publishers of the recorded topics (0: every recorded node has gone)."""
        return sum(sub.get_publisher_count() for sub in self._subs.values())

    def drain(self, spin_once: Callable[[float], None]) -> None:
        """Take what is still on its way before the bag is closed (see the module doc)."""
        self.discover()    # a latched topic whose publisher was discovered late
        start = time.monotonic()
        while True:
            spin_once(0.02)
            now = time.monotonic()
            quiet = now - max(self.last_message, start)
            if now - start >= DRAIN_MAX or quiet >= DRAIN_QUIET:
                return
            if quiet >= DRAIN_MIN and self.publishers_left() == 0:
                return

    def close(self) -> None:
        if not self.bag.closed:
            self.bag.close()
            st = self.bag.stats()
            self.get_logger().info(f"bag closed: {self.bag.path} ({st.message_count} messages)")


def _hash_string(type_hash: Any) -> str | None:
    """``RIHS01_...`` text of rclpy's TypeHash (None when the publisher sent none)."""
    text = str(type_hash) if type_hash is not None else ""
    return text if text.startswith("RIHS") else None


def main(argv: list[str] | None = None) -> int:
    """Entry point ``recorder_node`` (``ros2 run cdpr_bringup recorder_node --ros-args ...``)."""
    args = sys.argv if argv is None else [sys.argv[0], *argv]
    stop = install_stop_handlers()      # the first SIGINT/SIGTERM sets it, repeats do nothing
    use_dds_profile()
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    try:
        try:
            node = RecorderNode()
        except CdprError as exc:        # e.g. a bag directory that exists already
            print(f"recorder_node: error [{exc.code}]: {exc}", file=sys.stderr, flush=True)
            return 2
        except ParameterException as exc:   # a -p value of the wrong type or out of its descriptor's range
            print(f"recorder_node: error [BAD_PARAMETER]: {exc}", file=sys.stderr, flush=True)
            return 2
        print("recorder_node ready", flush=True)
        print(f"recorder_node bag: {node.bag.path}", flush=True)
        while not stop.is_set() and rclpy.ok():
            rclpy.spin_once(node, timeout_sec=0.05)
        if rclpy.ok():
            node.drain(lambda timeout: rclpy.spin_once(node, timeout_sec=timeout))
    finally:
        if node is not None:
            node.close()
            node.destroy_node()
        rclpy.try_shutdown()
    print("recorder_node stopped", flush=True)
    if argv is None:                    # the process's entry point: no interpreter teardown
        exit_now(0)
    return 0


if __name__ == "__main__":
    sys.exit(main())
