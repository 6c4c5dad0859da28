"""ROS 2 integration-test harness: real node processes over real DDS, isolated and cleaned up.

Run through ``make test`` (or after ``source env.sh``): the pytest process itself must run in
the project environment so that ``rclpy`` and ``cdpr_interfaces`` import.

What every test under tests/integration gets
--------------------------------------------
* Its own ROS domain (autouse fixture ``ros_domain_id``): an id in 1..101 that no other test
  of any pytest run on this machine holds at the same time. Ids are leased with ``flock`` on
  ``/tmp/cdpr-ros-test-domains/<id>.lock`` (released when the test ends or the process dies),
  and ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` keeps discovery on this host. The test
  process's own ``os.environ`` carries the same two settings for the test's duration.
* The marker ``integration`` (added automatically).

Fixtures
--------
``ros_env`` -> ``dict[str, str]``
    The complete environment for child processes: what ``source env.sh`` gives (venv,
    install/, LD_LIBRARY_PATH with the venv's ROS libraries and install/*/lib, the
    ``_ROS_WHEELS_BOOTSTRAP_COMPLETE`` flag set *for that path*), computed once per session
    from a sanitized copy of this process's environment, plus the test's ``ROS_DOMAIN_ID``,
    ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, ``PYTHONUNBUFFERED=1`` and a per-test
    ``ROS_LOG_DIR``. Copy it before changing it for one child (or pass ``env=`` to launch).

``launch`` -> ``launch(argv, name, ready_line=None, timeout=30.0, *, env=None, cwd=None) -> Popen``
    Starts ``argv`` in its own session/process group with ``ros_env`` (``env`` entries
    override), stdin closed, stdout+stderr to ``<tmp_path>/<name>.log``. With ``ready_line``
    it waits until that substring appears in the log (raises ``RuntimeError`` if the process
    exits first, ``TimeoutError`` after ``timeout`` s, both with the log tail). The returned
    Popen has ``.name``, ``.log_path`` and ``.log_text()``. More helpers on the fixture
    object: ``launch.wait_for_line(proc, text, timeout=30.0)``, ``launch.stop(proc)``
    (the same escalation as teardown; returns the leader's exit code).
    Teardown (also after failures, timeouts and Ctrl-C): for every process group, newest
    first, SIGINT -> up to 5 s -> SIGTERM -> up to 2 s -> SIGKILL. Children also get
    ``PR_SET_PDEATHSIG=SIGTERM``, so they die with pytest even if pytest is killed. When the
    test failed, the tail of every log is printed (shown under "Captured stdout teardown").

``ros_node`` -> ``RosTestNode``
    An rclpy node in the test process on the test's domain, in its own ``rclpy.Context`` and
    executor. Attribute access falls through to the ``rclpy.node.Node`` (``create_client``,
    ``create_subscription``, ...). Helpers: ``spin_until(predicate, timeout=10.0) -> bool``,
    ``spin_for(seconds)``, ``wait_for_service(client, timeout=15.0)``,
    ``call_service(client, request, timeout=30.0) -> response`` (waits for the service
    first; ``TimeoutError`` with a clear message), ``collect(msg_type, topic, qos=10) -> list``
    (a list that fills as messages arrive while spinning). Shut down at teardown.

``node_cmd`` -> ``node_cmd(package, executable) -> list[str]``
    argv of the installed console script ``install/<pkg>/lib/<pkg>/<exe>``, i.e. what
    ``ros2 run <pkg> <exe>`` runs. Also importable as a plain function: ``conftest.node_cmd``.

``helper_cmd`` -> ``helper_cmd(script, *args) -> list[str]``
    argv running ``tests/integration/helpers/<script>`` with the venv's Python.

Example::

    def test_planner_answers(launch, node_cmd, ros_node):
        launch(node_cmd("cdpr_planner", "planner_node"), "planner", ready_line="ready")
        client = ros_node.create_client(PlanPath, "/cdpr/plan_path")
        response = ros_node.call_service(client, PlanPath.Request(), timeout=60)
        assert response.error_code == PlanPath.Response.SUCCESS
"""
from __future__ import annotations

