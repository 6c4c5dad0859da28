"""Objectives (positive, additive, reward margins) and the config file."""
import math
from pathlib import Path

import numpy as np
import pytest

from cdpr_model.errors import ConfigError
from cdpr_planner import PlannerConfig, StateMargins, make_objective

REPO = Path(__file__).resolve().parents[3]


def _cost(obj, arc, c, d):
    """The objective's cost of a motion along x sampled at ``arc`` (its poses do not matter here)."""
    poses = np.zeros((arc.size, 7))
    poses[:, 0], poses[:, 6] = arc, 1.0
    return obj.motion_cost(poses, arc, StateMargins(np.asarray(c, float), np.asarray(d, float)))


@pytest.mark.parametrize("name", ["combined", "capacity", "dexterity", "length"])
def test_edge_cost_positive_and_additive(name):
    obj = make_objective(name, 0.1)
    rng = np.random.default_rng(0)
    for _ in range(20):
        arc = np.linspace(0.0, rng.uniform(0.01, 1.0), 21)
        # a linear field along the edge: trapezoid is exact, so splitting must add up exactly
        c = np.linspace(rng.uniform(0, 0.8), rng.uniform(0, 0.8), 21)
        d = np.linspace(rng.uniform(0, 1), rng.uniform(0, 1), 21)
        whole = _cost(obj, arc, c, d)
        k = int(rng.integers(1, 20))
        parts = _cost(obj, arc[:k + 1], c[:k + 1], d[:k + 1]) + _cost(obj, arc[k:], c[k:], d[k:])
        assert whole > 0
        assert math.isclose(whole, parts, rel_tol=1e-12)
        assert obj.lower_bound(arc[-1]) <= whole + 1e-15
        # closed form: ∫(γmax - γ) ds + η L for a linear γ
        gmax = 2.0 if name == "combined" else 1.0
        g = {"combined": c + d, "capacity": c, "dexterity": d, "length": None}[name]
        expect = arc[-1] if g is None else arc[-1] * (gmax - 0.5 * (g[0] + g[-1])) + 0.1 * arc[-1]
        assert math.isclose(whole, expect, rel_tol=1e-9)
        # the state cost integrates to the motion cost (OMPL's stateCost / motionCost pair)
        poses = np.zeros((21, 7))
        rate = obj.state_cost(poses, StateMargins(c, d))
        assert np.all(rate > 0)
        assert math.isclose(float(np.sum(0.5 * (rate[1:] + rate[:-1]) * np.diff(arc))), whole, rel_tol=1e-12)


def test_combined_prefers_high_margin_edges():
    obj = make_objective("combined", 0.1)
    arc = np.linspace(0, 1, 11)
    low = _cost(obj, arc, np.full(11, 0.2), np.full(11, 0.5))
    high = _cost(obj, arc, np.full(11, 0.6), np.full(11, 0.5))
    longer_high = _cost(obj, arc * 1.2, np.full(11, 0.6), np.full(11, 0.5))
    assert high < low
    assert longer_high < low          # 20 % longer but 0.4 more γ is still better
    assert _cost(make_objective("length"), arc, np.full(11, 0.2), np.full(11, 0.5)) == 1.0


def test_unknown_objective_rejected():
    with pytest.raises(ValueError):
        make_objective("speed")


def test_planner_yaml_holds_table_one():
    cfg = PlannerConfig.from_yaml(REPO / "config" / "planner.yaml")
    assert cfg.neighbor_radius == 0.15
    assert cfg.goal_tolerance == 0.15
    assert math.isclose(cfg.goal_angle_tolerance, math.pi / 16)
    assert cfg.transition_ratio == 0.05
    assert cfg.d_min == 0.05
    assert cfg.goal_bias == 0.7
    assert cfg.rotation_mode == "yaw" and cfg.objective == "combined" and cfg.anytime is False
    assert cfg == PlannerConfig()                 # the file and the dataclass defaults agree


def test_config_errors(tmp_path):
    bad = tmp_path / "p.yaml"
    bad.write_text("planner_node:\n  ros__parameters:\n    neighbour_radius: 0.1\n")
    with pytest.raises(ConfigError, match="neighbour_radius"):
        PlannerConfig.from_yaml(bad)
    bad.write_text("planner_node:\n  ros__parameters:\n    goal_bias: 1.5\n")
    with pytest.raises(ConfigError, match="goal_bias"):
        PlannerConfig.from_yaml(bad)
    bad.write_text("other: {}\n")
    with pytest.raises(ConfigError, match="ros__parameters"):
        PlannerConfig.from_yaml(bad)
    with pytest.raises(ConfigError):
        PlannerConfig(rotation_mode="xyz")
    with pytest.raises(ConfigError):
        PlannerConfig(max_iterations=0)

