"""controller_node's parameters, ROS-free (issue 26 item 5): every parameter declared with a type
and a range, its validator, the docs table generated from the declarations, the parameter file
complete, and — the property — every accepted set of live values takes effect in the simulation
(and the simulation still runs with it)."""
from __future__ import annotations

import math
from dataclasses import fields
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cdpr_controller_sim import ControllerConfig, ControllerSimulation, pose_trajectory
from cdpr_controller_sim import parameters as P
from cdpr_controller_sim.config import parameters_from_document
from cdpr_model import pose_from_xyz_yaw

REPO = Path(__file__).resolve().parents[3]
FILE = parameters_from_document(yaml.safe_load((REPO / "config/controller.yaml").read_text()), "controller_node",
                                "config/controller.yaml")


def test_every_parameter_is_declared_with_a_type_range_and_a_valid_default():
    d = P.defaults(FILE)
    assert set(FILE) == set(P.BY_NAME), "config/controller.yaml must list every parameter (and no other)"
    for spec in P.SPECS:
        assert spec.kind in (bool, int, float, str)
        if spec.kind in (int, float):
            assert spec.low is not None and spec.high is not None and spec.low <= spec.high, spec.name
        assert P.problem(spec.name, d[spec.name]) == "", (spec.name, d[spec.name])
        assert isinstance(d[spec.name], spec.kind) and not (spec.kind is int and isinstance(d[spec.name], bool))
    assert P.config_problem(d) == ""
    # the ControllerConfig fields are all parameters
    config_fields = set(P.config_defaults())
    assert config_fields <= set(P.BY_NAME)


def test_the_docs_table_is_the_declarations():
    text = (REPO / "docs/controller.md").read_text()
    block = text.split("<!-- parameters:begin -->\n")[1].split("\n<!-- parameters:end -->")[0]
    assert block == P.markdown_table(FILE)


@pytest.mark.parametrize("name, value, says", [
    ("limit_tolerance", math.nan, "NaN"), ("limit_tolerance", -0.1, "out of range"), ("limit_tolerance", math.inf, ""),
    ("settle_time", math.inf, "finite"), ("real_time_factor", -1.0, "out of range"), ("stop_time", 0.01, "out of range"),
    ("collision_stop_time", 0.02, "or 0"), ("collision_stop_time", 0.0, ""), ("max_trajectory_points", 1, "out of range"),
    ("max_trajectory_points", 2.5, "integer"), ("stream_depth", True, "integer"), ("kp", "1", "number"),
    ("frame_id", "", "must not be empty"), ("scenario", 3, "string"), ("collision_recovery", 1, "bool"),
    ("no_such_parameter", 1.0, "not a parameter"),
])
def test_problem_says_why(name, value, says):
    why = P.problem(name, value)
    assert (why == "") == (says == "") and says in why, why


def test_cross_field_rules_come_from_the_config():
    d = P.defaults(FILE)
    assert "control_rate" in P.config_problem({**d, "control_rate": 500.0})


_LIVE_CONFIG = [s for s in P.SPECS if s.live and s.name in P.config_defaults()]


def _value(spec: P.ParamSpec) -> st.SearchStrategy:
    if spec.kind is bool:
        return st.booleans()
    if spec.kind is int:
        return st.integers(int(spec.low), int(min(spec.high, 10_000)))
    lo, hi = float(spec.low), float(spec.high)
    hi = min(hi, 100.0)
    base = st.floats(lo, hi, allow_nan=False, allow_infinity=False)
    return st.one_of(base, st.just(0.0)) if spec.zero_ok else base


@st.composite
def _live_changes(draw) -> dict:
    names = draw(st.lists(st.sampled_from([s.name for s in _LIVE_CONFIG]), min_size=1, max_size=6, unique=True))
    return {n: draw(_value(P.BY_NAME[n])) for n in names}


@pytest.fixture(scope="module")
def short(robot, start_pose):
    return pose_trajectory(robot, np.vstack([start_pose, pose_from_xyz_yaw(np.array([1.8, 0.6, 0.4]))]), 1.5,
                           rate=100.0)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(changes=_live_changes())
def test_an_accepted_live_set_takes_effect_and_the_simulation_runs(robot, start_pose, short, changes):
    base = P.defaults(FILE)
    merged = {**base, **changes}
    assert all(P.problem(k, v) == "" for k, v in changes.items())
    why = P.config_problem(merged)
    if why:                                    # refused as a whole (a cross-field rule): nothing to apply
        return
    sim = ControllerSimulation(robot, None, ControllerConfig.from_parameters(base))
    sim.hold(start_pose)
    sim.reconfigure(ControllerConfig.from_parameters(merged))
    cfg = sim.config
    flat = {**{f.name: getattr(cfg.faults, f.name) for f in fields(cfg.faults)},
            **{f.name: getattr(cfg, f.name) for f in fields(cfg) if f.name not in ("prototype", "pid", "faults")}}
    for name, value in changes.items():
        assert flat[name] == value, name                                  # it took effect
    n = sim._n_coll
    assert n == 0                                                         # no scene: no collision check
    try:
        sim.load(short)
    except Exception as exc:  # noqa: BLE001 - a refusal of the trajectory is a documented outcome
        from cdpr_controller_sim import TrajectoryError
        assert isinstance(exc, TrajectoryError), exc
        return
    sim.advance(short.times[-1] + 0.2, stop_when_finished=False)        # runs (or stops on a fault) — no crash
    assert np.all(np.isfinite(sim.proto.x))
