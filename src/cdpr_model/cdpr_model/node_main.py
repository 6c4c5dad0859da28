"""One ``main()`` for the suite's single-threaded nodes (model, controller, viz): init, build,
spin, clean shutdown.

Ctrl-C or SIGTERM (also while callbacks still fire) ends with exit code 0; a start-up
:class:`~cdpr_model.errors.CdprError` (bad robot file, unknown scenario, port taken, ...)
prints ``<name>: error [<code>]: <message>`` on stderr and returns 2. This module imports
rclpy; the rest of ``cdpr_model``'s core does not.

**No message lost at shutdown.** rclpy's own signal handler shuts the context down at once, so a
reliable publisher dies with samples a matched subscriber has not acknowledged yet — after a
subscriber was starved of CPU (a recorder on a loaded machine), DDS repairs its losses only
at the writer's next heartbeat, and a node stopped before that takes the repair with it (seen:
the last 4–5 s of the controller's streams and the planner's latched path missing from a
recording after a 1 s stall of the recorder). So the nodes install their own SIGINT/SIGTERM
handlers (:func:`init_without_signal_handlers`, with :func:`wake_for_signals` so that a blocked
executor notices them), which raise ``KeyboardInterrupt``; the context
stays valid and :func:`drain_publishers` waits, within ``DRAIN_TIMEOUT`` in all, until every
reliable publisher's samples are acknowledged by every matched subscriber, then the node is
destroyed. A subscriber that never acknowledges (stopped for good) costs that timeout, well
inside ``ros2 launch``'s 5 s before SIGTERM.
"""
from __future__ import annotations

import signal
import sys
import time
from typing import Any, Callable

from .errors import CdprError

#: Longest wait at shutdown for the matched subscribers to acknowledge what was published [s].
DRAIN_TIMEOUT = 3.0


def init_without_signal_handlers(args: list[str] | None = None) -> None:
    """``rclpy.init`` without rclpy's signal handlers: SIGINT and SIGTERM raise
    ``KeyboardInterrupt`` in the main thread instead, and the context stays valid until the
    node has drained its publishers (:func:`drain_publishers`)."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)

    def interrupt(signum: int, _frame: Any) -> None:
        raise KeyboardInterrupt(signal.Signals(signum).name)

    signal.signal(signal.SIGINT, interrupt)
    signal.signal(signal.SIGTERM, interrupt)


#: Period of the no-op timer of :func:`wake_for_signals` [s]: the longest a signal waits.
SIGNAL_POLL = 0.1


def wake_for_signals(node: Any) -> None:
    """A no-op timer on ``node``: without rclpy's handlers nothing wakes an executor blocked in
    its wait set when a signal arrives (a node whose work runs in its own thread, like the
    controller's simulation, waits there for good), and Python runs a signal handler only when
    the main thread is back in the interpreter. The timer brings it back every ``SIGNAL_POLL``."""
    node.create_timer(SIGNAL_POLL, lambda: None)


def drain_publishers(node: Any, timeout: float = DRAIN_TIMEOUT) -> bool:
    """Wait until every reliable publisher of ``node`` has its samples acknowledged by every
    matched subscriber, ``timeout`` [s] in all; True when all were. Never raises (a context
    already shut down, a second Ctrl-C: it gives up quietly)."""
    from rclpy.duration import Duration
    from rclpy.qos import ReliabilityPolicy

    deadline = time.monotonic() + timeout
    ok = True
    try:
        for pub in list(getattr(node, "publishers", [])):
            if pub.qos_profile.reliability != ReliabilityPolicy.RELIABLE or pub.get_subscription_count() == 0:
                continue
            left = deadline - time.monotonic()
            if left <= 0 or not pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9))):
                ok = False
    except (Exception, KeyboardInterrupt):  # noqa: BLE001 - shutting down anyway
        return False
    return ok


def run_node(name: str, make_node: Callable[[], Any], args: list[str] | None = None) -> int:
    """Spin the node ``make_node()`` until Ctrl-C / SIGTERM / shutdown; the process exit code."""
    import rclpy
    from rclpy.exceptions import ParameterException
    from rclpy.executors import ExternalShutdownException

    init_without_signal_handlers(args)
    node = None
    try:
        node = make_node()
        wake_for_signals(node)
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except CdprError as exc:
        print(f"{name}: error [{exc.code}]: {exc}", file=sys.stderr, flush=True)
        return 2
    except ParameterException as exc:     # e.g. a --ros-args -p value of the wrong type or out of range
        print(f"{name}: error [BAD_PARAMETER]: {exc}", file=sys.stderr, flush=True)
        return 2
    except Exception:  # noqa: BLE001 - during Ctrl-C the context may already be invalid
        if rclpy.ok():
            raise
    finally:
        try:
            if node is not None:
                drain_publishers(node)
                node.destroy_node()
            rclpy.try_shutdown()
        except (Exception, KeyboardInterrupt):  # noqa: BLE001 - shutting down anyway (a second Ctrl-C too)
            pass
    return 0
