"""The integration harness itself: domain leases, child environment, process clean-up."""
from __future__ import annotations

import fcntl
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import conftest as harness  # noqa: E402  (the module pytest loaded this directory's fixtures from)

REPO = HERE.parents[1]


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # A zombie still answers kill(0); read its state.
    try:
        return Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0] != "Z"
    except OSError:
        return False


def _wait_dead(pid: int, timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if not _alive(pid):
            return True
        time.sleep(0.05)
    return not _alive(pid)


def test_domain_is_leased_machine_wide(ros_domain_id):
    assert 1 <= ros_domain_id <= 101
    assert os.environ["ROS_DOMAIN_ID"] == str(ros_domain_id)
    assert os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    # Another process cannot take the same id while this test holds it.
    probe = textwrap.dedent(f"""
        import fcntl, os, sys
        fd = os.open({str(harness.DOMAIN_LOCK_DIR / f'{ros_domain_id}.lock')!r}, os.O_RDWR)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            sys.exit(7)
        sys.exit(0)
    """)
    assert subprocess.run([sys.executable, "-c", probe]).returncode == 7
    # And a second lease in this process gets a different id.
    other = harness.DomainLease()
    try:
        assert other.domain_id != ros_domain_id
    finally:
        other.close()
    fd = os.open(harness.DOMAIN_LOCK_DIR / f"{other.domain_id}.lock", os.O_RDWR)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)  # released on close: lockable again
    finally:
        os.close(fd)


