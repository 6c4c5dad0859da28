"""Process manager: readiness, stop order, escalation SIGINT→SIGTERM→SIGKILL, no orphans."""
from __future__ import annotations

import os
import signal
import sys
import textwrap
import time
from pathlib import Path

import pytest

from cdpr_bringup.bringup import (BringupError, ProcessSpec, Suite, node_command, parse_params, ros_args,
                                  suite_specs)

FAKE = textwrap.dedent("""
    import os, signal, sys, time
    name, mode, log = sys.argv[1], sys.argv[2], sys.argv[3]
    def note(what):
        with open(log, 'a') as f:
            f.write(f'{time.monotonic():.6f} {name} {what}\\n')
    def on_int(s, f):
        if mode in ('normal', 'grandchild'):
            note('SIGINT'); sys.exit(0)
        if mode == 'wait_peer':   # exit only once the peer got its SIGINT too (bounded: a hang guard)
            note('SIGINT')
            peer = 'b' if name == 'a' else 'a'
            deadline = time.monotonic() + 20
            while time.monotonic() < deadline:
                if any(l.split()[1:] == [peer, 'SIGINT'] for l in open(log).read().splitlines()):
                    note('saw-peer'); sys.exit(0)
                time.sleep(0.01)
            sys.exit(5)
    def on_term(s, f):
        if mode in ('normal', 'ignore_int'):
            note('SIGTERM'); sys.exit(0)
    signal.signal(signal.SIGINT, on_int)
    signal.signal(signal.SIGTERM, on_term)
    if mode == 'grandchild':
        import subprocess
        # a grandchild that ignores SIGINT and outlives its parent unless the group is killed
        child = subprocess.Popen([sys.executable, '-c',
                                  'import signal, time; signal.signal(signal.SIGINT, signal.SIG_IGN); time.sleep(600)'])
        with open(log + '.pid', 'w') as f:
            f.write(str(child.pid))
    if mode == 'die':
        print('about to fail', flush=True); sys.exit(3)
    time.sleep(0.2)
    print(f'{name} ready', flush=True)
    while True:
        time.sleep(0.05)
""")


def spec(tmp_path: Path, name: str, mode: str = "normal", timeout: float = 10.0) -> ProcessSpec:
    script = tmp_path / "fake.py"
    script.write_text(FAKE)
    return ProcessSpec(name, [sys.executable, str(script), name, mode, str(tmp_path / "log.txt")],
                       f"{name} ready", timeout)


def events(tmp_path: Path) -> list[tuple[str, str]]:
    text = (tmp_path / "log.txt").read_text() if (tmp_path / "log.txt").exists() else ""
    return [(line.split()[1], line.split()[2]) for line in text.splitlines()]


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie still answers kill(0); check its state
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split()[2] != "Z"
    except FileNotFoundError:
        return False


def test_start_waits_for_ready_and_stops_recorder_last(tmp_path):
    lines: list[str] = []
    specs = [spec(tmp_path, "recorder_node"), spec(tmp_path, "model_node"), spec(tmp_path, "planner_node")]
    suite = Suite(specs, echo=lines.append, progress=lambda s: None, log_dir=tmp_path / "logs")
    suite.start()
    assert all(p.ready.is_set() and p.alive() for p in suite.procs.values())
    assert "[model_node] model_node ready" in lines
    results = suite.stop()
    order = [n for n, _ in events(tmp_path)]
    assert sorted(order[:2]) == ["model_node", "planner_node"] and order[2:] == ["recorder_node"]
    assert all(how == "SIGINT" and code == 0 for code, how in results.values())
    assert (tmp_path / "logs" / "model_node.log").read_text().strip() == "model_node ready"
    assert suite.stop() == results  # idempotent


def test_the_nodes_are_stopped_together_and_the_recorder_after_them(tmp_path):
    """a and b each exit only after the other one got its SIGINT: a stop one after the other
    would leave the first waiting (exit 5 after 20 s, or SIGTERM after the 8 s grace)."""
    specs = [spec(tmp_path, "recorder_node"), spec(tmp_path, "a", "wait_peer"), spec(tmp_path, "b", "wait_peer")]
    lines: list[str] = []
    suite = Suite(specs, echo=None, progress=lines.append)
    suite.start()
    results = suite.stop()
    assert results == {"a": (0, "SIGINT"), "b": (0, "SIGINT"), "recorder_node": (0, "SIGINT")}
    ev = events(tmp_path)
    assert ("a", "saw-peer") in ev and ("b", "saw-peer") in ev
    assert ev[-1] == ("recorder_node", "SIGINT")              # after both had exited
    assert lines[-1] == "bringup: recorder_node stopped (SIGINT, exit code 0)"


