"""The life cycle of the suite's nodes: one ``main()`` (init, build, spin, stop, drain, exit) and
one error boundary for their callbacks.

:func:`run_node` is the ``main()`` of planner_node, model_node, controller_node and viz_node;
recorder_node (its own loop) and ``bringup`` use :func:`install_stop_handlers`. This module
imports rclpy only inside its functions; the rest of ``cdpr_model``'s core never does.

**Exit codes.** 0 after SIGINT or SIGTERM — also when two or three of them arrive within
milliseconds, as under ``ros2 launch`` (the terminal's SIGINT to the whole process group, then
launch's own SIGINT to each node), and also while the node drains its publishers or a long
plan runs; 2 with ``<name>: error [<code>]: <message>`` on stderr for a start-up
:class:`~cdpr_model.errors.CdprError` (bad robot file, unknown scenario, port taken, ...) or a
bad ``--ros-args`` parameter; 1 with ``error [INTERNAL_ERROR]`` and the traceback for an
exception that escaped every boundary (a bug).

**Signals.** rclpy's own handler shuts the context down at once, which kills a reliable
publisher with samples a matched subscriber has not acknowledged yet (see below), so the nodes
start rclpy without it (:func:`init_without_signal_handlers`) and install their own
(:func:`install_stop_handlers`): the first SIGINT/SIGTERM sets the process's
:class:`StopRequest`, the repeats do nothing, so a repeated signal cannot interrupt the
clean-up; and the process ends with :func:`exit_now` after it, before Python would put the
default handlers back at interpreter exit, where a late repeat killed the process with ``-2``
(what ``ros2 launch`` reported for planner_node and model_node after every Ctrl-C; switching to
``SIG_IGN`` in the handler is no cure: a second signal already pending then prints "Signal 15
ignored due to race condition"). While the node spins, the signal only sets the
flag and the spin loop (:func:`spin_until_stopped`, a ``SIGNAL_POLL`` wait) notices it: no
``KeyboardInterrupt`` is raised inside rclpy's C++ code (pybind11 turned one into
``RuntimeError: Unable to convert call argument`` and viz_node died with exit code 1). During
start-up (robot loading, JIT warm-up) the first signal raises ``KeyboardInterrupt`` instead,
so a node that is told to stop while it starts stops at once.

**Stop, drain, exit** (:func:`run_node`, at most ``WORKER_TIMEOUT + DRAIN_TIMEOUT`` +
``SIGNAL_POLL`` and the teardown): the node's ``stop(timeout)`` (if it has one: the planner
aborts the running search, the controller ends its simulation thread) — a worker still running
after ``WORKER_TIMEOUT`` is abandoned, never joined; then :func:`drain_publishers` waits until
every reliable publisher's samples are acknowledged by every matched subscriber (a recorder
starved of CPU repairs its losses only at the writer's next heartbeat; a node gone before that
took the repair with it: the last seconds of the controller's streams missing from a bag),
within ``DRAIN_TIMEOUT``; then the node is destroyed and the context shut down and destroyed
(the DDS participant leaves). Then the process ends at once (:func:`exit_now`: output flushed,
``os._exit``): the interpreter's own teardown of numba, numpy & co. took another 0.3–1.4 s and
has nothing left to do — and would join a worker thread that is still running for good (the
planner stayed alive > 60 s after SIGTERM with a plan stuck in an unbounded loop).

**A short heartbeat** (:func:`use_dds_profile`): a reliable Fast DDS writer learns that a
reader has everything only from the reader's acknowledgement, which the reader sends on the
writer's heartbeat — every 3 s by default, so a drain took ≈ 3 s per node. The suite's Fast
DDS profile (``config/dds/fastdds_profiles.xml``: heartbeat period 0.1 s on every data writer)
makes it ≲ 0.1 s. It is used unless the environment already names a profile file
(``FASTRTPS_DEFAULT_PROFILES_FILE`` / ``FASTDDS_DEFAULT_PROFILES_FILE``; add the same
``<heartbeatPeriod>`` to yours).

**The error boundary** (:class:`ErrorBoundary`, :func:`guarded`): every callback of the
planner, model and viz nodes runs inside it. An exception becomes a logged error with its
traceback (throttled per callback), is counted and handed to the node's ``on_caught`` hook
(model_node publishes it on ``/diagnostics``), and ``on_error`` makes the callback's answer — a
service returns a code and the exception's text (``internal error: <Type>: <text>``); the node
keeps spinning. Exceptions of the boundary's ``expected`` types (bad input on a topic) are a
warning without traceback. While the node stops, a caught exception is logged at debug level
only (most likely a consequence of the stop).
"""
from __future__ import annotations