def test_ros_env_is_complete_and_isolated(ros_env, ros_domain_id):
    venv = REPO / ".venv"
    assert ros_env["ROS_DOMAIN_ID"] == str(ros_domain_id)
    assert ros_env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert ros_env["_ROS_WHEELS_BOOTSTRAP_COMPLETE"] == "1"
    ld = ros_env["LD_LIBRARY_PATH"].split(":")
    assert str(REPO / "install" / "cdpr_interfaces" / "lib") in ld
    assert str(venv / "lib") in ld
    assert any(p.endswith(".libs") and "/ros_" in p for p in ld)
    assert ros_env["AMENT_PREFIX_PATH"].split(":")[-1] == str(venv)
    # A child started with exactly this environment imports our interfaces and sees the domain.
    code = ("import os, cdpr_interfaces.srv as s, rclpy; "
            "print(os.environ['ROS_DOMAIN_ID'], s.PlanPath.Response.INTERNAL_ERROR)")
    out = subprocess.run([str(venv / "bin" / "python"), "-c", code], env=ros_env, capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == [str(ros_domain_id), "12"]


def test_stale_bootstrap_flag_does_not_leak(monkeypatch):
    # A flag (and a library path) inherited from some other venv must not reach children.
    monkeypatch.setattr(harness, "_WORKSPACE_ENV", None)
    monkeypatch.setenv("_ROS_WHEELS_BOOTSTRAP_COMPLETE", "1")
    monkeypatch.setenv("LD_LIBRARY_PATH", "/nonexistent/other-venv/lib")
    env = harness.workspace_env()
    assert "/nonexistent/other-venv/lib" not in env["LD_LIBRARY_PATH"]
    monkeypatch.setattr(harness, "_WORKSPACE_ENV", None)  # don't keep this one cached


def test_ready_line_and_early_exit_are_reported(launch):
    proc = launch([sys.executable, "-c", "import time; print('warming up', flush=True); time.sleep(0.3); "
                   "print('ready now', flush=True); time.sleep(60)"], "slow", ready_line="ready now", timeout=20)
    assert proc.poll() is None
    with pytest.raises(RuntimeError, match=r"(?s)exited with code 3 before printing 'never'.*boom"):
        launch([sys.executable, "-c", "import sys; print('boom', flush=True); sys.exit(3)"], "dies",
               ready_line="never", timeout=20)
    with pytest.raises(TimeoutError, match=r"did not print 'never' within 0.5 s"):
        launch([sys.executable, "-c", "import time; time.sleep(60)"], "mute", ready_line="never", timeout=0.5)
    t0 = time.monotonic()
    code = launch.stop(proc)
    # CPython dies of the SIGINT it did not handle (well within the 5 s SIGINT grace).
    assert code == -signal.SIGINT, (code, time.monotonic() - t0, proc.log_text())


def test_teardown_kills_the_whole_group(tmp_path, ros_env):
    launcher = harness.ProcessLauncher(ros_env, tmp_path)
    # A shell that leaves a grandchild behind, ignoring SIGINT in both.
    proc = launcher(["bash", "-c", "trap '' INT; sleep 300 & echo grandchild $!; wait"], "tree",
                    ready_line="grandchild")
    grandchild = int(proc.log_text().split()[1])
    assert _alive(grandchild)
    harness.terminate_group(proc, sigint_grace=0.3, sigterm_grace=1.0)   # returns: it does not hang
    assert _wait_dead(grandchild, 30.0), "grandchild survived the teardown"
    assert not _alive(proc.pid)
    assert proc.pid not in harness._LIVE_GROUPS


def test_escalates_to_sigkill(tmp_path, ros_env):
    launcher = harness.ProcessLauncher(ros_env, tmp_path)
    code = ("import signal, time; signal.signal(signal.SIGINT, signal.SIG_IGN); "
            "signal.signal(signal.SIGTERM, signal.SIG_IGN); print('stubborn', flush=True); time.sleep(300)")
    proc = launcher([sys.executable, "-c", code], "stubborn", ready_line="stubborn")
    assert harness.terminate_group(proc, sigint_grace=0.2, sigterm_grace=0.2) == -signal.SIGKILL


def test_children_die_with_a_killed_pytest(tmp_path):
    # Stand-in for pytest being SIGKILLed mid-test: a parent that launched a node dies at once;
    # PR_SET_PDEATHSIG must take the child down too.
    script = textwrap.dedent(f"""
        import os, sys, time
        from pathlib import Path
        sys.path.insert(0, {str(HERE)!r})
        import conftest as h
        launcher = h.ProcessLauncher(dict(os.environ), Path({str(tmp_path)!r}))
        p = launcher([sys.executable, "-c", "import time; print('up', flush=True); time.sleep(300)"],
                     "orphan", ready_line="up")
        print(p.pid, flush=True)
        time.sleep(300)
    """)
    parent = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True,
                              cwd=REPO, start_new_session=True)
    try:
        child_pid = int(parent.stdout.readline())
        assert _alive(child_pid)
        os.kill(parent.pid, signal.SIGKILL)
        parent.wait(timeout=10)
        assert _wait_dead(child_pid, 5.0), "child outlived its killed parent"
    finally:
        try:
            os.killpg(parent.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass


def test_domains_are_isolated(launch, helper_cmd, ros_node, ros_domain_id):
    # A server on another (leased) domain must stay invisible to this test's node ...
    from cdpr_interfaces.srv import EvaluatePose

    other = harness.DomainLease(exclude={ros_domain_id})
    try:
        launch(helper_cmd("echo_interfaces_server.py"), "elsewhere", ready_line="READY",
               env={"ROS_DOMAIN_ID": str(other.domain_id)})
        client = ros_node.create_client(EvaluatePose, "/cdpr/evaluate_pose")
        assert not ros_node.spin_until(client.service_is_ready, timeout=3.0)
        # ... while one on this test's domain is found.
        launch(helper_cmd("echo_interfaces_server.py"), "here", ready_line="READY")
        assert ros_node.spin_until(client.service_is_ready, timeout=15.0)
    finally:
        other.close()


def test_node_cmd_points_at_installed_console_scripts(node_cmd):
    argv = node_cmd("cdpr_planner", "planner_node")
    assert argv == [str(REPO / "install" / "cdpr_planner" / "lib" / "cdpr_planner" / "planner_node")]
    with pytest.raises(RuntimeError, match="does not exist"):
        node_cmd("cdpr_planner", "no_such_node")


def test_integration_marker_is_applied(request):
    assert request.node.get_closest_marker("integration") is not None
