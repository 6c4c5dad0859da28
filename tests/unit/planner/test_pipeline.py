"""The planner as a pipeline of stages, and objectives that see the poses.

* a user's pose-aware objective (a soft keep-out region) plans: every tree edge costs what an
  independent evaluation of the objective along it gives, the raw path's cost agrees with a
  brute-force 1 mm integration, and the path keeps away from the region the ``length``
  objective drives straight through;
* a replaced ``simplify`` stage is used, its uncertified path re-checked by ``recheck`` (a bad
  one is refused); every stage can be skipped (its pass-through) or run alone;
* an exception in user code comes back as INTERNAL_ERROR with the exception and its traceback;
  a non-Objective objective is a TypeError; the registry makes a user objective plannable by name;
* progress names the stages in order and counts the solutions.
"""
from __future__ import annotations

import math
import traceback

import numpy as np
import pytest

from cdpr_planner import (AfgRrtStar, Objective, PlanErrorCode, PlannerConfig, StateMargins, make_objective,
                          register_objective)
from cdpr_planner.objectives import CombinedObjective, objective_names
from cdpr_planner.postprocess import shortcut
from cdpr_planner.stages import STAGES, PathState, Pipeline, Simplify

CENTRE = np.array([1.8, 2.0])          # the keep-out region, on the straight start -> goal line
SIGMA = 0.3


def _penalty(xy):
    r2 = np.sum((np.asarray(xy) - CENTRE) ** 2, axis=-1)
    return 0.1 + 3.0 * np.exp(-r2 / (2 * SIGMA ** 2))


class KeepOut(Objective):
    """A user's objective that sees the poses: cost per metre high near CENTRE (x, y)."""

    name = "keep_out"

    def state_cost(self, poses, margins):
        return _penalty(poses[:, :2])

    def lower_bound(self, length):
        return 0.1 * length


def _yaw(q):
    return 2.0 * math.atan2(q[5], q[6])


def _own_motion(a, b, fractions):
    """Independent lerp + yaw interpolation (the nodes rotate about z only) — not planner code."""
    ya, yb = _yaw(a), _yaw(b)
    dy = (yb - ya + math.pi) % (2 * math.pi) - math.pi          # the shorter arc
    out = np.zeros((fractions.size, 7))
    out[:, :3] = a[:3] + fractions[:, None] * (b[:3] - a[:3])
    yaw = ya + fractions * dy
    out[:, 5], out[:, 6] = np.sin(yaw / 2), np.cos(yaw / 2)
    return out, float(np.linalg.norm(b[:3] - a[:3]) + 0.25 * abs(dy))


def _edge_cost(a, b, step):
    """The objective along a → b sampled ≤ ``step`` apart (trapezoid), independently."""
    length = _own_motion(a, b, np.zeros(1))[1]
    n = max(1, int(math.ceil(length / step - 1e-12)))
    fr = np.linspace(0.0, 1.0, n + 1)
    poses, _ = _own_motion(a, b, fr)
    f = _penalty(poses[:, :2])
    return float(np.sum(0.5 * (f[1:] + f[:-1]) * np.diff(fr * length)))


@pytest.fixture
def open_world(world_cls):
    return world_cls(centre=(10.0, 10.0, 10.0))           # the sphere far away: only the region matters


#: RRT* that explores sideways (uniform samples, long steps, a wide rewire radius, anytime): the
#: objective can only choose among the motions the tree holds
EXPLORE = dict(anytime=True, max_iterations=400, time_limit=60.0, neighbor_radius=0.6, sampler="uniform",
               transition_ratio=0.5, uniform_goal_bias=0.1)


def _penalty_integral(path):
    d = np.linalg.norm(np.diff(path[:, :3], axis=0), axis=1)
    f = _penalty(path[:, :2])
    return float(np.sum(0.5 * (f[1:] + f[:-1]) * d))