import atexit
import ctypes
import errno
import fcntl
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Callable

import pytest

REPO_ROOT = Path(__file__).resolve().parents[2]
INSTALL = REPO_ROOT / "install"
HELPERS = Path(__file__).resolve().parent / "helpers"
INTEGRATION_DIR = Path(__file__).resolve().parent

DOMAIN_IDS = range(1, 102)  # Fast DDS on Linux: ids whose port ranges stay below the ephemeral range
DOMAIN_LOCK_DIR = Path(os.environ.get("CDPR_TEST_DOMAIN_LOCK_DIR", "/tmp/cdpr-ros-test-domains"))

# Variables of another ROS environment that must not leak into the workspace environment.
_FOREIGN_VARS = (
    "_ROS_WHEELS_BOOTSTRAP_COMPLETE", "AMENT_PREFIX_PATH", "CMAKE_PREFIX_PATH", "COLCON_PREFIX_PATH",
    "PYTHONPATH", "LD_LIBRARY_PATH", "ROS_DISTRO", "ROS_VERSION", "ROS_PYTHON_VERSION", "PYTHONHOME",
    "ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_STATIC_PEERS", "ROS_LOCALHOST_ONLY",
    "PYTEST_CURRENT_TEST", "PYTEST_ADDOPTS",
)

SIGINT_GRACE = 5.0  # s
SIGTERM_GRACE = 2.0  # s
LOG_TAIL_LINES = 60


def _not_set_up(what: str) -> RuntimeError:
    return RuntimeError(f"{what}: the workspace is not set up for integration tests. Run `make test` "
                        "(or `make setup` and then `source env.sh` before pytest).")


# --------------------------------------------------------------------------------------------
# Domain leases
# --------------------------------------------------------------------------------------------
class DomainLease:
    """An exclusive, machine-wide lease on one ROS domain id (released on close or process exit)."""

    def __init__(self, exclude: set[int] | None = None) -> None:
        exclude = exclude or set()
        DOMAIN_LOCK_DIR.mkdir(parents=True, exist_ok=True)
        try:
            DOMAIN_LOCK_DIR.chmod(0o1777)  # other users' test runs lease from the same pool
        except OSError:
            pass
        ids = [d for d in DOMAIN_IDS if d not in exclude]
        start = random.Random(os.getpid() ^ time.monotonic_ns()).randrange(len(ids))
        for domain in ids[start:] + ids[:start]:
            fd = os.open(DOMAIN_LOCK_DIR / f"{domain}.lock", os.O_RDWR | os.O_CREAT, 0o666)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as exc:
                os.close(fd)
                if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN):
                    continue
                raise
            os.ftruncate(fd, 0)
            os.write(fd, f"{os.getpid()}\n".encode())
            self.domain_id = domain
            self._fd: int | None = fd
            return
        raise RuntimeError(f"all ROS domain ids {DOMAIN_IDS.start}..{DOMAIN_IDS.stop - 1} are leased "
                           f"(lock files in {DOMAIN_LOCK_DIR}); too many concurrent test runs")

    def close(self) -> None:
        if self._fd is not None:
            fcntl.flock(self._fd, fcntl.LOCK_UN)
            os.close(self._fd)
            self._fd = None


# --------------------------------------------------------------------------------------------
# Environment
# --------------------------------------------------------------------------------------------
_WORKSPACE_ENV: dict[str, str] | None = None


def workspace_env() -> dict[str, str]:
    """``source env.sh`` applied to a sanitized copy of this process's environment (cached)."""
    global _WORKSPACE_ENV
    if _WORKSPACE_ENV is None:
        if not (INSTALL / "setup.bash").is_file() or not (REPO_ROOT / ".venv" / "bin" / "python").exists():
            raise _not_set_up(f"no {INSTALL}/setup.bash or .venv")
        base = {k: v for k, v in os.environ.items() if k not in _FOREIGN_VARS}
        proc = subprocess.run(["bash", "-c", f'source "{REPO_ROOT}/env.sh" >/dev/null && env -0'],
                              env=base, capture_output=True, timeout=60)
        if proc.returncode != 0:
            raise RuntimeError(f"sourcing env.sh failed: {proc.stderr.decode(errors='replace')}")
        env = {}
        for entry in proc.stdout.split(b"\0"):
            key, sep, value = entry.decode(errors="surrogateescape").partition("=")
            if sep and key and not key.startswith("BASH_FUNC_"):
                env[key] = value
        env.pop("ROS_DOMAIN_ID", None)
        _WORKSPACE_ENV = env
    return dict(_WORKSPACE_ENV)