import functools
import os
import signal
import sys
import threading
import time
import traceback
from dataclasses import dataclass
from typing import Any, Callable, Protocol, TypeVar, cast, runtime_checkable

from .errors import CdprError

#: Longest wait at shutdown for the matched subscribers to acknowledge what was published [s].
DRAIN_TIMEOUT = 1.5
#: Longest wait at shutdown for a node's workers (a running plan, the simulation thread) [s];
#: a worker still running then is abandoned (see :func:`run_node`).
WORKER_TIMEOUT = DRAIN_TIMEOUT
#: Longest time the spin loop waits before it looks at the stop request again [s].
SIGNAL_POLL = 0.1
#: The signals that stop a node.
STOP_SIGNALS: tuple[signal.Signals, ...] = (signal.SIGINT, signal.SIGTERM)
#: The suite's Fast DDS profile, relative to the config directory.
DDS_PROFILE = ("dds", "fastdds_profiles.xml")
#: Environment variables naming a Fast DDS profile file (2.x, as in Jazzy; 3.x).
DDS_PROFILE_VARIABLES = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")


# ---------------------------------------------------------------------------------- signals
class StopRequest:
    """Set once, by the process's first SIGINT/SIGTERM or by :meth:`request`.

    ``interrupt``: while True, the first signal also raises ``KeyboardInterrupt`` in the main
    thread (to abort a start-up); :func:`run_node` clears it once the node spins.
    """

    def __init__(self, interrupt: bool = False) -> None:
        self._event = threading.Event()
        self.interrupt = interrupt
        self.reason = ""

    def request(self, reason: str) -> bool:
        """Set the request (the first reason is kept); True if this call set it."""
        if self._event.is_set():
            return False
        self.reason = reason
        self._event.set()
        return True

    def is_set(self) -> bool:
        return self._event.is_set()

    def wait(self, timeout: float | None = None) -> bool:
        return self._event.wait(timeout)


#: The process's stop request (the last one :func:`install_stop_handlers` made), or None.
_PROCESS_STOP: StopRequest | None = None


def process_stop_request() -> StopRequest | None:
    """The stop request of this process's signal handlers (None: none installed)."""
    return _PROCESS_STOP


def install_stop_handlers(interrupt: bool = False) -> StopRequest:
    """SIGINT and SIGTERM → the returned :class:`StopRequest` (call from the main thread).

    The first of them sets it (and, while ``stop.interrupt`` is true, raises
    ``KeyboardInterrupt``); the repeats do nothing. End the process with :func:`exit_now` (or
    call :func:`ignore_stop_signals`) once cleaned up: at interpreter exit Python restores the
    default actions, and a repeat arriving then kills the process (exit code -2 or -15).
    """
    global _PROCESS_STOP
    stop = StopRequest(interrupt)

    def handler(signum: int, _frame: Any) -> None:
        name = signal.Signals(signum).name
        if stop.request(name) and stop.interrupt:
            raise KeyboardInterrupt(name)

    for sig in STOP_SIGNALS:
        signal.signal(sig, handler)
    _PROCESS_STOP = stop
    return stop


def ignore_stop_signals() -> None:
    """From now on the process ignores SIGINT and SIGTERM (before a normal interpreter exit)."""
    for sig in STOP_SIGNALS:
        signal.signal(sig, signal.SIG_IGN)


def use_dds_profile() -> str | None:
    """Point Fast DDS at the suite's profile (short heartbeat, see the module doc) unless the
    environment names a profile file already; call before ``rclpy.init``. Returns the profile
    file in effect, None if there is none."""
    for var in DDS_PROFILE_VARIABLES:
        if os.environ.get(var):
            return os.environ[var]
    from .paths import config_path
    try:
        path = config_path(*DDS_PROFILE)
    except CdprError:
        return None
    if not path.is_file():
        return None
    for var in DDS_PROFILE_VARIABLES:
        os.environ[var] = str(path)
    return str(path)