def test_a_pose_aware_objective_plans_and_keeps_away_from_its_region(open_world, make_planner, endpoints):
    mine, straight = [], []
    for seed in range(1, 6):
        res = make_planner(open_world, **EXPLORE).plan(*endpoints, seed=seed, objective=KeepOut())
        assert res.success, res.message
        assert res.stats.objective == "keep_out"
        if seed == 1:
            tree = res.tree
            # every edge's cost is the objective's along the edge (the planner's 1 cm samples), recomputed
            for k in range(1, tree.poses.shape[0]):
                p = tree.parents[k]
                assert math.isclose(tree.costs[k] - tree.costs[p], _edge_cost(tree.poses[p], tree.poses[k], 0.01),
                                    rel_tol=1e-9, abs_tol=1e-12)
            # the raw path's cost by brute force (1 mm) is the search's best cost (to the trapezoid's error)
            brute = sum(_edge_cost(a, b, 0.001) for a, b in zip(res.raw_path[:-1], res.raw_path[1:]))
            assert math.isclose(res.stats.best_cost, brute, rel_tol=2e-3)
        short = make_planner(open_world, **EXPLORE).plan(*endpoints, seed=seed, objective="length")
        assert short.success, short.message
        mine.append(_penalty_integral(res.smoothed_path))
        straight.append(_penalty_integral(short.smoothed_path))
    # the same samples (same seeds): the length objective drives straight through the region every
    # time; the region's objective never does worse and, over the five seeds, pays < 85 % of it
    # (measured: 77 %; three of the five paths go around)
    assert all(math.isclose(v, straight[0], rel_tol=1e-9) for v in straight)
    assert all(m <= s + 1e-9 for m, s in zip(mine, straight)), (mine, straight)
    assert sum(mine) < 0.85 * sum(straight), (mine, straight)


class StraightShortcut:
    """A user's simplify stage: the visibility shortcut only, as straight pieces ≤ 2 cm, not certified."""

    def __init__(self):
        self.calls = 0
        self.out = None

    def run(self, ctx, request, found):
        self.calls += 1
        kept = shortcut(found.raw_path, ctx.validity)
        knots = found.raw_path[kept]
        pieces = []
        for a, b in zip(knots[:-1], knots[1:]):
            n = max(1, int(math.ceil(np.linalg.norm(b[:3] - a[:3]) / 0.02)))
            pieces.append(_own_motion(a, b, np.linspace(0.0, 1.0, n + 1))[0][:-1])
        poses = np.concatenate(pieces + [knots[-1:]])
        self.out = PathState(poses=poses, knots=knots, checked=False)
        return self.out


def test_a_replaced_simplify_stage_with_a_pose_aware_objective(open_world, make_planner, endpoints, monkeypatch):
    import cdpr_planner.stages.recheck as recheck_module
    rechecked = []
    real = recheck_module.polyline_problem

    def spy(checker, poses, step):
        rechecked.append(poses)
        return real(checker, poses, step)
    monkeypatch.setattr(recheck_module, "polyline_problem", spy)
    user = StraightShortcut()
    planner = make_planner(open_world, **EXPLORE)
    planner.pipeline = planner.pipeline.replace(simplify=user)
    res = planner.plan(*endpoints, seed=3, objective=KeepOut())
    assert res.success, res.message
    assert user.calls == 1
    # the answer is the user's path (straight pieces through its knots), re-checked densely
    np.testing.assert_array_equal(res.smoothed_path, user.out.poses)
    np.testing.assert_array_equal(res.knots, user.out.knots)
    assert res.stats.smoothed_path_nodes == user.out.knots.shape[0]
    reference = make_planner(open_world, **EXPLORE).plan(*endpoints, seed=3, objective=KeepOut())
    assert np.array_equal(res.raw_path, reference.raw_path)          # the same search
    assert len(rechecked) == 1 and rechecked[0] is user.out.poses  # the user's path got the dense re-check
    # (the built-in simplify certifies its own: no second check); the visibility shortcut of the
    # user's stage ignores the objective: it cuts back into the region
    assert _penalty_integral(res.smoothed_path) > _penalty_integral(reference.smoothed_path)


