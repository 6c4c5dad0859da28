"""A recorder starved of CPU must not lose the controller's high-rate streams.

The demo runs the controller as fast as possible (~600 messages/s per stream); the recorder
process is stopped (SIGSTOP) for 1 s while the trajectory executes, as a loaded machine does to
it. The review must still find /cdpr/platform_pose and /cdpr/joint_states without gaps: the
controller's reliable writers keep a deep enough history to resend what the stalled reader missed.
(With the old depth of 10, a 0.5 s stall lost 4 s of simulated time.)

A stall also delays DDS's repair of what the reader missed until the writer's next heartbeat
(≈ 3 s): a node stopped before that took the repair with it — the last 4–5 s of the streams, or
the planner's latched path, trajectory and plan events, were missing (stall right after the
plan response). The nodes now wait for their reliable publishers to be acknowledged before they
exit (``cdpr_model.node_main.drain_publishers``, ≤ ``DRAIN_TIMEOUT``).
"""
from __future__ import annotations

import os
import signal
import subprocess
import threading
import time

import pytest


def _recorder_pid(bag_name: str) -> int | None:
    out = subprocess.run(["pgrep", "-f", f"recorder_node.*{bag_name}"], capture_output=True, text=True).stdout
    pids = [int(p) for p in out.split()]
    return pids[0] if pids else None


@pytest.mark.parametrize("trigger, delay", [
    ("executing through /cdpr/follow_cable_trajectory", 0.2),   # mid-execution: the streams at full rate
    # around the plan result and the start of execution (planning takes ≈ 2–4 s here):
    # without the publishers' drain at shutdown this lost the streams' last 1–5 s in 2 of 3 runs
    ("planning through /cdpr/compute_path", 2.0),
])
def test_recorder_stalled_for_a_second_loses_no_message(ros_env, node_cmd, tmp_path, trigger, delay):
    runs = tmp_path / "runs"
    name = f"stall_{os.getpid()}"
    proc = subprocess.Popen(node_cmd("cdpr_bringup", "demo") + ["--runs-dir", str(runs), "--name", name],
                            env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            cwd=str(tmp_path))
    lines: list[str] = []
    executing = threading.Event()

    def reader() -> None:
        assert proc.stdout is not None
        for line in proc.stdout:
            lines.append(line)
            if trigger in line:
                executing.set()

    t = threading.Thread(target=reader, daemon=True)
    t.start()
    stalled = False
    try:
        assert executing.wait(timeout=150), "".join(lines)[-4000:]
        time.sleep(delay)
        pid = _recorder_pid(name)
        assert pid is not None, "recorder_node process not found"
        os.kill(pid, signal.SIGSTOP)
        stalled = True
        time.sleep(1.0)
        os.kill(pid, signal.SIGCONT)
        stalled = False
        proc.wait(timeout=150)
    finally:
        if stalled:
            os.kill(pid, signal.SIGCONT)
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        t.join(timeout=5)
    out = "".join(lines)
    assert proc.returncode == 0, out[-6000:]
    assert "recording        : complete" in out, out[-4000:]