def init_without_signal_handlers(args: list[str] | None = None) -> StopRequest:
    """``rclpy.init`` without rclpy's signal handlers, with the suite's DDS profile; SIGINT and
    SIGTERM set the returned :class:`StopRequest` (the first one also raises
    ``KeyboardInterrupt`` until ``interrupt`` is cleared); the context stays valid until the
    node has drained its publishers."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    use_dds_profile()
    stop = install_stop_handlers(interrupt=True)
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    return stop


def wake_for_signals(node: Any) -> None:
    """A no-op timer on ``node`` every ``SIGNAL_POLL``, for code that spins with ``rclpy.spin``:
    Python runs a signal handler only when the main thread is back in the interpreter, and
    without rclpy's handlers nothing else wakes an executor blocked in its wait set."""
    node.create_timer(SIGNAL_POLL, lambda: None)


def spin_until_stopped(executor: Any, stop: StopRequest, context: Any = None) -> None:
    """Spin ``executor`` until ``stop`` is set or the context is shut down."""
    ok = context.ok if context is not None else (lambda: True)
    while not stop.is_set() and ok():
        executor.spin_once(timeout_sec=SIGNAL_POLL)


# ---------------------------------------------------------------------------------- drain
def unacknowledged_publishers(node: Any, timeout: float = DRAIN_TIMEOUT) -> list[str]:
    """Wait until every reliable publisher of ``node`` has its samples acknowledged by every
    matched subscriber, ``timeout`` [s] in all; the topics that were not. Never raises (a
    context already shut down: it gives up quietly, returning ``["?"]``)."""
    from rclpy.duration import Duration
    from rclpy.qos import ReliabilityPolicy

    deadline = time.monotonic() + timeout
    late: list[str] = []
    try:
        for pub in list(getattr(node, "publishers", [])):
            if pub.qos_profile.reliability != ReliabilityPolicy.RELIABLE or pub.get_subscription_count() == 0:
                continue
            left = deadline - time.monotonic()
            if left <= 0 or not pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9))):
                late.append(str(pub.topic_name))
    except Exception:  # noqa: BLE001 - shutting down anyway
        return late or ["?"]
    return late


def drain_publishers(node: Any, timeout: float = DRAIN_TIMEOUT) -> bool:
    """:func:`unacknowledged_publishers` as a yes/no: True when every sample was acknowledged."""
    return not unacknowledged_publishers(node, timeout)


# ---------------------------------------------------------------------------------- main
@runtime_checkable
class StoppableNode(Protocol):
    """A node with workers outside the executor's callbacks (threads, a long callback)."""

    def stop(self, timeout: float) -> bool:
        """Stop the workers (no new work, abort what runs) and wait up to ``timeout`` [s] for
        them; True when none is running any more."""
        ...


def _say(text: str) -> None:
    try:
        print(text, file=sys.stderr, flush=True)
    except Exception:  # noqa: BLE001 - a closed stderr must not change the exit code
        pass


def exit_now(code: int) -> None:
    """End the process with ``code`` now: flush stdout and stderr, then ``os._exit`` (no
    interpreter teardown, no join of threads). Only after everything was closed."""
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except Exception:  # noqa: BLE001 - a closed stream must not change the exit code
            pass
    os._exit(code)


def run_node(name: str, make_node: Callable[[], Any], args: list[str] | None = None, *,
             executor: Callable[[], Any] | None = None, exit_process: bool = True) -> int:
    """Build the node ``make_node()``, spin it on ``executor()`` (default: a
    SingleThreadedExecutor) until SIGINT / SIGTERM / shutdown, stop it, drain its publishers,
    destroy it, and end the process with its exit code (see the module doc). With
    ``exit_process=False`` the code is returned instead, unless a worker thread is still
    running (then the process ends all the same)."""
    import rclpy
    from rclpy.exceptions import ParameterException
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

    stop = init_without_signal_handlers(args)
    node: Any = None
    spinner: Any = None
    code = 0
    try:
        node = make_node()
        spinner = (executor or SingleThreadedExecutor)()
        spinner.add_node(node)
        stop.interrupt = False          # from now on a signal only sets the flag
        spin_until_stopped(spinner, stop, node.context)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except CdprError as exc:
        _say(f"{name}: error [{exc.code}]: {exc}")
        code = 2
    except ParameterException as exc:     # e.g. a --ros-args -p value of the wrong type or out of range
        _say(f"{name}: error [BAD_PARAMETER]: {exc}")
        code = 2
    except Exception as exc:  # noqa: BLE001 - escaped every boundary: a bug, unless it is the stop itself
        if not stop.is_set() and rclpy.ok():
            _say(f"{name}: error [INTERNAL_ERROR]: {type(exc).__name__}: {exc}\n{traceback.format_exc()}")
            code = 1
    finally:
        stop.interrupt = False
        stop.request("shutdown")
        abandoned = _shut_down(name, node, spinner)
    if exit_process or abandoned:
        exit_now(code)
    ignore_stop_signals()
    return code


