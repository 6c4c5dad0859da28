"""The planner's two backends (:mod:`cdpr_planner.backend`): the compiled one (numba,
:mod:`cdpr_planner.kernels`) against the numpy oracle it twins — the motion model's scalar twin
(:func:`cdpr_model.rotations.pose_motion_into`, compiled and plain), the pose metric, the
transition law, the star of candidate edges (samples, layout, the margin test and every
objective's costs, a custom objective through its own ``motion_costs``, with the poses), the AFG
candidates, and a whole seeded plan, which must grow the same tree (same parents, poses to
1e-12). The switch itself: chosen once, taken by the objects when they are built."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cdpr_model.rotations import pose_motion, pose_motion_into
from cdpr_planner import AfgRrtStar, PlannerConfig, backend
from cdpr_planner.interfaces import StateMargins
from cdpr_planner.objectives import CombinedObjective, make_objective
from cdpr_planner.transition import pose_distance, transition
from cdpr_planner.tree import Tree
from cdpr_planner.validity import ValidityModel

REPO = Path(__file__).resolve().parents[3]
needs_numba = pytest.mark.skipif(not backend.AVAILABLE, reason="numba not installed or CDPR_PLANNER_JIT=0")


@pytest.fixture
def numpy_path():
    """Objects built in the body's ``with numpy_path():`` part take the numpy backend."""
    return lambda: backend.using("numpy")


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


def test_the_motion_model_and_its_scalar_twin():
    """pose_motion (numpy) against pose_motion_into, plain Python and compiled, on random motions
    (tilted and yaw-only, both quaternion signs, a tiny rotation: slerp's linear branch)."""
    rng = np.random.default_rng(2)
    a, b = _poses(rng, 60), _poses(rng, 60)
    b[:5, 3:] = a[:5, 3:] + 1e-12                   # (almost) no rotation
    b[:5, 3:] /= np.linalg.norm(b[:5, 3:], axis=1, keepdims=True)
    t = rng.uniform(0.0, 1.0, 60)
    t[:3] = [0.0, 1.0, 0.5]
    ref = pose_motion(a, b, t)                       # row-wise
    plain = np.empty((60, 7))
    for k in range(60):
        pose_motion_into(a[k], b[k], float(t[k]), plain[k])
    np.testing.assert_allclose(plain, ref, rtol=0, atol=1e-12)
    np.testing.assert_allclose(ref[:, 0], a[:, 0] + t * (b[:, 0] - a[:, 0]), rtol=0, atol=1e-15)
    assert np.allclose(np.linalg.norm(ref[:, 3:], axis=1), 1.0, atol=1e-12)
    # the shapes agree: one motion at many fractions, one pose, every fraction of every motion
    np.testing.assert_array_equal(pose_motion(a[7], b[7], t[:9]), np.stack([pose_motion(a[7], b[7], x) for x in t[:9]]))
    from cdpr_model.rotations import interpolate_poses
    np.testing.assert_array_equal(interpolate_poses(a[:4], b[:4], t[:5])[2], pose_motion(a[2], b[2], t[:5]))
    if backend.AVAILABLE:
        compiled = np.empty((60, 7))
        for k in range(60):
            compiled[k] = backend.NumbaBackend().transition(a[k], b[k], float(t[k]))
        np.testing.assert_allclose(compiled, ref, rtol=0, atol=1e-12)


@needs_numba
def test_pose_metric_and_pruned_nodes(numpy_path):
    rng = np.random.default_rng(3)
    trees = []
    for _ in range(2):
        with numpy_path() if trees else backend.using("numba"):
            tree = Tree(capacity=8)                 # grows past its first capacity
        for p in _poses(np.random.default_rng(30), 40):
            tree.add(p, tree.n - 1, 0.0, 0.5, 0.5, True)
        tree.prune(30)                              # nodes 30..39 go
        trees.append(tree)
    assert trees[0].backend.name == "numba" and trees[1].backend.name == "numpy"
    tree = trees[0]
    q = _poses(rng, 1)[0]
    fast = tree.distances(q, 0.25)
    ref = trees[1].distances(q, 0.25)
    assert np.isinf(fast[30:]).all() and np.isinf(ref[30:]).all()
    np.testing.assert_allclose(fast[:30], ref[:30], rtol=0, atol=1e-12)
    np.testing.assert_allclose(fast[:30], pose_distance(tree.poses[:30], q, 0.25), rtol=0, atol=1e-12)
    # the same pose (q and −q) is at distance 0
    tree.add(q, 0, 0.0, 0.5, 0.5, True)
    tree.add(np.concatenate([q[:3], -q[3:]]), 0, 0.0, 0.5, 0.5, True)
    assert np.all(tree.distances(q, 0.25)[-2:] < 1e-7)


