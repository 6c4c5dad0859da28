"""The planner's seams (custom StateValidator / Objective / Sampler plugged in) and the path
optimizer (objectives shape the executed path; the exact check stays the last word)."""
import math

import numpy as np
import pytest

import path_recheck as pr
from cdpr_model import RobotModel
from cdpr_model.scene import Scene
from cdpr_planner import (AfgRrtStar, MotionValidator, Objective, PlanErrorCode, PlannerConfig, Sampler,
                          StateValidator, UniformSampler, make_objective)
from cdpr_planner.optimize import ClearanceProxy, optimize_path, path_measures
from cdpr_planner.transition import edge_fractions, interpolate


# ---------------------------------------------------------------------- seams on the toy world
class ForbiddenSlab:
    """A user's StateValidator: the sphere world's check plus a slab x < 1.55 m that is forbidden."""

    def __init__(self, world):
        self.world = world
        self.calls = 0

    def valid(self, poses):
        self.calls += 1
        return self.world.state_valid(poses) & (poses[:, 0] >= 1.55)


class SlabMotion:
    """A user's MotionValidator, batched: the world's exact segment test, and the slab (convex)."""

    def __init__(self, world):
        self.world = world

    def valid(self, starts, ends):
        free = self.world.distance_to_segment(starts, ends) > self.world.limit
        return free & (starts[:, 0] >= 1.55) & (ends[:, 0] >= 1.55)


class SquaredCapacityDeficit(Objective):
    """A user's Objective: ∫ ((1 − γC)² + 0.05) ds (a state-cost integral: additive, positive)."""

    name = "squared_capacity_deficit"

    def state_cost(self, poses, margins):
        return (1.0 - np.asarray(margins.capacity)) ** 2 + 0.05

    def lower_bound(self, length):
        return 0.05 * length


def _user_cost(arc, capacity):
    """The user's objective written out (the oracle of the tree costs)."""
    f = (1.0 - np.asarray(capacity)) ** 2 + 0.05
    return float(np.sum(0.5 * (f[1:] + f[:-1]) * np.diff(arc)))


def test_interfaces_are_runtime_checkable(world):
    assert isinstance(ForbiddenSlab(world), StateValidator)
    assert isinstance(SlabMotion(world), MotionValidator)
    assert not isinstance(world.state_valid, StateValidator)       # a bare callable is adapted instead
    sampler = UniformSampler(np.zeros(3), np.ones(3), np.array([0.5, 0.5, 0.5, 0, 0, 0, 1.0]),
                             PlannerConfig(), np.random.default_rng(0))
    assert isinstance(sampler, Sampler)
    with pytest.raises(TypeError):
        Objective()                                                # abstract: state_cost is required


def test_custom_state_validator_and_objective_plan(robot, world, endpoints):
    """A notebook-style validator and objective plug in: the path avoids the user's slab (checked
    by an independent dense scan) and every tree cost is the user's objective's cost."""
    sv, mv = ForbiddenSlab(world), SlabMotion(world)
    obj = SquaredCapacityDeficit()
    planner = AfgRrtStar(robot, None, PlannerConfig(), state_validator=sv, motion_validator=mv,
                         margin_function=world.margins)
    res = planner.plan(*endpoints, seed=3, objective=obj)
    assert res.success, res.message
    assert res.stats.objective == "squared_capacity_deficit"
    assert sv.calls > 0
    dense = pr.dense_samples(res.smoothed_path, 0.005)
    assert np.all(dense[:, 0] >= 1.55)
    assert np.all(np.linalg.norm(dense[:, :3] - world.centre, axis=1) > world.limit)
    tree = res.tree
    for k in range(1, tree.poses.shape[0]):
        a, b = tree.poses[tree.parents[k]], tree.poses[k]
        fr, length = edge_fractions(a, b, 0.01, 0.25)
        m = world.margins(interpolate(a, b, fr))
        expect = tree.costs[tree.parents[k]] + _user_cost(fr * length, m.capacity)
        assert math.isclose(tree.costs[k], expect, rel_tol=1e-9, abs_tol=1e-12)


