"""Edge-cost screening (``edge_cost_screening``, :mod:`cdpr_planner.search`): the search gives
the margins only to the candidate edges whose cost could decide choose-parent or a rewire.

The oracle is the full star (``edge_cost_screening: false``, every candidate edge evaluated,
the search as it was): a seeded plan must grow the same tree bit for bit (parents, rewires,
goal exactly; poses and costs exactly) and return the same raw path, with fewer margin
evaluations; the real model on ``icra2021`` and the analytic sphere world (every built-in
objective, the bidirectional search, a region where γC < 0 so that candidate edges fail their
margins). The bound the screening trusts is checked against exact edge costs of the real model.
"""
from __future__ import annotations

import numpy as np
import pytest

from cdpr_planner import AfgRrtStar, PlannerConfig
from cdpr_planner.objectives import make_objective
from cdpr_planner.validity import ValidityModel, search_band


def _same_tree(a, b) -> None:
    ta, tb = a.tree, b.tree
    assert ta is not None and tb is not None
    assert a.error_code == b.error_code
    np.testing.assert_array_equal(ta.parents, tb.parents)
    np.testing.assert_array_equal(ta.poses, tb.poses)
    np.testing.assert_array_equal(ta.costs, tb.costs)
    assert (ta.goal_index, ta.rewires) == (tb.goal_index, tb.rewires)
    np.testing.assert_array_equal(a.raw_path, b.raw_path)
    assert a.stats.iterations == b.stats.iterations
    assert a.stats.motion_checks == b.stats.motion_checks
    assert a.stats.state_checks == b.stats.state_checks


@pytest.fixture(scope="module")
def icra(robot):
    from cdpr_model.scene import Scene
    return Scene.load("icra2021", robot)


@pytest.mark.parametrize("seed,objective", [(1, "combined"), (2, "combined"), (3, "length"), (4, "capacity")])
def test_icra2021_same_tree_fewer_margin_evaluations(robot, icra, seed, objective):
    plans = [AfgRrtStar(robot, icra, PlannerConfig(optimize=False, edge_cost_screening=on)).plan(
        icra.start, icra.goal, seed=seed, objective=objective) for on in (False, True)]
    full, screened = plans
    assert full.success
    _same_tree(full, screened)
    # the same post-processing of the same raw path: the difference is the search's margins
    np.testing.assert_array_equal(full.smoothed_path, screened.smoothed_path)
    assert screened.stats.margin_evaluations < 0.9 * full.stats.margin_evaluations


@pytest.mark.parametrize("objective,fields", [
    ("combined", {}), ("capacity", {}), ("dexterity", {}), ("length", {}),
    ("combined", {"goal_tree": True}), ("combined", {"neighbor_radius": 0.4}),
    # anytime: the goal node is rewired too (the iteration cap, not the clock, ends the run)
    ("combined", {"anytime": True, "max_iterations": 700, "time_limit": 120.0}),
])
def test_sphere_world_same_tree(make_planner, world, endpoints, objective, fields):
    start, goal = endpoints
    plans = [make_planner(world, optimize=False, edge_cost_screening=on, **fields).plan(
        start, goal, seed=3, objective=objective) for on in (False, True)]
    assert plans[0].success
    _same_tree(*plans)
    assert plans[1].stats.margin_evaluations < plans[0].stats.margin_evaluations


def test_edges_failing_their_margins(make_planner, world_cls, endpoints):
    """A slab where γC < 0 across the way: candidate edges into it fail their margins, so the
    screening must look further than its first choice (and X_new in it is rejected)."""
    start, goal = endpoints
    w = world_cls(infeasible_box=((0.0, 1.2, 0.0), (1.7, 1.6, 3.0)))
    plans = [make_planner(w, optimize=False, edge_cost_screening=on, neighbor_radius=0.3).plan(
        start, goal, seed=s, objective="combined") for s in (1, 2) for on in (False, True)]
    for full, screened in (plans[:2], plans[2:]):
        assert full.success
        _same_tree(full, screened)


def test_off_without_a_compiled_objective_or_in_eager_mode(make_planner, world, endpoints):
    """The screening needs the deficit form (a custom objective's costs are its own) and lazy
    motion checks: otherwise the search is the full star's, margin call for margin call."""
    from cdpr_planner import Objective

    class Custom(Objective):
        name = "custom_rate"

        def state_cost(self, poses, margins):
            return 1.0 + np.abs(poses[:, 0] - 1.8)

    start, goal = endpoints
    for objective, fields in ((Custom(), {}), ("combined", {"lazy_motion_checks": False})):
        plans = [make_planner(world, optimize=False, edge_cost_screening=on, **fields).plan(
            start, goal, seed=2, objective=objective) for on in (False, True)]
        _same_tree(*plans)
        assert plans[0].stats.margin_evaluations == plans[1].stats.margin_evaluations


def test_the_bound_on_real_edges(robot, icra):
    """|exact − two-point estimate| ≤ edge_cost_slack · L² on random edges of the real model
    (lengths up to D_N + max_step, the longest candidate edge), the band's validity on: the
    exact cost is the star's own (1 cm trapezoid), the estimate from the two end margins."""
    cfg = PlannerConfig()
    vm = ValidityModel.from_model(robot, icra, tension_margin=search_band(cfg, robot))
    dc = make_objective("combined", cfg.length_weight).compiled()
    assert dc is not None
    rng = np.random.default_rng(7)
    worst = 0.0
    checked = 0
    lo, hi = np.array([0.3, 0.3, 0.05]), np.array([3.4, 3.9, 1.5])
    while checked < 150:
        a = np.concatenate([rng.uniform(lo, hi), [0.0, 0.0, 0.0, 1.0]])
        yaw = rng.uniform(-0.6, 0.6)
        a[5], a[6] = np.sin(yaw / 2), np.cos(yaw / 2)
        step = rng.normal(size=3)
        b = a.copy()
        b[:3] += step / np.linalg.norm(step) * rng.uniform(0.01, cfg.neighbor_radius + cfg.max_step)
        yb = yaw + rng.uniform(-0.3, 0.3)
        b[5], b[6] = np.sin(yb / 2), np.cos(yb / 2)
        ca, da = vm.margins(a[None])
        if not (ca[0] > 0.0 and vm.inside_frame(b[None])[0]):
            continue
        cb, db, (e,), _ = vm.star_edges(a[None], ca, da, b, objective=make_objective("combined", cfg.length_weight))
        if not e.margins_ok:
            continue
        v = [max(dc.gamma_max - dc.capacity_weight * c - dc.dexterity_weight * d, 0.0)
             for c, d in ((ca[0], da[0]), (cb, db))]
        est = (0.5 * (v[0] + v[1]) + dc.length_weight) * e.length
        worst = max(worst, abs(e.cost - est) / e.length ** 2)
        checked += 1
    print(f"worst |exact - estimate| / L^2 = {worst:.3f}")
    assert worst <= cfg.edge_cost_slack, worst
    assert worst > 0.0
