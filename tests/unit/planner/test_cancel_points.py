"""planner_node's cancel points (issue 24: one generic wrapper instead of four stage subclasses):
a ComputePath goal's post-search stages are the node's own stage objects, each wrapped so that a
canceled goal ends at the start of the next stage with CANCELED; a goal not canceled gets the
same plan as the plain pipeline."""
from __future__ import annotations

import numpy as np
import pytest

from cdpr_model import RobotModel, Scene
from cdpr_planner import AfgRrtStar, PlannerConfig
from cdpr_planner.errors import PlanErrorCode
from cdpr_planner.stages import Pipeline

pn = pytest.importorskip("cdpr_planner.planner_node")


class _Goal:
    def __init__(self) -> None:
        self.canceled = False


class _CancelAt:
    """A stage that cancels the goal when it runs (a cancel arriving during that stage)."""

    def __init__(self, stage: object, goal: _Goal) -> None:
        self.stage, self.goal, self.runs = stage, goal, 0

    def run(self, *args: object) -> object:
        self.runs += 1
        self.goal.canceled = True
        return self.stage.run(*args)


@pytest.fixture(scope="module")
def model():
    robot = RobotModel.default()
    return robot, Scene.load("icra2021", robot)


def test_the_goal_pipeline_wraps_the_post_search_stages_of_the_base_pipeline():
    base = Pipeline()
    goal = _Goal()
    wrapped = pn._goal_pipeline(base, goal)
    for name in pn.CANCEL_POINTS:
        stage = getattr(wrapped, name)
        assert isinstance(stage, pn._CancelPoint)
        assert stage._stage is getattr(base, name)       # the node's own stage: its caches are kept
    for name in ("check", "search", "stats"):
        assert getattr(wrapped, name) is getattr(base, name)


def test_an_uncanceled_goal_plans_as_the_plain_pipeline(model):
    robot, scene = model
    cfg = PlannerConfig(time_limit=10.0)
    plain = AfgRrtStar(robot, scene, cfg).plan(scene.start, scene.goal, seed=3)
    goal = _Goal()
    wrapped = AfgRrtStar(robot, scene, cfg, pipeline=pn._goal_pipeline(Pipeline(), goal)).plan(
        scene.start, scene.goal, seed=3)
    assert plain.success and wrapped.success
    np.testing.assert_array_equal(wrapped.smoothed_path, plain.smoothed_path)
    np.testing.assert_array_equal(wrapped.trajectory.positions, plain.trajectory.positions)


@pytest.mark.parametrize("during", ["search", "simplify", "optimize", "recheck"])
def test_a_cancel_during_a_stage_ends_the_plan_at_the_next_cancel_point(model, during):
    robot, scene = model
    goal = _Goal()
    base = Pipeline()
    spy = _CancelAt(getattr(base, during), goal)
    pipeline = pn._goal_pipeline(base.replace(**{during: spy}), goal)
    res = AfgRrtStar(robot, scene, PlannerConfig(time_limit=10.0), pipeline=pipeline).plan(
        scene.start, scene.goal, seed=3)
    assert spy.runs == 1
    assert res.error_code == PlanErrorCode.CANCELED
    assert res.message.endswith("canceled")
    assert res.raw_path.shape[0] >= 2                   # the tree path found before the cancel
    assert res.trajectory is None
