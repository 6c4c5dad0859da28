"""The benches' sweep runner: a list of jobs (seeds × planners × scenes × parameters) mapped
over local processes (default) or a Ray cluster, rows back in job order.

    from _sweep import add_backend_args, Sweep
    ap = argparse.ArgumentParser(); add_backend_args(ap); args = ap.parse_args()
    with Sweep.from_args(args) as sw:
        rows = sw.map(run_one, jobs, init=setup, initargs=("icra2021",))
        rows += sw.map(run_ompl_trial, ompl_jobs, fresh_process=True)

* ``--backend local`` (default): ``concurrent.futures.ProcessPoolExecutor`` (forkserver with the
  libraries preloaded; ``BENCH_MP=fork|spawn`` to change it), ``--workers``
  processes, ``init(*initargs)`` once per process; ``fresh_process=True``: one job per fresh
  process (``multiprocessing.Pool(maxtasksperchild=1)``; OMPL's RNG seed works only there).
* ``--backend ray``: ``ray.init(num_cpus=--workers)`` starts a local Ray instance bound to
  127.0.0.1 (no dashboard); ``--address auto`` or ``--address HOST:PORT`` / ``ray://HOST:PORT``
  joins a running cluster instead. A job is a Ray task running ``fn(job)`` in a worker process;
  ``init(*initargs)`` runs once per worker process and argument tuple; ``fresh_process=True``
  uses ``max_calls=1`` (the worker exits after one task). Functions are shipped by *name*
  (module + qualified name; a bench script run as ``__main__`` is imported by its file name),
  so module-level state set by ``init`` lives in the worker. Workers find the code through
  ``PYTHONPATH`` (this repo's ``src/*`` and ``bench/``), set in the job's runtime environment:
  every node of a cluster needs this repository at the same path with ``make setup`` (and the
  bench extras) done — see docs/bench.md.
* Bounded: ``timeout`` [s] for the whole map (``SweepTimeout`` after it; Ray tasks are
  cancelled); without one, :data:`JOB_TIMEOUT_S` per job and worker. Ray is optional (``requirements/bench.txt``) and imported only by this backend.

A job function must be deterministic in its inputs for the backends to agree; rows are plain
dicts (JSON-able values, numpy arrays allowed).
"""
from __future__ import annotations

import argparse
import importlib
import math
import multiprocessing as mp
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any, Callable, Sequence

REPO = Path(__file__).resolve().parents[1]
BACKENDS = ("local", "ray")
#: a sweep without a ``timeout`` gets this many seconds per job (per worker) plus a minute
JOB_TIMEOUT_S = 600.0
#: modules the forkserver imports once for all local workers
_PRELOAD = ["numpy", "scipy.optimize", "cdpr_model", "cdpr_planner"]
_PATHS = [str(REPO / "src" / p) for p in ("cdpr_model", "cdpr_planner", "cdpr_controller_sim", "cdpr_bringup")] \
    + [str(REPO / "bench")]


#: Ray start-up waits (a raylet gives up on its agents after ~15 s by default; on a loaded
#: 2-core machine they can take longer)
_SLOW_START = {"RAY_agent_register_timeout_ms": "180000", "RAY_raylet_start_wait_time_s": "180"}
#: a local instance binds to loopback only: Ray turns 127.0.0.1 into the host's reachable address
#: unless its "cluster" mode is off (the switch Ray uses on macOS/Windows)
_LOOPBACK = {"RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0"}


class SweepTimeout(RuntimeError):
    """The sweep did not finish within its time bound."""


def add_backend_args(ap: argparse.ArgumentParser, workers: int = 2) -> None:
    """``--backend``, ``--address``, ``--workers`` (shared by every sweep bench)."""
    g = ap.add_argument_group("sweep backend (bench/_sweep.py)")
    g.add_argument("--backend", choices=BACKENDS, default="local",
                   help="local: processes on this machine (default); ray: Ray tasks")
    g.add_argument("--address", default=None,
                   help="ray only: 'auto' or HOST:PORT or ray://HOST:PORT of a running cluster "
                        "(default: start a local Ray instance with --workers CPUs)")
    g.add_argument("--workers", type=int, default=workers,
                   help="local processes, or CPUs of the local Ray instance")


def _fn_ref(fn: Callable) -> tuple[str, str]:
    """(module, qualname) by which a worker can import ``fn``."""
    mod = fn.__module__
    if mod == "__main__":
        main = sys.modules["__main__"]
        path = getattr(main, "__file__", None)
        if not path:
            raise ValueError("a sweep function defined in an interactive __main__ cannot be shipped")
        mod = Path(path).stem
    return mod, fn.__qualname__


def _resolve(ref: tuple[str, str] | None) -> Callable | None:
    if ref is None:
        return None
    for p in _PATHS:
        if p not in sys.path:
            sys.path.insert(0, p)
    mod, name = ref
    if mod == Path(getattr(sys.modules.get("__main__"), "__file__", "") or "").stem:
        obj: Any = sys.modules["__main__"]        # the driver itself (local fresh processes)
    else:
        obj = importlib.import_module(mod)
    for part in name.split("."):
        obj = getattr(obj, part)
    return obj


_INITIALIZED: set = set()


def _call(fn_ref: tuple[str, str], init_ref: tuple[str, str] | None, initargs: tuple, job: Any) -> Any:
    """Run one job in a worker: ``init(*initargs)`` once per process and key, then ``fn(job)``."""
    if init_ref is not None:
        key = (init_ref, repr(initargs))
        if key not in _INITIALIZED:
            _resolve(init_ref)(*initargs)
            _INITIALIZED.add(key)
    return _resolve(fn_ref)(job)


def _call_packed(args: tuple) -> Any:
    return _call(*args)