@needs_numba
@pytest.mark.parametrize("lam", [0.0, 0.05, 0.37, 1.0])
def test_transition(lam):
    rng = np.random.default_rng(4)
    a, b = _poses(rng, 2)
    fast = backend.NumbaBackend()
    np.testing.assert_allclose(fast.transition(a, b, lam), transition(a, b, lam), rtol=0, atol=1e-12)
    # a tiny rotation takes the linear weights of slerp's small-angle branch
    c = a.copy()
    c[:3] += 0.1
    np.testing.assert_allclose(fast.transition(a, c, lam), transition(a, c, lam), rtol=0, atol=1e-12)


class _Margins:
    """A smooth analytic margin field (γC may go negative, so some edges fail)."""

    def __call__(self, poses):
        p = np.atleast_2d(poses)
        from types import SimpleNamespace
        cap = 0.3 * np.sin(2.0 * p[:, 0]) + 0.2 * np.cos(p[:, 1]) + 0.05 * p[:, 5]
        dex = 0.4 + 0.1 * np.cos(3.0 * p[:, 2]) * p[:, 6]
        return SimpleNamespace(capacity=cap, dexterity=dex)


class _Custom(CombinedObjective):
    """A subclass: the kernel must not cost it itself, its own ``motion_costs`` decides."""

    def motion_costs(self, poses, arc, margins, offsets):
        return super().motion_costs(poses, arc, margins, offsets) * 3.0 + 1.0


class _Heights(CombinedObjective):
    """A pose-aware cost (the platform's height along the motion): it must see the edge's poses."""

    def motion_cost(self, poses, arc, margins):
        z = poses[:, 2]
        return float(np.sum(0.5 * (z[1:] + z[:-1]) * np.diff(arc))) + 0.1 * float(arc[-1] - arc[0])

    def motion_costs(self, poses, arc, margins, offsets):
        return np.array([self.motion_cost(poses[a:b], arc[a:b], None) for a, b in zip(offsets[:-1], offsets[1:])])


@needs_numba
@pytest.mark.parametrize("objective", [None, "combined", "capacity", "dexterity", "length", "custom", "heights"])
def test_star_edges(numpy_path, objective):
    rng = np.random.default_rng(5)
    obj = {"custom": _Custom(0.1), "heights": _Heights(0.1)}.get(objective) or (
        make_objective(objective) if objective else None)
    target = _poses(rng, 1)[0]
    # the threshold just under γC at the target: edges from below it fail, the others pass
    vms = []
    for name in ("numba", "numpy"):
        with backend.using(name):
            vms.append(ValidityModel(np.zeros(3), np.full(3, 5.0), lambda p: np.ones(len(p), bool),
                                     lambda a, b: True, _Margins(),
                                     capacity_threshold=float(_Margins()(target).capacity[0]) - 0.005,
                                     edge_resolution=0.01))
    sources = target + np.concatenate([rng.normal(0, 0.06, (9, 3)), np.zeros((9, 4))], axis=1)
    sources[:, 3:] = _poses(rng, 9, tilt=0.2)[:, 3:]
    sources[0] = target                              # a zero-length edge
    sources[1, :3] = target[:3] + 1e-5               # shorter than the resolution: no inner sample
    m = _Margins()(sources)
    extra = _poses(rng, 3)
    fast = vms[0].star_edges(sources, m.capacity, m.dexterity, target, extra=extra, objective=obj, poses=True)
    ref = vms[1].star_edges(sources, m.capacity, m.dexterity, target, extra=extra, objective=obj, poses=True)
    assert fast[:2] == pytest.approx(ref[:2], abs=1e-12)
    for k in range(2):
        np.testing.assert_allclose(fast[3][k], ref[3][k], rtol=0, atol=1e-12)
    assert len(fast[2]) == len(ref[2]) == 9
    oks = [e.margins_ok for e in ref[2]]
    assert any(oks) and not all(oks)                 # both outcomes are exercised
    for j, (e, r) in enumerate(zip(fast[2], ref[2])):
        assert e.margins_ok == r.margins_ok and e.length == pytest.approx(r.length, abs=1e-15)
        for name in ("arc", "capacity", "dexterity", "poses"):
            np.testing.assert_allclose(getattr(e, name), getattr(r, name), rtol=0, atol=1e-12)
        # the samples are the motion source j -> target (the one motion model)
        np.testing.assert_array_equal(r.poses[0], sources[j])
        np.testing.assert_array_equal(r.poses[-1], target)
        inner = r.arc[1:-1] / r.arc[-1] if r.arc.size > 2 else np.empty(0)
        np.testing.assert_allclose(r.poses[1:-1], pose_motion(sources[j], target, inner).reshape(-1, 7),
                                   rtol=0, atol=1e-12)
        if obj is None or not r.margins_ok:
            assert np.isnan(e.cost) and np.isnan(r.cost)
        else:
            assert e.cost == pytest.approx(r.cost, rel=1e-12, abs=1e-14)
            one = np.array([0, r.arc.size])                   # the edge alone, through the objective
            assert e.cost == pytest.approx(obj.motion_costs(r.poses, r.arc, StateMargins(r.capacity, r.dexterity),
                                                            one)[0], rel=1e-12)


S = np.array([1.8, 0.4, 0.1, 0.0, 0.0, 0.0, 1.0])
G = np.array([1.8, 3.6, 0.1, 0.0, 0.0, 0.0, 1.0])


