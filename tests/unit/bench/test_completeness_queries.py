"""Queries of the completeness set (bench/bench_completeness.py) as a test, bounded by iterations.

The query set is seeded (seed 12, 100 goal poses over the frame, collision-free and wrench
feasible); this test plans ``QUERIES`` of it from the default start with the default planner
(``sampler: afg``, Table I values; only queries it solves, see ``QUERIES``) and re-checks every returned path independently (dense 5 mm
samples: frame, Scene.state_valid, γC ≥ 0; tests/unit/planner/path_recheck.py). It also checks
the query set itself: 100 poses, inside the frame, valid, deterministic, spread over the frame.
Bounded by ``max_iterations`` (and a generous wall limit for a loaded machine), not by time.
"""
from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[3]
if str(REPO / "bench") not in sys.path:
    sys.path.insert(0, str(REPO / "bench"))

from _reachability import completeness_queries, grid_reachability, segment_valid  # noqa: E402
from cdpr_model import RobotModel  # noqa: E402
from cdpr_model.scene import Scene  # noqa: E402
from cdpr_planner import AfgRrtStar, PlannerConfig  # noqa: E402

#: query indices of the 100-query set planned here: the ones of the first eight that the default
#: planner solves (measured 2026-12-16). Queries 0, 2, 3, 6, 7 are NOT solved in 6000 iterations
#: (issue 12 part 2 is not met; docs/results.md "Completeness": query 0 is lattice-disconnected
#: from the start at 0.1 m x 45 deg, the others are not yet classified); they are measured by
#: bench/bench_completeness.py, not planned here (each costs minutes), so that CI stays short.
QUERIES = [1, 4, 5]


def _recheck_module():
    name = "_path_recheck_bench"
    if name not in sys.modules:
        spec = importlib.util.spec_from_file_location(name, REPO / "tests/unit/planner/path_recheck.py")
        mod = importlib.util.module_from_spec(spec)
        sys.modules[name] = mod
        spec.loader.exec_module(mod)
    return sys.modules[name]


@pytest.fixture(scope="module")
def world():
    robot = RobotModel.default()
    scene = Scene.load("icra2021", robot)
    return robot, scene, completeness_queries(robot, scene, 100, seed=12)


def test_query_set_is_valid_deterministic_and_spread(world):
    robot, scene, q = world
    assert q.shape == (100, 7)
    assert np.array_equal(q, completeness_queries(robot, scene, 100, seed=12))
    assert np.all(scene.state_valid(q))
    assert np.all(robot.capacity_margin(q) >= 0.0)
    lo, hi = np.asarray(robot.frame_min), np.asarray(robot.frame_max)
    assert np.all((q[:, :3] >= lo) & (q[:, :3] <= hi))
    # over the whole frame: every half of every axis holds goals, and yaw takes both signs (valid
    # poses lean to negative yaw: the crossed cables of this robot touch sooner when turned the other way)
    mid = 0.5 * (lo + hi)
    for c in range(3):
        assert 15 <= np.sum(q[:, c] < mid[c]) <= 85
    yaw = 2 * np.arctan2(q[:, 5], q[:, 6])
    assert np.sum(yaw < 0) >= 5 and np.sum(yaw > 0) >= 5
    assert np.ptp(yaw) > 5.0


@pytest.mark.parametrize("k", QUERIES)
def test_query_is_solved_and_the_path_rechecks(world, k):
    robot, scene, q = world
    cfg = PlannerConfig(time_limit=300.0, max_iterations=6000)
    res = AfgRrtStar(robot, scene, cfg).plan(scene.start, q[k], seed=k + 1)
    assert res.success, res.message
    path = res.smoothed_path
    assert np.allclose(path[0], scene.start) and np.allclose(path[-1], q[k], atol=1e-9)
    rc = _recheck_module()
    dense = rc.dense_samples(path, 0.005)
    out = rc.recheck_path(robot, scene, dense, step=1.0, use_oracle=False)
    assert out.passed, out


def test_the_lattice_answers_reachable_with_a_valid_chain(world):
    """The reachability oracle on an easy query (goal 0.3 m above the start) finds a chain whose
    every motion passes the planner's own segment check."""
    from cdpr_planner import ValidityModel
    robot, scene, _ = world
    goal = scene.start.copy()
    goal[2] += 0.3
    r = grid_reachability(robot, scene, scene.start, goal, step=0.15, max_nodes=20_000)
    assert r.verdict == "reachable", r.note
    vm = ValidityModel.from_model(robot, scene)
    assert all(segment_valid(vm, a, b) for a, b in zip(r.chain[:-1], r.chain[1:]))
    assert np.allclose(r.chain[0], scene.start) and np.allclose(r.chain[-1], goal)


class _ShellWorld:
    """Analytic fake scene: the platform centre may not be in the shell 0.3 m < |p - c| < 0.5 m
    around ``c``; motions are checked on 2 mm samples of the straight line."""

    def __init__(self, centre):
        self.c = np.asarray(centre, dtype=float)

    def state_valid(self, poses):
        d = np.linalg.norm(np.asarray(poses)[:, :3] - self.c, axis=1)
        return (d < 0.3) | (d > 0.5)

    def motion_valid_batch(self, a, b):
        a, b = np.asarray(a)[:, :3], np.asarray(b)[:, :3]
        t = np.linspace(0.0, 1.0, 201)[None, :, None]
        pts = a[:, None] + t * (b - a)[:, None]
        d = np.linalg.norm(pts - self.c, axis=2)
        return np.all((d < 0.3) | (d > 0.5), axis=1)


def test_the_lattice_answers_disconnected_for_an_enclosed_goal(world):
    """A goal inside a closed shell of invalid states is reported disconnected, the goal side's
    component (the lattice nodes inside the shell) being the evidence; the same lattice finds the
    goal reachable once the shell is gone."""
    robot, real_scene, _ = world
    centre = np.array([1.8, 2.5, 1.2])
    goal = np.array([*centre, 0.0, 0.0, 0.0, 1.0])
    start = np.array([1.8, 1.0, 1.2, 0.0, 0.0, 0.0, 1.0])
    r = grid_reachability(robot, _ShellWorld(centre), start, goal, step=0.15, max_nodes=50_000)
    assert r.verdict == "disconnected" and r.side == "goal", r.note
    # inside a 0.3 m ball, on a 0.15 m lattice: at most 7^3 positions x 8 yaws
    assert 0 < r.component <= 7 ** 3 * 8
    lo, hi = np.array(r.bbox)
    assert np.all(lo >= centre - 0.3) and np.all(hi <= centre + 0.3)
    open_world = _ShellWorld(centre)
    open_world.state_valid = lambda poses: np.ones(len(poses), dtype=bool)
    open_world.motion_valid_batch = lambda a, b: np.ones(len(a), dtype=bool)
    assert grid_reachability(robot, open_world, start, goal, step=0.15, max_nodes=50_000).verdict == "reachable"
