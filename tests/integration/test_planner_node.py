"""planner_node over real DDS: the one-line request plans the default scenario and publishes the
path and the trajectory; each error code comes back from a crafted bad request and the node keeps
serving afterwards; /cdpr/plan_events carries the request and the full PlannerStats. Concurrent
requests are all answered (FIFO) while the executor keeps serving other services and progress
flows; SIGINT during a plan exits cleanly; anytime mode uses its time budget and never ends
worse than the first solution of the same seed."""
import json
import math
import os
import signal
import subprocess
import time

import pytest
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from cdpr_interfaces.msg import Obstacle, PlannerStats
from rcl_interfaces.msg import ParameterType
from rcl_interfaces.srv import GetParameters
from cdpr_interfaces.srv import PlanPath
from nav_msgs.msg import Path
from shape_msgs.msg import SolidPrimitive
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory

LATCHED = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
QUEUE_ALL = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE)
#: Budget [s] of the long anytime plan while the node is probed for responsiveness.
LONG_PLAN = 3.0


def _req(x=1.8, y=3.6, z=0.1, q=(0.0, 0.0, 0.0, 1.0), start=None, **kw):
    r = PlanPath.Request()
    r.goal.position.x, r.goal.position.y, r.goal.position.z = x, y, z
    r.goal.orientation.x, r.goal.orientation.y, r.goal.orientation.z, r.goal.orientation.w = q
    if start is not None:
        r.start.position.x, r.start.position.y, r.start.position.z = start
        r.start.orientation.w = 1.0
    for k, v in kw.items():
        setattr(r, k, v)
    return r


def _box(id_, xyz, dims=(0.6, 0.6, 0.6)):
    box = Obstacle(id=id_, shape=SolidPrimitive(type=SolidPrimitive.BOX, dimensions=list(dims)))
    box.pose.position.x, box.pose.position.y, box.pose.position.z = xyz
    box.pose.orientation.w = 1.0
    return box


@pytest.fixture
def planner_proc(launch, node_cmd):
    return launch(node_cmd("cdpr_planner", "planner_node"), "planner", ready_line="planner_node ready", timeout=60)


@pytest.fixture
def planner(planner_proc, ros_node):
    client = ros_node.create_client(PlanPath, "/cdpr/plan_path")
    return lambda req, timeout=90: ros_node.call_service(client, req, timeout=timeout)


def _send_all(ros_node, client, requests):
    """Send ``requests`` back to back (async); return the futures and a ``seen(indices)``
    predicate for ``spin_until`` that records in ``seen.at[i]`` when future ``i`` was first
    seen done (monotonic s). Polled rather than done callbacks: rclpy runs those as executor
    tasks, later and newest first, which would blur the order."""
    ros_node.wait_for_service(client)
    futures = [client.call_async(req) for req in requests]

    def seen(indices=range(len(futures))) -> bool:
        now = time.monotonic()
        for i, f in enumerate(futures):
            if f.done() and i not in seen.at:
                seen.at[i] = now
        return all(i in seen.at for i in indices)
    seen.at = {}
    return futures, seen


def _progress_docs(msgs, request_number):
    docs = [json.loads(m.data) for m in msgs]
    return [d for d in docs if d["request"] == request_number]


