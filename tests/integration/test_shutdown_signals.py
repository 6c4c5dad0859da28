"""Ctrl-C and SIGTERM as `ros2 launch` delivers them, for all five nodes (issue 20 "Ctrl-C under
launch and bringup", issue 26 item 1).

The five nodes run in one process group, as under `ros2 launch` in a terminal. Ctrl-C there
sends SIGINT to the whole group, then launch sends each node its own SIGINT (SIGTERM after
5 s): every node sees two or three signals within milliseconds, often while it drains its
publishers. On main, planner_node and model_node (and the recorder, the controller) died of the
second one with exit code -2, and viz_node with exit code 1 (a KeyboardInterrupt raised inside
pybind11 became "RuntimeError: Unable to convert call argument").

Checked here: every exit code is 0, no traceback, and the recorder's bag is complete — closed
(summary, indexes), every node's topics recorded, the streams in it, the controller's /cdpr/joint_states without a
hole (header stamps, sim time) and with its tail: it keeps publishing until the stop reaches it,
so its last sample in the bag was published after the first signal. In the drain variant the
recorder is frozen (SIGSTOP) before the signals and thawed while the others drain into it:
without the drain the samples of the frozen interval were lost. Timeouts only guard against
hangs; nothing asserts a duration.

A plan stuck in a loop that never looks at ``should_stop`` (issue 26 item 1: SIGTERM left the
process alive > 60 s) no longer keeps the planner alive: it is abandoned after WORKER_TIMEOUT.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from cdpr_bringup.bagdir import is_finalized, mcap_files
from cdpr_bringup.bringup import ALL_SUBSCRIBED, NODE_TOPICS, suite_specs
from cdpr_interfaces.srv import PlanPath

sys.path.insert(0, str(Path(__file__).resolve().parent))
import conftest as harness  # noqa: E402  (the module pytest loaded this directory's fixtures from)

START_TIMEOUT = 240.0       # s, all five nodes on a loaded machine (JIT warm-up)
EXIT_TIMEOUT = 60.0         # s, against a hang only
INT, TERM = signal.SIGINT, signal.SIGTERM


class Group:
    """The suite's five nodes in one process group (the group of the first one started)."""

    def __init__(self, tmp_path: Path, env: dict[str, str], bag_name: str) -> None:
        self.runs = tmp_path / "runs"
        self.bag = self.runs / bag_name
        specs = suite_specs(record=bag_name, runs_dir=self.runs, viz=True, params={"viz_node": {"port": "0"}})
        self.procs: dict[str, subprocess.Popen] = {}
        self.logs: dict[str, Path] = {}
        self.ready = {s.name: s.ready_line for s in specs}
        pgid = 0
        for spec in specs:
            log = tmp_path / f"{spec.name}.log"
            with open(log, "wb") as out:
                proc = subprocess.Popen(spec.argv, stdin=subprocess.DEVNULL, stdout=out, stderr=subprocess.STDOUT,
                                        env=env, process_group=pgid, preexec_fn=harness._child_preexec)
            pgid = pgid or proc.pid
            self.procs[spec.name] = proc
            self.logs[spec.name] = log
        self.pgid = pgid

    def text(self, name: str) -> str:
        return self.logs[name].read_text(errors="replace")

    def all_logs(self) -> str:
        return "\n".join(f"----- {n} (exit {p.returncode}) -----\n{self.text(n)[-3000:]}" for n, p in self.procs.items())

    def wait_line(self, name: str, line: str, timeout: float) -> None:
        deadline = time.monotonic() + timeout
        while line not in self.text(name):
            if self.procs[name].poll() is not None or time.monotonic() > deadline:
                pytest.fail(f"{name} did not print {line!r}:\n{self.all_logs()}")
            time.sleep(0.1)

    def wait_ready(self) -> None:
        for name, line in self.ready.items():
            self.wait_line(name, line, START_TIMEOUT)
        self.wait_line("recorder_node", ALL_SUBSCRIBED, START_TIMEOUT)

    def signal_group(self, sig: int) -> None:
        os.killpg(self.pgid, sig)

    def signal_each(self, sig: int) -> None:
        for p in self.procs.values():
            if p.poll() is None:
                try:
                    os.kill(p.pid, sig)
                except ProcessLookupError:
                    pass

    def wait_exit(self) -> dict[str, int | None]:
        deadline = time.monotonic() + EXIT_TIMEOUT
        for p in self.procs.values():
            try:
                p.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                pass
        return {n: p.poll() for n, p in self.procs.items()}

    def kill(self) -> None:
        for p in self.procs.values():
            if p.poll() is None:
                os.kill(p.pid, signal.SIGCONT)
        harness._signal_group(self.pgid, signal.SIGKILL)
        for p in self.procs.values():
            try:
                p.wait(timeout=5)
            except subprocess.TimeoutExpired:  # pragma: no cover
                pass


def _bag_messages(bag: Path) -> tuple[set[str], dict[str, list[tuple[int, bytes]]]]:
    """(the recorded topics, topic -> [(publish_time_ns, cdr bytes)] of every message)."""
    topics: set[str] = set()
    out: dict[str, list[tuple[int, bytes]]] = {}
    for f in mcap_files(bag):
        with open(f, "rb") as fh:
            reader = make_reader(fh)
            summary = reader.get_summary()
            topics |= {c.topic for c in summary.channels.values()} if summary is not None else set()
            for _schema, channel, message in reader.iter_messages(log_time_order=False):
                out.setdefault(channel.topic, []).append((message.publish_time, message.data))
    return topics, out


