"""AFG-RRT* on the analytic toy world: success, tree invariants, reproducibility, preferences."""
import math

import numpy as np
import pytest

from cdpr_planner import PlanErrorCode, StateMargins, make_objective
from cdpr_planner.transition import edge_fractions, interpolate
from cdpr_planner.tree import Tree


def _edge_cost_oracle(world, obj, a, b, resolution=0.01, w=0.25):
    """Edge cost recomputed from the analytic field (independent of the planner's caches)."""
    fr, length = edge_fractions(a, b, resolution, w)
    poses = interpolate(a, b, fr)
    ms = world.margins(poses)
    return obj.motion_cost(poses, fr * length, StateMargins(ms.capacity, ms.dexterity))


def test_finds_a_valid_path_and_tree_costs_are_consistent(world, make_planner, endpoints):
    start, goal = endpoints
    res = make_planner(world).plan(start, goal, seed=7)
    assert res.success and res.error_code == PlanErrorCode.SUCCESS, res.message
    assert np.array_equal(res.raw_path[0], start) and np.allclose(res.raw_path[-1], goal)
    tree = res.tree
    obj = make_objective("combined", 0.1)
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
    original = Tree.reparent

    def spy(self, node, new_parent, new_cost, *args):
        changes.append(new_cost - self.cost[node])
        original(self, node, new_parent, new_cost, *args)
    monkeypatch.setattr(Tree, "reparent", spy)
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
    the same seed (asserted); they differ in how they connect it. Summed over the seeds, the
    `combined` path must have the lower combined cost (recomputed from the analytic field, an
    oracle independent of the planner's caches) and the higher mean γ. Per seed they may tie,
    and the `length` run is not reliably shorter: after 1200 iterations RRT* is far from its
    asymptotic optimum (seen: ±1.5 cm either way), so length is not asserted.
    """
    class Band(world_cls):
        def capacity(self, poses):
            p = np.atleast_2d(poses)
            return 0.1 + 0.5 / (1.0 + np.exp(-(p[:, 0] - 2.2) / 0.15))

    band = Band(centre=(10.0, 10.0, 10.0))
    obj = make_objective("combined", 0.1)

    def mean_gamma(path):
        fr_paths = [interpolate(a, b, edge_fractions(a, b, 0.005, 0.25)[0]) for a, b in zip(path[:-1], path[1:])]
        pts = np.concatenate(fr_paths)
        m = band.margins(pts)
        return float(np.mean(m.capacity + m.dexterity))

    def combined_cost(path):
        return sum(_edge_cost_oracle(band, obj, a, b) for a, b in zip(path[:-1], path[1:]))

    cost_gain, gamma_gain = 0.0, 0.0
    for seed in (1, 2, 6):
        runs = {}
        for name in ("combined", "length"):
            runs[name] = make_planner(band, anytime=True, max_iterations=1200, time_limit=60.0, objective=name,
                                      neighbor_radius=0.6, sampler="uniform", uniform_goal_bias=0.1,
                                      min_step=0.02,   # the seeds' tree (with 0.04 all three tie)
                                      ).plan(*endpoints, seed=seed)
            assert runs[name].success
        assert np.array_equal(runs["combined"].tree.poses, runs["length"].tree.poses)
        pc, pl = runs["combined"].raw_path, runs["length"].raw_path
        assert math.isclose(runs["combined"].stats.best_cost, combined_cost(pc), rel_tol=1e-9)
        cost_gain += combined_cost(pl) - combined_cost(pc)
        gamma_gain += mean_gamma(pc) - mean_gamma(pl)
    assert cost_gain > 1e-3
    assert gamma_gain > 0.0


def test_uniform_sampler_also_plans(world, make_planner, endpoints):
    res = make_planner(world, sampler="uniform", max_iterations=6000).plan(*endpoints, seed=2)
    assert res.success, res.message


def test_full_rotation_mode_plans_with_a_yawed_goal(world, make_planner, endpoints):
    start, goal = endpoints
    goal[3:] = [0.0, 0.0, math.sin(0.2), math.cos(0.2)]
    res = make_planner(world, rotation_mode="full").plan(start, goal, seed=1)
    assert res.success, res.message
    assert np.allclose(np.linalg.norm(res.smoothed_path[:, 3:], axis=1), 1.0)


class _PlateWorld:
    """A 2 cm plate across the frame at y = 2 with a window at x ∈ [0.9, 1.5], z < 0.8.

    Most planner steps (2–30 cm) jump over the plate with both end states valid, so only the
    motion check sees the crossing: the case lazy motion checking must repair by pruning.
    Exact oracles: a state is inside the plate slab; a segment crosses the plane y = 2 at
    one point, which must lie in the window.
    """

    def __init__(self):
        self.margins = SphereWorldMargins()

    @staticmethod
    def _in_window(p):
        return (p[..., 0] > 0.9) & (p[..., 0] < 1.5) & (p[..., 2] < 0.8)

    def state_valid(self, poses):
        p = np.atleast_2d(poses)[:, :3]
        return (np.abs(p[:, 1] - 2.0) > 0.01) | self._in_window(p)

    def motion_valid(self, a, b):
        a, b = np.asarray(a, float)[:3], np.asarray(b, float)[:3]
        ends_ok = bool(self.state_valid(a[None])[0] and self.state_valid(b[None])[0])
        lo, hi = 1.99, 2.01
        if not ends_ok:
            return False
        if max(a[1], b[1]) < lo or min(a[1], b[1]) > hi:
            return True
        # the part of the segment inside the slab must stay in the window (convex: check its ends)
        d = b[1] - a[1]
        if abs(d) < 1e-12:
            return bool(self._in_window(a))
        t0, t1 = sorted(((lo - a[1]) / d, (hi - a[1]) / d))
        t0, t1 = max(t0, 0.0), min(t1, 1.0)
        return bool(self._in_window(a + t0 * (b - a)) and self._in_window(a + t1 * (b - a)))


class SphereWorldMargins:
    def __call__(self, poses):
        from types import SimpleNamespace
        p = np.atleast_2d(poses)
        cap = 0.3 + 0.1 * np.cos(p[:, 0])
        dex = 0.5 + 0.1 * np.cos(p[:, 2])
        return SimpleNamespace(capacity=cap, dexterity=dex, capacity_raw=cap * 40.0,
                               global_index=cap + dex, wrench_feasible=cap >= 0)


def test_lazy_motion_checks_prune_bad_edges_and_return_valid_paths(robot, endpoints, monkeypatch):
    from cdpr_planner import AfgRrtStar, PlannerConfig
    world = _PlateWorld()
    pruned = []
    original = Tree.prune

    def spy(self, node):
        pruned.append(node)
        original(self, node)
    monkeypatch.setattr(Tree, "prune", spy)
    for lazy in (True, False):
        for seed in (1, 3):
            res = AfgRrtStar(robot, None, PlannerConfig(lazy_motion_checks=lazy, max_iterations=5000),
                             state_validity=world.state_valid, motion_validity=world.motion_valid,
                             margin_function=world.margins).plan(*endpoints, seed=seed)
            assert res.success, res.message
            for path in (res.raw_path, res.smoothed_path):
                assert all(world.motion_valid(a, b) for a, b in zip(path[:-1], path[1:]))
            assert np.all(world.state_valid(res.tree.poses))
            # the snapshot is a tree of live nodes: every node reaches the root, no dangling parent
            par = res.tree.parents
            assert par[0] == -1 and np.all((par[1:] >= 0) & (par[1:] < par.size))
            for k in range(1, par.size):
                j, d = k, 0
                while j != 0 and d <= par.size:
                    j, d = par[j], d + 1
                assert j == 0
            gi = res.tree.goal_index
            assert np.array_equal(res.tree.poses[gi], res.raw_path[-1])
        if lazy:
            assert pruned, "lazy mode never met a bad edge: the world does not test the repair"
        else:
            assert len(pruned) == n_lazy
        n_lazy = len(pruned)
    # anytime + lazy: rewiring after the first solution never breaks the accepted goal path
    res = AfgRrtStar(robot, None, PlannerConfig(anytime=True, max_iterations=1500, time_limit=30.0),
                     state_validity=world.state_valid, motion_validity=world.motion_valid,
                     margin_function=world.margins).plan(*endpoints, seed=1)
    assert res.success and res.tree.rewires > 0, res.message
    assert all(world.motion_valid(a, b) for a, b in zip(res.raw_path[:-1], res.raw_path[1:]))