def test_custom_sampler_factory_is_used(robot, world, endpoints):
    drawn = []

    def factory(lo, hi, goal, cfg, rng):
        inner = UniformSampler(lo, hi, goal, cfg.with_changes(uniform_goal_bias=0.2), rng)

        class Recording:
            def draw(self, n):
                out = inner.draw(n)
                drawn.append(out)
                return out
        return Recording()

    res = AfgRrtStar(robot, None, PlannerConfig(max_iterations=6000), state_validity=world.state_valid,
                     motion_validity=world.motion_valid, margin_function=world.margins,
                     sampler_factory=factory).plan(*endpoints, seed=2)
    assert res.success, res.message
    assert len(drawn) > 0
    # every tree node but the root and the goal came from a drawn sample by a transition: it lies
    # in the frame; and the uniform samples themselves cover the frame, not a ball around the goal
    d = np.concatenate(drawn)
    assert np.ptp(d[:, 0]) > 0.8 * (robot.frame_max[0] - robot.frame_min[0])


def test_unknown_objective_name_is_a_request_error(robot, world, endpoints, make_planner):
    res = make_planner(world).plan(*endpoints, seed=1, objective="speed")
    assert res.error_code == PlanErrorCode.UNKNOWN_OBJECTIVE


# ---------------------------------------------------------------------- optimizer on the toy world
def test_optimizer_raises_the_mean_index_within_the_length_budget(robot, world_cls, make_planner, endpoints):
    """Band field: γC rises with x. A straight path along x = 1.8 gets pushed to larger x, its
    mean γC (recomputed from the analytic field on the returned path) goes up, and its length
    stays within (1 + κ) of the input's."""
    class Band(world_cls):
        def capacity(self, poses):
            p = np.atleast_2d(poses)
            return 0.1 + 0.5 / (1.0 + np.exp(-(p[:, 0] - 2.2) / 0.3))

    band = Band(centre=(10.0, 10.0, 10.0))
    runs = {o: make_planner(band, optimize_length_slack=0.2).plan(*endpoints, seed=1, objective=o)
            for o in ("length", "capacity")}
    plain = make_planner(band, optimize=False).plan(*endpoints, seed=1, objective="capacity")
    assert all(r.success for r in runs.values()) and plain.success
    lp, cp = runs["length"].smoothed_path, runs["capacity"].smoothed_path
    assert runs["capacity"].stats.optimized and not runs["length"].stats.optimized
    len_l, gc_l = path_measures(lp, band.capacity(lp))
    len_c, gc_c = path_measures(cp, band.capacity(cp))
    assert gc_c > gc_l + 0.02
    # κ = 0.2 of the unoptimized path's length (the optimizer's probes are 10 cm apart, the
    # output samples 1 cm: allow 1 % for the difference in discretization)
    assert len_c <= 1.2 * plain.stats.path_length * 1.01
    # the response's margins are those of the returned path
    m = band.margins(cp)
    ds = np.linalg.norm(np.diff(cp[:, :3], axis=0), axis=1)       # the platform centre's arc length
    cap = np.asarray(m.capacity, dtype=float)
    assert runs["capacity"].stats.mean_capacity == pytest.approx(
        float(np.sum(0.5 * (cap[1:] + cap[:-1]) * ds) / ds.sum()), rel=1e-12)


def test_optimizer_falls_back_when_the_exact_check_rejects_its_path(world_cls, robot, endpoints):
    """The optimizer's probes and proxy see nothing, but the exact motion validator rejects
    every motion off the straight line: the planner must return the unoptimized path."""
    class Band(world_cls):
        def capacity(self, poses):
            p = np.atleast_2d(poses)
            return 0.1 + 0.5 / (1.0 + np.exp(-(p[:, 0] - 2.2) / 0.3))

    band = Band(centre=(10.0, 10.0, 10.0))

    def motion(a, b):                  # only motions that stay on the line x = 1.8 are allowed
        return bool(abs(a[0] - 1.8) < 1e-6 and abs(b[0] - 1.8) < 1e-6)

    planner = AfgRrtStar(robot, None, PlannerConfig(sampler="uniform", uniform_goal_bias=1.0),
                         state_validity=band.state_valid, motion_validity=motion, margin_function=band.margins)
    res = planner.plan(*endpoints, seed=1, objective="capacity")
    assert res.success, res.message
    assert res.stats.optimizer_iterations > 0          # the optimizer ran and proposed a path ...
    assert not res.stats.optimized                     # ... which the exact check rejected
    assert np.allclose(res.smoothed_path[:, 0], 1.8)


