"""Hypothesis over every node's parameters (issue 26 items 1 and 3): a running node gets random
``set_parameters`` calls — values in and out of range, NaN, ±inf, huge, of the wrong type, on
live and read-only parameters — and

* a set is accepted only when the value is inside the parameter's stated range (the oracle: the
  range compared by hand, :func:`param_oracle.inside_stated_range`), and read-only parameters are never changed;
* ``get_parameters`` then returns exactly the values accepted so far (a refused set changes nothing);
* a good request is still served, within the documented bound where there is one (planner:
  ``time_limit + postprocess_time_limit + ANSWER_MARGIN``, checked with a generous factor for the
  loaded machine — a hang guard, not a speed assertion), and an accepted live value takes effect
  in it (planner: ``objective`` and the clamped ``time_limit`` in the response; model_node:
  ``capacity_threshold`` decides CheckPath against the library's γC).

Plus the regressions of items 1 and 3 on the real node: ``optimize_waypoints 1000000000`` and
``optimize_length_slack 1e308`` are refused and the next plan succeeds.
"""
from __future__ import annotations

import math
import time

import numpy as np
import pytest

pytest.importorskip("rclpy")

from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
from rcl_interfaces.msg import ParameterType  # noqa: E402
from rcl_interfaces.srv import GetParameters, SetParameters  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402

from cdpr_interfaces.srv import CheckPath, PlanPath  # noqa: E402
from geometry_msgs.msg import PoseStamped  # noqa: E402
from param_oracle import inside_stated_range  # tests/support (pytest.ini pythonpath)

