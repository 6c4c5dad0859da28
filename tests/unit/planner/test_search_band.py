"""Search validity at the timing's tension band (issue 22).

With the TOPP-RA timing (a tension margin δ > 0) the planner's validity margin is γC_δ, the
capacity margin of the band [t_min + δ, t_max − δ] the timing holds the platform in, not γC of
the full band [t_min, t_max]: states, edges, the end points, the post-processing's checks and
the optimizer's constraint all test γC_δ ≥ threshold, so a path the search accepts can be timed.

Oracles, none of them the planner's code: Qhull's facets of the available wrench set at the
narrowed bounds (``model_testlib.qhull_capacity``: the signed distance of the task wrench) and a
linear program (``scipy.optimize.linprog``: is there t ∈ [t_min + δ, t_max − δ]^m with W t = w,
the platform held at rest?).
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import linprog

from cdpr_model import RobotModel
from cdpr_model.scene import Scene
from cdpr_planner import AfgRrtStar, PlannerConfig, ValidityModel
from cdpr_planner.backend import using
from cdpr_planner.errors import PlanErrorCode
from cdpr_planner.validity import search_band

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "model"))
from model_testlib import qhull_capacity  # noqa: E402

DELTA = 0.5            # the default tension margin on the default robot (t_max = 86 N, reference 86 N)
#: the floor strip at y = 0.3 m: γC ≥ 0 everywhere on it, γC_δ < 0 for x ≈ 0.9 … 2.25 m
STRIP_A = np.array([0.70, 0.30, 0.10, 0.0, 0.0, 0.0, 1.0])
STRIP_B = np.array([2.50, 0.30, 0.10, 0.0, 0.0, 0.0, 1.0])


def _free(p: np.ndarray) -> np.ndarray:
    return np.ones(np.atleast_2d(p).shape[0], dtype=bool)


def _vm(robot: RobotModel, delta: float) -> ValidityModel:
    return ValidityModel(robot.frame_min, robot.frame_max, _free, lambda a, b: True, robot.margins,
                         tension_margin=delta, capacity_normalization=robot.wrench_model.capacity_normalization)


def _held_at_rest(W: np.ndarray, w: np.ndarray, lo: float, hi: float) -> bool:
    """LP oracle: some tensions in [lo, hi] balance the task wrench (W t = w)."""
    m = W.shape[1]
    res = linprog(np.zeros(m), A_eq=W, b_eq=w, bounds=[(lo, hi)] * m, method="highs")
    return bool(res.status == 0)


def _probe_poses(rng: np.random.Generator) -> np.ndarray:
    """Poses where the band matters: the floor strip, the walls and the top, plus random ones."""
    strip = np.column_stack([np.linspace(0.6, 2.8, 23), np.full(23, 0.3), np.full(23, 0.1)])
    wall = np.column_stack([np.full(12, 0.23), np.linspace(0.4, 3.8, 12), np.full(12, 0.8)])
    top = np.column_stack([rng.uniform(0.6, 3.0, 15), rng.uniform(0.5, 3.8, 15), np.full(15, 2.5)])
    rand = rng.uniform([0.2, 0.2, 0.1], [3.4, 4.0, 2.6], (20, 3))
    pos = np.vstack([strip, wall, top, rand])
    yaw = rng.uniform(-0.3, 0.3, pos.shape[0])
    return np.column_stack([pos, np.zeros((pos.shape[0], 2)), np.sin(yaw / 2), np.cos(yaw / 2)])


def test_state_validity_is_gamma_c_of_the_band_against_qhull_and_an_lp(robot):
    rng = np.random.default_rng(22)
    poses = _probe_poses(rng)
    vm = _vm(robot, DELTA)
    ok, cap, _ = vm.check_states(poses)
    gate = vm.validity_capacity(poses)
    full_ok = _vm(robot, 0.0).check_states(poses)[0]
    W = robot.wrench_matrix(poses)                                   # homogenized (N, 6, m)
    tasks, per_pose = robot.wrench_model.task_wrenches_at(poses)
    lo, hi = robot.t_min + DELTA, robot.t_max - DELTA
    norm = robot.wrench_model.capacity_normalization
    oracle = np.array([qhull_capacity(W[i], tasks[i] if per_pose else tasks, lo, hi) for i in range(len(poses))])
    full = np.array([qhull_capacity(W[i], tasks[i] if per_pose else tasks, robot.t_min, robot.t_max)
                     for i in range(len(poses))])
    np.testing.assert_allclose(gate * norm, oracle, rtol=0, atol=1e-6 * max(1.0, np.abs(oracle).max()))
    np.testing.assert_allclose(cap * norm, full, rtol=0, atol=1e-6 * max(1.0, np.abs(full).max()))
    clear = np.abs(oracle) > 1e-3                                    # away from the boundary
    assert np.array_equal(ok[clear], oracle[clear] >= 0)
    held = np.array([_held_at_rest(W[i], (tasks[i] if per_pose else tasks)[0], lo, hi) for i in range(len(poses))])
    assert np.array_equal(ok[clear], held[clear])
    # the band is stricter than γC >= 0: poses the full band accepts and the timing cannot hold
    gap = full_ok & ~ok
    assert gap.sum() >= 10, gap.sum()
    assert np.all(full[gap] >= 0) and np.all(oracle[gap] < 0)
    assert np.all(ok <= full_ok)


@pytest.mark.parametrize("backend", ["numpy", "numba"])
def test_an_edge_through_the_band_gap_is_rejected_its_cost_keeps_the_full_band(robot, backend):
    from cdpr_planner.backend import AVAILABLE
    if backend == "numba" and not AVAILABLE:
        pytest.skip("numba not importable here")   # the numpy oracle case still runs
    from cdpr_planner.objectives import make_objective
    obj = make_objective("combined", 0.1)
    with using(backend):
        full, band = _vm(robot, 0.0), _vm(robot, DELTA)
    ends = np.stack([STRIP_A, STRIP_B])
    assert band.check_states(ends)[0].all()                  # both ends hold in the band
    side = STRIP_A.copy()
    side[1] = 0.5                                            # a second source, off the strip
    sources = np.stack([STRIP_A, side])
    evals = {}
    for name, vm in (("full", full), ("band", band)):
        c, d = vm.margins(sources)
        evals[name] = vm.star_edges(sources, c, d, STRIP_B, objective=obj, poses=True)
    _, _, e_full, _ = evals["full"]
    _, _, e_band, _ = evals["band"]
    # along the strip: γC >= 0 at every sample, γC_δ < 0 in the middle
    assert e_full[0].margins_ok and not e_band[0].margins_ok and not e_band[0].band_ok
    mid = e_band[0].poses[len(e_band[0].poses) // 2]
    assert band.validity_capacity(mid[None])[0] < 0 <= full.validity_capacity(mid[None])[0]
    # the same samples and full-band margins either way
    for a, b in zip(e_full, e_band):
        np.testing.assert_array_equal(a.capacity, b.capacity)
        np.testing.assert_array_equal(a.dexterity, b.dexterity)
    # the detour source: valid in both, the same cost (the objective keeps the full-band γC)
    g = band.validity_capacity(e_band[1].poses)
    assert e_band[1].margins_ok == bool(np.all(g >= 0)) and e_full[1].margins_ok
    if e_band[1].margins_ok:
        assert e_band[1].cost == e_full[1].cost


def test_the_band_applies_with_the_toppra_timing_only(robot):
    assert search_band(PlannerConfig(), robot) == pytest.approx(DELTA)
    assert search_band(PlannerConfig(timing_method="kinematic"), robot) == 0.0
    assert search_band(PlannerConfig(tension_margin=0.0), robot) == 0.0
    scene = Scene.load("empty", robot)
    assert AfgRrtStar(robot, scene).validity_model().banded
    assert not AfgRrtStar(robot, scene, PlannerConfig(timing_method="kinematic")).validity_model().banded
    # a caller's margin function is the validity as given
    assert not AfgRrtStar(robot, scene, margin_function=robot.margins).validity_model().banded
    replaced = AfgRrtStar(robot, scene)
    replaced.margin_function = lambda poses: robot.margins(poses)     # set after construction
    assert not replaced.validity_model().banded
    with pytest.raises(ValueError, match="tension_margin"):
        ValidityModel(robot.frame_min, robot.frame_max, _free, lambda a, b: True, robot.margins, tension_margin=-1.0)


def test_an_end_outside_the_band_is_refused_by_the_band_test_itself(robot):
    """The end-point check is the band's own test (one margin call): an end the full band
    accepts and the band does not is START/GOAL_NOT_WRENCH_FEASIBLE with the band in the message."""
    scene = Scene.load("empty", robot)
    goal = STRIP_A.copy()
    goal[0] = 1.5                                            # the middle of the strip
    vm = _vm(robot, DELTA)
    assert vm.margins(goal[None])[0][0] > 0 > vm.validity_capacity(goal[None])[0]
    res = AfgRrtStar(robot, scene, PlannerConfig(time_limit=5.0)).plan(
        np.array([1.5, 1.0, 0.3, 0, 0, 0, 1.0]), goal, seed=1)
    assert res.error_code in (PlanErrorCode.GOAL_NOT_WRENCH_FEASIBLE, PlanErrorCode.GOAL_IN_COLLISION)
    if res.error_code == PlanErrorCode.GOAL_NOT_WRENCH_FEASIBLE:
        assert "[1.5, 85.5] N" in res.message and "γC of the band" in res.message


#: along y at the top (z = 2.5 m, x = 1.19 m): γC >= 0 all the way, γC_δ < 0 at y ≈ 1.85 … 2.25 m
TOP_START = np.array([1.19, 1.2, 2.5, 0.0, 0.0, 0.0, 1.0])
TOP_GOAL = np.array([1.19, 3.0, 2.5, 0.0, 0.0, 0.0, 1.0])


@pytest.mark.parametrize("seed", [1, 2])
def test_a_path_through_the_band_gap_is_timed_now(robot, seed):
    """Table II's ``length`` pipeline (no optimizer) on the empty scene, start and goal at the
    top: on int2 @ cb4cc72 seeds 1-4 searched, post-processed to the straight line and failed
    TIMING_INFEASIBLE ("no tension distribution in [1.5, 85.5] N holds the platform at rest at
    s = 0.660 m (pose [1.19, 1.86, 2.5])"). With the band as validity the path bends round
    the gap and is timed."""
    scene = Scene.load("empty", robot)
    cfg = PlannerConfig(time_limit=30.0, optimize=False)
    mid = np.array([[1.19, 1.86, 2.5, 0.0, 0.0, 0.0, 1.0]])
    vm = _vm(robot, DELTA)
    assert vm.margins(mid)[0][0] >= 0 > vm.validity_capacity(mid)[0]     # the pose the base failed at
    res = AfgRrtStar(robot, scene, cfg).plan(TOP_START, TOP_GOAL, seed=seed, objective="length")
    assert res.error_code == PlanErrorCode.SUCCESS, res.message
    # independent re-check: every trajectory pose (100 Hz) is held at rest in the band (LP)
    poses = res.trajectory.poses
    W = robot.wrench_matrix(poses)
    tasks, per_pose = robot.wrench_model.task_wrenches_at(poses)
    lo, hi = robot.t_min + DELTA, robot.t_max - DELTA
    pick = np.linspace(0, len(poses) - 1, 60).astype(int)
    assert all(_held_at_rest(W[i], (tasks[i] if per_pose else tasks)[0], lo, hi) for i in pick)
    # and it stays off the straight line through the gap
    near = np.abs(res.smoothed_path[:, 1] - 2.05) < 0.2
    assert near.any() and np.all(res.smoothed_path[near, 2] < 2.5 - 1e-3)
