"""Seeded scene generators (cdpr_model.scene_generators): determinism, schema, valid start/goal.

Start/goal validity is re-checked with an independent brute-force oracle (dense points along the
cable segments and on the platform box against the closed-form point-to-box distance), not with
the scene's own collision code.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from cdpr_model import RobotModel
from cdpr_model.errors import ConfigError
from cdpr_model.scene import Scene
from cdpr_model.scene_generators import GENERATORS, SHELF_TOP, generate, random_clutter, shelf

REPO = Path(__file__).resolve().parents[3]


@pytest.fixture(scope="module")
def robot():
    return RobotModel.default()


def _rot_z(yaw):
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _box_distance(points, ob):
    """Closed-form distance of world points to a box obstacle entry {dimensions, position, yaw}."""
    R = _rot_z(float(ob.get("yaw", 0.0)))
    q = (points - np.asarray(ob["position"])) @ R
    return np.linalg.norm(np.maximum(np.abs(q) - 0.5 * np.asarray(ob["dimensions"]), 0.0), axis=-1)


def _oracle_free(robot, pose_entry, obstacles, clearance):
    """True when every cable (dense 2 mm points) keeps cable_radius + clearance from every box and
    the platform box (surface grid, 1 cm) keeps clearance from every box."""
    p = np.asarray(pose_entry["position"], dtype=float)
    R = _rot_z(float(pose_entry.get("yaw", 0.0)))
    A = p + np.asarray(robot.anchor_points) @ R.T          # platform attachment points (world)
    B = np.asarray(robot.exit_points)
    t = np.linspace(0.0, 1.0, 2001)[:, None]
    half = 0.5 * np.asarray(robot.platform_size)
    g = [np.linspace(-h, h, max(2, int(2 * h / 0.01) + 1)) for h in half]
    X, Y, Z = np.meshgrid(*g, indexing="ij")
    plat = np.stack([X.ravel(), Y.ravel(), Z.ravel()], axis=1)
    plat = plat[np.any(np.isclose(np.abs(plat), half), axis=1)] @ R.T + p
    for ob in obstacles:
        assert ob["shape"] == "box"
        if _box_distance(plat, ob).min() < clearance:
            return False
        for a, b in zip(A, B):
            # the cable's first 5 cm at the platform are excluded, as in the scene model
            pts = a + t * (b - a)
            pts = pts[np.linalg.norm(pts - a, axis=1) > 0.05]
            if _box_distance(pts, ob).min() < robot.cable_radius + clearance:
                return False
    return True


def test_clutter_is_deterministic_per_seed(robot):
    a, b = random_clutter(5, robot=robot), random_clutter(5, robot=robot)
    assert a == b
    c = random_clutter(6, robot=robot)
    assert c["obstacles"] != a["obstacles"]
    assert a["name"] == "clutter_12_s5"


@pytest.mark.parametrize("seed", [1, 2, 3, 17])
def test_clutter_scene_loads_with_valid_start_and_goal(robot, seed):
    doc = random_clutter(seed, robot=robot)
    scene = Scene.from_dict(doc, robot)                    # validates start/goal against obstacles
    bases = [o for o in doc["obstacles"] if not o["id"].endswith("_top")]
    assert len(bases) == 12
    lo, hi = np.asarray(robot.frame_min), np.asarray(robot.frame_max)
    for o in doc["obstacles"]:
        z0 = o["position"][2] - o["dimensions"][2] / 2
        assert z0 == pytest.approx(0.0) or o["id"].endswith("_top")      # resting on the floor (or a stack)
        assert lo[0] < o["position"][0] < hi[0] and lo[1] < o["position"][1] < hi[1]
    poses = np.stack([scene.start, scene.goal])
    assert np.all(scene.state_valid(poses))
    assert np.all(robot.capacity_margin(poses) >= 0.0)
    for key in ("start", "goal"):
        assert _oracle_free(robot, doc[key], doc["obstacles"], doc["safety_clearance"]), key


def test_clutter_rejects_bad_input_with_config_errors(robot):
    with pytest.raises(ConfigError, match="n_boxes"):
        random_clutter(1, n_boxes=-1, robot=robot)
    with pytest.raises(ConfigError, match="seed"):
        random_clutter("x", robot=robot)
    with pytest.raises(ConfigError, match="size_range"):
        random_clutter(1, robot=robot, size_range=(0.5, 0.1))
    with pytest.raises(ConfigError, match="placed only"):         # bounded: never hangs
        random_clutter(1, n_boxes=200, robot=robot, max_tries=300)


def test_shelf_goal_is_high_and_valid_and_matches_the_yaml(robot):
    doc = shelf(robot=robot)
    assert doc["goal"]["position"][2] > SHELF_TOP > 1.8
    scene = Scene.from_dict(doc, robot)
    assert robot.capacity_margin(scene.goal[None])[0] >= 0.0
    for key in ("start", "goal"):
        assert _oracle_free(robot, doc[key], doc["obstacles"], doc["safety_clearance"]), key
    # the goal sits between the side panels, above the top tray
    panels = [o for o in doc["obstacles"] if o["id"].startswith("panel")]
    gx = doc["goal"]["position"][0]
    assert min(p["position"][0] for p in panels) < gx < max(p["position"][0] for p in panels)
    shipped = yaml.safe_load((REPO / "config/scenarios/shelf.yaml").read_text())
    assert shipped["goal"]["position"] == pytest.approx(doc["goal"]["position"])
    assert len(shipped["obstacles"]) == len(doc["obstacles"])
    for a, b in zip(shipped["obstacles"], doc["obstacles"]):
        assert a["id"] == b["id"]
        assert a["dimensions"] == pytest.approx(b["dimensions"])
        assert a["position"] == pytest.approx(b["position"])
    assert Scene.load("shelf", robot).name == "shelf"
    with pytest.raises(ConfigError, match="goal_x"):
        shelf(robot=robot, goal_x=3.0)


def test_generate_by_name(robot):
    assert set(GENERATORS) >= {"clutter", "shelf"}
    assert generate("clutter", 4, robot) == random_clutter(4, robot=robot)
    with pytest.raises(ConfigError, match="unknown scene generator"):
        generate("nope", 1, robot)


def test_the_oracle_sees_a_cable_collision(robot):
    """The oracle is not vacuous: a 0.9 m counter at y = 2 cuts cable 5 of the start pose
    (Scene.collisions reports cable_5/counter for the same document)."""
    counter = {"id": "counter", "shape": "box", "dimensions": [1.6, 0.5, 0.9], "position": [1.8, 2.0, 0.45]}
    start = {"position": [1.8, 0.4, 0.1], "yaw": 0.0}
    assert not _oracle_free(robot, start, [counter], 0.005)
    lower = dict(counter, dimensions=[1.2, 0.5, 0.7], position=[1.8, 2.0, 0.35])
    assert _oracle_free(robot, start, [lower], 0.005)
    doc = {"start": start, "obstacles": [counter]}
    scene = Scene.from_dict(doc, robot, validate=False)
    assert "cable_5/counter" in [c.label for c in scene.collisions(scene.start)]