def test_recheck_refuses_an_invalid_path_from_a_replaced_stage(world, make_planner, endpoints):
    class ThroughTheSphere:
        def run(self, ctx, request, found):
            line = _own_motion(request.start, request.goal, np.linspace(0.0, 1.0, 200))[0]
            return PathState(poses=line, knots=line[[0, -1]], checked=False)
    planner = make_planner(world)
    planner.pipeline = planner.pipeline.replace(simplify=ThroughTheSphere())
    res = planner.plan(*endpoints, seed=1)
    assert res.error_code == PlanErrorCode.POSTPROCESS_FAILED, res.message
    assert "dense re-check" in res.message and "collision" in res.message and res.stage == "recheck"
    # skipping the recheck lets the caller take the risk: the same path is answered
    planner.pipeline = planner.pipeline.skip("recheck")
    res = planner.plan(*endpoints, seed=1)
    assert res.success, res.message
    assert not np.all(world.state_valid(res.smoothed_path))


def test_every_stage_can_be_skipped(open_world, make_planner, endpoints):
    full = make_planner(open_world).plan(*endpoints, seed=4)
    assert full.success, full.message

    def run(*names):
        planner = make_planner(open_world)
        planner.pipeline = Pipeline().skip(*names)
        return planner.plan(*endpoints, seed=4)
    trusted = run("check")                  # the end poses trusted: the same search and answer
    assert trusted.success and np.array_equal(trusted.raw_path, full.raw_path)
    np.testing.assert_array_equal(trusted.tree.parents, full.tree.parents)
    straight = run("search")                # the straight motion start -> goal
    assert straight.success, straight.message
    assert straight.raw_path.shape[0] == 2 and straight.stats.iterations == 0 and straight.tree.poses.shape[0] == 2
    raw = run("simplify", "optimize")       # the raw path itself, re-checked by recheck
    assert raw.success and np.array_equal(raw.smoothed_path, raw.raw_path)
    kept = run("optimize")
    assert kept.success and not kept.stats.optimized and full.stats.optimized
    untimed = run("time")
    assert untimed.success and untimed.trajectory is None and math.isnan(untimed.stats.trajectory_duration)
    np.testing.assert_array_equal(untimed.smoothed_path, full.smoothed_path)
    with pytest.raises(ValueError, match="stats"):
        Pipeline().skip("stats")
    with pytest.raises(ValueError, match="unknown stage"):
        Pipeline().skip("shortcut")
    with pytest.raises(ValueError, match="unknown stage"):
        Pipeline().replace(smooth=Simplify())


def test_stages_run_alone_give_the_plan(world, make_planner, endpoints):
    planner = make_planner(world)
    res = planner.plan(*endpoints, seed=6)
    ctx = planner.context()
    pipe = planner.pipeline
    request = pipe.check.run(ctx, planner.query(*endpoints, seed=6))
    found = pipe.search.run(ctx, request)
    path = pipe.optimize.run(ctx, request, pipe.simplify.run(ctx, request, found))
    final = pipe.recheck.run(ctx, path)
    np.testing.assert_array_equal(found.raw_path, res.raw_path)
    np.testing.assert_array_equal(final.poses, res.smoothed_path)
    np.testing.assert_array_equal(pipe.time.run(ctx, final).positions, res.trajectory.positions)


class Fragile(CombinedObjective):
    """A user's objective with a bug: it divides by zero once it sees a pose beyond y = 2 m."""

    def motion_costs(self, poses, arc, margins, offsets):
        beyond = int(np.sum(poses[:, 1] > 2.0))
        if beyond:
            arc = arc * (1 / (beyond - beyond))                     # the bug: ZeroDivisionError
        return super().motion_costs(poses, arc, margins, offsets)


def test_an_exception_in_user_code_keeps_its_traceback(world, make_planner, endpoints):
    res = make_planner(world).plan(*endpoints, seed=1, objective=Fragile(0.1))
    assert res.error_code == PlanErrorCode.INTERNAL_ERROR and not res.success
    assert res.stage == "search"
    assert isinstance(res.exception, ZeroDivisionError)
    assert res.message.startswith("internal error in the search stage: ZeroDivisionError")
    frames = traceback.extract_tb(res.exception.__traceback__)
    assert frames[-1].name == "motion_costs" and frames[-1].filename == __file__      # where it happened
    assert "motion_costs" in res.traceback and "ZeroDivisionError" in res.traceback
    with pytest.raises(ZeroDivisionError):
        raise res.exception
    assert res.stats.state_checks > 0 and res.stats.total_time > 0   # the work done before is reported


