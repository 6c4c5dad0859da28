"""cdpr_model.node_main without ROS: the stop signals (first one counts, repeats are ignored by
the process), the spin loop, the DDS profile, the thread check, and the one error boundary of
the nodes' callbacks (code + message out, traceback logged, throttled, quiet while stopping)."""
from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import threading
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import pytest

from cdpr_model import node_main as nm
from cdpr_model.errors import CdprError, ConfigError

SRC = Path(nm.__file__).resolve().parents[1]


def _run(code: str) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ, PYTHONPATH=str(SRC))
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], env=env, capture_output=True, text=True,
                          timeout=60)


# ------------------------------------------------------------------------------- signals
def test_the_first_signal_sets_the_request_and_the_repeats_do_nothing():
    """Three SIGINTs and a SIGTERM back to back (the terminal's and launch's): the first sets the
    request, the others change nothing (no exception, no "ignored due to race condition"
    message), and after ignore_stop_signals a late one cannot kill the process at exit."""
    out = _run("""
        import os, signal, sys, time
        from cdpr_model import node_main as nm
        stop = nm.install_stop_handlers()
        assert nm.process_stop_request() is stop and not stop.is_set()
        for sig in (signal.SIGINT, signal.SIGINT, signal.SIGTERM, signal.SIGINT):
            os.kill(os.getpid(), sig)
        time.sleep(0.05)                      # let the interpreter run the handler
        print(stop.is_set(), stop.reason, flush=True)
        nm.ignore_stop_signals()
        os.kill(os.getpid(), signal.SIGINT)
        os.kill(os.getpid(), signal.SIGTERM)
        sys.exit(7)
    """)
    assert out.returncode == 7, out.stderr
    assert out.stdout.split() == ["True", "SIGINT"], out
    assert out.stderr == "", out.stderr


def test_exit_now_ends_the_process_with_its_code_and_flushed_output():
    out = _run("""
        import sys, threading
        from cdpr_model import node_main as nm
        threading.Thread(target=threading.Event().wait).start()   # a thread nobody will join
        sys.stdout.write("flushed")                               # no newline, still buffered
        nm.exit_now(3)
    """)
    assert out.returncode == 3 and out.stdout == "flushed", out


def test_during_start_up_the_first_signal_interrupts_once():
    out = _run("""
        import os, signal, time
        from cdpr_model import node_main as nm
        stop = nm.install_stop_handlers(interrupt=True)
        caught = 0
        try:
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(5)                     # a start-up step: interrupted at once
        except KeyboardInterrupt as exc:
            caught += 1
            print("interrupted", exc, flush=True)
        os.kill(os.getpid(), signal.SIGINT)   # a repeat: no second KeyboardInterrupt
        time.sleep(0.05)
        print("caught", caught, stop.reason, flush=True)
    """)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["interrupted", "SIGTERM", "caught", "1", "SIGTERM"], out


def test_a_stop_requested_in_code_keeps_the_first_reason():
    stop = nm.StopRequest()
    assert stop.request("shutdown") and not stop.request("SIGINT")
    assert stop.is_set() and stop.reason == "shutdown" and stop.wait(0)


class _Executor:
    def __init__(self, stop: nm.StopRequest, after: int) -> None:
        self.stop, self.after, self.calls, self.timeouts = stop, after, 0, []

    def spin_once(self, timeout_sec: float) -> None:
        self.calls += 1
        self.timeouts.append(timeout_sec)
        if self.calls == self.after:
            self.stop.request("SIGINT")


class _Context:
    def __init__(self, ok: bool = True) -> None:
        self.value = ok

    def ok(self) -> bool:
        return self.value


def test_the_spin_loop_looks_at_the_request_after_every_bounded_wait():
    stop = nm.StopRequest()
    ex = _Executor(stop, after=3)
    nm.spin_until_stopped(ex, stop, _Context())
    assert ex.calls == 3 and ex.timeouts == [nm.SIGNAL_POLL] * 3
    ex2 = _Executor(nm.StopRequest(), after=-1)
    nm.spin_until_stopped(ex2, ex2.stop, _Context(ok=False))       # a context shut down: no spin
    assert ex2.calls == 0