def test_a_stop_while_starting_stops_what_was_started(tmp_path):
    started: list[str] = []

    def progress(text: str) -> None:
        started.append(text)
    specs = [spec(tmp_path, "recorder_node"), spec(tmp_path, "model_node"), spec(tmp_path, "planner_node")]
    suite = Suite(specs, echo=None, progress=progress,
                  cancelled=lambda: any("model_node ready" in t for t in started))
    with pytest.raises(BringupError) as err:
        suite.start()
    assert err.value.code == "CANCELLED"
    assert "planner_node" not in suite.procs                      # never started
    assert suite.stop_results == {"recorder_node": (0, "SIGINT"), "model_node": (0, "SIGINT")}


def test_escalation_to_sigterm_and_sigkill(tmp_path, monkeypatch):
    specs = [spec(tmp_path, "a", "ignore_int"), spec(tmp_path, "b", "ignore_all")]
    suite = Suite(specs, echo=None, progress=lambda s: None)
    suite.start()
    for p in suite.procs.values():       # escalates after the graces: stop() returns, it does not hang
        code, how = p.stop(grace_int=0.3, grace_term=0.3)
        if p.spec.name == "a":
            assert how == "SIGTERM" and code == 0
        else:
            assert how == "SIGKILL" and code == -signal.SIGKILL
    assert ("a", "SIGTERM") in events(tmp_path)


def test_no_orphans(tmp_path):
    suite = Suite([spec(tmp_path, "g", "grandchild")], echo=None, progress=lambda s: None)
    suite.start()
    grandchild = int((tmp_path / "log.txt.pid").read_text())
    assert alive(grandchild)
    suite.stop()
    deadline = time.monotonic() + 3.0
    while alive(grandchild) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not alive(grandchild)


def test_exit_before_ready_is_reported_and_rest_stopped(tmp_path):
    suite = Suite([spec(tmp_path, "ok"), spec(tmp_path, "bad", "die")], echo=None, progress=lambda s: None)
    with pytest.raises(BringupError) as err:
        suite.start()
    assert "bad exited with code 3" in str(err.value) and "about to fail" in str(err.value)
    assert not suite.procs["ok"].alive()
    assert ("ok", "SIGINT") in events(tmp_path)


def test_ready_timeout(tmp_path):
    s = spec(tmp_path, "slow", timeout=0.05)
    s.ready_line = "never printed"
    suite = Suite([s], echo=None, progress=lambda s: None)
    with pytest.raises(BringupError, match="not ready after"):
        suite.start()
    assert not suite.procs["slow"].alive()


def test_dead_detection(tmp_path):
    suite = Suite([spec(tmp_path, "x")], echo=None, progress=lambda s: None)
    suite.start()
    assert suite.dead() == []
    os.kill(suite.procs["x"].pid, signal.SIGKILL)
    suite.procs["x"].proc.wait(timeout=5)
    assert suite.dead() == ["x"]
    suite.stop()


def test_commands_and_arguments(tmp_path, monkeypatch):
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(tmp_path / "install" / "cdpr_model"))
    exe = tmp_path / "install" / "cdpr_model" / "lib" / "cdpr_model" / "model_node"
    exe.parent.mkdir(parents=True)
    exe.write_text("#!/bin/sh\n")
    exe.chmod(0o755)
    assert node_command("model_node") == [str(exe)]
    fallback = node_command("planner_node", python="/usr/bin/python3")
    assert fallback[:2] == ["/usr/bin/python3", "-c"] and "cdpr_planner.planner_node" in fallback[2]
    cfg = tmp_path / "cfg"
    cfg.mkdir()
    (cfg / "model.yaml").write_text("model_node:\n  ros__parameters: {}\n")
    assert ros_args("model_node", cfg, {"a": "1"}) == ["--ros-args", "--params-file", str(cfg / "model.yaml"),
                                                       "-p", "a:=1"]
    assert ros_args("planner_node", cfg, {}) == ["--ros-args"]
    specs = suite_specs(record="r1", runs_dir=tmp_path / "runs", controller=False, cfg_dir=cfg)
    assert [s.name for s in specs] == ["recorder_node", "model_node", "planner_node"]
    rec = specs[0].argv
    assert f"bag_name:=r1" in rec and f"output_dir:={tmp_path / 'runs'}" in rec
    assert [s.name for s in suite_specs(record=None, runs_dir=tmp_path, cfg_dir=cfg)] == \
        ["model_node", "planner_node", "controller_node"]
    assert [s.name for s in suite_specs(record="r", runs_dir=tmp_path, viz=True, cfg_dir=cfg)] == \
        ["recorder_node", "viz_node", "model_node", "planner_node", "controller_node"]
    assert parse_params(["controller_node:real_time_factor:=0.0"]) == {"controller_node": {"real_time_factor": "0.0"}}
    with pytest.raises(BringupError):
        parse_params(["nobody:x:=1"])
    with pytest.raises(BringupError):
        parse_params(["model_node:x=1"])


