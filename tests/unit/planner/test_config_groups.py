"""PlannerConfig's groups against the flat parameter file: every value of config/planner.yaml
lands in its group field, read independently of the config code (PyYAML on the file), and the
flat views (constructor, attributes, with_changes, to_flat, the node's parameter list) agree."""
from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import pytest
import yaml

from cdpr_model.errors import ConfigError
from cdpr_planner.config import (FLAT, GROUPS, NODE_ONLY_KEYS, OptimizeConfig, PlannerConfig, SearchConfig,
                                 SimplifyConfig, TimingConfig)

REPO = Path(__file__).resolve().parents[3]
FILE = REPO / "config" / "planner.yaml"

#: the flat names whose group field is named differently (the rest: the same name)
RENAMED = {"shortcut": ("simplify", "do_shortcut"), "spline": ("simplify", "do_spline"),
           "optimize": ("optimize", "enabled"), "optimize_length_slack": ("optimize", "length_slack"),
           "optimize_length_weight": ("optimize", "length_weight"), "optimize_waypoints": ("optimize", "n_waypoints"),
           "optimize_probe_step": ("optimize", "probe_step"), "optimize_max_iterations": ("optimize", "max_iterations"),
           "optimize_capacity_margin": ("optimize", "capacity_margin"),
           "postprocess_time_limit": ("postprocess", "time_limit"), "trajectory_rate": ("timing", "rate"),
           "timing_method": ("timing", "method"), "tension_speed_margin": ("timing", "speed_margin"),
           "timing_smoothing": ("timing", "smoothing_time"), "timing_grid_step": ("timing", "grid_step")}


def _file_params() -> dict:
    doc = yaml.safe_load(FILE.read_text())
    return {k: v for k, v in doc["planner_node"]["ros__parameters"].items() if k not in NODE_ONLY_KEYS}


def _changed(value):
    """A different valid value of the same type (for the round trip through a modified file)."""
    if isinstance(value, bool):
        return not value
    if isinstance(value, int):
        return value + 1
    if isinstance(value, float):
        return value * 0.9 if value else 0.0
    return value


def test_every_flat_value_of_the_file_lands_in_its_group():
    params = _file_params()
    assert set(params) == set(PlannerConfig.flat_names()), "the file and the groups list the same 54 settings"
    assert len(params) == 54
    cfg = PlannerConfig.from_yaml(FILE)
    for name, value in params.items():
        group, attr = RENAMED.get(name, (FLAT[name][0], name))
        assert FLAT[name] == (group, attr), name
        got = getattr(getattr(cfg, group), attr)
        assert got == value and type(got) in (type(value), float), (name, got, value)
        # the flat views; ``cfg.optimize`` is the group, whose truth value is the switch
        flat_attr = bool(cfg.optimize) if name == "optimize" else getattr(cfg, name)
        assert cfg.flat(name) == got and flat_attr == got
    assert math.isclose(cfg.search.goal_angle_tolerance, math.pi / 16)
    assert cfg == PlannerConfig()                          # the file and the defaults agree


def test_a_modified_file_round_trips(tmp_path):
    params = _file_params()
    changed = {k: _changed(v) for k, v in params.items()}
    changed.update(max_step=0.4, d_max=0.0, objective="capacity", sampler="uniform", timing_method="kinematic",
                   rotation_mode="full", direction_mode="sphere", wrench_space="task")
    f = tmp_path / "planner.yaml"
    f.write_text(yaml.safe_dump({"planner_node": {"ros__parameters": {**changed, "scenario": "empty"}}}))
    cfg = PlannerConfig.from_yaml(f)
    for name, value in changed.items():
        assert cfg.flat(name) == value, name
    assert cfg.to_flat() == changed
    assert PlannerConfig(**changed) == cfg == PlannerConfig.from_mapping(cfg.to_flat())
    assert cfg.search.max_step == 0.4 and cfg.timing.method == "kinematic" and not cfg.simplify.do_shortcut


def test_groups_flat_arguments_and_with_changes():
    cfg = PlannerConfig(optimize=False, check_step=0.004, optimize_length_slack=0.3)
    assert cfg.optimize.enabled is False and not cfg.optimize and cfg.optimize.length_slack == 0.3
    assert cfg.simplify == SimplifyConfig(check_step=0.004)
    again = cfg.with_changes(optimize=True)                 # the switch only: the other optimizer settings stay
    assert again.optimize == OptimizeConfig(length_slack=0.3) and again.simplify.check_step == 0.004
    grouped = PlannerConfig(search=SearchConfig(anytime=True, max_iterations=50), timing=TimingConfig(rate=50.0))
    assert grouped.anytime is True and grouped.search.max_iterations == 50 and grouped.trajectory_rate == 50.0
    assert grouped.with_changes(search=SearchConfig()).search == SearchConfig()
    assert dataclasses.replace(cfg, check_step=0.01).simplify.check_step == 0.01
    assert {g for g, _ in GROUPS} == {f.name for f in dataclasses.fields(PlannerConfig)}
    with pytest.raises(TypeError, match="neighbour_radius"):
        PlannerConfig(neighbour_radius=0.1)
    with pytest.raises(TypeError, match="SearchConfig"):
        PlannerConfig(search=SimplifyConfig())
    with pytest.raises(AttributeError):
        _ = cfg.no_such_setting


@pytest.mark.parametrize("flat, value", [("check_step", 0.0), ("goal_bias", 1.5), ("optimize_waypoints", 0),
                                         ("timing_method", "fast"), ("max_step", 0.01), ("d_max", 0.01),
                                         ("shortcut", "yes"), ("postprocess_time_limit", -1.0),
                                         ("tension_speed_margin", float("nan"))])
def test_validation_names_the_flat_parameter(flat, value):
    with pytest.raises(ConfigError, match=f"'{flat}'"):
        PlannerConfig(**{flat: value})


def test_tension_margins_scale_with_the_robot():
    cfg = PlannerConfig()
    assert cfg.tension_margins(type("R", (), {"t_max": 172.0})()) == (1.0, 2.0)
    assert cfg.with_changes(tension_margin_reference=0.0).timing.margins_for(5000.0) == (0.5, 1.0)