def test_one_line_request_plans_and_publishes(planner, ros_node):
    paths = ros_node.collect(Path, "/cdpr/planned_path", LATCHED)
    trajs = ros_node.collect(JointTrajectory, "/cdpr/cable_trajectory", LATCHED)
    events = ros_node.collect(String, "/cdpr/plan_events", LATCHED)
    # exactly the one-liner: only a goal (no seed, no scenario, no time limit)
    req = PlanPath.Request()
    req.goal.position.x, req.goal.position.y, req.goal.position.z = 1.8, 3.6, 0.1
    req.goal.orientation.w = 1.0
    res = planner(req)
    assert res.error_code == PlanPath.Response.SUCCESS, res.message
    assert len(res.smoothed_path.poses) > 10 and res.smoothed_path.header.frame_id == "cdpr_base"
    first, last = res.smoothed_path.poses[0].pose.position, res.smoothed_path.poses[-1].pose.position
    assert (first.x, first.y, first.z) == pytest.approx((1.8, 0.4, 0.1), abs=1e-9)    # the scenario's start
    assert (last.x, last.y, last.z) == pytest.approx((1.8, 3.6, 0.1), abs=1e-9)
    assert res.trajectory.joint_names == [f"cable_{i}" for i in range(1, 9)] and len(res.trajectory.points) > 10
    assert len(res.margins) == len(res.smoothed_path.poses)
    assert min(m.capacity for m in res.margins) >= 0.0
    assert res.stats.seed != 0 and res.stats.iterations > 0 and res.stats.total_time > 0
    # latched topics carry the same path and trajectory
    assert ros_node.spin_until(lambda: paths and trajs, timeout=10)
    assert len(paths[-1].poses) == len(res.smoothed_path.poses)
    assert len(trajs[-1].points) == len(res.trajectory.points)
    # the events: the request, then its response with the request echoed and every PlannerStats field
    assert ros_node.spin_until(lambda: len(events) >= 2, timeout=10)
    docs = [json.loads(m.data) for m in events]
    request = next(d for d in docs if d["event"] == "request")
    response = next(d for d in docs if d["event"] == "response")
    assert request["request"] == response["request"] == 1
    assert response["query"]["goal"] == pytest.approx([1.8, 3.6, 0.1, 0.0, 0.0, 0.0, 1.0])
    assert response["query"]["start_used"] == pytest.approx([1.8, 0.4, 0.1, 0.0, 0.0, 0.0, 1.0])
    assert response["error_code"] == 0
    stats = response["stats"]
    assert set(stats) == set(PlannerStats.get_fields_and_field_types())
    assert stats["seed"] == res.stats.seed and stats["iterations"] == res.stats.iterations
    assert stats["mean_capacity"] == pytest.approx(res.stats.mean_capacity)
    assert stats["path_length"] == pytest.approx(res.stats.path_length)


def test_each_error_code_and_still_serving(planner, ros_node):
    events = ros_node.collect(String, "/cdpr/plan_events", LATCHED)
    bad_shape = Obstacle(id="bad", shape=SolidPrimitive(type=SolidPrimitive.BOX, dimensions=[0.3, -0.3, 0.3]))
    bad_shape.pose.position.x, bad_shape.pose.position.y, bad_shape.pose.position.z = 1.0, 1.0, 1.0
    bad_shape.pose.orientation.w = 1.0
    R = PlanPath.Response
    cases = [
        (_req(y=float("nan")), R.MALFORMED_REQUEST),
        (_req(q=(0.0, 0.0, 0.0, 0.9)), R.MALFORMED_REQUEST),                              # non-unit quaternion
        (_req(q=(math.sin(0.05), 0.0, 0.0, math.cos(0.05))), R.MALFORMED_REQUEST),       # tilt about x
        (_req(extra_obstacles=[bad_shape]), R.MALFORMED_REQUEST),                        # negative box size
        (_req(scenario="no_such_scene"), R.UNKNOWN_SCENARIO),
        (_req(objective="fastest"), R.UNKNOWN_OBJECTIVE),
        (_req(start=(-0.5, 0.4, 0.1)), R.START_OUTSIDE_FRAME),
        (_req(z=3.5), R.GOAL_OUTSIDE_FRAME),
        (_req(extra_obstacles=[_box("on_start", (1.8, 0.4, 0.3))]), R.START_IN_COLLISION),
        (_req(extra_obstacles=[_box("on_goal", (1.8, 3.6, 0.3))]), R.GOAL_IN_COLLISION),
        (_req(start=(0.4, 2.2, 2.5)), R.START_NOT_WRENCH_FEASIBLE),          # free, γC ≈ -0.18
        (_req(x=0.4, y=2.2, z=2.5), R.GOAL_NOT_WRENCH_FEASIBLE),
        (_req(time_limit=0.001, seed=3), R.NO_PATH_FOUND),
    ]
    for req, code in cases:
        res = planner(req)
        assert res.error_code == code, (code, res.error_code, res.message)
        assert res.message
        assert len(res.smoothed_path.poses) == 0 and len(res.trajectory.points) == 0
    ok = planner(_req(seed=2))
    assert ok.error_code == R.SUCCESS and ok.stats.seed == 2, ok.message
    # every request got a request and a response event, with the error code and the stats
    assert ros_node.spin_until(lambda: len(events) >= 2 * (len(cases) + 1), timeout=10)
    responses = [d for d in map(lambda m: json.loads(m.data), events) if d["event"] == "response"]
    assert [d["error_code"] for d in responses] == [c for _, c in cases] + [R.SUCCESS]
    assert all(set(d["stats"]) == set(PlannerStats.get_fields_and_field_types()) for d in responses)


