"""The planner's parameter ranges (issue 26 items 1 and 3): one spec per PlannerConfig field, the
YAML check and planner_node's declarations read the same table, the values of the issue that
were accepted on main are refused (BAD_CONFIG naming the field and the range), NaN / inf /
wrong types never pass, every default is inside its range, and — the property — a random value
is accepted by PlannerConfig exactly when its field's stated range holds (and the cross-field
rules, checked by hand here)."""
from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from cdpr_model.errors import ConfigError
from cdpr_planner.config import (FLAT, GROUPS, OPTIMIZE_MAX_WAYPOINTS, OPTIMIZE_MIN_PROBE_STEP, PlannerConfig,
                                 field_spec, param_specs)
from param_oracle import inside_stated_range  # tests/support (pytest.ini pythonpath)

SPECS = {s.name: s for s in param_specs()}

#: issue 26 item 3 (accepted on main, then INTERNAL_ERROR, a wedge or a nonsense band) and item 1
ISSUE_VALUES = [
    ("optimize_waypoints", 1_000_000_000), ("optimize_length_slack", 1e308), ("optimize_probe_step", 1e-300),
    ("optimize_probe_step", 1e-4), ("optimize_probe_step", 1e-3), ("capacity_threshold", -1.0), ("max_step", 0.0),
    ("tension_margin_reference", 1e-300), ("optimize_max_iterations", 10 ** 9), ("timing_grid_step", 1e-9),
    ("edge_resolution", 1e-12), ("check_step", 1e-12), ("check_step", 1e-4), ("check_step", 1e-3), ("optimize_waypoints", 50),
    ("optimize_max_iterations", 100), ("speed_scale", 0.01), ("acceleration_scale", 0.05), ("trajectory_rate", 1e12), ("sample_max_tries", 10 ** 12),
    ("max_refinements", 10 ** 6), ("time_limit", 1e308), ("postprocess_time_limit", 1e308),
]


def test_every_field_has_a_spec_named_by_its_flat_name_and_its_default_is_valid():
    assert list(SPECS) == list(FLAT) and len(SPECS) == 54
    for group, cls in GROUPS:
        for f in dataclasses.fields(cls):
            s = field_spec(f)
            assert FLAT[s.name] == (group, f.name)
            assert s.kind is type(f.default) and s.problem(f.default) == "", (s.name, f.default)
            if s.kind in (int, float):
                assert s.low is not None and s.high is not None and math.isfinite(s.high), s.name
                assert s.low <= s.high and math.isfinite(s.low), s.name
            assert s.live


@pytest.mark.parametrize("name, value", ISSUE_VALUES)
def test_the_values_of_issue_26_are_refused_naming_the_field_and_the_range(name, value, tmp_path):
    with pytest.raises(ConfigError, match=f"'{name}' = .* is out of range"):
        PlannerConfig(**{name: value})
    f = tmp_path / "planner.yaml"
    f.write_text(yaml.safe_dump({"planner_node": {"ros__parameters": {name: value}}}))
    with pytest.raises(ConfigError) as err:
        PlannerConfig.from_yaml(f)
    assert err.value.code == "BAD_CONFIG"
    assert f"'{name}'" in str(err.value) and str(f) in str(err.value)
    assert "out of range [" in str(err.value)


@pytest.mark.parametrize("name", [n for n, s in SPECS.items() if s.kind is float])
def test_nan_and_inf_are_refused_for_every_float(name):
    for bad in (math.nan, math.inf, -math.inf):
        with pytest.raises(ConfigError, match=f"'{name}'"):
            PlannerConfig(**{name: bad})


def test_wrong_types_are_refused():
    with pytest.raises(ConfigError, match="'optimize_waypoints' must be an integer"):
        PlannerConfig(optimize_waypoints=3.5)
    with pytest.raises(ConfigError, match="'rotation_mode' must be one of yaw | full"):
        PlannerConfig(rotation_mode="roll")
    with pytest.raises(ConfigError, match="'anytime' must be a bool"):
        PlannerConfig(anytime=1)
    with pytest.raises(ConfigError, match="wrong type"):
        PlannerConfig.from_mapping({"optimize_waypoints": "many"})


def test_the_optimizer_loop_bounds_are_the_ranges():
    assert SPECS["optimize_waypoints"].high == OPTIMIZE_MAX_WAYPOINTS == 20
    assert SPECS["optimize_probe_step"].low == OPTIMIZE_MIN_PROBE_STEP == 0.02
    assert SPECS["optimize_max_iterations"].high == 50
    assert PlannerConfig(optimize_waypoints=20, optimize_probe_step=0.02).optimize.n_waypoints == 20
    with pytest.raises(ConfigError, match="out of range"):
        PlannerConfig(optimize_probe_step=0.019)


def test_planner_node_declares_exactly_the_config_specs():
    """One table: planner_node's planner parameters are the config's specs (not a copy)."""
    pytest.importorskip("rclpy")
    from cdpr_planner import planner_node
    node_specs = {s.name: s for s in planner_node.parameter_specs()}
    for name, s in SPECS.items():
        assert node_specs[name] == s
    assert set(node_specs) - set(SPECS) == {s.name for s in planner_node.NODE_SPECS}
    defaults = planner_node.parameter_defaults()
    assert all(s.problem(defaults[s.name]) == "" for s in planner_node.parameter_specs())


def _value_for(s):
    """Values around and far outside the spec's range, NaN / inf, and of another type."""
    if s.kind is bool:
        return st.sampled_from([True, False, 0, "true"])
    if s.kind is str:
        return st.sampled_from(list(s.choices or ("combined", "length")) + ["", "nonsense"])
    lo, hi = float(s.low), float(s.high)
    if s.kind is int:
        return st.one_of(st.integers(int(lo) - 3, int(hi) + 3), st.integers(-(2 ** 63), 2 ** 63 - 1),
                         st.just(float(lo)))
    return st.one_of(st.floats(lo - abs(lo) - 1.0, hi * 2 + 1.0), st.floats(allow_nan=True, allow_infinity=True),
                     st.sampled_from([lo, hi, 0.0, -0.0, 1e-300, 1e308]), st.integers(-5, 5))


@settings(max_examples=300, deadline=None)
@given(st.data())
def test_a_random_value_is_accepted_exactly_when_its_range_and_the_cross_rules_hold(data):
    name = data.draw(st.sampled_from(sorted(SPECS)))
    s = SPECS[name]
    v = data.draw(_value_for(s))
    expected = inside_stated_range(s, v)
    d = {n: PlannerConfig.flat_default(n) for n in SPECS}
    d[name] = v
    if expected:               # the cross-field rules, by hand
        expected = (d["d_max"] == 0 or d["d_max"] > d["d_min"]) and d["max_step"] >= d["min_step"]
    try:
        PlannerConfig(**{name: v})
        accepted = True
    except ConfigError:
        accepted = False
    assert accepted == expected, (name, v)
