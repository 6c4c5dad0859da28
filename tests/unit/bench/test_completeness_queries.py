"""Queries of the completeness set (bench/bench_completeness.py) as a test, bounded by iterations.

The query set is seeded (seed 12, 100 goal poses over the frame, collision-free and wrench
feasible). This test plans ``QUERIES`` (10 of it, lattice-reachable ones) from the default start
with ``goal_tree: true`` (bidirectional growth, cdpr_planner.bidirectional) and ``PAPER_QUERIES``
with the default planner (``sampler: afg``, Table I values, single tree), and re-checks every
returned path independently (dense 5 mm samples: frame, Scene.state_valid, γC ≥ 0;
tests/unit/planner/path_recheck.py). It also checks the query set itself (100 poses, inside the
frame, valid, deterministic, spread over the frame), the disconnection evidence of an unsolved
query (a yaw cut), the lattice oracle on analytic worlds (a goal that joins no lattice node is
decided on a finer local lattice), and query 65 of the ``--yaw-max 90`` set, whose goal the
timing's tension band cannot hold at rest (the search reaches it; the timing refuses it). Bounded by ``max_iterations`` (and a
generous wall limit for a loaded machine), not by time.
"""
from __future__ import annotations

import importlib.util
import math
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[3]
if str(REPO / "bench") not in sys.path:
    sys.path.insert(0, str(REPO / "bench"))

from _reachability import (_yaw_of, build_lattice, classify, completeness_queries, grid_reachability,  # noqa: E402
                           rest_excess, segment_valid, yaw_cut, yaw_separated)
from cdpr_model import RobotModel  # noqa: E402
from cdpr_model.scene import Scene  # noqa: E402
from cdpr_planner import AfgRrtStar, PlannerConfig  # noqa: E402

#: query indices planned with ``goal_tree: true`` (bench/bench_completeness.py, variant ``bidir``):
#: lattice-reachable goals spread over the frame, among them 30 — a goal at a contact (cable/platform
#: clearance 0.2 mm) that the single tree and the goal tree without EndpointSplitValidity never
#: solved (no motion of >= 2 cm out of it passes the conservative motion validator) — and 18, 20, 26,
#: which the 0.1 m x 45 deg lattice cannot join (too close to the top of the workspace)
QUERIES = [1, 9, 13, 18, 20, 26, 30, 37, 64, 86]
#: queries the default planner (the paper's AFG-RRT*, single tree) solves quickly
PAPER_QUERIES = [1, 4, 5]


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


def _solve_and_recheck(robot, scene, goal, cfg, seed):
    res = AfgRrtStar(robot, scene, cfg).plan(scene.start, goal, seed=seed)
    assert res.success, res.message
    path = res.smoothed_path
    assert np.allclose(path[0], scene.start) and np.allclose(path[-1], goal, atol=1e-9)
    rc = _recheck_module()
    dense = rc.dense_samples(path, 0.005)
    out = rc.recheck_path(robot, scene, dense, step=1.0, use_oracle=False)
    assert out.passed, out
    return res


@pytest.mark.parametrize("k", QUERIES)
def test_query_is_solved_bidirectionally_and_the_path_rechecks(world, k):
    robot, scene, q = world
    cfg = PlannerConfig(time_limit=300.0, max_iterations=3000, goal_tree=True)
    _solve_and_recheck(robot, scene, q[k], cfg, k + 1)


@pytest.mark.parametrize("k", PAPER_QUERIES)
def test_query_is_solved_by_the_paper_planner_and_the_path_rechecks(world, k):
    robot, scene, q = world
    cfg = PlannerConfig(time_limit=300.0, max_iterations=6000)
    _solve_and_recheck(robot, scene, q[k], cfg, k + 1)


def test_the_chimney_goal_of_issue_12_is_solved_bidirectionally(world):
    """Goal (0.3, 0.3, 2.6), yaw 0: reachable only through a ~0.1 m wide passage at yaw 0 (the
    lattice chain climbs it); the single AFG tree stalls 0.33 m away at the wrong yaw."""
    robot, scene, _ = world
    goal = np.array([0.3, 0.3, 2.6, 0.0, 0.0, 0.0, 1.0])
    cfg = PlannerConfig(time_limit=300.0, max_iterations=3000, goal_tree=True)
    _solve_and_recheck(robot, scene, goal, cfg, 1)