def test_the_shutdown_budget_fits_launch_s_escalation():
    """Stop + drain + the spin loop's wait stay well inside the 5 s after which ros2 launch (and
    bringup's 8 s) escalate to SIGTERM."""
    assert nm.WORKER_TIMEOUT <= nm.DRAIN_TIMEOUT
    assert nm.SIGNAL_POLL + nm.WORKER_TIMEOUT + nm.DRAIN_TIMEOUT < 4.0


def test_threads_left_reports_a_running_worker_only_while_it_runs():
    release = threading.Event()
    worker = threading.Thread(target=release.wait, name="stuck-worker")
    worker.start()
    try:
        assert "stuck-worker" in nm._threads_left(0.0)
    finally:
        release.set()
        worker.join()
    assert "stuck-worker" not in nm._threads_left(0.0)


# ------------------------------------------------------------------------------- DDS profile
def test_the_dds_profile_shortens_the_heartbeat_of_every_writer(monkeypatch):
    for var in nm.DDS_PROFILE_VARIABLES:
        monkeypatch.delenv(var, raising=False)
    path = nm.use_dds_profile()
    assert path is not None and all(os.environ[v] == path for v in nm.DDS_PROFILE_VARIABLES)
    ns = {"f": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}
    writer = ET.parse(path).getroot().find("f:profiles/f:data_writer", ns)
    assert writer is not None and writer.get("is_default_profile") == "true"
    hb = writer.find("f:times/f:heartbeatPeriod", ns)
    period = int(hb.findtext("f:sec", namespaces=ns)) + 1e-9 * int(hb.findtext("f:nanosec", namespaces=ns))
    assert period == pytest.approx(0.1)
    assert writer.find("f:qos", ns) is None          # the nodes' own QoS policies stay in force


def test_a_profile_named_by_the_environment_is_kept(monkeypatch):
    monkeypatch.setenv("FASTRTPS_DEFAULT_PROFILES_FILE", "/somewhere/mine.xml")
    monkeypatch.delenv("FASTDDS_DEFAULT_PROFILES_FILE", raising=False)
    assert nm.use_dds_profile() == "/somewhere/mine.xml"
    assert "FASTDDS_DEFAULT_PROFILES_FILE" not in os.environ


# ------------------------------------------------------------------------------- boundary
class _Logger:
    def __init__(self) -> None:
        self.lines: list[tuple[str, str]] = []

    def __getattr__(self, level: str) -> Any:
        return lambda text: self.lines.append((level, text))


class _Node:
    def __init__(self) -> None:
        self.logger = _Logger()
        self.context = _Context()

    def get_logger(self) -> _Logger:
        return self.logger


@pytest.fixture(autouse=True)
def _no_process_stop(monkeypatch):
    monkeypatch.setattr(nm, "_PROCESS_STOP", None)


def _boom(x: int) -> int:
    raise RuntimeError(f"boom {x}")


def test_an_unexpected_exception_becomes_a_code_a_message_and_a_logged_traceback():
    node = _Node()
    seen: list[nm.CaughtError] = []
    b = nm.ErrorBoundary(node, on_caught=seen.append)
    answer = b.run("plan request", _boom, 3, on_error=lambda exc, x: f"internal error: {nm.error_text(exc)} ({x})")
    assert answer == "internal error: RuntimeError: boom 3 (3)"
    assert b.errors == 1 and len(seen) == 1
    err = seen[0]
    assert (err.what, err.code, err.message, err.expected) == ("plan request", "INTERNAL_ERROR", "RuntimeError: boom 3",
                                                              False)
    [(level, text)] = node.logger.lines
    assert level == "error" and text.startswith("plan request: RuntimeError: boom 3\nTraceback")
    assert "in _boom" in text and 'raise RuntimeError(f"boom {x}")' in text     # where it was raised


