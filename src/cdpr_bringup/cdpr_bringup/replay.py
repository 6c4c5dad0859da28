"""cdpr-replay: republish a recorded run on its original topics, with its timing and QoS.

``cdpr-replay <bag> [--rate R] [--topics T ...] [--loop] [--salvage] [--start-delay S] [--viz [--viz-port P]]``

Messages are published as the stored CDR bytes (no decode/re-encode) in log-time order, spaced
as recorded divided by ``--rate``. Each topic gets a publisher whose reliability and durability
are those the original publishers offered (from ``metadata.yaml``), so latched topics such as
``/cdpr/cable_trajectory`` stay latched for late subscribers. ``/clock`` is replayed like any
other topic, so nodes with ``use_sim_time`` follow the recording.

A bag that cannot be read whole (not MCAP, damaged, or fewer messages than its own summary says;
:mod:`cdpr_bringup.bagread`) is refused with exit code 2 and a line per file saying how many
messages were lost; ``--salvage`` replays the messages that could be read after the same warning.

``--viz`` also runs viz_node in this process (the Foxglove view of docs/visualization.md, on
``ws://localhost:<--viz-port>``), fed by the replayed messages; it keeps serving after the last
message for ``--viz-linger`` seconds (default: until Ctrl-C). Without ``--viz`` a running
viz_node shows the replay just as well.
"""
from __future__ import annotations

import argparse
import signal
import sys
import time
from pathlib import Path
from typing import Any

from .bagdir import BagError, read_metadata
from .bagread import CORRUPT_BAG, BagRead, read_bag


def publisher_qos_from_offers(offers: list[dict[str, Any]], message_count: int):
    """QoS for the replay publisher of one topic from the recorded offered profiles.

    Reliable / transient-local when every original publisher offered it (what subscribers of the
    live system could rely on); keep-last with a depth that holds every recorded message of a
    latched topic (cap 1000), 10 otherwise — DDS does not report the original depth.
    """
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    reliable = all(o.get("reliability") == "reliable" for o in offers) if offers else True
    latched = bool(offers) and all(o.get("durability") == "transient_local" for o in offers)
    depth = max(1, min(1000, message_count)) if latched else 10
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


def load_schedule(bag: Path, topics: list[str] | None) -> tuple[list[tuple[int, str, bytes]], dict[str, dict]]:
    """(log_time_ns, topic, data) sorted by time, and {topic: {type, offers, count}}, of every
    readable message of ``bag`` (:func:`schedule_of` of :func:`~cdpr_bringup.bagread.read_bag`)."""
    return schedule_of(read_bag(bag), topics)


def schedule_of(read: BagRead, topics: list[str] | None) -> tuple[list[tuple[int, str, bytes]], dict[str, dict]]:
    """The replay schedule of a bag already read: (log_time_ns, topic, data) sorted by time, and
    {topic: {type, offers, count}} (offered QoS from ``metadata.yaml``, else the MCAP channel)."""
    bag = read.path
    info: dict[str, dict] = {}
    try:
        meta = read_metadata(bag)
        for entry in meta.get("topics_with_message_count", []):
            tm = entry["topic_metadata"]
            offers = tm.get("offered_qos_profiles") or []
            if isinstance(offers, str):  # metadata version < 9 stored the list as a YAML string
                import yaml
                offers = yaml.safe_load(offers) or []
            info[tm["name"]] = {"type": tm["type"], "offers": offers, "count": 0}
    except BagError:
        pass
    schedule: list[tuple[int, str, bytes]] = []
    for m in read.messages:
        if topics and m.topic not in topics:
            continue
        entry = info.setdefault(m.topic, {"type": m.msgtype, "offers": [], "count": 0})
        if not entry["offers"] and m.channel_metadata.get("offered_qos_profiles"):
            import yaml
            entry["offers"] = yaml.safe_load(m.channel_metadata["offered_qos_profiles"]) or []
        entry["count"] += 1
        schedule.append((m.log_time_ns, m.topic, m.data))
    schedule.sort(key=lambda x: x[0])
    return schedule, {k: v for k, v in info.items() if v["count"] > 0}