class Sweep:
    """A sweep backend; use as a context manager (shuts Ray down if it started it)."""

    def __init__(self, backend: str = "local", *, address: str | None = None, workers: int = 2):
        if backend not in BACKENDS:
            raise ValueError(f"unknown sweep backend {backend!r}; expected one of {BACKENDS}")
        if workers < 1:
            raise ValueError(f"workers must be >= 1, got {workers}")
        if address is not None and backend != "ray":
            raise ValueError("--address is only meaningful with --backend ray")
        self.backend = backend
        self.address = address
        self.workers = int(workers)
        self._ray = None
        self._started_ray = False

    @classmethod
    def from_args(cls, args: argparse.Namespace) -> "Sweep":
        return cls(args.backend, address=args.address, workers=args.workers)

    def describe(self) -> str:
        if self.backend == "local":
            return f"local processes ×{self.workers}"
        if self.address:
            return f"ray cluster at {self.address}"
        return f"local ray instance, {self.workers} CPUs"

    # ------------------------------------------------------------------ ray
    def _ray_init(self):
        if self._ray is not None:
            return self._ray
        if not self.address:
            # before Ray is imported: it reads its cluster switch (loopback or not) at import time
            for k, v in {**_SLOW_START, **_LOOPBACK}.items():
                os.environ.setdefault(k, v)
        try:
            import ray
        except ImportError as exc:
            raise RuntimeError("--backend ray needs the `ray` package (pip install -r requirements/bench.txt)") from exc
        env = {"env_vars": {"PYTHONPATH": os.pathsep.join(_PATHS + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p])}}
        if not ray.is_initialized():
            if self.address:
                ray.init(address=self.address, runtime_env=env, log_to_driver=False)
            else:
                # Ray was imported earlier in this process (its switch already read): set it here
                from ray._private import ray_constants
                ray_constants.ENABLE_RAY_CLUSTER = False
                # Ray gives its raylet a fixed 30 s to register; on an overloaded machine that can
                # fail: try a bounded number of times
                for attempt in range(3):
                    try:
                        ray.init(num_cpus=self.workers, include_dashboard=False, _node_ip_address="127.0.0.1",
                                 runtime_env=env, log_to_driver=False)
                        break
                    except Exception:
                        ray.shutdown()
                        if attempt == 2:
                            raise
                self._started_ray = True
        self._ray = ray
        return ray

    def _map_ray(self, fn_ref, init_ref, initargs, jobs, fresh_process: bool, timeout: float | None):
        ray = self._ray_init()
        opts: dict = {"num_cpus": 1, "max_retries": 0}
        if fresh_process:
            opts["max_calls"] = 1
        task = ray.remote(**opts)(_call)
        refs = [task.remote(fn_ref, init_ref, initargs, j) for j in jobs]
        try:
            return ray.get(refs, timeout=timeout)
        except ray.exceptions.GetTimeoutError:
            for r in refs:
                ray.cancel(r, force=True)
            raise SweepTimeout(f"ray sweep of {len(jobs)} jobs did not finish in {timeout:g} s") from None

    # ------------------------------------------------------------------ local
    def _map_local(self, fn_ref, init_ref, initargs, jobs, fresh_process: bool, timeout: float | None):
        method = os.environ.get("BENCH_MP", "forkserver")
        ctx = mp.get_context(method)
        if method == "forkserver":
            # workers fork from a clean server process that imported the libraries once (as fast
            # as fork, without inheriting the parent's threads: a forked numba/BLAS parent left a
            # worker blocked on a futex for good)
            ctx.set_forkserver_preload(_PRELOAD)
        packed = [(fn_ref, init_ref, initargs, j) for j in jobs]
        if fresh_process:
            with ctx.Pool(self.workers, maxtasksperchild=1) as pool:
                res = pool.map_async(_call_packed, packed, chunksize=1)
                try:
                    return res.get(timeout)
                except mp.TimeoutError:
                    pool.terminate()
                    raise SweepTimeout(f"local sweep of {len(jobs)} jobs did not finish in {timeout:g} s") from None
        with ProcessPoolExecutor(max_workers=self.workers, mp_context=ctx) as ex:
            futs = [ex.submit(_call_packed, p) for p in packed]
            deadline = None if timeout is None else time.monotonic() + timeout
            out = []
            try:
                for f in futs:
                    out.append(f.result(None if deadline is None else max(0.0, deadline - time.monotonic())))
            except TimeoutError:
                for f in futs:
                    f.cancel()
                for p in list(getattr(ex, "_processes", {}).values()):
                    p.terminate()
                raise SweepTimeout(f"local sweep of {len(jobs)} jobs did not finish in {timeout:g} s") from None
            return out

    # ------------------------------------------------------------------ API
    def map(self, fn: Callable[[Any], Any], jobs: Sequence[Any], *, init: Callable[..., None] | None = None,
            initargs: tuple = (), fresh_process: bool = False, timeout: float | None = None) -> list:
        """``[fn(job) for job in jobs]`` on the backend, in job order."""
        jobs = list(jobs)
        if not jobs:
            return []
        if timeout is None:              # never unbounded: a stuck worker ends the sweep
            timeout = JOB_TIMEOUT_S * math.ceil(len(jobs) / max(1, self.workers)) + 60.0
        fn_ref = _fn_ref(fn)
        init_ref = _fn_ref(init) if init is not None else None
        if self.backend == "ray":
            return self._map_ray(fn_ref, init_ref, tuple(initargs), jobs, fresh_process, timeout)
        return self._map_local(fn_ref, init_ref, tuple(initargs), jobs, fresh_process, timeout)

    def close(self) -> None:
        if self._ray is not None and self._started_ray:
            self._ray.shutdown()
        self._ray = None
        self._started_ray = False

    def __enter__(self) -> "Sweep":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