def _shut_down(name: str, node: Any, spinner: Any) -> list[str]:
    """Stop, drain, destroy, shut down — each step even if one before failed (never raises);
    the names of the threads still running."""
    import rclpy

    def step(what: str, fn: Callable[[], Any]) -> Any:
        try:
            return fn()
        except Exception as exc:  # noqa: BLE001 - shutting down anyway
            _say(f"{name}: while shutting down ({what}): {type(exc).__name__}: {exc}")
            return None

    worker_done = True
    if node is not None and isinstance(node, StoppableNode):
        worker_done = step("stop", lambda: bool(node.stop(WORKER_TIMEOUT))) is True
    if not worker_done:
        step("log", lambda: node.get_logger().warning(
            f"a worker was still running {WORKER_TIMEOUT:g} s after the stop request: exiting without it"))
    if spinner is not None:
        step("executor", lambda: spinner.shutdown(timeout_sec=0.0))
        pool = getattr(spinner, "_executor", None)   # MultiThreadedExecutor's ThreadPoolExecutor
        if pool is not None and hasattr(pool, "shutdown"):
            step("thread pool", lambda: pool.shutdown(wait=False, cancel_futures=True))
    if node is not None:
        late = unacknowledged_publishers(node, DRAIN_TIMEOUT)
        if late:
            step("log", lambda: node.get_logger().warning(
                f"not acknowledged by every subscriber within {DRAIN_TIMEOUT:g} s: " + ", ".join(late)))
        context = getattr(node, "context", None)
        step("destroy", node.destroy_node)
    else:
        context = None
    step("context", rclpy.try_shutdown)
    if context is not None:
        step("context", context.destroy)      # the DDS participant leaves now, not at interpreter exit
    return _threads_left(0.5)


def _threads_left(timeout: float) -> list[str]:
    """Non-daemon threads other than this one still alive after up to ``timeout`` [s] (the idle
    threads of a thread pool that was shut down end within it)."""
    deadline = time.monotonic() + timeout
    me = threading.current_thread()
    while True:
        left = [t for t in threading.enumerate() if t is not me and not t.daemon and t.is_alive()]
        if not left or time.monotonic() >= deadline:
            return [t.name for t in left]
        time.sleep(0.01)


# ---------------------------------------------------------------------------------- boundary
def error_text(exc: BaseException) -> str:
    """``<Type>: <text>`` of an exception (what a node answers with)."""
    return f"{type(exc).__name__}: {exc}"


def error_code(exc: BaseException) -> str:
    """The stable code of an exception: a CdprError's own, else ``INTERNAL_ERROR``."""
    return str(exc.code) if isinstance(exc, CdprError) else "INTERNAL_ERROR"


@dataclass(frozen=True)
class CaughtError:
    """What the boundary caught in one callback."""

    what: str                 # the callback, e.g. "plan request"
    code: str                 # :func:`error_code`
    message: str              # :func:`error_text`
    traceback: str
    expected: bool            # one of the boundary's expected types (bad input)
    exception: BaseException


#: Throttle of the boundary's log lines, per callback [s] (the count goes on).
LOG_THROTTLE = 1.0

R = TypeVar("R")


