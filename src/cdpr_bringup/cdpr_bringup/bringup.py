"""bringup: start the suite as separate node processes, wait until each is ready, stop them cleanly.

Processes (in start order): recorder (so it sees everything from the first message), with
``--viz`` the Foxglove view (viz_node), model, planner, controller. Each is the installed console script (``<prefix>/lib/<pkg>/<exe>`` on
``AMENT_PREFIX_PATH``) or, from a source checkout, ``python -c 'from <module> import main'``;
each gets ``--ros-args --params-file config/<node>.yaml`` and runs in its own process group.

Stopping (Ctrl-C, SIGTERM, a child dying, or :meth:`Suite.stop`): every node at once, the recorder
last so the bag holds everything (each node drains its publishers into it before it exits,
:mod:`cdpr_model.node_main`); each gets SIGINT, then SIGTERM, then SIGKILL after grace periods,
to its whole process group (no orphans). A Ctrl-C while the suite starts stops what was started.
A recorder that had to be killed leaves a bag that is repaired with
:func:`cdpr_bringup.bagdir.reindex`.

Children die with their parent: each node is started with ``PR_SET_PDEATHSIG = SIGTERM``
(Linux ``prctl``, set in the child between fork and exec), so when bringup itself is killed —
even by SIGKILL, which runs none of the clean-up above — the kernel sends every node SIGTERM,
which the nodes treat like Ctrl-C (the recorder closes its bag). The signal is tied to the
thread that started the child: start the suite from a thread that outlives it (bringup and demo
use the main thread).

This module does not import ROS.

``bringup [--record NAME | --no-record] [--no-controller] [--viz] [--runs-dir DIR] [-p node:param:=value ...]``
"""
from __future__ import annotations

import argparse
import collections
import ctypes
import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import IO, Any, Callable, Sequence

from cdpr_model.errors import CdprError
from cdpr_model.node_main import exit_now, install_stop_handlers

# node name -> (package, executable, python module with main(), ready line)
NODES: dict[str, tuple[str, str, str, str]] = {
    "recorder_node": ("cdpr_bringup", "recorder_node", "cdpr_bringup.recorder_node", "recorder_node ready"),
    "model_node": ("cdpr_model", "model_node", "cdpr_model.model_node", "model_node ready"),
    "planner_node": ("cdpr_planner", "planner_node", "cdpr_planner.planner_node", "planner_node ready"),
    "controller_node": ("cdpr_controller_sim", "controller_node", "cdpr_controller_sim.controller_node",
                        "controller_node ready"),
    "viz_node": ("cdpr_bringup", "viz_node", "cdpr_bringup.viz_node", "viz_node ready"),
}
START_ORDER = ["recorder_node", "viz_node", "model_node", "planner_node", "controller_node"]
#: Topics each node publishes (what a recording of the suite must hold; cdpr_bringup.review's
#: EXPECTED_TOPICS is their union). The recorder is told those of the nodes started.
NODE_TOPICS: dict[str, tuple[str, ...]] = {
    "model_node": ("/cdpr/cable_lengths", "/cdpr/margins", "/cdpr/scene"),
    "planner_node": ("/cdpr/planned_path", "/cdpr/cable_trajectory", "/cdpr/plan_events"),
    "controller_node": ("/cdpr/joint_states", "/cdpr/platform_pose", "/cdpr/controller_status", "/diagnostics",
                        "/clock"),
}
#: Printed once by recorder_node when every expected topic has a matched publisher.
ALL_SUBSCRIBED = "recorder_node subscribed to every expected topic"
PARAM_FILES = {"recorder_node": "recorder.yaml", "model_node": "model.yaml", "planner_node": "planner.yaml",
               "controller_node": "controller.yaml", "viz_node": "viz.yaml"}