def test_an_unsolved_query_is_cut_off_by_empty_yaw_slices(world):
    """Query 0 (yaw -147 deg) fails with every planner: no position of a 0.1 m grid over the frame
    is a valid state at yaw -91 deg nor at +92 deg (crossed cables touch), and every turn from
    the start's yaw 0 to -147 deg crosses one of them. A solved query (1, yaw -13 deg) is not cut off."""
    robot, scene, q = world
    cuts = [math.radians(-91.0), math.radians(92.0)]
    for y in cuts:
        c = yaw_cut(robot, scene, y, grid_step=0.1, pair_samples=20)
        assert c.positions > 40_000 and c.valid == 0, c
        assert all("cable/cable" in k for k in c.pairs), c.pairs
    assert yaw_separated(_yaw_of(scene.start), _yaw_of(q[0]), cuts)
    assert not yaw_separated(_yaw_of(scene.start), _yaw_of(q[1]), cuts)
    # and a yaw between the cuts on the start's side is not empty
    assert yaw_cut(robot, scene, math.radians(-45.0), grid_step=0.3, pair_samples=0).valid > 0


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


class _FreeRobot:
    """The real frame box; every pose wrench feasible (the lattice tests need no margins)."""

    def __init__(self, robot):
        self.frame_min, self.frame_max = robot.frame_min, robot.frame_max

    def capacity_margin(self, poses):
        return np.ones(len(poses))


def test_the_labelled_lattice_separates_an_enclosed_goal_and_caches(world, tmp_path):
    """build_lattice + classify on the shell world: the goal inside the shell is disconnected (its
    component = the nodes inside the 0.3 m ball), a goal outside it reachable with a chain of valid
    motions; the cache round trip returns the same labels."""
    robot, _, _ = world
    centre = np.array([1.8, 2.5, 1.2])
    world_ = _ShellWorld(centre)
    world_.obstacles = []
    free = _FreeRobot(robot)
    start = np.array([1.8, 1.0, 1.2, 0.0, 0.0, 0.0, 1.0])
    lat = build_lattice(free, world_, step=0.3, yaw_step=math.pi / 2, cache_dir=tmp_path)
    assert lat.meta["components"] >= 2
    inside = classify(free, world_, lat, start, np.array([*centre, 0.0, 0.0, 0.0, 1.0]))
    assert inside.verdict == "disconnected", inside.note
    assert 0 < inside.component <= 3 ** 3 * 4
    outside = classify(free, world_, lat, start, np.array([1.8, 3.5, 2.0, 0.0, 0.0, 0.7071067811865476, 0.7071067811865476]))
    assert outside.verdict == "reachable", outside.note
    assert all(world_.motion_valid_batch(outside.chain[:-1], outside.chain[1:]))
    again = build_lattice(free, world_, step=0.3, yaw_step=math.pi / 2, cache_dir=tmp_path)
    assert "cached" in again.meta and np.array_equal(again.labels, lat.labels)


class _CellWorld:
    """Analytic fake scene around the centre ``c`` of one lattice cell: the 8 corners of that cell
    (balls of 0.05 m) are invalid, and with ``shell`` so is 0.1 m < |p - c| < 0.2 m; motions
    are checked on 2 mm samples of the straight line."""

    def __init__(self, centre, half, shell):
        self.c = np.asarray(centre, dtype=float)
        self.corners = self.c + half * np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)])
        self.shell = shell
        self.obstacles = [("cell", tuple(self.c), shell)]

    def _ok(self, p):
        bad = np.any(np.linalg.norm(p[..., None, :] - self.corners, axis=-1) < 0.05, axis=-1)
        if self.shell:
            d = np.linalg.norm(p - self.c, axis=-1)
            bad |= (d > 0.1) & (d < 0.2)
        return ~bad

    def state_valid(self, poses):
        return self._ok(np.asarray(poses)[:, :3])

    def motion_valid_batch(self, a, b):
        a, b = np.asarray(a)[:, :3], np.asarray(b)[:, :3]
        t = np.linspace(0.0, 1.0, 201)[None, :, None]
        return np.all(self._ok(a[:, None] + t * (b - a)[:, None]), axis=1)


