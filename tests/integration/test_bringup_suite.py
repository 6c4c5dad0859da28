"""The real suite under `bringup` (issue 10, item 5): `kill -9` of bringup leaves no node process
behind — every node gets SIGTERM from the kernel (PR_SET_PDEATHSIG) and stops as on Ctrl-C, the
recorder closing its bag (finalized, readable by indexed readers)."""
import os
import signal
import time
from pathlib import Path

from cdpr_bringup.bagdir import is_finalized, mcap_files


def _children(pid: int) -> list[int]:
    out = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                out.append(int(entry.name))
    return out


def _alive(pid: int) -> bool:
    try:
        return (Path("/proc") / str(pid) / "stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def test_sigkill_of_bringup_leaves_no_node_behind(launch, node_cmd, tmp_path):
    proc = launch(node_cmd("cdpr_bringup", "bringup") + ["--record", "killed", "--runs-dir", str(tmp_path),
                                                          "--quiet"],
                  "bringup", ready_line="bringup ready", timeout=180)
    nodes = _children(proc.pid)
    assert len(nodes) == 4, nodes            # recorder, model, planner, controller
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=10)
    deadline = time.monotonic() + 20.0
    while any(_alive(p) for p in nodes) and time.monotonic() < deadline:
        time.sleep(0.1)
    left = [p for p in nodes if _alive(p)]
    for p in left:
        os.killpg(p, signal.SIGKILL)
    assert not left, f"still running after bringup was SIGKILLed: {left}"
    bag = tmp_path / "killed"
    assert all(is_finalized(f) for f in mcap_files(bag))   # the recorder closed its bag on SIGTERM


def test_sigint_of_bringup_stops_every_node_with_exit_code_0(launch, node_cmd, tmp_path):
    """Ctrl-C of bringup: every node gets SIGINT (reverse start order, recorder last) and exits 0."""
    proc = launch(node_cmd("cdpr_bringup", "bringup") + ["--record", "clean", "--runs-dir", str(tmp_path)],
                  "bringup", ready_line="bringup ready", timeout=180)
    nodes = _children(proc.pid)
    os.killpg(proc.pid, signal.SIGINT)        # what Ctrl-C in the terminal delivers
    assert proc.wait(timeout=60) == 0, proc.log_text()
    log = proc.log_text()
    for name in ("controller_node", "planner_node", "model_node", "recorder_node"):
        assert f"bringup: {name} stopped (SIGINT, exit code 0)" in log, log
    assert "Traceback" not in log, log
    assert not [p for p in nodes if _alive(p)]
    assert all(is_finalized(f) for f in mcap_files(tmp_path / "clean"))