_PR_SET_PDEATHSIG = 1
_PRCTL: Any
try:
    # PyDLL: the call keeps the GIL, so nothing else runs in the child between fork and exec
    _PRCTL = ctypes.PyDLL(None).prctl
    _PRCTL.argtypes = [ctypes.c_int, ctypes.c_ulong, ctypes.c_ulong, ctypes.c_ulong, ctypes.c_ulong]
    _PRCTL.restype = ctypes.c_int
except (OSError, AttributeError):  # pragma: no cover - not Linux/glibc: no parent-death signal
    _PRCTL = None


def _die_with_parent(parent_pid: int, sig: int = signal.SIGTERM) -> Callable[[], None]:
    """A ``preexec_fn``: ask the kernel to send ``sig`` to the child when its parent dies; if the
    parent already died between fork and here (the child was re-parented), exit at once. The
    child starts with the default SIGINT/SIGTERM actions (an ignored signal is inherited across
    exec, e.g. SIGINT from a shell that started bringup in the background)."""
    def preexec() -> None:
        for s in (signal.SIGINT, signal.SIGTERM):
            signal.signal(s, signal.SIG_DFL)
        if _PRCTL is not None:
            _PRCTL(_PR_SET_PDEATHSIG, int(sig), 0, 0, 0)
        if os.getppid() != parent_pid:
            os._exit(1)
    return preexec


class BringupError(CdprError):
    """A node could not be started or did not become ready."""

    code = "BRINGUP_FAILED"


def find_executable(package: str, executable: str) -> Path | None:
    """``<prefix>/lib/<package>/<executable>`` on ``AMENT_PREFIX_PATH`` (what ``ros2 run`` runs)."""
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if prefix:
            cand = Path(prefix) / "lib" / package / executable
            if cand.is_file() and os.access(cand, os.X_OK):
                return cand
    return None


def node_command(node: str, python: str | None = None) -> list[str]:
    """argv that runs ``node`` (installed console script, else its module's ``main``)."""
    package, exe, module, _ = NODES[node]
    path = find_executable(package, exe)
    if path is not None:
        return [str(path)]
    return [python or sys.executable, "-c", f"import sys; from {module} import main; sys.exit(main())"]


def config_dir() -> Path:
    try:
        from cdpr_model.paths import config_dir as model_config_dir
        return model_config_dir()
    except CdprError:
        return Path.cwd() / "config"


@dataclass
class ProcessSpec:
    """One process of the suite."""

    name: str
    argv: list[str]
    ready_line: str | None = None
    ready_timeout: float = 60.0   # [s]
    env: dict[str, str] = field(default_factory=dict)