def _start_long_plan(ros_node) -> None:
    """An anytime plan of 30 s, under way (its first progress message seen) when this returns."""
    progress = ros_node.collect(String, "/cdpr/plan_progress", 50)
    client = ros_node.create_client(PlanPath, "/cdpr/plan_path")
    ros_node.wait_for_service(client, timeout=30)
    req = PlanPath.Request()
    req.goal.position.x, req.goal.position.y, req.goal.position.z = 1.8, 3.6, 0.1
    req.goal.orientation.w = 1.0
    req.anytime, req.time_limit, req.seed = True, 30.0, 7
    client.call_async(req)
    assert ros_node.spin_until(lambda: len(progress) > 0, timeout=60), "the plan did not start"


def _check_bag(group: Group, t_first_signal_ns: int, t_freeze_ns: int | None, planned: bool) -> None:
    files = mcap_files(group.bag)
    assert files and all(is_finalized(f) for f in files), "the recorder did not close its bag"
    recorded, msgs = _bag_messages(group.bag)
    for node, topics in NODE_TOPICS.items():
        missing = set(topics) - recorded
        assert not missing, f"{node}'s {sorted(missing)} not recorded (bag: {sorted(recorded)})"
    for topic in ("/cdpr/joint_states", "/cdpr/platform_pose", "/cdpr/cable_lengths", "/cdpr/margins"):
        assert msgs.get(topic), f"no {topic} message in the bag"
    joints = msgs["/cdpr/joint_states"]
    stamps = np.sort([(lambda h: h.stamp.sec + 1e-9 * h.stamp.nanosec)(deserialize_message(d, JointState).header)
                      for _, d in joints])
    steps = np.diff(stamps)
    period = float(np.median(steps))
    assert period > 0 and steps.max() <= 3.0 * period, \
        f"/cdpr/joint_states has a hole of {steps.max():.3f} s (sim) in the bag (period {period:.4f} s)"
    last_published = max(t for t, _ in joints)
    # the controller publishes every few ms until the stop reaches it (<= SIGNAL_POLL later)
    assert last_published >= t_first_signal_ns - 50_000_000, \
        f"the tail is missing: last /cdpr/joint_states published {(t_first_signal_ns - last_published) / 1e9:.3f} s " \
        "before the first signal"
    if t_freeze_ns is not None:
        during = [t for t, _ in joints if t > t_freeze_ns + 100_000_000]
        assert during, "nothing published while the recorder was frozen reached the bag"
    if planned:
        events = [deserialize_message(d, String).data for _, d in msgs["/cdpr/plan_events"]]
        assert any('"event": "request"' in e for e in events), events


@pytest.mark.parametrize("variant", ["int_group_then_each", "int_triple", "in_the_drain", "term_group_then_each"])
def test_every_node_exits_0_on_repeated_signals_and_the_bag_is_complete(variant, ros_env, ros_node, tmp_path):
    group = Group(tmp_path, ros_env, f"signals_{variant}")
    try:
        group.wait_ready()
        planned = variant in ("int_group_then_each", "in_the_drain")
        if planned:
            _start_long_plan(ros_node)
        time.sleep(0.5)
        t_freeze = None
        recorder = group.procs["recorder_node"]
        if variant == "in_the_drain":
            os.kill(recorder.pid, signal.SIGSTOP)       # the others cannot drain into it now
            t_freeze = time.time_ns()
            time.sleep(0.3)
        t_signal = time.time_ns()
        if variant == "int_group_then_each":
            group.signal_group(INT)                     # the terminal's Ctrl-C
            group.signal_each(INT)                      # launch's own SIGINT to each node
        elif variant == "int_triple":
            group.signal_group(INT)
            group.signal_each(INT)
            group.signal_each(INT)
        elif variant == "term_group_then_each":
            group.signal_group(TERM)
            group.signal_each(TERM)
        else:                                           # in_the_drain
            group.signal_group(INT)
            time.sleep(0.25)                            # the nodes are draining into the frozen recorder
            group.signal_each(INT)
            time.sleep(0.15)
            group.signal_each(TERM)
            time.sleep(0.2)
            os.kill(recorder.pid, signal.SIGCONT)       # within DRAIN_TIMEOUT of the first signal
        codes = group.wait_exit()
        assert all(c == 0 for c in codes.values()), f"exit codes {codes}\n{group.all_logs()}"
        for name in group.procs:
            assert "Traceback" not in group.text(name), group.all_logs()
        _check_bag(group, t_signal, t_freeze, planned)
    finally:
        group.kill()


@pytest.mark.parametrize("signals", [(TERM, TERM), (INT, INT, INT)], ids=["term_term", "int_int_int"])
def test_a_plan_that_never_returns_does_not_keep_the_planner_alive(signals, launch, helper_cmd, ros_node):
    """The plan callback loops for ever without looking at should_stop; the node still exits 0
    (it abandons the callback after WORKER_TIMEOUT instead of joining its thread at exit)."""
    proc = launch(helper_cmd("stuck_planner.py"), "stuck_planner", ready_line="planner_node ready", timeout=120)
    client = ros_node.create_client(PlanPath, "/cdpr/plan_path")
    ros_node.wait_for_service(client, timeout=30)
    client.call_async(PlanPath.Request())
    assert ros_node.spin_until(lambda: "stuck in plan" in proc.log_text(), timeout=60), proc.log_text()
    for sig in signals:
        os.killpg(proc.pid, sig)
    try:
        code = proc.wait(timeout=EXIT_TIMEOUT)
    except subprocess.TimeoutExpired:
        pytest.fail(f"planner_node still running {EXIT_TIMEOUT:g} s after {signals}:\n{proc.log_text()[-3000:]}")
    log = proc.log_text()
    assert code == 0, log[-3000:]
    assert "a worker was still running" in log, log[-3000:]
    assert "Traceback" not in log, log[-3000:]