# ---------------------------------------------------------------------- the real scene
@pytest.fixture(scope="module")
def real():
    robot = RobotModel.default()
    return robot, Scene.default(robot)


def test_objectives_give_different_smoothed_paths_on_the_real_scene(real):
    """icra2021, seed 1: `combined` and `length` smoothed paths differ; the combined one has the
    higher mean γC and γ (1 cm samples, independent interpolation) at ≤ 1.3× the length, and
    both pass the dense independent re-check (5 mm: Scene.state_valid, γC ≥ 0, frame, oracle)."""
    robot, scene = real
    planner = AfgRrtStar(robot, scene, PlannerConfig(time_limit=20.0))
    runs = {o: planner.plan(scene.start, scene.goal, seed=1, objective=o) for o in ("length", "combined")}
    for r in runs.values():
        assert r.success, r.message
        dense = pr.dense_samples(r.smoothed_path, 0.005)
        assert np.all(scene.state_valid(dense))
        assert np.all(robot.capacity_margin(dense) >= 0.0)
        check = pr.recheck_path(robot, scene, dense[::4], step=1.0)
        assert check.oracle_invalid == 0, check
    a, b = runs["length"].smoothed_path, runs["combined"].smoothed_path
    assert a.shape != b.shape or np.max(np.abs(a - b)) > 0.05
    meas = {}
    for o, r in runs.items():
        s = pr.dense_samples(r.smoothed_path, 0.01)
        m = robot.margins(s)
        meas[o] = (path_measures(s, m.capacity)[0], float(m.capacity.mean()), float((m.capacity + m.dexterity).mean()))
    assert meas["combined"][1] > meas["length"][1]
    assert meas["combined"][2] >= meas["length"][2]
    assert meas["combined"][0] <= 1.3 * meas["length"][0]


def test_optimizer_candidates_that_pass_its_filters_are_still_rechecked(real):
    """optimize_path's own filters (probes collision-free, proxy clearance) are not the last
    word: every candidate it returns is re-checked by the exact dense check in the planner, and
    the planner's path passes an independent dense check whatever the optimizer proposed."""
    robot, scene = real
    cfg = PlannerConfig(time_limit=20.0, optimize=False)
    planner = AfgRrtStar(robot, scene, cfg)
    base = planner.plan(scene.start, scene.goal, seed=2, objective="capacity")
    assert base.success
    vm = planner.validity_model()
    out = optimize_path(base.smoothed_path, vm, make_objective("capacity"), knots=base.knots,
                        clearance=ClearanceProxy(robot, scene))
    assert out.candidates, out.message
    assert out.mean_index_after > out.mean_index_before
    full = AfgRrtStar(robot, scene, PlannerConfig(time_limit=20.0)).plan(scene.start, scene.goal, seed=2,
                                                                         objective="capacity")
    assert full.success
    dense = pr.dense_samples(full.smoothed_path, 0.005)
    assert np.all(scene.state_valid(dense)) and np.all(robot.capacity_margin(dense) >= 0.0)


def test_config_wrench_space_reaches_the_default_margin_function():
    """Without an injected margin function the planner evaluates γC in config.wrench_space."""
    from cdpr_model import RobotModel, Scene
    from cdpr_planner import AfgRrtStar, PlannerConfig
    robot = RobotModel.default()
    scene = Scene.default(robot)
    poses = np.array([[1.8, 2.0, 0.8, 0, 0, 0, 1.0], [1.0, 1.0, 1.2, 0, 0, 0, 1.0]])
    for ws in ("full", "task"):
        vm = AfgRrtStar(robot, scene, PlannerConfig(wrench_space=ws)).validity_model()
        cap, _ = vm.margins(poses)
        np.testing.assert_allclose(cap, robot.capacity_margin(poses, wrench_space=ws), rtol=1e-12)
    assert not np.allclose(robot.capacity_margin(poses, wrench_space="task"), robot.capacity_margin(poses))
