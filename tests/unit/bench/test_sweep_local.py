"""bench/_sweep.py, local backend: job order, once-per-process init, fresh processes, bounds."""
from __future__ import annotations

import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[3]
for p in (REPO / "bench", REPO / "bench" / "tests"):
    if str(p) not in sys.path:
        sys.path.insert(0, str(p))

import _sweep  # noqa: E402
import sweep_jobs  # noqa: E402


def test_rows_in_job_order_and_equal_to_a_plain_loop():
    jobs = list(range(7, -1, -1))
    with _sweep.Sweep("local", workers=2) as sw:
        rows = sw.map(sweep_jobs.square, jobs)
    assert [r["x"] for r in rows] == jobs
    assert [r["y"] for r in rows] == [j * j for j in jobs]


def test_init_once_per_process_and_fresh_processes():
    with _sweep.Sweep("local", workers=1) as sw:
        rows = sw.map(sweep_jobs.plan, [("afg", 1), ("afg", 2)], init=sweep_jobs.init, initargs=("icra2021",))
        assert all(r["success"] for r in rows)
        assert len({r["pid"] for r in rows}) == 1 and [r["inits"] for r in rows] == [1, 1]
        fresh = sw.map(sweep_jobs.square, [1, 2, 3], fresh_process=True)
    assert len({r["pid"] for r in fresh}) == 3
    # the same seed gives the same plan in another process (what the Ray equality test relies on)
    again = sweep_jobs
    again.init("icra2021")
    row = again.plan(("afg", 2))
    for k in ("iterations", "tree_size", "best_cost", "path_length", "raw_path_nodes"):
        assert row[k] == rows[1][k]


def test_bounded_and_bad_arguments():
    with _sweep.Sweep("local", workers=2) as sw:
        with pytest.raises(_sweep.SweepTimeout):
            sw.map(sweep_jobs.slow, [5.0, 5.0], timeout=1.0)
    with pytest.raises(ValueError, match="backend"):
        _sweep.Sweep("dask")
    with pytest.raises(ValueError, match="address"):
        _sweep.Sweep("local", address="auto")
    with pytest.raises(ValueError, match="workers"):
        _sweep.Sweep("local", workers=0)