def test_concurrent_requests_all_answered_while_executor_serves(planner, ros_node):
    """A burst at once: a 3 s anytime plan, two first-solution plans and twelve malformed
    requests (more than the executor has threads). Every one is answered, first come first
    served, each with its own seed; while the long plan runs the node's parameter service
    is served (again and again), and progress messages of that plan arrive."""
    progress = ros_node.collect(String, "/cdpr/plan_progress", 50)
    events = ros_node.collect(String, "/cdpr/plan_events", LATCHED)
    # 15 calls in flight: the client's response queue must hold them all (the services default,
    # KEEP_LAST 10, would drop the oldest answers of the burst of quick MALFORMED responses)
    client = ros_node.create_client(PlanPath, "/cdpr/plan_path", qos_profile=QUEUE_ALL)
    params = ros_node.create_client(GetParameters, "/planner_node/get_parameters")
    ros_node.wait_for_service(params)
    assert ros_node.spin_until(lambda: ros_node.count_publishers("/cdpr/plan_progress") > 0, timeout=10)
    R = PlanPath.Response
    bad_seeds = list(range(101, 113))
    requests = ([_req(seed=21, anytime=True, time_limit=LONG_PLAN), _req(seed=22), _req(seed=23)]
                + [_req(y=float("nan"), seed=s) for s in bad_seeds])
    n = len(requests)
    t_sent = time.monotonic()
    futures, seen = _send_all(ros_node, client, requests)
    # while the long plan runs, get_parameters is served (its own callback group), again and
    # again: answers that arrive before the plan's. No latency is asserted (a loaded machine);
    # the 60 s timeout only guards against a hang.
    during = 0
    while not seen([0]):
        pf = params.call_async(GetParameters.Request(names=["goal_bias", "neighbor_radius"]))
        assert ros_node.spin_until(lambda: (seen([]), pf.done())[1], timeout=60.0), \
            "get_parameters not answered during a plan"
        if seen([0]):
            break
        during += 1
        values = pf.result().values
        assert [v.type for v in values] == [ParameterType.PARAMETER_DOUBLE] * 2
        assert [v.double_value for v in values] == [0.7, 0.15]            # Table I: P_g, D_N
        ros_node.spin_until(lambda: seen([0]), timeout=0.1)
    assert during >= 2, during                       # served more than once while the plan ran
    assert ros_node.spin_until(seen, timeout=60), f"answered: {sorted(seen.at)} of {n}"
    responses = [f.result() for f in futures]
    assert [r.error_code for r in responses] == [R.SUCCESS] * 3 + [R.MALFORMED_REQUEST] * len(bad_seeds), \
        [r.message for r in responses]
    assert [r.stats.seed for r in responses] == [21, 22, 23] + bad_seeds
    assert all(len(r.smoothed_path.poses) > 10 for r in responses[:3])
    assert responses[0].stats.planning_time >= LONG_PLAN        # anytime uses its whole budget
    # one plan at a time, in arrival order: the node took each request up after answering the
    # one before (request/response events alternate) and nothing is answered before the long plan
    assert seen.at[0] - t_sent >= LONG_PLAN and all(seen.at[i] >= seen.at[0] for i in range(1, n))
    assert ros_node.spin_until(lambda: len(events) >= 2 * n, timeout=10)
    docs = [json.loads(m.data) for m in events]
    assert [(d["event"], d["request"]) for d in docs] == [(e, k) for k in range(1, n + 1) for e in ("request", "response")]
    assert [d["seed"] for d in docs if d["event"] == "request"] == [21, 22, 23] + bad_seeds
    # progress while the long plan (request 1) ran: JSON with growing iterations, the last one
    # marked done and agreeing with the response
    assert ros_node.spin_until(lambda: any(d.get("done") for d in _progress_docs(progress, 3)), timeout=10)
    long_docs = _progress_docs(progress, 1)
    assert len(long_docs) >= 2, long_docs             # progress while it ran, then the final one
    assert all(isinstance(d["iterations"], int) and isinstance(d["tree_size"], int) for d in long_docs)
    its = [d["iterations"] for d in long_docs]
    elapsed = [d["elapsed"] for d in long_docs]
    assert its == sorted(its) and its[0] > 0 and elapsed == sorted(elapsed)
    assert long_docs[-1].get("done") is True and not any(d.get("done") for d in long_docs[:-1])
    assert long_docs[-1]["iterations"] == responses[0].stats.iterations
    assert long_docs[-1]["best_cost"] == pytest.approx(responses[0].stats.best_cost)
    # every progress message belongs to one of the three plans (malformed requests never plan)
    assert {json.loads(m.data)["request"] for m in progress} == {1, 2, 3}