def test_a_non_objective_is_a_clear_type_error(world, make_planner, endpoints):
    class LooksLikeOne:
        def state_cost(self, poses, margins):
            return np.ones(len(poses))
    with pytest.raises(TypeError, match="cdpr_planner.Objective"):
        make_planner(world).plan(*endpoints, seed=1, objective=LooksLikeOne())
    res = make_planner(world).plan(*endpoints, seed=1, objective="speed")
    assert res.error_code == PlanErrorCode.UNKNOWN_OBJECTIVE and "speed" in res.message


def test_the_registry_makes_a_user_objective_plannable_by_name(open_world, make_planner, endpoints):
    if "keep_out" not in objective_names():
        register_objective("keep_out", lambda eta: KeepOut())
    with pytest.raises(ValueError, match="already registered"):
        register_objective("keep_out", lambda eta: KeepOut())
    assert isinstance(make_objective("keep_out"), KeepOut)
    by_name = make_planner(open_world).plan(*endpoints, seed=2, objective="keep_out")
    by_object = make_planner(open_world).plan(*endpoints, seed=2, objective=KeepOut())
    assert by_name.success and by_name.stats.objective == "keep_out"
    np.testing.assert_array_equal(by_name.raw_path, by_object.raw_path)


def test_compiled_forms_are_declared_once():
    """The built-ins' compiled forms are their weights; a subclass that costs differently has none."""
    forms = {n: make_objective(n, 0.1).compiled() for n in ("combined", "capacity", "dexterity", "length")}
    assert [(f.capacity_weight, f.dexterity_weight, f.gamma_max, f.length_weight) for f in forms.values()] == \
        [(1.0, 1.0, 2.0, 0.1), (1.0, 0.0, 1.0, 0.1), (0.0, 1.0, 1.0, 0.1), (0.0, 0.0, 0.0, 1.0)]
    assert Fragile(0.1).compiled() is None and KeepOut().compiled() is None
    # the numpy cost of a built-in is its compiled formula
    arc = np.linspace(0.0, 0.3, 7)
    c, d = np.linspace(0.1, 0.7, 7), np.linspace(0.9, 0.2, 7)
    f = forms["capacity"]
    g = np.clip(f.gamma_max - (f.capacity_weight * c + f.dexterity_weight * d), 0.0, None)
    expect = float(np.sum(0.5 * (g[1:] + g[:-1]) * np.diff(arc))) + f.length_weight * 0.3
    assert math.isclose(make_objective("capacity").motion_cost(np.zeros((7, 7)), arc, StateMargins(c, d)), expect,
                        rel_tol=1e-12)


def test_progress_names_the_stages_and_counts_solutions(world, make_planner, endpoints):
    seen = []
    res = make_planner(world, anytime=True, max_iterations=400, time_limit=30.0).plan(*endpoints, seed=3,
                                                                                       progress=seen.append)
    assert res.success, res.message
    stages = [d["stage"] for d in seen]
    order = [s for i, s in enumerate(stages) if i == 0 or s != stages[i - 1]]
    # (the search reports every 0.5 s: none when it took less, as on an idle machine)
    assert order[-5:] == ["simplify", "optimize", "recheck", "time", "stats"] and order[:-5] in ([], ["search"])
    assert seen[-1].get("done") is True and not any(d.get("done") for d in seen[:-1])
    last = seen[-1]
    assert last["iterations"] == res.stats.iterations and last["best_cost"] == pytest.approx(res.stats.best_cost)
    assert last["solutions_found"] >= 1
    elapsed = [d["elapsed"] for d in seen]
    assert elapsed == sorted(elapsed)
    costs = [d["best_cost"] for d in seen]
    assert all(b <= a for a, b in zip(costs, costs[1:]))
    assert set(STAGES) >= set(stages)
    # a refused request reports nothing
    quiet = []
    bad = make_planner(world).plan(endpoints[0], np.array([np.nan] * 7), seed=1, progress=quiet.append)
    assert bad.error_code == PlanErrorCode.MALFORMED_REQUEST and quiet == []
