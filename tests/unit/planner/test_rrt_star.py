"""AFG-RRT* on the analytic toy world: success, tree invariants, reproducibility, preferences."""
import math

import numpy as np
import pytest

from cdpr_planner import Objective, PlanErrorCode
from cdpr_planner import rrt_star as rrt_mod
from cdpr_planner.transition import edge_fractions, interpolate


def _edge_cost_oracle(world, obj, a, b, resolution=0.01, w=0.25):
    """Edge cost recomputed from the analytic field (independent of the planner's caches)."""
    fr, length = edge_fractions(a, b, resolution, w)
    ms = world.margins(interpolate(a, b, fr))
    return obj.edge_cost(fr * length, ms.capacity, ms.dexterity)


def test_finds_a_valid_path_and_tree_costs_are_consistent(world, make_planner, endpoints):
    start, goal = endpoints
    res = make_planner(world).plan(start, goal, seed=7)
    assert res.success and res.error_code == PlanErrorCode.SUCCESS, res.message
    assert np.array_equal(res.raw_path[0], start) and np.allclose(res.raw_path[-1], goal)
    tree = res.tree
    obj = Objective("combined", 0.1)
    # cost-to-come = parent's cost + independently recomputed edge cost, for every node
    for k in range(1, tree.poses.shape[0]):
        p = tree.parents[k]
        expect = tree.costs[p] + _edge_cost_oracle(world, obj, tree.poses[p], tree.poses[k])
        assert math.isclose(tree.costs[k], expect, rel_tol=1e-9, abs_tol=1e-12)
    # every raw edge is collision-free (exact segment distance) and wrench-feasible
    for a, b in zip(res.raw_path[:-1], res.raw_path[1:]):
        assert world.distance_to_segment(a, b) > world.limit
        fr, _ = edge_fractions(a, b, 0.002, 0.25)
        assert np.all(world.capacity(interpolate(a, b, fr)) >= 0)
    # the goal region was reached through a real connection
    assert res.stats.iterations >= 1 and res.stats.tree_size == tree.poses.shape[0]
    assert math.isclose(res.stats.best_cost, tree.costs[tree.goal_index])


def test_rewiring_never_increases_a_cost(world, make_planner, endpoints, monkeypatch):
    changes = []
    original = rrt_mod._Tree.reparent

    def spy(self, node, new_parent, new_cost):
        changes.append(new_cost - self.cost[node])
        original(self, node, new_parent, new_cost)
    monkeypatch.setattr(rrt_mod._Tree, "reparent", spy)
    res = make_planner(world, anytime=True, max_iterations=600, time_limit=20.0).plan(*endpoints, seed=3)
    assert res.success
    assert len(changes) > 0, "the anytime run should rewire at least once"
    assert max(changes) < 0


def test_anytime_improves_on_first_solution(world, make_planner, endpoints):
    first = make_planner(world).plan(*endpoints, seed=5)
    more = make_planner(world, anytime=True, max_iterations=1500, time_limit=30.0).plan(*endpoints, seed=5)
    assert first.success and more.success
    assert more.stats.best_cost <= first.stats.best_cost + 1e-12
    assert more.stats.iterations == 1500


def test_same_seed_is_bit_for_bit_reproducible(world, make_planner, endpoints):
    a = make_planner(world).plan(*endpoints, seed=42)
    b = make_planner(world).plan(*endpoints, seed=42)
    c = make_planner(world).plan(*endpoints, seed=43)
    assert a.success and b.success and c.success
    for name in ("raw_path", "smoothed_path"):
        assert np.array_equal(getattr(a, name), getattr(b, name))
    assert np.array_equal(a.trajectory.positions, b.trajectory.positions)
    assert np.array_equal(a.tree.poses, b.tree.poses)
    assert a.stats.iterations == b.stats.iterations
    assert not (a.raw_path.shape == c.raw_path.shape and np.array_equal(a.raw_path, c.raw_path))


def test_combined_objective_prefers_high_margin_paths(world_cls, make_planner, endpoints):
    """Toy field: γC is low on the straight line x = 1.8 and high for x > 2.2, no obstacle.

    RRT* places nodes by the metric only, so both objectives grow the very same node set from
    the same seed (asserted); they differ in how they connect it. The `combined` path must have
    a mean γ at least as high as the `length` path, and never be shorter (a trade-off, not a
    bug), with a strict gain on at least one seed.
    """
    class Band(world_cls):
        def capacity(self, poses):
            p = np.atleast_2d(poses)
            return 0.1 + 0.5 / (1.0 + np.exp(-(p[:, 0] - 2.2) / 0.15))

    band = Band(centre=(10.0, 10.0, 10.0))

    def mean_gamma(path):
        fr_paths = [interpolate(a, b, edge_fractions(a, b, 0.005, 0.25)[0]) for a, b in zip(path[:-1], path[1:])]
        pts = np.concatenate(fr_paths)
        m = band.margins(pts)
        return float(np.mean(m.capacity + m.dexterity))

    gains = []
    for seed in (1, 3):
        runs = {}
        for obj in ("combined", "length"):
            runs[obj] = make_planner(band, anytime=True, max_iterations=1200, time_limit=60.0, objective=obj,
                                     neighbor_radius=0.6, sampler="uniform", uniform_goal_bias=0.1
                                     ).plan(*endpoints, seed=seed)
            assert runs[obj].success
        assert np.array_equal(runs["combined"].tree.poses, runs["length"].tree.poses)
        g_c, g_l = mean_gamma(runs["combined"].raw_path), mean_gamma(runs["length"].raw_path)
        assert g_c >= g_l - 1e-9
        assert runs["combined"].stats.raw_path_length >= runs["length"].stats.raw_path_length - 1e-9
        gains.append(g_c - g_l)
    assert max(gains) > 1e-3


def test_uniform_sampler_also_plans(world, make_planner, endpoints):
    res = make_planner(world, sampler="uniform", max_iterations=6000).plan(*endpoints, seed=2)
    assert res.success, res.message


def test_full_rotation_mode_plans_with_a_yawed_goal(world, make_planner, endpoints):
    start, goal = endpoints
    goal[3:] = [0.0, 0.0, math.sin(0.2), math.cos(0.2)]
    res = make_planner(world, rotation_mode="full").plan(start, goal, seed=1)
    assert res.success, res.message
    assert np.allclose(np.linalg.norm(res.smoothed_path[:, 3:], axis=1), 1.0)