PARENT = textwrap.dedent("""
    import sys
    sys.path[:0] = {paths!r}
    from cdpr_bringup.bringup import ProcessSpec, Suite
    specs = [ProcessSpec(n, [sys.executable, {fake!r}, n, 'normal', {log!r}], n + ' ready', 10.0) for n in ('a', 'b')]
    suite = Suite(specs, echo=None, progress=lambda s: None)
    suite.start()
    print(' '.join(str(p.pid) for p in suite.procs.values()), flush=True)
    import time
    time.sleep(600)
""")


def test_children_die_with_a_sigkilled_parent(tmp_path):
    """On main `kill -9` of bringup left every node running (own sessions, nobody watching):
    now the kernel sends each child SIGTERM when its parent dies (PR_SET_PDEATHSIG)."""
    import subprocess
    repo = Path(__file__).resolve().parents[3]
    script = tmp_path / "fake.py"
    script.write_text(FAKE)
    paths = [str(repo / "src" / "cdpr_model"), str(repo / "src" / "cdpr_bringup")]
    parent = subprocess.Popen([sys.executable, "-c", PARENT.format(paths=paths, fake=str(script),
                                                                   log=str(tmp_path / "log.txt"))],
                              stdout=subprocess.PIPE, text=True)
    try:
        pids = [int(p) for p in parent.stdout.readline().split()]
        assert len(pids) == 2 and all(alive(p) for p in pids)
    finally:
        parent.kill()
        parent.wait(timeout=10)
    deadline = time.monotonic() + 5.0
    while any(alive(p) for p in pids) and time.monotonic() < deadline:
        time.sleep(0.05)
    survivors = [p for p in pids if alive(p)]
    for p in survivors:            # never leave them behind, even when the test fails
        os.killpg(p, signal.SIGKILL)
    assert not survivors
    assert sorted(events(tmp_path)) == [("a", "SIGTERM"), ("b", "SIGTERM")]   # a clean stop, not a kill


def test_recorder_is_told_the_topics_of_the_nodes_started(tmp_path):
    """The recorder's expected_topics are exactly the topics of the nodes bringup starts, and
    their union over the whole suite is what cdpr-review expects in a bag."""
    from cdpr_bringup.bringup import NODE_TOPICS
    from cdpr_bringup.review import EXPECTED_TOPICS
    assert {t for ts in NODE_TOPICS.values() for t in ts} == set(EXPECTED_TOPICS)

    def expected(specs):
        rec = next(s for s in specs if s.name == "recorder_node")
        arg = next(a for a in rec.argv if a.startswith("expected_topics:="))
        import yaml
        return set(yaml.safe_load(arg.split(":=", 1)[1]))
    full = suite_specs(record="r", runs_dir=tmp_path, cfg_dir=tmp_path)
    assert expected(full) == set(EXPECTED_TOPICS)
    no_ctrl = suite_specs(record="r", runs_dir=tmp_path, cfg_dir=tmp_path, controller=False)
    assert expected(no_ctrl) == set(EXPECTED_TOPICS) - set(NODE_TOPICS["controller_node"])


def test_wait_for_a_line_after_ready(tmp_path):
    script = tmp_path / "late.py"
    script.write_text("import time\nprint('x ready', flush=True)\ntime.sleep(0.3)\n"
                      "print('all subscribed', flush=True)\ntime.sleep(30)\n")
    suite = Suite([ProcessSpec("x", [sys.executable, str(script)], "x ready", 10.0)], echo=None,
                  progress=lambda s: None)
    suite.start()
    try:
        p = suite.procs["x"]
        assert not p.wait_for_line("never", 0.2)
        t0 = time.monotonic()
        assert p.wait_for_line("all subscribed", 120.0)
        # returned when the line came (~0.3 s), not at its timeout: half of it is a generous margin
        assert time.monotonic() - t0 < 60.0
    finally:
        suite.stop()
