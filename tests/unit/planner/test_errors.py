"""Each PlanPath error code from a crafted bad input (never an exception to the caller)."""
import math

import numpy as np
import pytest

from cdpr_planner import PlanErrorCode as E

S = np.array([1.8, 0.4, 0.1, 0.0, 0.0, 0.0, 1.0])
G = np.array([1.8, 3.6, 0.1, 0.0, 0.0, 0.0, 1.0])


def _pose(xyz, q=(0.0, 0.0, 0.0, 1.0)):
    return np.array([*xyz, *q], dtype=float)


TILT = (math.sin(0.05), 0.0, 0.0, math.cos(0.05))          # 0.1 rad about x


@pytest.mark.parametrize("start, goal, kwargs, code", [
    (S, _pose((1.8, float("nan"), 0.1)), {}, E.MALFORMED_REQUEST),
    (S, _pose((1.8, 3.6, 0.1), (0.0, 0.0, 0.0, 0.9)), {}, E.MALFORMED_REQUEST),
    (S, _pose((1.8, 3.6, 0.1), TILT), {}, E.MALFORMED_REQUEST),
    (S, np.zeros(6), {}, E.MALFORMED_REQUEST),
    (S, G, {"time_limit": -1.0}, E.MALFORMED_REQUEST),
    (S, G, {"objective": "fastest"}, E.UNKNOWN_OBJECTIVE),
    (_pose((-0.5, 0.4, 0.1)), G, {}, E.START_OUTSIDE_FRAME),
    (S, _pose((1.8, 3.6, 3.5)), {}, E.GOAL_OUTSIDE_FRAME),
    (_pose((1.8, 2.0, 0.3)), G, {}, E.START_IN_COLLISION),
    (S, _pose((1.9, 2.1, 0.5)), {}, E.GOAL_IN_COLLISION),
    (_pose((3.0, 0.5, 1.0)), G, {}, E.START_NOT_WRENCH_FEASIBLE),
    (S, _pose((3.2, 3.5, 1.2)), {}, E.GOAL_NOT_WRENCH_FEASIBLE),
])
def test_request_errors(world_cls, make_planner, start, goal, kwargs, code):
    world = world_cls(infeasible_box=((2.8, 0.0, 0.0), (3.67, 4.24, 2.76)))
    res = make_planner(world).plan(start, goal, seed=1, **kwargs)
    assert not res.success
    assert res.error_code == int(code), res.message
    assert res.message


def test_tilt_is_accepted_in_full_rotation_mode(world, make_planner):
    res = make_planner(world, rotation_mode="full").plan(S, _pose((1.8, 3.6, 0.1), TILT), seed=1)
    assert res.error_code != E.MALFORMED_REQUEST


def test_no_path_within_the_limits(world_cls, make_planner):
    # the goal sits in a pocket: free itself, but enclosed by infeasible γC all around
    world = world_cls(infeasible_box=((1.2, 2.6, 0.0), (2.4, 3.4, 2.76)))
    res = make_planner(world, max_iterations=300).plan(S, G, seed=1)
    assert res.error_code == E.NO_PATH_FOUND and "iteration" in res.message
    res = make_planner(world, time_limit=0.05).plan(S, G, seed=1)
    assert res.error_code == E.NO_PATH_FOUND and "time limit" in res.message
    assert res.stats.planning_time < 1.0


def test_postprocess_failure_is_reported(world_cls, make_planner):
    class Picky(world_cls):
        # motions shorter than 1.5 cm are refused: the planner's steps (>= 2 cm) pass,
        # the 1 cm pieces of the dense re-check cannot
        def motion_valid(self, a, b):
            if np.linalg.norm(np.asarray(b)[:3] - np.asarray(a)[:3]) < 0.015:
                return False
            return super().motion_valid(a, b)
    res = make_planner(Picky()).plan(S, G, seed=4)
    assert res.error_code == E.POSTPROCESS_FAILED, res.message
    assert res.raw_path.shape[0] >= 2


def test_internal_errors_are_caught(world_cls, make_planner):
    class Broken(world_cls):
        def margins(self, poses):
            raise RuntimeError("boom")
    res = make_planner(Broken()).plan(S, G, seed=1)
    assert res.error_code == E.INTERNAL_ERROR and "boom" in res.message


def test_random_seed_is_reported(world, make_planner):
    # the drawn seed is random, so the outcome is too: the fake world's margins are not the
    # robot's, and about 1 seed in 120 routes the path where the robot's timing band cannot hold
    # the platform (TIMING_INFEASIBLE). What must hold for every seed: it is reported, and
    # replaying it reproduces the same answer and the same search.
    res = make_planner(world).plan(S, G, seed=0)
    assert res.stats.seed != 0
    assert res.raw_path.shape[0] >= 2, res.message
    again = make_planner(world).plan(S, G, seed=res.stats.seed)
    assert again.stats.seed == res.stats.seed
    assert (again.error_code, again.message) == (res.error_code, res.message)
    assert np.array_equal(again.raw_path, res.raw_path)
