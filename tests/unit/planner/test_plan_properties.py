"""Property-based robustness of the core entry ``AfgRrtStar.plan`` (issue 10): generated requests —
poses in and far outside the frame, NaN/inf, absurd magnitudes, non-unit and tilted quaternions,
tiny moves, unknown objectives, odd time limits — always get an answer with a documented code
without hanging (HANG_BOUND, a generous bound: no speed is asserted), never an exception or
INTERNAL_ERROR, and the same planner then serves a good request. Bounded: a fixed number of
examples, each with a short search budget.
"""
from __future__ import annotations

import math
import time

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cdpr_model import RobotModel
from cdpr_model.scene import Scene
from cdpr_planner import AfgRrtStar, PlannerConfig
from cdpr_planner.errors import PlanErrorCode

SEARCH_LIMIT = 0.3            # [s] default search budget of the planner under test
POST_LIMIT = 3.0              # [s] post-processing budget
#: [s] per request: the budgets plus a generous allowance; only a hang (a loop that ignores the
#: budgets) exceeds it, whatever the load
HANG_BOUND = SEARCH_LIMIT + POST_LIMIT + 60.0

_robot = RobotModel.default()
_scene = Scene.load("icra2021", _robot)
_planner = AfgRrtStar(_robot, _scene, PlannerConfig(time_limit=SEARCH_LIMIT, max_iterations=400,
                                                     postprocess_time_limit=POST_LIMIT))
LO, HI = np.asarray(_robot.frame_min, float), np.asarray(_robot.frame_max, float)
TALLY = {"tried": 0, "crashes": 0, "hangs": 0}

weird = st.sampled_from([math.nan, math.inf, -math.inf, 1e308, -1e308, 1e154, 1e200, -1e-300, 0.0, 5e-324])
coordinate = st.one_of(st.floats(-1.0, 5.0, allow_nan=False), weird)


@st.composite
def poses(draw):
    kind = draw(st.sampled_from(["inside", "anywhere", "near_start", "raw"]))
    if kind == "raw":
        return [draw(coordinate) for _ in range(7)]
    if kind == "near_start":
        p = np.asarray(_scene.start, float).copy()
        p[:3] += np.array([draw(st.floats(-0.01, 0.01)) for _ in range(3)])
    elif kind == "inside":
        p = np.concatenate([[draw(st.floats(float(LO[k]), float(HI[k]))) for k in range(3)], [0, 0, 0, 1.0]])
    else:
        p = np.concatenate([[draw(coordinate) for _ in range(3)], [0, 0, 0, 1.0]])
    quat = draw(st.sampled_from(["identity", "yaw", "tilt", "nonunit", "zero", "raw"]))
    if quat == "yaw":
        a = draw(st.floats(-math.pi, math.pi))
        p[3:] = [0.0, 0.0, math.sin(a / 2), math.cos(a / 2)]
    elif quat == "tilt":
        a = draw(st.floats(1e-4, 0.5))
        p[3:] = [math.sin(a / 2), 0.0, 0.0, math.cos(a / 2)]
    elif quat == "nonunit":
        p[3:] = [0.0, 0.0, 0.0, draw(st.floats(0.0, 3.0))]
    elif quat == "zero":
        p[3:] = 0.0
    elif quat == "raw":
        p[3:] = [draw(coordinate) for _ in range(4)]
    return p.tolist()


requests = st.fixed_dictionaries({
    "start": st.one_of(st.just(None), poses()),
    "goal": st.one_of(st.just(None), poses()),
    "seed": st.one_of(st.none(), st.integers(0, 2 ** 32 - 1)),
    "time_limit": st.one_of(st.none(), st.sampled_from([0.0, -1.0, math.nan, math.inf, 1e-9, 1e-3]),
                            st.floats(0.01, SEARCH_LIMIT)),
    "objective": st.one_of(st.none(), st.sampled_from(["", "combined", "capacity", "dexterity", "length",
                                                        "nonsense", "COMBINED", "combined\x00"])),
    "anytime": st.one_of(st.none(), st.booleans()),
})

DOCUMENTED = {int(c) for c in PlanErrorCode}


@settings(max_examples=60, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(req=requests)
def test_generated_requests_get_a_documented_answer(req):
    start = _scene.start if req["start"] is None else req["start"]
    goal = _scene.goal if req["goal"] is None else req["goal"]
    TALLY["tried"] += 1
    t0 = time.perf_counter()
    try:
        res = _planner.plan(start, goal, seed=req["seed"], time_limit=req["time_limit"],
                            objective=req["objective"], anytime=req["anytime"])
    except Exception:
        TALLY["crashes"] += 1
        raise
    took = time.perf_counter() - t0
    if took > HANG_BOUND:
        TALLY["hangs"] += 1
    if res.error_code == PlanErrorCode.INTERNAL_ERROR:
        TALLY["crashes"] += 1
    assert res.error_code in DOCUMENTED and res.error_code != PlanErrorCode.INTERNAL_ERROR, res.message
    assert took <= HANG_BOUND, (took, req)
    assert res.message
    if res.success:
        t = np.asarray(res.trajectory.times)
        assert t.size >= 2 and np.all(np.diff(t) > 0)
        assert np.all(np.isfinite(res.trajectory.positions))
    else:
        assert res.trajectory is None and res.smoothed_path.shape[0] == 0


def test_zz_good_request_served_after_the_generated_ones():
    """Runs after the property test (file order): the same planner object still plans."""
    res = _planner.plan(_scene.start, _scene.goal, seed=1, time_limit=10.0)
    assert res.error_code == PlanErrorCode.SUCCESS, res.message
    print(f"\nAfgRrtStar.plan: inputs tried / crashes / hangs = "
          f"{TALLY['tried']} / {TALLY['crashes']} / {TALLY['hangs']}")
    assert TALLY["crashes"] == 0 and TALLY["hangs"] == 0


if __name__ == "__main__":   # pragma: no cover
    pytest.main([__file__, "-q", "-s"])