def test_a_cdpr_error_keeps_its_code_and_no_error_passes_the_result_through():
    seen: list[nm.CaughtError] = []
    b = nm.ErrorBoundary(_Node(), on_caught=seen.append)

    def bad() -> None:
        raise ConfigError("robot.yaml: mass must be finite")
    assert b.run("load", bad) is None
    assert seen[0].code == "BAD_CONFIG" and nm.error_code(CdprError("x", code="MINE")) == "MINE"
    assert b.run("add", lambda a, c: a + c, 2, 3) == 5 and b.errors == 1


def test_expected_bad_input_is_a_warning_without_traceback():
    node = _Node()
    b = nm.ErrorBoundary(node)
    wrapped = b.wrap("platform pose", lambda m: float(m), expected=(ValueError, TypeError))
    assert wrapped("not a number") is None and wrapped(2) == 2.0
    [(level, text)] = node.logger.lines
    assert level == "warning" and text.startswith("ignoring platform pose: could not convert")
    assert "Traceback" not in text and b.errors == 1


def test_log_lines_are_throttled_per_callback_and_the_suppressed_ones_counted():
    node = _Node()
    b = nm.ErrorBoundary(node, throttle=3600.0)
    for i in range(3):
        b.run("pose", _boom, i)
    b.run("timer", _boom, 9)                       # another callback has its own throttle
    assert [t.split("\n")[0] for _, t in node.logger.lines] == ["pose: RuntimeError: boom 0",
                                                                 "timer: RuntimeError: boom 9"]
    b.throttle = 0.0
    b.run("pose", _boom, 5)
    assert node.logger.lines[-1][1].split("\n")[0] == "pose: RuntimeError: boom 5 (2 more since the last report)"
    assert b.errors == 5


def test_while_stopping_only_a_debug_line_and_no_report(monkeypatch):
    node = _Node()
    seen: list[nm.CaughtError] = []
    b = nm.ErrorBoundary(node, on_caught=seen.append)
    node.context.value = False                     # the context is shut down
    assert b.run("pose", _boom, 1, on_error=lambda exc, x: "answered") == "answered"
    stop = nm.StopRequest()
    stop.request("SIGINT")
    node.context.value = True
    monkeypatch.setattr(nm, "_PROCESS_STOP", stop)  # the process is stopping
    b.run("pose", _boom, 2)
    assert [lvl for lvl, _ in node.logger.lines] == ["debug", "debug"] and not seen


def test_a_failing_error_handler_or_report_is_caught_too():
    node = _Node()

    def report(err: nm.CaughtError) -> None:
        raise OSError("diagnostics publisher gone")
    b = nm.ErrorBoundary(node, on_caught=report)

    def handler(exc: Exception, x: int) -> str:
        raise KeyError("no response")
    assert b.run("srv", _boom, 1, on_error=handler) is None
    assert [t.split("\n")[0] for _, t in node.logger.lines] == ["srv: RuntimeError: boom 1",
                                                                 "srv (error handler): KeyError: 'no response'"]


def test_guarded_methods_share_the_node_s_boundary_and_get_the_node_in_on_error():
    class Node(_Node):
        @nm.guarded("plan request", lambda node, exc, req: (node.name, req, nm.error_text(exc)))
        def plan(self, req: int) -> str:
            if req < 0:
                raise ValueError("negative")
            return f"planned {req}"

        @nm.guarded("parameters")
        def params(self) -> None:
            raise RuntimeError("bad")

    node = Node()
    node.name = "planner"
    assert node.plan(1) == "planned 1"
    assert node.plan(-1) == ("planner", -1, "ValueError: negative")
    assert node.params() is None
    assert nm.ErrorBoundary.of(node) is node.error_boundary and node.error_boundary.errors == 2
    assert Node.plan.__name__ == "plan"