def node_cmd(package: str, executable: str) -> list[str]:
    """argv of ``install/<package>/lib/<package>/<executable>`` (what ``ros2 run`` would run)."""
    exe = INSTALL / package / "lib" / package / executable
    if not exe.is_file():
        raise _not_set_up(f"{exe} does not exist (is '{executable}' an entry point of {package}'s setup.py?)")
    return [str(exe)]


def helper_cmd(script: str, *args: str) -> list[str]:
    """argv running ``tests/integration/helpers/<script>`` with the workspace's Python."""
    path = HELPERS / script
    if not path.is_file():
        raise FileNotFoundError(f"no helper script {path}")
    return [str(REPO_ROOT / ".venv" / "bin" / "python"), str(path), *args]


# --------------------------------------------------------------------------------------------
# Processes
# --------------------------------------------------------------------------------------------
_LIVE_GROUPS: set[int] = set()
_PARENT_PID = os.getpid()
try:
    _LIBC: Any = ctypes.CDLL(None, use_errno=True)
except OSError:  # pragma: no cover - non-glibc platforms
    _LIBC = None
_PR_SET_PDEATHSIG = 1


def _child_preexec() -> None:
    # Runs in the child between fork and exec (after setsid): die with the parent.
    if _LIBC is not None:
        _LIBC.prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)
    if os.getppid() != _PARENT_PID:
        os.kill(os.getpid(), signal.SIGTERM)


