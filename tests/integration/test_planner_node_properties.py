"""Property-based robustness of a live planner_node over DDS (issue 10): generated PlanPath
requests — poses with NaN/inf/absurd values, odd quaternions, unknown or hostile scenario and
objective strings, extra obstacles of any shape type with any dimensions and poses, odd time
limits, anytime — each get an answer with a documented code (never INTERNAL_ERROR), the process
stays alive, and a good request is served after every batch and at the end. Each call waits
HANG_TIMEOUT (the documented max_time_limit + postprocess_time_limit + ANSWER_MARGIN, plus a
generous allowance for a loaded machine) before it counts as a hang: no speed is asserted.

Prints ``planner_node: inputs tried / crashes / hangs = N / 0 / 0``. Bounded: a fixed number of
examples, the node's time limits set to 1 s.
"""
import math

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cdpr_interfaces.msg import Obstacle
from cdpr_interfaces.srv import PlanPath
from shape_msgs.msg import SolidPrimitive

from cdpr_planner.planner_node import ANSWER_MARGIN

LIMIT = 1.0                    # the node's max_time_limit, time_limit and postprocess_time_limit [s]
LOAD_SLACK = 30.0              # discovery, transport, a loaded machine [s]: only a hang exceeds it
HANG_TIMEOUT = 2 * LIMIT + ANSWER_MARGIN + LOAD_SLACK
EXAMPLES = 40
GOOD_EVERY = 10
DOCUMENTED = {v for k, v in vars(PlanPath.Response).items() if k.isupper() and isinstance(v, int)}

weird = st.sampled_from([math.nan, math.inf, -math.inf, 1e308, -1e308, 1e154, 1e-300, 0.0, -0.0])
number = st.one_of(st.floats(-1.0, 5.0, allow_nan=False), weird)
quats = st.one_of(st.just((0.0, 0.0, 0.0, 1.0)), st.just((0.0, 0.0, 0.0, 0.0)),
                  st.tuples(st.just(0.0), st.just(0.0), st.floats(-1, 1), st.floats(-1, 1)),
                  st.tuples(number, number, number, number))
poses = st.tuples(st.tuples(number, number, number), quats)
near_start = st.tuples(st.tuples(st.floats(1.75, 1.85), st.floats(0.35, 0.45), st.floats(0.08, 0.12)),
                       st.just((0.0, 0.0, 0.0, 1.0)))
obstacles = st.lists(st.fixed_dictionaries({
    "id": st.text(max_size=8),
    "type": st.integers(0, 255),
    "dims": st.lists(st.one_of(st.floats(-1.0, 2.0, allow_nan=False), weird), max_size=3),
    "pose": poses}), max_size=4)
requests = st.fixed_dictionaries({
    "start": st.one_of(st.none(), poses),
    "goal": st.one_of(st.none(), poses, near_start),
    "scenario": st.one_of(st.just(""), st.just(""), st.just("icra2021"),
                          st.sampled_from(["no_such_scene", "../../etc/passwd", "x" * 300, "é\u2603"])),
    "objective": st.sampled_from(["", "combined", "capacity", "dexterity", "length", "nonsense", "LENGTH"]),
    "extra": obstacles,
    "seed": st.integers(0, 2 ** 32 - 1),
    "time_limit": st.one_of(st.sampled_from([0.0, -1.0, math.nan, math.inf, 1e9, 1e-12]), st.floats(0.001, 0.5)),
    "anytime": st.booleans(),
})


def _set_pose(msg, pose):
    (x, y, z), (qx, qy, qz, qw) = pose
    msg.position.x, msg.position.y, msg.position.z = x, y, z
    msg.orientation.x, msg.orientation.y, msg.orientation.z, msg.orientation.w = qx, qy, qz, qw


def _request(d):
    r = PlanPath.Request()
    for field in ("start", "goal"):
        if d[field] is not None:
            _set_pose(getattr(r, field), d[field])
    r.scenario, r.objective, r.seed = d["scenario"], d["objective"], d["seed"]
    r.time_limit, r.anytime = d["time_limit"], d["anytime"]
    for o in d["extra"]:
        ob = Obstacle(id=o["id"], shape=SolidPrimitive(type=o["type"], dimensions=o["dims"]))
        _set_pose(ob.pose, o["pose"])
        r.extra_obstacles.append(ob)
    return r


def _good():
    r = PlanPath.Request()
    _set_pose(r.goal, ((1.8, 0.45, 0.1), (0.0, 0.0, 0.0, 1.0)))
    r.seed = 1
    return r


def test_generated_requests_never_crash_or_wedge_the_node(launch, node_cmd, ros_node):
    params = [f"max_time_limit:={LIMIT}", f"time_limit:={LIMIT}", f"postprocess_time_limit:={LIMIT}"]
    proc = launch(node_cmd("cdpr_planner", "planner_node") + ["--ros-args"] + [x for p in params for x in ("-p", p)],
                  "planner", ready_line="planner_node ready", timeout=60)
    client = ros_node.create_client(PlanPath, "/cdpr/plan_path")
    ros_node.wait_for_service(client)
    tally = {"tried": 0, "crashes": 0, "hangs": 0, "codes": {}}

    def good_request_served():
        res = ros_node.call_service(client, _good(), timeout=60)
        assert res.error_code == PlanPath.Response.SUCCESS, res.message

    @settings(max_examples=EXAMPLES, deadline=None, derandomize=True, database=None,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
    @given(d=requests)
    def check(d):
        tally["tried"] += 1
        try:
            res = ros_node.call_service(client, _request(d), timeout=HANG_TIMEOUT)
        except TimeoutError:
            tally["hangs"] += 1
            raise
        finally:
            if proc.poll() is not None:
                tally["crashes"] += 1
        tally["codes"][res.error_code] = tally["codes"].get(res.error_code, 0) + 1
        if res.error_code == PlanPath.Response.INTERNAL_ERROR:
            tally["crashes"] += 1
        assert res.error_code in DOCUMENTED and res.error_code != PlanPath.Response.INTERNAL_ERROR, res.message
        assert res.message
        assert proc.poll() is None, proc.log_text()
        if tally["tried"] % GOOD_EVERY == 0:
            good_request_served()

    try:
        check()
        good_request_served()
    finally:
        print(f"\nplanner_node: inputs tried / crashes / hangs = "
              f"{tally['tried']} / {tally['crashes']} / {tally['hangs']} (codes {dict(sorted(tally['codes'].items()))})")
    assert tally["crashes"] == 0 and tally["hangs"] == 0
    assert proc.poll() is None
    log = proc.log_text()
    assert "Traceback" not in log, log