def _same_tree(fast, ref):
    assert fast.success and ref.success, (fast.message, ref.message)
    assert fast.stats.iterations == ref.stats.iterations
    assert np.array_equal(fast.tree.parents, ref.tree.parents)
    np.testing.assert_allclose(fast.tree.poses, ref.tree.poses, rtol=0, atol=1e-12)
    np.testing.assert_allclose(fast.tree.costs, ref.tree.costs, rtol=1e-12)


@needs_numba
def test_a_seeded_plan_grows_the_same_tree(numpy_path, world, make_planner):
    fast = make_planner(world).plan(S, G, seed=7)
    with numpy_path():
        ref = make_planner(world).plan(S, G, seed=7)
    _same_tree(fast, ref)


@needs_numba
def test_the_default_scenario_grows_the_same_tree(numpy_path, robot):
    from cdpr_model import Scene
    scene = Scene.load("icra2021", robot)
    cfg = PlannerConfig(optimize=False)
    fast = AfgRrtStar(robot, scene, cfg).plan(scene.start, scene.goal, seed=3)
    with numpy_path():
        ref = AfgRrtStar(robot, scene, cfg).plan(scene.start, scene.goal, seed=3)
    _same_tree(fast, ref)
    np.testing.assert_allclose(fast.smoothed_path, ref.smoothed_path, rtol=0, atol=1e-9)


@needs_numba
@pytest.mark.parametrize("mode", ["paper", "sphere"])
@pytest.mark.parametrize("rotation", ["yaw", "full"])
def test_afg_candidates_are_the_numpy_samplers(numpy_path, mode, rotation):
    from cdpr_planner.samplers import AfgSampler
    cfg = PlannerConfig(direction_mode=mode, rotation_mode=rotation)
    lo, hi = np.zeros(3), np.array([3.7, 4.2, 2.8])
    fast = AfgSampler(lo, hi, G, cfg, np.random.default_rng(9), backend.NumbaBackend()).draw_with_centres(200)
    with numpy_path():
        ref = AfgSampler(lo, hi, G, cfg, np.random.default_rng(9)).draw_with_centres(200)
    np.testing.assert_array_equal(fast[1], ref[1])
    np.testing.assert_array_equal(fast[2], ref[2])
    assert 0 < ref[2].sum() < 200                     # goal and uniform centres both drawn
    np.testing.assert_allclose(fast[0], ref[0], rtol=0, atol=1e-12)


@needs_numba
def test_a_length_that_is_not_finite_takes_the_numpy_path():
    """The numba star falls back to the numpy code for lengths that are not finite numbers (the
    same answer either way), and lays out edges of 5, 1 and 3 segments as the numpy code does."""
    rng = np.random.default_rng(6)
    src = _poses(rng, 3)
    margins = lambda p: (np.full(len(p), 0.5), np.full(len(p), 0.4))   # noqa: E731
    fast, ref = backend.NumbaBackend(), backend.NumpyBackend()
    for bad in (np.nan, np.inf, -1.0):
        lengths = np.array([0.05, bad, 0.02])
        outcomes = []
        for b in (fast, ref):
            try:
                with np.errstate(invalid="ignore"):
                    outcomes.append(b.star(src, np.ones(3), np.ones(3), src[0], lengths, 0.01, margins, None, 0.0,
                                           None).offsets.tolist())
            except ValueError as exc:            # numpy cannot lay out a negative count either
                outcomes.append(type(exc).__name__)
        assert outcomes[0] == outcomes[1]
    lay = fast.star(src, np.ones(3), np.ones(3), src[0], np.array([0.05, 0.0, 0.021]), 0.01, margins, None, 0.0,
                    make_objective("length").compiled())
    assert lay.inner.tolist() == [4, 0, 2] and lay.samples.shape == (6, 7) and lay.offsets.tolist() == [0, 6, 8, 12]
    np.testing.assert_allclose(lay.costs, [0.05, 0.0, 0.021], rtol=0, atol=1e-15)


def test_the_backend_is_chosen_once():
    """select/using change what objects built afterwards take; CDPR_PLANNER_JIT=0 in the
    environment selects numpy at import; an unknown name is an error."""
    with backend.using("numpy"):
        vm = ValidityModel(np.zeros(3), np.ones(3), lambda p: np.ones(len(p), bool), lambda a, b: True, _Margins())
        assert backend.current().name == "numpy"
    assert vm.backend.name == "numpy"                    # kept after the switch went back
    assert backend.current().name == ("numba" if backend.AVAILABLE else "numpy")
    with pytest.raises(ValueError, match="unknown planner backend"):
        backend.select("cuda")
    code = "from cdpr_planner import backend; print(backend.AVAILABLE, backend.current().name)"
    env = {"CDPR_PLANNER_JIT": "0", "PYTHONPATH": f"{REPO}/src/cdpr_model:{REPO}/src/cdpr_planner",
           "PATH": "/usr/bin:/bin"}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["False", "numpy"]