def _group_alive(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _signal_group(pgid: int, sig: int) -> None:
    try:
        os.killpg(pgid, sig)
    except (ProcessLookupError, PermissionError):
        pass


def _wait_group(proc: subprocess.Popen, deadline: float) -> bool:
    """Reap the leader and wait until its whole group is gone or ``deadline``; True if gone."""
    while True:
        proc.poll()
        if proc.returncode is not None and not _group_alive(proc.pid):
            return True
        if time.monotonic() >= deadline:
            return False
        time.sleep(0.02)


def terminate_group(proc: subprocess.Popen, sigint_grace: float = SIGINT_GRACE,
                    sigterm_grace: float = SIGTERM_GRACE) -> int | None:
    """SIGINT -> SIGTERM -> SIGKILL the process group led by ``proc``; return the leader's code."""
    pgid = proc.pid
    for sig, grace in ((signal.SIGINT, sigint_grace), (signal.SIGTERM, sigterm_grace), (signal.SIGKILL, 2.0)):
        if proc.poll() is not None and not _group_alive(pgid):
            break
        _signal_group(pgid, sig)
        if _wait_group(proc, time.monotonic() + grace):
            break
    try:
        proc.wait(timeout=1.0)
    except subprocess.TimeoutExpired:  # pragma: no cover - SIGKILL did not work
        pass
    _LIVE_GROUPS.discard(pgid)
    return proc.returncode


def _kill_leftovers() -> None:
    # Last resort at interpreter exit (Ctrl-C, internal errors): nothing we started survives us.
    for pgid in list(_LIVE_GROUPS):
        _signal_group(pgid, signal.SIGTERM)
    deadline = time.monotonic() + 1.0
    while time.monotonic() < deadline and any(_group_alive(p) for p in _LIVE_GROUPS):
        time.sleep(0.02)
    for pgid in list(_LIVE_GROUPS):
        _signal_group(pgid, signal.SIGKILL)
    _LIVE_GROUPS.clear()


atexit.register(_kill_leftovers)


def _tail(path: Path, lines: int = LOG_TAIL_LINES) -> str:
    try:
        text = path.read_text(errors="replace")
    except OSError:
        return "<no log>"
    return "\n".join(text.splitlines()[-lines:])


class ProcessLauncher:
    """The ``launch`` fixture: starts child processes and owns their clean-up."""

    def __init__(self, env: dict[str, str], log_dir: Path) -> None:
        self._env = env
        self._log_dir = log_dir
        self.processes: list[subprocess.Popen] = []

    def __call__(self, argv: list[str], name: str, ready_line: str | None = None, timeout: float = 30.0,
                 *, env: dict[str, str] | None = None, cwd: str | Path | None = None) -> subprocess.Popen:
        if not argv or not all(isinstance(a, (str, os.PathLike)) for a in argv):
            raise TypeError(f"argv must be a non-empty list of strings, got {argv!r}")
        if any(p.name == name for p in self.processes):
            raise ValueError(f"a process named {name!r} was already launched in this test")
        child_env = dict(self._env)
        if env:
            child_env.update({k: str(v) for k, v in env.items()})
        log_path = self._log_dir / f"{name}.log"
        with open(log_path, "wb") as log:
            proc = subprocess.Popen([str(a) for a in argv], stdin=subprocess.DEVNULL, stdout=log,
                                    stderr=subprocess.STDOUT, env=child_env, cwd=cwd or REPO_ROOT,
                                    start_new_session=True, preexec_fn=_child_preexec)
        _LIVE_GROUPS.add(proc.pid)
        proc.name = name  # type: ignore[attr-defined]
        proc.log_path = log_path  # type: ignore[attr-defined]
        proc.log_text = lambda: log_path.read_text(errors="replace")  # type: ignore[attr-defined]
        self.processes.append(proc)
        if ready_line is not None:
            self.wait_for_line(proc, ready_line, timeout)
        return proc

    def wait_for_line(self, proc: subprocess.Popen, text: str, timeout: float = 30.0) -> None:
        """Wait until ``text`` appears in ``proc``'s log."""
        deadline = time.monotonic() + timeout
        log_path: Path = proc.log_path  # type: ignore[attr-defined]
        while True:
            if text in log_path.read_text(errors="replace"):
                return
            if proc.poll() is not None:
                time.sleep(0.1)  # let the last output land
                if text in log_path.read_text(errors="replace"):
                    return
                raise RuntimeError(f"process {proc.name!r} exited with code {proc.returncode} before "  # type: ignore[attr-defined]
                                   f"printing {text!r}; log tail:\n{_tail(log_path)}")
            if time.monotonic() >= deadline:
                raise TimeoutError(f"process {proc.name!r} did not print {text!r} within {timeout} s; "  # type: ignore[attr-defined]
                                   f"log tail:\n{_tail(log_path)}")
            time.sleep(0.05)

    def stop(self, proc: subprocess.Popen) -> int | None:
        """Stop one process (SIGINT first, like Ctrl-C on ``ros2 run``); return its exit code."""
        return terminate_group(proc)

    def stop_all(self) -> None:
        for proc in reversed(self.processes):
            terminate_group(proc)

    def log_tails(self) -> str:
        parts = []
        for proc in self.processes:
            parts.append(f"----- {proc.name} (exit code {proc.returncode}) {proc.log_path} -----\n"  # type: ignore[attr-defined]
                         f"{_tail(proc.log_path)}")  # type: ignore[attr-defined]
        return "\n".join(parts)


# --------------------------------------------------------------------------------------------
# In-process node
# --------------------------------------------------------------------------------------------
class RosTestNode:
    """An rclpy node with its own context and executor, plus helpers for tests."""

    def __init__(self, name: str, domain_id: int) -> None:
        try:
            import rclpy
            from rclpy.executors import SingleThreadedExecutor
        except ImportError as exc:
            raise _not_set_up(f"cannot import rclpy ({exc})") from exc
        self._rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def __getattr__(self, item: str) -> Any:
        return getattr(self.node, item)

    def spin_for(self, seconds: float) -> None:
        deadline = time.monotonic() + seconds
        while (left := deadline - time.monotonic()) > 0:
            self.executor.spin_once(timeout_sec=min(0.05, left))

    def spin_until(self, predicate: Callable[[], Any], timeout: float = 10.0) -> bool:
        """Spin until ``predicate()`` is truthy or ``timeout`` s pass; return its last truth value."""
        deadline = time.monotonic() + timeout
        while True:
            if predicate():
                return True
            left = deadline - time.monotonic()
            if left <= 0:
                return bool(predicate())
            self.executor.spin_once(timeout_sec=min(0.05, left))

    def wait_for_service(self, client: Any, timeout: float = 15.0) -> None:
        if not self.spin_until(client.service_is_ready, timeout):
            raise TimeoutError(f"service {client.srv_name} not available within {timeout} s")

    def call_service(self, client: Any, request: Any, timeout: float = 30.0) -> Any:
        """Wait for the service, call it and spin until the response arrives."""
        start = time.monotonic()
        self.wait_for_service(client, timeout)
        future = client.call_async(request)
        if not self.spin_until(future.done, max(0.0, timeout - (time.monotonic() - start))):
            client.remove_pending_request(future)
            raise TimeoutError(f"no response from {client.srv_name} within {timeout} s")
        return future.result()

    def collect(self, msg_type: Any, topic: str, qos: Any = 10) -> list:
        received: list = []
        self.node.create_subscription(msg_type, topic, received.append, qos)
        return received

    def close(self) -> None:
        try:
            self.executor.shutdown(timeout_sec=1.0)
            self.node.destroy_node()
        finally:
            self._rclpy.try_shutdown(context=self.context)


# --------------------------------------------------------------------------------------------
# Hooks and fixtures
# --------------------------------------------------------------------------------------------
def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    for item in items:
        if INTEGRATION_DIR in Path(str(item.path)).resolve().parents:
            item.add_marker(pytest.mark.integration)


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo):
    outcome = yield
    report = outcome.get_result()
    setattr(item, f"_cdpr_rep_{report.when}", report)


