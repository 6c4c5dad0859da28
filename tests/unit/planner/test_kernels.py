"""The planner's compiled bookkeeping (:mod:`cdpr_planner.kernels`) against the numpy code it
twins: the pose metric, the transition law, the star of candidate edges (samples, layout, the
margin test and every objective's costs, a custom objective through its own ``edge_costs``),
and a whole seeded plan, which must grow the same tree (same parents, poses to 1e-12)."""
from __future__ import annotations

import numpy as np
import pytest

from cdpr_planner import AfgRrtStar, PlannerConfig, kernels
from cdpr_planner.objectives import CombinedObjective, make_objective
from cdpr_planner.transition import pose_distance, transition
from cdpr_planner.tree import Tree
from cdpr_planner.validity import ValidityModel

pytestmark = pytest.mark.skipif(not kernels.AVAILABLE, reason="numba not installed or CDPR_PLANNER_JIT=0")


@pytest.fixture
def numpy_path(monkeypatch):
    """Run the body's ``with numpy_path():`` part on the numpy code."""
    class Switch:
        def __enter__(self):
            monkeypatch.setattr(kernels, "use_jit", False)

        def __exit__(self, *exc):
            monkeypatch.setattr(kernels, "use_jit", True)
    return Switch


def _poses(rng, n, tilt=0.3):
    p = np.empty((n, 7))
    p[:, :3] = rng.uniform([0.2, 0.2, 0.05], [3.4, 4.0, 2.5], (n, 3))
    axis = rng.normal(size=(n, 3))
    axis[: n // 2, :2] = 0.0                       # half of them yaw-only
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    ang = rng.uniform(-np.pi, np.pi, n) * np.where(np.arange(n) < n // 2, 1.0, tilt)
    p[:, 3:6] = np.sin(ang / 2)[:, None] * axis
    p[:, 6] = np.cos(ang / 2)
    p[rng.random(n) < 0.3, 3:] *= -1.0             # both signs of the same rotation
    return p


def test_pose_metric_and_pruned_nodes(numpy_path):
    rng = np.random.default_rng(3)
    tree = Tree(capacity=8)                        # grows past its first capacity
    for p in _poses(rng, 40):
        tree.add(p, tree.n - 1, 0.0, 0.5, 0.5, True)
    tree.prune(30)                                 # nodes 30..39 go
    q = _poses(rng, 1)[0]
    fast = tree.distances(q, 0.25)
    with numpy_path():
        ref = tree.distances(q, 0.25)
    assert np.isinf(fast[30:]).all() and np.isinf(ref[30:]).all()
    np.testing.assert_allclose(fast[:30], ref[:30], rtol=0, atol=1e-12)
    np.testing.assert_allclose(fast[:30], pose_distance(tree.poses[:30], q, 0.25), rtol=0, atol=1e-12)
    # the same pose (q and −q) is at distance 0
    tree.add(q, 0, 0.0, 0.5, 0.5, True)
    tree.add(np.concatenate([q[:3], -q[3:]]), 0, 0.0, 0.5, 0.5, True)
    assert np.all(tree.distances(q, 0.25)[-2:] < 1e-7)


@pytest.mark.parametrize("lam", [0.0, 0.05, 0.37, 1.0])
def test_transition(lam):
    rng = np.random.default_rng(4)
    a, b = _poses(rng, 2)
    np.testing.assert_allclose(kernels.transition(a, b, lam), transition(a, b, lam), rtol=0, atol=1e-12)
    # a tiny rotation takes the linear weights of slerp's small-angle branch
    c = a.copy()
    c[:3] += 0.1
    np.testing.assert_allclose(kernels.transition(a, c, lam), transition(a, c, lam), rtol=0, atol=1e-12)


class _Margins:
    """A smooth analytic margin field (γC may go negative, so some edges fail)."""

    def __call__(self, poses):
        p = np.atleast_2d(poses)
        from types import SimpleNamespace
        cap = 0.3 * np.sin(2.0 * p[:, 0]) + 0.2 * np.cos(p[:, 1]) + 0.05 * p[:, 5]
        dex = 0.4 + 0.1 * np.cos(3.0 * p[:, 2]) * p[:, 6]
        return SimpleNamespace(capacity=cap, dexterity=dex)


class _Custom(CombinedObjective):
    """A subclass: the kernel must not cost it itself, its own ``edge_costs`` decides."""

    def edge_costs(self, arc, capacity, dexterity, offsets):
        return super().edge_costs(arc, capacity, dexterity, offsets) * 3.0 + 1.0


@pytest.mark.parametrize("objective", [None, "combined", "capacity", "dexterity", "length", "custom"])
def test_star_edges(numpy_path, objective):
    rng = np.random.default_rng(5)
    obj = _Custom(0.1) if objective == "custom" else (make_objective(objective) if objective else None)
    target = _poses(rng, 1)[0]
    # the threshold just under γC at the target: edges from below it fail, the others pass
    vm = ValidityModel(np.zeros(3), np.full(3, 5.0), lambda p: np.ones(len(p), bool), lambda a, b: True,
                       _Margins(), capacity_threshold=float(_Margins()(target).capacity[0]) - 0.005,
                       edge_resolution=0.01)
    sources = target + np.concatenate([rng.normal(0, 0.06, (9, 3)), np.zeros((9, 4))], axis=1)
    sources[:, 3:] = _poses(rng, 9, tilt=0.2)[:, 3:]
    sources[0] = target                              # a zero-length edge
    sources[1, :3] = target[:3] + 1e-5               # shorter than the resolution: no inner sample
    m = _Margins()(sources)
    extra = _poses(rng, 3)
    fast = vm.star_edges(sources, m.capacity, m.dexterity, target, extra=extra, objective=obj)
    with numpy_path():
        ref = vm.star_edges(sources, m.capacity, m.dexterity, target, extra=extra, objective=obj)
    assert fast[:2] == pytest.approx(ref[:2], abs=1e-12)
    for k in range(2):
        np.testing.assert_allclose(fast[3][k], ref[3][k], rtol=0, atol=1e-12)
    assert len(fast[2]) == len(ref[2]) == 9
    oks = [e.margins_ok for e in ref[2]]
    assert any(oks) and not all(oks)                 # both outcomes are exercised
    for e, r in zip(fast[2], ref[2]):
        assert e.margins_ok == r.margins_ok and e.length == pytest.approx(r.length, abs=1e-15)
        for name in ("arc", "capacity", "dexterity"):
            np.testing.assert_allclose(getattr(e, name), getattr(r, name), rtol=0, atol=1e-12)
        if obj is None or not r.margins_ok:
            assert np.isnan(e.cost) and np.isnan(r.cost)
        else:
            assert e.cost == pytest.approx(r.cost, rel=1e-12, abs=1e-14)
            one = np.array([0, r.arc.size])                   # the edge alone, through the objective
            assert e.cost == pytest.approx(obj.edge_costs(r.arc, r.capacity, r.dexterity, one)[0], rel=1e-12)


S = np.array([1.8, 0.4, 0.1, 0.0, 0.0, 0.0, 1.0])
G = np.array([1.8, 3.6, 0.1, 0.0, 0.0, 0.0, 1.0])


def _same_tree(fast, ref):
    assert fast.success and ref.success, (fast.message, ref.message)
    assert fast.stats.iterations == ref.stats.iterations
    assert np.array_equal(fast.tree.parents, ref.tree.parents)
    np.testing.assert_allclose(fast.tree.poses, ref.tree.poses, rtol=0, atol=1e-12)
    np.testing.assert_allclose(fast.tree.costs, ref.tree.costs, rtol=1e-12)


def test_a_seeded_plan_grows_the_same_tree(numpy_path, world, make_planner):
    fast = make_planner(world).plan(S, G, seed=7)
    with numpy_path():
        ref = make_planner(world).plan(S, G, seed=7)
    _same_tree(fast, ref)


def test_the_default_scenario_grows_the_same_tree(numpy_path, robot):
    from cdpr_model import Scene
    scene = Scene.load("icra2021", robot)
    cfg = PlannerConfig(optimize=False)
    fast = AfgRrtStar(robot, scene, cfg).plan(scene.start, scene.goal, seed=3)
    with numpy_path():
        ref = AfgRrtStar(robot, scene, cfg).plan(scene.start, scene.goal, seed=3)
    _same_tree(fast, ref)
    np.testing.assert_allclose(fast.smoothed_path, ref.smoothed_path, rtol=0, atol=1e-9)


@pytest.mark.parametrize("mode", ["paper", "sphere"])
@pytest.mark.parametrize("rotation", ["yaw", "full"])
def test_afg_candidates_are_the_numpy_samplers(numpy_path, mode, rotation):
    from cdpr_planner.samplers import AfgSampler
    cfg = PlannerConfig(direction_mode=mode, rotation_mode=rotation)
    lo, hi = np.zeros(3), np.array([3.7, 4.2, 2.8])
    fast = AfgSampler(lo, hi, G, cfg, np.random.default_rng(9)).draw_with_centres(200)
    with numpy_path():
        ref = AfgSampler(lo, hi, G, cfg, np.random.default_rng(9)).draw_with_centres(200)
    np.testing.assert_array_equal(fast[1], ref[1])
    np.testing.assert_array_equal(fast[2], ref[2])
    assert 0 < ref[2].sum() < 200                     # goal and uniform centres both drawn
    np.testing.assert_allclose(fast[0], ref[0], rtol=0, atol=1e-12)


def test_a_length_that_is_not_finite_takes_the_numpy_path():
    rng = np.random.default_rng(6)
    src = _poses(rng, 3)
    for bad in (np.nan, np.inf, -1.0):
        assert kernels.edge_samples(src, src[0], np.array([0.05, bad, 0.02]), 0.01) is None
    pts, nseg, inner = kernels.edge_samples(src, src[0], np.array([0.05, 0.0, 0.021]), 0.01)
    assert nseg.tolist() == [5, 1, 3] and inner.tolist() == [4, 0, 2] and pts.shape == (6, 7)