R = PlanPath.Response
FUZZ = settings(max_examples=12, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
#: a generous factor on the documented answer bound: a hang guard on 2 loaded cores, not a speed check
SLACK = 3.0


# ------------------------------------------------------------------------------ oracles
def _values(s, cap: dict[str, tuple[float, float]] | None = None):
    """Random values for spec ``s``: inside (within ``cap[name] = (lo, hi)`` where given, so that
    an example stays short), at and beyond the bounds, NaN / inf / huge, and of other types."""
    cap = cap or {}
    bad = st.sampled_from([math.nan, math.inf, -math.inf, 1e308, -1e308, 1e-300, "nonsense", True, 10 ** 15, -1])
    if s.kind is bool:
        return st.one_of(st.booleans(), st.sampled_from([1, "true", 0.0]))
    if s.kind is str:
        good = list(s.choices) if s.choices else ["x", "length", "capacity", "combined"]
        return st.one_of(st.sampled_from(good + ["", "  ", "no_such_thing"]), st.sampled_from([3, 2.5, False]))
    if s.kind is list:
        return st.one_of(st.lists(st.sampled_from(["/cdpr/a", ""]), max_size=3), st.just("nonsense"))
    lo, hi = float(s.low), float(s.high)
    bottom, top = cap.get(s.name, (lo, hi))
    if s.kind is int:
        inside = st.integers(int(bottom), int(top))
        edges = st.sampled_from([int(lo) - 1, int(hi) + 1, int(hi) * 1000 + 7, float(lo)])
    else:
        inside = st.floats(bottom, top, allow_nan=False)
        edges = st.sampled_from([lo - max(abs(lo), 1e-3) * 0.5, hi * 2 + 1.0, -0.0 if lo > 0 else -1.0])
    return st.one_of(inside, inside, edges, bad)


class Params:
    """set / get over a node's parameter services."""

    def __init__(self, ros_node, node: str) -> None:
        self.n = ros_node
        self.set_cli = ros_node.create_client(SetParameters, f"/{node}/set_parameters")
        self.get_cli = ros_node.create_client(GetParameters, f"/{node}/get_parameters")

    def set(self, name: str, value) -> tuple[bool, str]:
        req = SetParameters.Request()
        try:
            req.parameters = [Parameter(name, value=value).to_parameter_msg()]
        except (TypeError, ValueError, AssertionError):
            return False, "not representable as a ROS parameter"
        (res,) = self.n.call_service(self.set_cli, req, timeout=30).results
        return bool(res.successful), str(res.reason)

    def get(self, names: list[str]) -> dict:
        res = self.n.call_service(self.get_cli, GetParameters.Request(names=names), timeout=30)
        out = {}
        for name, v in zip(names, res.values):
            out[name] = {ParameterType.PARAMETER_BOOL: v.bool_value, ParameterType.PARAMETER_INTEGER: v.integer_value,
                         ParameterType.PARAMETER_DOUBLE: v.double_value, ParameterType.PARAMETER_STRING: v.string_value,
                         ParameterType.PARAMETER_STRING_ARRAY: list(v.string_array_value)}.get(v.type)
        return out


def _same(a, b) -> bool:
    if isinstance(a, float) or isinstance(b, float):
        return float(a) == float(b)
    return a == b


#: sets accepted / refused over the whole module (a fuzz that never gets one accepted or never
#: one refused would test nothing: checked at the end of each node's test)
COUNTS = {"accepted": 0, "refused": 0}


def _fuzz_sets(params: Params, specs, data, n: int, expected: dict, cap: dict | None = None,
               names: list[str] | None = None) -> None:
    """``n`` random sets; each accepted only if inside its range (and live); ``expected`` tracks
    the values the node must now hold."""
    by = {s.name: s for s in specs}
    for _ in range(n):
        name = data.draw(st.sampled_from(names or sorted(by)), label="name")
        s = by[name]
        value = data.draw(_values(s, cap), label=name)
        ok, why = params.set(name, value)
        if ok:
            assert s.live, f"read-only {name} was set to {value!r}"
            assert inside_stated_range(s, value), f"{name} = {value!r} accepted outside {s.low}..{s.high}"
            expected[name] = value
            COUNTS["accepted"] += 1
        else:
            assert why, (name, value)
            COUNTS["refused"] += 1
    got = params.get(sorted(expected))
    for name, value in expected.items():
        assert _same(got[name], value), (name, got[name], value)


# ------------------------------------------------------------------------------ planner_node
def _plan_req(seed: int, time_limit: float = 2.0) -> PlanPath.Request:
    r = PlanPath.Request()
    r.goal.position.x, r.goal.position.y, r.goal.position.z = 1.8, 3.6, 0.1
    r.goal.orientation.w = 1.0
    r.seed, r.time_limit = seed, time_limit
    return r


#: in-range values are capped so that one example stays short (out-of-range ones are not)
PLANNER_CAP = {"time_limit": (1e-3, 3.0), "max_time_limit": (1e-3, 3.0), "postprocess_time_limit": (1e-3, 5.0),
               "max_iterations": (1, 50_000), "trajectory_rate": (1.0, 500.0), "min_step": (1e-4, 0.3),
               "check_step": (2.5e-3, 0.1), "output_step": (1e-3, 0.5), "timing_grid_step": (5e-3, 1.0),
               # the optimizer does not honour postprocess_time_limit yet (#26 item 2, branch pspeed): its
               # in-range values are kept where one plan stays short; widen to the full ranges when it does
               "optimize_waypoints": (1, 10), "optimize_probe_step": (0.05, 1.0), "optimize_max_iterations": (1, 20)}
#: the planner parameters whose random values a good request must survive (not the ones that
#: legitimately make the default query unsolvable, e.g. capacity_threshold 0.9 or tension margins
#: of hundreds of N: those are fuzzed for acceptance only, then put back)
PLANNER_SERVED = ["optimize_waypoints", "optimize_probe_step", "optimize_length_slack", "optimize_length_weight",
                  "optimize_max_iterations", "optimize_capacity_margin", "optimize", "max_step", "min_step",
                  "d_max", "sample_batch", "sample_max_tries", "motion_check_batch", "check_step", "output_step",
                  "max_refinements", "trajectory_rate", "timing_smoothing", "timing_grid_step", "edge_resolution",
                  "postprocess_time_limit", "max_time_limit", "time_limit", "progress_rate", "objective",
                  "lazy_motion_checks", "shortcut", "spline", "timing_method", "edge_cost_screening", "edge_cost_slack"]


@pytest.fixture
def planner(launch, node_cmd, ros_node):
    proc = launch(node_cmd("cdpr_planner", "planner_node"), "planner", ready_line="planner_node ready", timeout=90)
    client = ros_node.create_client(PlanPath, "/cdpr/plan_path")
    return proc, Params(ros_node, "planner_node"), (lambda req, timeout: ros_node.call_service(client, req, timeout))


def test_planner_regressions_of_items_1_and_3(planner):
    """On main both sets were accepted: the first wedged the node for good, the second answered
    INTERNAL_ERROR (OverflowError)."""
    proc, params, plan = planner
    for name, value in (("optimize_waypoints", 1_000_000_000), ("optimize_length_slack", 1e308),
                        ("optimize_probe_step", 1e-300), ("capacity_threshold", -1.0), ("max_step", 0.0),
                        ("tension_margin_reference", 1e-300), ("d_max", math.nan), ("time_limit", math.inf)):
        ok, why = params.set(name, value)
        assert not ok and name in why, (name, value, why)
    res = plan(_plan_req(1), 2.0 + 10.0 + 60.0)
    assert res.error_code == R.SUCCESS, res.message
    # accepted live sets take effect in the next request
    for name, value in (("frame_id", "fuzz_frame"), ("objective", "length"), ("max_time_limit", 1.5),
                        ("optimize_waypoints", 20), ("optimize_length_slack", 10.0)):
        ok, why = params.set(name, value)
        assert ok, (name, why)
    res = plan(_plan_req(2, time_limit=5.0), 1.5 + 10.0 + 60.0)
    assert res.error_code == R.SUCCESS, res.message
    assert res.smoothed_path.header.frame_id == "fuzz_frame" and res.trajectory.header.frame_id == "fuzz_frame"
    assert res.stats.objective == "length" and "clamped to 1.5 s" in res.message, res.message
    assert proc.poll() is None


def test_planner_fuzzed_parameters_then_a_good_request_is_served_in_the_bound(planner):
    from cdpr_planner.planner_node import ANSWER_MARGIN, parameter_defaults, parameter_specs
    proc, params, plan = planner
    specs = parameter_specs()
    defaults = parameter_defaults()
    expected: dict = {}
    seeds = iter(range(100, 10_000))

    @FUZZ
    @given(data=st.data())
    def example(data):
        # 1. anything, on any parameter: accepted only inside the range; then back to the defaults
        wild: dict = {}
        _fuzz_sets(params, specs, data, 3, wild, PLANNER_CAP)
        pending = list(wild)
        for _ in range(3):                 # a cross-field rule may refuse one until another is back
            pending = [n for n in pending if not params.set(n, expected.get(n, defaults[n]))[0]]
        assert not pending, pending
        # 2. the parameters a good request must survive, then the request
        _fuzz_sets(params, specs, data, 4, expected, PLANNER_CAP, PLANNER_SERVED)
        cur = {**defaults, **expected}
        requested = data.draw(st.sampled_from([0.0, 1.0, 2.0, 1e9]), label="request time_limit")
        limit = min(cur["time_limit"] if requested == 0 else requested, cur["max_time_limit"])
        bound = limit + cur["postprocess_time_limit"] + ANSWER_MARGIN
        t0 = time.monotonic()
        res = plan(_plan_req(next(seeds), requested), SLACK * bound + 30.0)
        took = time.monotonic() - t0
        assert res.error_code in (R.SUCCESS, R.NO_PATH_FOUND, R.POSTPROCESS_FAILED, R.TIMING_INFEASIBLE), \
            (res.error_code, res.message, expected)
        assert took <= SLACK * bound + 30.0
        assert res.stats.objective == cur["objective"], (res.stats.objective, cur["objective"])   # taken effect
        assert res.stats.planning_time <= limit + 0.5 * SLACK, (res.stats.planning_time, limit)
        assert proc.poll() is None

    COUNTS.update(accepted=0, refused=0)
    example()
    assert COUNTS["accepted"] > 0 and COUNTS["refused"] > 0, COUNTS


# ------------------------------------------------------------------------------ model_node
def _check(ros_node, client, pose, threshold: float = 0.0):
    req = CheckPath.Request()
    req.capacity_threshold = float(threshold)
    req.path.header.frame_id = "cdpr_base"
    for _ in range(2):
        ps = PoseStamped()
        ps.pose.position.x, ps.pose.position.y, ps.pose.position.z = (float(v) for v in pose[:3])
        ps.pose.orientation.w = 1.0
        req.path.poses.append(ps)
    return ros_node.call_service(client, req, timeout=60)


def test_model_node_fuzzed_parameters_and_capacity_threshold_takes_effect(launch, node_cmd, ros_node):
    from cdpr_model import RobotModel
    from cdpr_model.model_node import DEFAULTS, SPECS
    proc = launch(node_cmd("cdpr_model", "model_node"), "model_node", ready_line="model_node ready", timeout=90)
    params = Params(ros_node, "model_node")
    client = ros_node.create_client(CheckPath, "/cdpr/check_path")
    pose = np.array([1.8, 2.0, 1.0, 0.0, 0.0, 0.0, 1.0])
    gamma = float(RobotModel.default().margins(pose).capacity[0])        # the library's γC, the oracle
    assert 0.0 < gamma < 1.0
    expected: dict = {}

    @FUZZ
    @given(data=st.data())
    def example(data):
        _fuzz_sets(params, SPECS, data, 4, expected)
        for name in ("robot_file", "scenario", "frame_id", "wrench_space", "publish_rate"):
            assert _same(params.get([name])[name], DEFAULTS[name]), name        # read-only: unchanged
        threshold = expected.get("capacity_threshold", DEFAULTS["capacity_threshold"])
        res = _check(ros_node, client, pose)                                    # 0 = the parameter
        assert res.error_code == CheckPath.Response.SUCCESS, res.message
        assert res.valid == (gamma >= threshold) or abs(gamma - threshold) < 1e-9, (gamma, threshold, res.reason)
        assert proc.poll() is None

    COUNTS.update(accepted=0, refused=0)
    example()
    assert COUNTS["accepted"] > 0 and COUNTS["refused"] > 0, COUNTS
    # and deterministically on both sides of the library's γC
    for threshold, valid in ((gamma * 0.5, True), (min(1.0, gamma * 1.5), False)):
        assert params.set("capacity_threshold", threshold)[0]
        res = _check(ros_node, client, pose)
        assert res.error_code == CheckPath.Response.SUCCESS and res.valid is valid, (threshold, gamma, res.reason)


# ------------------------------------------------------------------------------ viz / recorder
def test_viz_node_refuses_every_set_and_keeps_serving(launch, node_cmd, ros_node):
    from cdpr_bringup.viz_node import DEFAULTS, SPECS
    proc = launch(node_cmd("cdpr_bringup", "viz_node") + ["--ros-args", "-p", "port:=0"], "viz_node",
                  ready_line="viz_node ready", timeout=90)
    params = Params(ros_node, "viz_node")
    expected: dict = {}

    @FUZZ
    @given(data=st.data())
    def example(data):
        _fuzz_sets(params, SPECS, data, 4, expected)
        assert not expected                            # every parameter is read-only
        got = params.get([s.name for s in SPECS if s.name != "port"])
        assert all(_same(got[k], DEFAULTS[k]) for k in got), got
        assert proc.poll() is None

    COUNTS.update(accepted=0, refused=0)
    example()
    assert COUNTS["accepted"] == 0 and COUNTS["refused"] > 0, COUNTS


def test_recorder_node_refuses_every_set_and_keeps_recording(launch, node_cmd, ros_node, tmp_path):
    from cdpr_bringup.recorder_node import DEFAULTS, SPECS
    proc = launch(node_cmd("cdpr_bringup", "recorder_node") + ["--ros-args", "-p", f"output_dir:={tmp_path}",
                                                                "-p", "bag_name:=fuzz"],
                  "recorder", ready_line="recorder_node ready", timeout=90)
    params = Params(ros_node, "recorder_node")
    expected: dict = {}

    @FUZZ
    @given(data=st.data())
    def example(data):
        _fuzz_sets(params, SPECS, data, 4, expected)
        assert not expected
        got = params.get(["chunk_size", "compression", "topic_prefixes", "subscription_depth"])
        assert all(_same(got[k], DEFAULTS[k]) for k in got), got
        assert proc.poll() is None

    COUNTS.update(accepted=0, refused=0)
    example()
    assert COUNTS["accepted"] == 0 and COUNTS["refused"] > 0, COUNTS


# ------------------------------------------------------------------------------ controller_node
def test_controller_node_fuzzed_parameters_then_a_good_goal_succeeds(launch, node_cmd, ros_node):
    """controller_node's own validator and live sets are tested in test_controller_action.py and
    tests/unit/controller/test_parameters.py; here: random sets, then the defaults back, and a
    round trip goal must still SUCCEED (the node was not wedged by any set)."""
    from rclpy.action import ActionClient
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
    from builtin_interfaces.msg import Duration
    from cdpr_controller_sim import pose_trajectory
    from cdpr_controller_sim.controller_node import _file_defaults
    from cdpr_controller_sim.parameters import SPECS, defaults
    from cdpr_interfaces.action import FollowCableTrajectory
    from cdpr_model import RobotModel

    proc = launch(node_cmd("cdpr_controller_sim", "controller_node") + ["--ros-args", "-p", "real_time_factor:=0.0"],
                  "controller", ready_line="controller_node ready", timeout=90)
    params = Params(ros_node, "controller_node")
    base = {**defaults(_file_defaults()), "real_time_factor": 0.0}
    robot = RobotModel.default()
    start = np.array([1.8, 0.4, 0.1, 0.0, 0.0, 0.0, 1.0])
    up = np.array([1.8, 0.5, 0.3, 0.0, 0.0, 0.0, 1.0])
    tr = pose_trajectory(robot, np.vstack([start, up, start]), 2.0, rate=50.0)
    msg = JointTrajectory(joint_names=list(robot.cable_names))
    msg.header.frame_id = "cdpr_base"
    for k, t in enumerate(tr.times):
        sec = int(math.floor(t))
        msg.points.append(JointTrajectoryPoint(
            positions=tr.positions[k].tolist(), velocities=tr.velocities[k].tolist(),
            accelerations=tr.accelerations[k].tolist(),
            time_from_start=Duration(sec=sec, nanosec=min(int(round((t - sec) * 1e9)), 999_999_999))))
    client = ActionClient(ros_node.node, FollowCableTrajectory, "/cdpr/follow_cable_trajectory")
    assert ros_node.spin_until(client.server_is_ready, 30)

    @FUZZ
    @given(data=st.data())
    def example(data):
        wild: dict = {}
        _fuzz_sets(params, SPECS, data, 4, wild)
        pending = list(wild)
        for _ in range(3):
            pending = [n for n in pending if not params.set(n, base[n])[0]]
        assert not pending, pending
        sent = client.send_goal_async(FollowCableTrajectory.Goal(trajectory=msg))
        assert ros_node.spin_until(sent.done, 30) and sent.result().accepted
        result = sent.result().get_result_async()
        assert ros_node.spin_until(result.done, 120), "goal not finished (a hang guard)"
        res = result.result().result
        assert res.error_code == FollowCableTrajectory.Result.SUCCESSFUL, (res.error_code, res.error_string, wild)
        assert proc.poll() is None

    COUNTS.update(accepted=0, refused=0)
    example()
    assert COUNTS["accepted"] > 0 and COUNTS["refused"] > 0, COUNTS


@pytest.mark.parametrize("node, pkg, exe, param", [
    ("planner_node", "cdpr_planner", "planner_node", "optimize_waypoints:=1000000000"),
    ("model_node", "cdpr_model", "model_node", "capacity_threshold:=-1.0"),
    ("viz_node", "cdpr_bringup", "viz_node", "trail_max_points:=0"),
    ("recorder_node", "cdpr_bringup", "recorder_node", "compression:=zstd"),
])
def test_a_bad_start_value_stops_the_node_with_bad_parameter(ros_env, node_cmd, node, pkg, exe, param):
    import subprocess
    out = subprocess.run(node_cmd(pkg, exe) + ["--ros-args", "-p", param], env=ros_env, capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 2, (out.returncode, out.stderr[-2000:])
    assert "BAD_PARAMETER" in out.stderr and param.split(":=")[0] in out.stderr, out.stderr[-2000:]