def test_sigint_during_plan_exits_cleanly(planner_proc, ros_node):
    """Ctrl-C while a long plan runs and another waits in the queue: exit code 0 within a few
    seconds and no traceback in the log."""
    progress = ros_node.collect(String, "/cdpr/plan_progress", 50)
    client = ros_node.create_client(PlanPath, "/cdpr/plan_path")
    assert ros_node.spin_until(lambda: ros_node.count_publishers("/cdpr/plan_progress") > 0, timeout=10)
    futures, _ = _send_all(ros_node, client, [_req(seed=31, anytime=True, time_limit=30.0),
                                              _req(seed=32, anytime=True, time_limit=30.0)])
    # the first plan is under way (and has found its first solution: ~0.5 s at the paper's settings)
    assert ros_node.spin_until(lambda: any(d["elapsed"] > 1.0 for d in _progress_docs(progress, 1)), timeout=15)
    assert not futures[0].done() and not futures[1].done()
    os.killpg(planner_proc.pid, signal.SIGINT)       # what Ctrl-C on `ros2 run` delivers
    # The two 30 s plans are cancelled, not waited for: exit well before the first would end. The
    # 20 s only tells "cancelled" from "waited" (no speed is asserted: a loaded machine).
    try:
        code = planner_proc.wait(timeout=20.0)
    except subprocess.TimeoutExpired:
        pytest.fail(f"planner_node still running 20 s after SIGINT; log:\n{planner_proc.log_text()}")
    log = planner_proc.log_text()
    assert code == 0, log
    for bad in ("Traceback", "Exception", "exception", "Error:", "[ERROR]", "[WARN]"):
        assert bad not in log, log


def test_anytime_uses_the_budget_and_improves_on_first_solution(planner, ros_node):
    """anytime with a 4 s limit: SUCCESS, the whole budget used, best cost ≤ the first-solution
    cost of the same seed (the search is deterministic per seed, anytime only goes on longer: more
    iterations), and the best cost in the progress stream never increases. The budget leaves a
    loaded machine room to reach the first solution (~0.5 s idle); no speed is asserted."""
    progress = ros_node.collect(String, "/cdpr/plan_progress", 50)
    assert ros_node.spin_until(lambda: ros_node.count_publishers("/cdpr/plan_progress") > 0, timeout=10)
    first = planner(_req(seed=41))
    assert first.error_code == PlanPath.Response.SUCCESS, first.message
    best = planner(_req(seed=41, anytime=True, time_limit=4.0))
    assert best.error_code == PlanPath.Response.SUCCESS, best.message
    assert best.stats.seed == 41
    # stops at its budget (a generous bound against one that is ignored), not before it
    assert 4.0 <= best.stats.planning_time <= 4.0 + 30.0, best.stats.planning_time
    assert best.stats.iterations > first.stats.iterations
    assert math.isfinite(first.stats.best_cost) and first.stats.best_cost > 0
    assert best.stats.best_cost <= first.stats.best_cost + 1e-9, (best.stats.best_cost, first.stats.best_cost)
    assert ros_node.spin_until(lambda: any(d.get("done") for d in _progress_docs(progress, 2)), timeout=10)
    costs = [d["best_cost"] for d in _progress_docs(progress, 2) if d["best_cost"] is not None]
    assert costs and all(b <= a + 1e-12 for a, b in zip(costs, costs[1:])), costs
    assert costs[0] <= first.stats.best_cost + 1e-9 and costs[-1] == pytest.approx(best.stats.best_cost)


def test_bad_start_parameters_stop_the_node_with_a_clear_error(ros_env, node_cmd):
    """A typo in the default scenario or the robot file is reported at start (exit code 2), not
    by failing every later goal-only request."""
    for param, expected in (("scenario:=no_such_scene", "unknown scenario 'no_such_scene'"),
                            ("robot_file:=/nonexistent/robot.yaml", "robot file not found")):
        proc = subprocess.run(node_cmd("cdpr_planner", "planner_node") + ["--ros-args", "-p", param],
                              env=ros_env, capture_output=True, text=True, timeout=60)
        out = proc.stdout + proc.stderr
        assert proc.returncode == 2, out
        assert expected in out, out
        assert "Traceback" not in out and "planner_node ready" not in out, out
