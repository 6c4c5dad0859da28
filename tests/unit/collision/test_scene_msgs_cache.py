"""The subscriber's parse cache of /cdpr/planning_scene (scene_msgs.obstacles_from_planning_scene
with a cache): the same obstacles as a fresh parse, unchanged messages not parsed again (the very
same objects), a changed one parsed anew, removed ids dropped."""
from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("cdpr_interfaces")  # the message types (the ROS environment)

from cdpr_interfaces.msg import PlanningScene  # noqa: E402

from cdpr_model import RobotModel, Scene  # noqa: E402
from cdpr_model import scene_msgs as sm  # noqa: E402
from cdpr_model.scene_ops import same_obstacle  # noqa: E402


def _msg(obstacles, version):
    m = PlanningScene()
    m.version = version
    m.obstacles = [sm.obstacle_to_msg(o) for o in obstacles]
    return m


def test_the_cache_parses_only_what_changed():
    scene = Scene.load("icra2021", RobotModel.default())
    obs = list(scene.obstacles)
    cache: dict = {}
    first = sm.obstacles_from_planning_scene(_msg(obs, 1), cache)
    fresh = sm.obstacles_from_planning_scene(_msg(obs, 1))
    assert len(first) == len(obs) and all(same_obstacle(a, b) for a, b in zip(first, fresh))
    assert set(cache) == {o.id for o in obs}
    moved = obs[3].with_pose([2.9, 3.1, 0.3, 0.0, 0.0, 0.0, 1.0])
    second = sm.obstacles_from_planning_scene(_msg([*obs[:3], moved, *obs[5:]], 2), cache)
    assert second[0] is first[0] and second[2] is first[2]                 # not parsed again
    assert second[3] is not first[3] and np.allclose(second[3].pose[:3], [2.9, 3.1, 0.3])
    assert obs[4].id not in cache and len(second) == len(obs) - 1           # the removed one is gone
