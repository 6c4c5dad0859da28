"""bench/_sweep.py on Ray: a tiny planner sweep on a local 2-CPU Ray instance, and on a cluster
joined by address, gives the same rows as the local backend for the same seeds.

Run by ``make bench`` (scripts/bench.sh: after installing requirements/bench.txt, before the
bench scripts), not by ``make test``: Ray is an optional bench dependency. When ``ray`` is not
importable this test FAILS (it does not skip): the bench extras are supposed to be installed.
Bounded: every sweep has a timeout; the address-mode cluster is owned by a child process that
this test starts and ends by its pid.
"""
from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve().parent
for p in (REPO / "bench", HERE):
    if str(p) not in sys.path:
        sys.path.insert(0, str(p))

import _sweep  # noqa: E402
import sweep_jobs  # noqa: E402

JOBS = [("afg", 1), ("afg", 2), ("uniform", 3), ("afg", 4)]


def _strip(rows):
    return [{k: v for k, v in r.items() if k not in sweep_jobs.TIMING_KEYS + ("inits",)} for r in rows]


def _same_rows(a, b):
    """Rows equal: every int, bool and str field exactly; float fields to 1e-9 relative.

    Ray's workers run with OMP_NUM_THREADS=1 (Ray sets it to the task's CPU count) while the
    forked local workers inherit the parent's BLAS threads; a different BLAS thread count changes
    the summation order of the SLSQP path optimizer's linear algebra, so a path length can differ
    in the 13th digit (measured: 4.651959032763037 vs 4.651959032762724) with the same iterations,
    tree, nodes and checks. Anything beyond rounding (another seed, another tree) still fails.
    """
    a, b = _strip(a), _strip(b)
    assert [sorted(r) for r in a] == [sorted(r) for r in b]
    for ra, rb in zip(a, b):
        for k, va in ra.items():
            vb = rb[k]
            if isinstance(va, float) and not isinstance(va, bool):
                assert va == pytest.approx(vb, rel=1e-9, abs=1e-12), (k, ra, rb)
            else:
                assert va == vb, (k, ra, rb)
    return True


@pytest.fixture(scope="module")
def local_rows():
    with _sweep.Sweep("local", workers=2) as sw:
        return sw.map(sweep_jobs.plan, JOBS, init=sweep_jobs.init, initargs=("icra2021",), timeout=600)


def _ray_env():
    # bench/tests on the workers' path too (the sweep adds src/* and bench/)
    os.environ["PYTHONPATH"] = os.pathsep.join([str(HERE)] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p])


def test_ray_is_installed():
    import ray  # noqa: F401  (a missing bench extra is a failure here, not a skip)


def test_local_ray_rows_equal_local_rows(local_rows):
    _ray_env()
    assert all(r["success"] for r in local_rows)
    with _sweep.Sweep("ray", workers=2) as sw:
        rows = sw.map(sweep_jobs.plan, JOBS, init=sweep_jobs.init, initargs=("icra2021",), timeout=600)
        import ray
        gcs = ray.get_runtime_context().gcs_address
        assert gcs.rsplit(":", 1)[0] == "127.0.0.1", gcs                # the local instance is loopback only
        fresh = sw.map(sweep_jobs.square, [1, 2, 3], fresh_process=True, timeout=300)
    assert _same_rows(rows, local_rows)
    assert os.getpid() not in {r["pid"] for r in rows}          # they really ran in Ray workers
    assert len({r["pid"] for r in fresh}) == 3                   # max_calls=1: one process per job


def test_ray_by_address_rows_equal_local_rows(local_rows, tmp_path):
    """A child process owns a 2-CPU Ray cluster on 127.0.0.1 and prints its address; the sweep
    joins it with --address (as on a real cluster)."""
    _ray_env()
    addr_file = tmp_path / "address"
    env = dict(os.environ, **_sweep._SLOW_START, **_sweep._LOOPBACK)
    owner = subprocess.Popen([sys.executable, "-c", textwrap.dedent(f"""
        import ray, time, pathlib
        for attempt in range(3):          # bounded retries: the raylet has 30 s to register
            try:
                ray.init(num_cpus=2, include_dashboard=False, _node_ip_address="127.0.0.1", log_to_driver=False)
                break
            except Exception:
                ray.shutdown()
                if attempt == 2:
                    raise
        pathlib.Path({str(addr_file)!r}).write_text(ray.get_runtime_context().gcs_address)
        time.sleep(600)
        """)], env=env)
    try:
        deadline = time.monotonic() + 400
        while not addr_file.exists() or not addr_file.read_text():
            assert owner.poll() is None, "the Ray cluster process died"
            assert time.monotonic() < deadline, "the Ray cluster did not start in 400 s"
            time.sleep(0.5)
        address = addr_file.read_text().strip()
        assert address.rsplit(":", 1)[0] in ("127.0.0.1", "localhost"), address     # loopback only
        out = subprocess.run([sys.executable, "-c", textwrap.dedent(f"""
            import json, sys
            sys.path[:0] = [{str(REPO / 'bench')!r}, {str(HERE)!r}]
            import _sweep, sweep_jobs
            with _sweep.Sweep("ray", address={address!r}) as sw:
                rows = sw.map(sweep_jobs.plan, {JOBS!r}, init=sweep_jobs.init, initargs=("icra2021",), timeout=600)
            print("ROWS" + json.dumps(rows))
            """)], capture_output=True, text=True, timeout=900, env=dict(os.environ))
        assert out.returncode == 0, out.stderr[-3000:]
        import json
        line = next(ln for ln in out.stdout.splitlines() if ln.startswith("ROWS"))
        rows = json.loads(line[4:])
        assert _same_rows(rows, [{k: (list(v) if isinstance(v, tuple) else v) for k, v in r.items()}
                                 for r in local_rows])
    finally:
        owner.terminate()
        try:
            owner.wait(60)
        except subprocess.TimeoutExpired:
            owner.kill()
            owner.wait(30)
