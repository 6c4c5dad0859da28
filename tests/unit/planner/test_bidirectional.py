"""goal_tree (cdpr_planner.bidirectional): off by default (the paper's single tree), seeded runs
reproducible, a join grafts a verified path ending at the exact goal, and EndpointSplitValidity
accepts a rejected end-point motion only when each of its pieces passes the motion validator."""
from __future__ import annotations

import numpy as np

from cdpr_model import RobotModel
from cdpr_model.scene import Scene
from cdpr_planner import AfgRrtStar, PlannerConfig, ValidityModel
from cdpr_planner.bidirectional import EndpointSplitValidity
from cdpr_planner.transition import interpolate

ROBOT = RobotModel.default()
SCENE = Scene.load("icra2021", ROBOT)
GOAL = np.array([2.46, 0.49, 2.47, 0.0, 0.0, -0.1132, 0.99357])
GOAL[3:] /= np.linalg.norm(GOAL[3:])


def test_default_config_is_the_single_tree():
    assert PlannerConfig().goal_tree is False
    assert PlannerConfig.default_file().goal_tree is False


def test_goal_tree_plans_are_seeded_and_end_at_the_goal():
    cfg = PlannerConfig(goal_tree=True, max_iterations=2000, time_limit=300.0)
    a = AfgRrtStar(ROBOT, SCENE, cfg).plan(SCENE.start, GOAL, seed=3)
    b = AfgRrtStar(ROBOT, SCENE, cfg).plan(SCENE.start, GOAL, seed=3)
    assert a.success and b.success, (a.message, b.message)
    assert np.array_equal(a.raw_path, b.raw_path)
    assert np.allclose(a.raw_path[0], SCENE.start) and np.allclose(a.raw_path[-1], GOAL, atol=1e-12)
    # every raw edge passes the planner's own motion check (split at the end points only)
    vm = EndpointSplitValidity.wrap(ValidityModel.from_model(ROBOT, SCENE), np.stack([a.raw_path[0], a.raw_path[-1]]), 0.01)
    assert np.all(vm.motions_valid(a.raw_path[:-1], a.raw_path[1:]))


class _Gate:
    """A motion validator that rejects any motion longer than 3 cm (states all valid)."""

    def valid(self, a, b):
        return np.linalg.norm(np.asarray(b)[:, :3] - np.asarray(a)[:, :3], axis=1) <= 0.03


def test_endpoint_split_rechecks_only_motions_at_the_end_points():
    base = ValidityModel(ROBOT.frame_min, ROBOT.frame_max, lambda p: np.ones(len(p), dtype=bool), _Gate(),
                         ROBOT.margins)
    end = np.array([1.0, 1.0, 1.0, 0.0, 0.0, 0.0, 1.0])
    other = end.copy(); other[2] += 0.2
    far = end.copy(); far[2] += 0.5
    vm = EndpointSplitValidity.wrap(base, end[None], piece=0.01, max_length=0.3)
    a = np.stack([end, other, other + [0.0, 0.0, 0.1, 0, 0, 0, 0], end])
    b = np.stack([other, end, other, far])
    # 0.2 m from/to the end point: re-checked in 1 cm pieces -> valid; not touching it -> the
    # plain answer (0.1 m > 3 cm -> invalid); longer than max_length -> not re-checked
    assert vm.motions_valid(a, b).tolist() == [True, True, False, False]
    assert not base.motions_valid(end[None], other[None])[0]
    assert vm.counters is base.counters and vm.counters.motion_checks > 4
    # the pieces are the motion's own: interpolate at the piece fractions, consecutive pieces meet
    pts = interpolate(end, other, np.linspace(0.0, 1.0, 21))
    assert np.allclose(pts[0], end) and np.allclose(pts[-1], other)