class ManagedProcess:
    """A child in its own process group whose merged output is watched for its ready line."""

    def __init__(self, spec: ProcessSpec, echo: Callable[[str], None] | None, log_dir: Path | None) -> None:
        self.spec = spec
        self.ready = threading.Event()
        self.tail: collections.deque[str] = collections.deque(maxlen=60)
        self.lines: list[str] = []
        self._echo = echo
        self._log: IO[str] | None = None
        if log_dir is not None:
            log_dir.mkdir(parents=True, exist_ok=True)
            self._log = open(log_dir / f"{spec.name}.log", "w", encoding="utf-8")
        env = dict(os.environ)
        env.update(spec.env)
        env.setdefault("PYTHONUNBUFFERED", "1")
        self.started_at = time.monotonic()
        self.proc = subprocess.Popen(spec.argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                     env=env, start_new_session=True, text=True, bufsize=1,
                                     preexec_fn=_die_with_parent(os.getpid()))
        self._reader = threading.Thread(target=self._read, name=f"out-{spec.name}", daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            line = line.rstrip("\n")
            self.tail.append(line)
            self.lines.append(line)
            if self._log is not None:
                self._log.write(line + "\n")
                self._log.flush()
            if self._echo is not None:
                self._echo(f"[{self.spec.name}] {line}")
            if self.spec.ready_line and self.spec.ready_line in line:
                self.ready.set()
        if self._log is not None:
            self._log.close()

    @property
    def pid(self) -> int:
        return self.proc.pid

    def alive(self) -> bool:
        return self.proc.poll() is None

    def signal_group(self, sig: int) -> None:
        try:
            os.killpg(self.proc.pid, sig)
        except ProcessLookupError:
            pass

    def wait_for_line(self, text: str, timeout: float) -> bool:
        """True once a line containing ``text`` was printed, False after ``timeout`` [s] or if
        the process exited without printing it."""
        deadline = time.monotonic() + timeout
        seen = 0
        while True:
            n = len(self.lines)
            if any(text in line for line in self.lines[seen:n]):
                return True
            seen = n
            if not self.alive():
                self._reader.join(timeout=0.5)      # the last lines of a process that exited
                return any(text in line for line in self.lines)
            if time.monotonic() >= deadline:
                return False
            time.sleep(0.05)

    def stop(self, grace_int: float = 8.0, grace_term: float = 3.0) -> tuple[int | None, str]:
        """SIGINT → SIGTERM → SIGKILL to the process group; returns (exit code, last signal used)."""
        how = "exited"
        for sig, grace in ((signal.SIGINT, grace_int), (signal.SIGTERM, grace_term), (signal.SIGKILL, 5.0)):
            if self.proc.poll() is not None:
                break
            how = signal.Signals(sig).name
            self.signal_group(sig)
            try:
                self.proc.wait(timeout=grace)
            except subprocess.TimeoutExpired:
                continue
        # Children of the node (if any) die with the group.
        self.signal_group(signal.SIGKILL)
        self._reader.join(timeout=2.0)
        return self.proc.poll(), how


class Suite:
    """Starts specs in order (each waits for its ready line) and stops them in a safe order.

    Args:
        specs: processes in start order.
        stop_last: names stopped after all others (the recorder).
        echo: called with each output line prefixed ``[name]``; None = silent.
        log_dir: write ``<name>.log`` per process there.
        progress: called with short progress messages.
        cancelled: polled while starting; once it returns True, :meth:`start` stops what it
            started and raises :class:`BringupError` (code ``CANCELLED``).
    """

    def __init__(self, specs: Sequence[ProcessSpec], stop_last: Sequence[str] = ("recorder_node",),
                 echo: Callable[[str], None] | None = print, log_dir: Path | None = None,
                 progress: Callable[[str], None] = print, cancelled: Callable[[], bool] | None = None) -> None:
        self.specs = list(specs)
        self.cancelled = cancelled
        self.stop_last = list(stop_last)
        self.echo = echo
        self.log_dir = log_dir
        self.progress = progress
        self.procs: dict[str, ManagedProcess] = {}
        self.stop_results: dict[str, tuple[int | None, str]] = {}

    def start(self) -> None:
        """Start every process in order; raises :class:`BringupError` (after stopping what was
        started) if one exits or misses its ready timeout."""
        try:
            for spec in self.specs:
                self._check_cancelled()
                self.progress(f"bringup: starting {spec.name}")
                p = ManagedProcess(spec, self.echo, self.log_dir)
                self.procs[spec.name] = p
                if spec.ready_line is None:
                    continue
                deadline = time.monotonic() + spec.ready_timeout
                while not p.ready.wait(0.05):
                    self._check_cancelled()
                    if not p.alive():
                        p._reader.join(timeout=1.0)
                        raise BringupError(f"{spec.name} exited with code {p.proc.returncode} before it was ready; "
                                           f"last output:\n" + "\n".join(p.tail))
                    if time.monotonic() > deadline:
                        raise BringupError(f"{spec.name} not ready after {spec.ready_timeout:.0f} s "
                                           f"(waiting for {spec.ready_line!r}); last output:\n" + "\n".join(p.tail))
                self.progress(f"bringup: {spec.name} ready ({time.monotonic() - p.started_at:.1f} s)")
        except BaseException:
            self.stop()
            raise

    def _check_cancelled(self) -> None:
        if self.cancelled is not None and self.cancelled():
            raise BringupError("stopped while starting", code="CANCELLED")

    def dead(self) -> list[str]:
        """Names of processes that exited on their own."""
        return [n for n, p in self.procs.items() if not p.alive() and n not in self.stop_results]

    def stop(self) -> dict[str, tuple[int | None, str]]:
        """Stop all: every node at once, then the ``stop_last`` ones (in their order). Idempotent."""
        first = [n for n in reversed(list(self.procs)) if n not in self.stop_last]
        self._stop_together(first)
        for name in self.stop_last:
            if name in self.procs:
                self._stop_together([name])
        return self.stop_results

    def _stop_together(self, names: Sequence[str]) -> None:
        """Signal every process of ``names`` at once (each escalates on its own) and wait for all."""
        todo = [n for n in names if n not in self.stop_results]
        alive = {n: self.procs[n].alive() for n in todo}
        lock = threading.Lock()

        def one(name: str) -> None:
            code, how = self.procs[name].stop()
            with lock:
                self.stop_results[name] = (code, how)
                if alive[name]:
                    self.progress(f"bringup: {name} stopped ({how}, exit code {code})")
                else:
                    self.progress(f"bringup: {name} had exited (exit code {code})")
        threads = [threading.Thread(target=one, args=(n,), name=f"stop-{n}") for n in todo]
        for t in threads:
            t.start()
        for t in threads:
            t.join()

    def wait_recorder_subscribed(self, timeout: float = 30.0) -> None:
        """Wait until the recorder (if started) reports every expected topic subscribed with a
        matched publisher; raises :class:`BringupError` with its last output otherwise."""
        rec = self.procs.get("recorder_node")
        if rec is None:
            return
        if not rec.wait_for_line(ALL_SUBSCRIBED, timeout):
            raise BringupError(f"recorder_node did not subscribe to every expected topic within {timeout:.0f} s; "
                               "last output:\n" + "\n".join(rec.tail))
        self.progress("bringup: recorder subscribed to every expected topic")

    def output(self, name: str) -> list[str]:
        return list(self.procs[name].lines) if name in self.procs else []

    def __enter__(self) -> "Suite":
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


def ros_args(node: str, cfg_dir: Path, params: dict[str, str]) -> list[str]:
    """``--ros-args --params-file <cfg>/<node>.yaml -p k:=v ...`` for one node."""
    out = ["--ros-args"]
    pf = cfg_dir / PARAM_FILES[node]
    if pf.is_file():
        out += ["--params-file", str(pf)]
    for k, v in params.items():
        out += ["-p", f"{k}:={v}"]
    return out


def suite_specs(*, record: str | None, runs_dir: Path, controller: bool = True, viz: bool = False,
                params: dict[str, dict[str, str]] | None = None, ready_timeout: float = 60.0,
                python: str | None = None, cfg_dir: Path | None = None) -> list[ProcessSpec]:
    """The process list of the suite (see module doc)."""
    cfg = cfg_dir or config_dir()
    params = {k: dict(v) for k, v in (params or {}).items()}
    names = [n for n in START_ORDER if (n != "recorder_node" or record) and (n != "controller_node" or controller)
             and (n != "viz_node" or viz)]
    specs = []
    for n in names:
        p = params.get(n, {})
        if n == "recorder_node":
            expected = [t for m in names for t in NODE_TOPICS.get(m, ())]
            p = {"bag_name": str(record), "output_dir": str(runs_dir),
                 "expected_topics": "[" + ", ".join(f"'{t}'" for t in expected) + "]", **p}
        specs.append(ProcessSpec(n, node_command(n, python) + ros_args(n, cfg, p), NODES[n][3], ready_timeout))
    return specs


def repair_if_killed(suite: Suite, bag: Path | None, progress: Callable[[str], None] = print) -> None:
    """Reindex the bag if the recorder did not finish its file (it had to be SIGKILLed)."""
    if bag is None or not bag.is_dir():
        return
    from .bagdir import is_finalized, mcap_files, reindex
    try:
        files = mcap_files(bag)
    except CdprError:
        return
    if files and not all(is_finalized(f) for f in files):
        progress(f"bringup: recorder did not finalize {bag}; reindexing")
        reindex(bag)


def parse_params(items: Sequence[str]) -> dict[str, dict[str, str]]:
    """``node:param:=value`` items → {node: {param: value}}."""
    out: dict[str, dict[str, str]] = {}
    for item in items:
        head, sep, value = item.partition(":=")
        node, sep2, param = head.partition(":")
        if not sep or not sep2 or node not in NODES or not param:
            raise BringupError(f"parameter override {item!r} is not node:param:=value with node in {sorted(NODES)}",
                               code="BAD_ARGUMENT")
        out.setdefault(node, {})[param] = value
    return out


def default_runs_dir() -> Path:
    return Path(os.environ.get("CDPR_RUNS_DIR") or (Path.cwd() / "runs"))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="bringup", description="Start the cdpr suite; Ctrl-C stops it cleanly.")
    ap.add_argument("--record", metavar="NAME", default=None, help="bag name (default run_<timestamp>)")
    ap.add_argument("--no-record", action="store_true", help="do not start the recorder")
    ap.add_argument("--no-controller", action="store_true", help="do not start the controller")
    ap.add_argument("--viz", action="store_true",
                    help="also start viz_node: live 3-D view for Foxglove on ws://localhost:8765 (docs/visualization.md)")
    ap.add_argument("--runs-dir", type=Path, default=None, help="parent of the bag directory (default ./runs)")
    ap.add_argument("-p", "--param", action="append", default=[], metavar="NODE:PARAM:=VALUE",
                    help="parameter override, e.g. controller_node:real_time_factor:=0.0")
    ap.add_argument("--ready-timeout", type=float, default=60.0, help="per node [s]")
    ap.add_argument("--quiet", action="store_true", help="do not echo node output")
    args = ap.parse_args(argv)
    try:
        params = parse_params(args.param)
    except BringupError as exc:
        print(f"bringup: {exc}", file=sys.stderr)
        return 2
    record = None if args.no_record else (args.record or datetime.now().strftime("run_%Y%m%d_%H%M%S"))
    runs_dir = (args.runs_dir or default_runs_dir()).resolve()
    specs = suite_specs(record=record, runs_dir=runs_dir, controller=not args.no_controller, viz=args.viz,
                        params=params, ready_timeout=args.ready_timeout)
    stop = install_stop_handlers()      # the first SIGINT/SIGTERM sets it, repeats do nothing
    suite = Suite(specs, echo=None if args.quiet else print, cancelled=stop.is_set)
    rc = 0
    try:
        suite.start()
        if record:
            suite.wait_recorder_subscribed()
        print("bringup ready" + (f"; recording to {runs_dir / record}" if record else ""), flush=True)
        while not stop.wait(0.2):
            dead = suite.dead()
            if dead:
                print(f"bringup: {', '.join(dead)} exited; shutting down", flush=True)
                rc = 1
                break
    except BringupError as exc:
        if exc.code != "CANCELLED":
            print(f"bringup: {exc}", file=sys.stderr)
            rc = 1
    finally:
        suite.stop()
        repair_if_killed(suite, runs_dir / record if record else None)
    if record:
        print(f"bringup: bag {runs_dir / record}", flush=True)
    if argv is None:        # the process's entry point: end before Python restores the default
        exit_now(rc)        # signal actions (a late Ctrl-C would kill bringup with -2)
    return rc


if __name__ == "__main__":
    sys.exit(main())