def due_offsets(log_times_ns: list[int], rate: float) -> list[float]:
    """When each message of a schedule is due [s after the first], at playback speed ``rate``:
    the recorded spacing divided by ``rate`` (the replay publishes a message once it is due and
    never earlier; a late one is published at once, so the replay catches up)."""
    if not log_times_ns:
        return []
    t_first = log_times_ns[0]
    return [(t - t_first) * 1e-9 / rate for t in log_times_ns]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="cdpr-replay", description="Republish a recorded cdpr run.")
    ap.add_argument("bag", help="bag directory (runs/<name>/) or .mcap file")
    ap.add_argument("--rate", type=float, default=1.0, help="playback speed factor (default 1)")
    ap.add_argument("--topics", nargs="+", default=None, help="only these topics")
    ap.add_argument("--loop", action="store_true", help="start over at the end")
    ap.add_argument("--salvage", action="store_true",
                    help="replay what can be read of a damaged or short bag (default: refuse it, exit 2)")
    ap.add_argument("--start-delay", type=float, default=1.0,
                    help="wait this long after creating publishers so subscribers can match [s]")
    ap.add_argument("--wait-subscribers", type=float, default=0.0, metavar="TIMEOUT",
                    help="then also wait (up to TIMEOUT s) until every non-latched topic has a subscriber")
    ap.add_argument("--viz", action="store_true", help="serve the replay to Foxglove (viz_node in this process)")
    ap.add_argument("--viz-port", type=int, default=8765, help="port of the --viz server (default 8765; 0 = any)")
    ap.add_argument("--viz-linger", type=float, default=float("inf"), metavar="S",
                    help="with --viz: keep serving S seconds after the last message (default: until Ctrl-C)")
    args = ap.parse_args(argv)
    if not args.rate > 0:
        print("cdpr-replay: --rate must be > 0", file=sys.stderr)
        return 2
    bag = Path(args.bag)
    try:
        read = read_bag(bag)
    except BagError as exc:
        print(f"cdpr-replay: error [{exc.code}]: {exc}", file=sys.stderr)
        return 2
    if not read.intact:
        for problem in read.problems():
            print(f"cdpr-replay: {'warning' if args.salvage else 'error'} [{CORRUPT_BAG}]: {problem}",
                  file=sys.stderr, flush=True)
        if not args.salvage:
            print("cdpr-replay: not replaying a damaged or short bag; --salvage publishes the messages that "
                  "could be read", file=sys.stderr)
            return 2
    schedule, info = schedule_of(read, args.topics)
    if not schedule:
        print(f"cdpr-replay: no messages to replay in {bag}", file=sys.stderr)
        return 1

    import rclpy
    from rclpy.qos import DurabilityPolicy
    from rclpy.signals import SignalHandlerOptions

    from .recorder_node import message_class

    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    stop = {"flag": False}

    def on_signal(signum: int, _frame: Any) -> None:
        stop["flag"] = True

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    node = rclpy.create_node("cdpr_replay")
    pubs = {}
    viz_stop = None
    try:
        if args.viz:
            from rclpy.parameter import Parameter

            from cdpr_model.errors import CdprError

            from .viz_node import start_in_process
            try:
                _, viz_stop = start_in_process(parameter_overrides=[Parameter("port", value=int(args.viz_port))])
            except CdprError as exc:
                print(f"cdpr-replay: error [{exc.code}]: {exc}", file=sys.stderr, flush=True)
                return 2
        for topic, entry in sorted(info.items()):
            try:
                cls = message_class(entry["type"])
            except (ImportError, AttributeError, ValueError) as exc:
                print(f"cdpr-replay: skipping {topic}: type {entry['type']} not available ({exc})", flush=True)
                continue
            pubs[topic] = node.create_publisher(cls, topic, publisher_qos_from_offers(entry["offers"], entry["count"]))
        duration = (schedule[-1][0] - schedule[0][0]) * 1e-9
        print(f"cdpr-replay: {len(schedule)} messages on {len(pubs)} topics, {duration:.2f} s recorded, "
              f"rate {args.rate:g}", flush=True)
        end = time.monotonic() + args.start_delay
        while time.monotonic() < end and not stop["flag"]:
            rclpy.spin_once(node, timeout_sec=0.05)
        if args.wait_subscribers > 0:
            volatile = [p for t, p in pubs.items()
                        if p.qos_profile.durability != DurabilityPolicy.TRANSIENT_LOCAL]
            end = time.monotonic() + args.wait_subscribers
            while (not stop["flag"] and time.monotonic() < end
                   and not all(p.get_subscription_count() > 0 for p in volatile)):
                rclpy.spin_once(node, timeout_sec=0.05)
        published = 0
        offsets = due_offsets([t for t, _, _ in schedule], args.rate)
        while not stop["flag"]:
            wall0 = time.monotonic()
            for (_, topic, data), offset in zip(schedule, offsets):
                if stop["flag"]:
                    break
                due = wall0 + offset
                while not stop["flag"]:
                    delay = due - time.monotonic()
                    if delay <= 0:
                        break
                    time.sleep(min(delay, 0.05))
                pub = pubs.get(topic)
                if pub is not None:
                    pub.publish(data)
                    published += 1
            if not args.loop:
                break
        # Latched topics must stay available a moment for subscribers that are still matching.
        end = time.monotonic() + 0.5
        while time.monotonic() < end and not stop["flag"]:
            rclpy.spin_once(node, timeout_sec=0.05)
        print(f"cdpr-replay: done, {published} messages published", flush=True)
        if viz_stop is not None:
            end = time.monotonic() + max(0.0, args.viz_linger)
            while time.monotonic() < end and not stop["flag"]:
                time.sleep(0.05)
    finally:
        if viz_stop is not None:
            viz_stop()
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