def _test_failed(request: pytest.FixtureRequest) -> bool:
    return any(getattr(getattr(request.node, f"_cdpr_rep_{when}", None), "failed", False)
               for when in ("setup", "call"))


@pytest.fixture(autouse=True)
def ros_domain_id(monkeypatch: pytest.MonkeyPatch) -> int:
    """This test's private ROS domain id (also set in this process's os.environ)."""
    exclude = set()
    if os.environ.get("ROS_DOMAIN_ID", "").isdigit():
        exclude.add(int(os.environ["ROS_DOMAIN_ID"]))  # the developer's interactive domain
    lease = DomainLease(exclude)
    monkeypatch.setenv("ROS_DOMAIN_ID", str(lease.domain_id))
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    try:
        yield lease.domain_id
    finally:
        lease.close()


@pytest.fixture
def ros_env(ros_domain_id: int, tmp_path: Path) -> dict[str, str]:
    env = workspace_env()
    log_dir = tmp_path / "ros_log"
    log_dir.mkdir(exist_ok=True)
    env.update({
        "ROS_DOMAIN_ID": str(ros_domain_id),
        "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
        "PYTHONUNBUFFERED": "1",
        "RCUTILS_COLORIZED_OUTPUT": "0",
        "ROS_LOG_DIR": str(log_dir),
    })
    return env


@pytest.fixture
def launch(ros_env: dict[str, str], tmp_path: Path, request: pytest.FixtureRequest):
    launcher = ProcessLauncher(ros_env, tmp_path)
    try:
        yield launcher
    finally:
        launcher.stop_all()
        if launcher.processes and _test_failed(request):
            print(f"\n===== logs of processes started by {request.node.nodeid} =====")
            print(launcher.log_tails())


@pytest.fixture
def ros_node(ros_domain_id: int, request: pytest.FixtureRequest):
    name = "test_" + "".join(c if c.isalnum() else "_" for c in request.node.name)[:40]
    node = RosTestNode(name, ros_domain_id)
    try:
        yield node
    finally:
        node.close()


@pytest.fixture(name="node_cmd")
def node_cmd_fixture() -> Callable[[str, str], list[str]]:
    return node_cmd


@pytest.fixture(name="helper_cmd")
def helper_cmd_fixture() -> Callable[..., list[str]]:
    return helper_cmd