@pytest.mark.parametrize("shell", [False, True])
def test_a_goal_that_joins_no_lattice_node_is_decided_on_a_finer_local_lattice(world, tmp_path, shell):
    """The goal at the centre of a lattice cell whose 8 corners are invalid joins no lattice node
    (the old "undecided"). The finer local lattice (half the step) decides: without a shell its
    nodes lead out of the cell to a lattice node of the start's component (reachable, every link
    a valid motion, the chain ends at the goal); inside a closed shell the goal's fine component
    is the cell centre alone (8 yaws): disconnected."""
    robot, _, _ = world
    free = _FreeRobot(robot)
    step = 0.5
    lo, hi = np.asarray(robot.frame_min, float), np.asarray(robot.frame_max, float)
    origin = lo + 0.5 * ((hi - lo) - np.floor((hi - lo) / step) * step)
    centre = origin + step * np.array([5, 7, 3]) + step / 2
    w = _CellWorld(centre, step / 2, shell)
    start = np.array([*(origin + step * np.array([2, 2, 2])), 0.0, 0.0, 0.0, 1.0])
    goal = np.array([*centre, 0.0, 0.0, 0.0, 1.0])
    lat = build_lattice(free, w, step=step, yaw_step=math.pi / 2, cache_dir=tmp_path)
    r = classify(free, w, lat, start, goal)
    if shell:
        assert r.verdict == "disconnected" and r.side == "goal", r.note
        assert r.component == 8 and "0.25 m x 45 deg" in r.note, r.note
        assert np.allclose(r.bbox, [centre.round(3), centre.round(3)])
    else:
        assert r.verdict == "reachable", r.note
        assert "fine local lattice 0.25 m x 45 deg" in r.note, r.note
        assert np.allclose(r.chain[0], start) and np.allclose(r.chain[-1], goal)
        assert all(w.motion_valid_batch(r.chain[:-1], r.chain[1:]))
        assert np.all(w.state_valid(r.chain))


def test_a_goal_outside_the_timing_band_is_refused_up_front_and_left_out_of_the_set(world):
    """Query 65 of the ``--yaw-max 90`` set as first drawn with the full band (goal 3.42 0.61
    0.57, γC 0.016): the lattice joins it to the start, but no tension distribution in the
    timing's band [t_min + 0.5, t_max − 0.5] N holds the platform at rest there — checked by an
    independent LP (scipy linprog on W t = w_g), which finds it holdable in the full band
    [t_min, t_max]. The planner refuses such an end point before searching (it used to search,
    post-process and fail at timing), and the query set, which follows the planner's contract,
    no longer draws it. With ``tension_margin: 0`` the same request plans and the path passes
    the dense re-check."""
    from scipy.optimize import linprog

    from cdpr_model.dynamics import gravity_wrench
    from cdpr_planner import PlanErrorCode
    robot, scene, _ = world
    full_band = completeness_queries(robot, scene, 100, seed=12, yaw_max=math.radians(90), tension_margin=0.0)
    goal = full_band[65]
    assert np.allclose(goal[:3], [3.4166, 0.6077, 0.5749], atol=1e-3)
    W = robot.wrench_matrix(goal[None], homogenized=False)[0]
    wg = gravity_wrench(robot, goal[None])[0]
    margin, _ = PlannerConfig().tension_margins(robot)

    def holdable(m):
        lp = linprog(np.zeros(W.shape[1]), A_eq=W, b_eq=wg, bounds=[(robot.t_min + m, robot.t_max - m)] * W.shape[1],
                     method="highs")
        return lp.status == 0

    assert margin > 0 and holdable(0.0) and not holdable(margin)
    cfg = PlannerConfig(time_limit=300.0, max_iterations=400, goal_tree=True)
    res = AfgRrtStar(robot, scene, cfg).plan(scene.start, goal, seed=66)
    assert res.error_code == PlanErrorCode.GOAL_NOT_WRENCH_FEASIBLE, res.message
    assert res.stats.iterations == 0 and "at rest" in res.message and f"{robot.t_min + margin:g}" in res.message
    band = completeness_queries(robot, scene, 100, seed=12, yaw_max=math.radians(90))
    assert not np.any(np.all(np.isclose(band, goal), axis=1))            # left out of the set
    assert rest_excess(robot, band, margin).max() <= 0 < rest_excess(robot, goal[None], margin)[0]
    _solve_and_recheck(robot, scene, goal, cfg.with_changes(tension_margin=0.0), 66)