class ErrorBoundary:
    """The one exception boundary of a node's callbacks (see the module doc).

    Args:
        node: the rclpy node (``get_logger()``, ``context``).
        on_caught: called with every :class:`CaughtError` (not while stopping); must not raise.
        throttle: least time between two log lines of the same callback [s].
    """

    def __init__(self, node: Any, *, on_caught: Callable[[CaughtError], None] | None = None,
                 throttle: float = LOG_THROTTLE) -> None:
        self.node = node
        self.on_caught = on_caught
        self.throttle = throttle
        self.errors = 0                               # exceptions caught (expected or not)
        self._last_log: dict[str, float] = {}
        self._suppressed: dict[str, int] = {}
        self._lock = threading.Lock()

    @staticmethod
    def of(node: Any) -> "ErrorBoundary":
        """The node's boundary (``node.error_boundary``; a default one is made on first use)."""
        boundary = getattr(node, "error_boundary", None)
        if not isinstance(boundary, ErrorBoundary):
            boundary = ErrorBoundary(node)
            node.error_boundary = boundary
        return boundary

    def stopping(self) -> bool:
        """True once the process was told to stop or the node's context is shut down."""
        stop = _PROCESS_STOP
        if stop is not None and stop.is_set():
            return True
        try:
            return not bool(self.node.context.ok())
        except Exception:  # noqa: BLE001
            return True

    def caught(self, what: str, exc: BaseException, expected: bool = False) -> CaughtError:
        """Log, count and report ``exc`` (caught in the callback ``what``)."""
        err = CaughtError(what=what, code=error_code(exc), message=error_text(exc),
                          traceback="" if expected else traceback.format_exc(), expected=expected, exception=exc)
        with self._lock:
            self.errors += 1
        if self.stopping():
            self._log("debug", f"{what} (while stopping): {err.message}")
            return err
        now = time.monotonic()
        with self._lock:
            last = self._last_log.get(what)
            if last is not None and now - last < self.throttle:
                self._suppressed[what] = self._suppressed.get(what, 0) + 1
                line = None
            else:
                self._last_log[what] = now
                n = self._suppressed.pop(what, 0)
                more = f" ({n} more since the last report)" if n else ""
                line = (f"ignoring {what}: {exc}{more}" if expected
                        else f"{what}: {err.message}{more}\n{err.traceback.rstrip()}")
        if line is not None:
            self._log("warning" if expected else "error", line)
        if self.on_caught is not None:
            try:
                self.on_caught(err)
            except Exception:  # noqa: BLE001 - a report must never take the node down
                pass
        return err

    def _log(self, level: str, text: str) -> None:
        try:
            getattr(self.node.get_logger(), level)(text)
        except Exception:  # noqa: BLE001 - logging after shutdown
            pass

    def run(self, what: str, fn: Callable[..., R], *args: Any, on_error: Callable[..., R] | None = None,
            expected: tuple[type[BaseException], ...] = ()) -> R | None:
        """``fn(*args)`` inside the boundary; on an exception ``on_error(exc, *args)`` (None:
        None) is the result."""
        try:
            return fn(*args)
        except Exception as exc:  # noqa: BLE001 - the boundary
            self.caught(what, exc, expected=isinstance(exc, expected))
            if on_error is None:
                return None
            try:
                return on_error(exc, *args)
            except Exception as again:  # noqa: BLE001 - the error handler failed too
                self.caught(f"{what} (error handler)", again)
                return None

    def wrap(self, what: str, fn: Callable[..., R], *, on_error: Callable[..., R] | None = None,
             expected: tuple[type[BaseException], ...] = ()) -> Callable[..., R | None]:
        """``fn`` as a callback that runs inside the boundary (see :meth:`run`)."""
        @functools.wraps(fn)
        def call(*args: Any) -> R | None:
            return self.run(what, fn, *args, on_error=on_error, expected=expected)
        return call


F = TypeVar("F", bound=Callable[..., Any])


def guarded(what: str, on_error: Callable[..., Any] | None = None, *,
            expected: tuple[type[BaseException], ...] = ()) -> Callable[[F], F]:
    """Decorator of a node method: it runs inside the node's :class:`ErrorBoundary`
    (:meth:`ErrorBoundary.of`); on an exception ``on_error(node, exc, *args)`` (None: None) is
    the method's result."""
    def wrap(fn: F) -> F:
        @functools.wraps(fn)
        def call(self: Any, *args: Any) -> Any:
            handler = None if on_error is None else functools.partial(on_error, self)
            return ErrorBoundary.of(self).run(what, functools.partial(fn, self), *args,
                                              on_error=handler, expected=expected)
        return cast(F, call)
    return wrap
