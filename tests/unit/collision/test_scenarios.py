"""Scenario files: loading, validation errors, and the properties the icra2021 reconstruction must have."""
from __future__ import annotations

import numpy as np
import pytest
import yaml

import collision_oracle as orc
from cdpr_model import ConfigError, Obstacle, Scene, pose_from_xyz_yaw
from cdpr_model.geometry import interpolate_poses

YAW = 0.0     # the paper plans at constant yaw 0 between these poses
BOX = 0.445


def test_available_and_load(robot):
    names = Scene.available()
    assert {"icra2021", "empty", "narrow_passage"} <= set(names)
    for name in names:
        sc = Scene.load(name, robot)
        assert sc.name == name and sc.start.shape == (7,) and sc.goal.shape == (7,)
    with pytest.raises(ConfigError) as err:
        Scene.load("no_such_scene", robot)
    assert err.value.code == "UNKNOWN_SCENARIO" and "icra2021" in str(err.value)


def test_icra2021_is_the_papers_18_box_scene(icra):
    assert icra.reconstruction and len(icra.obstacles) == 18
    np.testing.assert_allclose(icra.start, [1.8, 0.4, 0.1, 0, 0, 0, 1])
    np.testing.assert_allclose(icra.goal, [1.8, 3.6, 0.1, 0, 0, 0, 1])
    tops = set()
    for ob in icra.obstacles:
        assert ob.shape == "box"
        np.testing.assert_allclose(ob.dimensions, [BOX] * 3)
        level = (ob.pose[2] - BOX / 2) / BOX
        assert abs(level - round(level)) < 1e-9          # resting on the floor or on a box
        if round(level) > 0:                             # ... and then on a box right below it
            below = [o for o in icra.obstacles if np.allclose(o.pose[:2], ob.pose[:2])
                     and abs(o.pose[2] - (ob.pose[2] - BOX)) < 1e-9]
            assert below, ob.id
        tops.add(round(level))
    assert tops == {0, 1, 2}
    # no two boxes overlap (axis-aligned cubes: separated along some axis)
    c = np.array([o.pose[:3] for o in icra.obstacles])
    gap = np.abs(c[:, None] - c[None]).max(axis=2) + np.eye(18) * 10
    assert gap.min() >= BOX - 1e-9


def test_start_and_goal_are_free_of_obstacles_and_rest_on_the_floor(icra):
    ids = {o.id for o in icra.obstacles}
    for pose in (icra.start, icra.goal):
        assert icra.collisions(pose) == []
        yawed = pose_from_xyz_yaw(pose[:3], YAW)
        assert icra.state_valid(yawed)[0]
        assert icra.clearance(yawed).platform_frame == pytest.approx(0.0, abs=1e-12)   # resting contact
        sunk = yawed.copy()
        sunk[2] -= 0.002
        assert "platform/floor" in {h.label for h in icra.collisions(sunk)}


def test_straight_motion_is_blocked_for_the_platform(icra):
    a = pose_from_xyz_yaw(icra.start[:3], YAW)
    b = pose_from_xyz_yaw(icra.goal[:3], YAW)
    assert not icra.motion_valid(a, b)
    states = interpolate_poses(a, b, np.linspace(0, 1, 401))
    platform_hits = {h.label for p in states[::8] for h in icra.collisions(p) if h.first == "platform"}
    assert platform_hits, "the wall must block the platform itself, not only its cables"


def platform_only_free(scene, poses, spacing=0.01):
    """Independent platform-only check: dense surface points vs analytic box distances."""
    half = 0.5 * scene.robot.platform_size
    pts = orc.box_surface_points(half, spacing)
    R = orc.quat_to_matrix(poses[:, 3:])
    world = poses[:, None, :3] + np.einsum("nij,pj->npi", R, pts)
    dmin = np.full(len(poses), np.inf)
    for ob in scene.obstacles:
        dmin = np.minimum(dmin, orc.shape_distance(world, ob.shape, ob.dimensions, ob.pose).min(axis=1))
    return (dmin > scene.safety_clearance + spacing) & (world[..., 2].min(axis=1) >= -1e-9)


def waypoint_path(points):
    wps = pose_from_xyz_yaw(np.array(points, dtype=float), YAW)
    return wps, np.concatenate([interpolate_poses(a, b, np.linspace(0, 1, 60)) for a, b in zip(wps[:-1], wps[1:])])


def test_a_path_exists_over_the_wall_and_is_wrench_feasible(icra, robot):
    wps, dense = waypoint_path([[1.8, 0.4, 0.1], [1.8, 0.4, 0.85], [1.3, 1.6, 0.85], [1.3, 2.6, 0.85],
                                [1.8, 3.6, 0.85], [1.8, 3.6, 0.1]])
    assert all(icra.motion_valid(a, b) for a, b in zip(wps[:-1], wps[1:]))
    assert np.all(robot.capacity_margin(dense) > 0)
    # it has to climb: the same path 0.30 m lower hits the wall
    low = wps.copy()
    low[1:-1, 2] -= 0.30
    assert not all(icra.motion_valid(a, b) for a, b in zip(low[:-1], low[1:]))


def test_platform_only_path_through_the_door_hits_cables(icra):
    wps, dense = waypoint_path([[1.8, 0.4, 0.1], [2.5025, 1.0, 0.1], [2.5025, 3.1, 0.1], [1.8, 3.6, 0.1]])
    assert platform_only_free(icra, dense).all()            # fine for a platform-only planner
    assert not any(icra.motion_valid(a, b) for a, b in zip(wps[:-1], wps[1:]))
    ids = {o.id for o in icra.obstacles}
    labels = {h.label for p in dense[::5] for h in icra.collisions(p)}
    assert labels and all(lab.startswith("cable_") and lab.split("/")[1] in ids for lab in labels)


def test_other_scenarios(robot):
    empty = Scene.load("empty", robot)
    assert empty.obstacles == [] and empty.motion_valid(pose_from_xyz_yaw(empty.start[:3], YAW),
                                                        pose_from_xyz_yaw([1.8, 2.0, 0.8], YAW))
    narrow = Scene.load("narrow_passage", robot)
    assert {o.shape for o in narrow.obstacles} == {"box", "cylinder", "sphere"}
    a = pose_from_xyz_yaw(narrow.start[:3], YAW)
    assert not narrow.motion_valid(a, pose_from_xyz_yaw(narrow.goal[:3], YAW))
    # in the notch at 0.95 m it is free; 0.25 m to the side the platform hits the wall top
    assert narrow.state_valid(pose_from_xyz_yaw([1.8, 2.1, 0.95], YAW))[0]
    assert "platform/wall_left" in {h.label for h in narrow.collisions(pose_from_xyz_yaw([1.55, 2.1, 0.95], YAW))}


# ------------------------------------------------------------------ bad files
GOOD = {"name": "t", "safety_clearance": 0.005, "start": {"position": [1.8, 0.4, 0.1], "yaw": 0.0},
        "obstacles": [{"id": "b1", "shape": "box", "dimensions": [0.4, 0.4, 0.4], "position": [1.0, 2.0, 0.2]}]}


def write(tmp_path, doc):
    path = tmp_path / "scn.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


@pytest.mark.parametrize("patch, field", [
    ({"shape": "cone"}, "obstacles[0].shape"),
    ({"dimensions": [0.4, -0.4, 0.4]}, "obstacles[0].dimensions"),
    ({"dimensions": [0.4, 0.4]}, "obstacles[0].dimensions"),
    ({"dimensions": [0.4, float("nan"), 0.4]}, "obstacles[0].dimensions"),
    ({"position": [1.0, 2.0]}, "obstacles[0].position"),
    ({"orientation": [0, 0, 0.5, 0.5]}, "obstacles[0].orientation"),
    ({"colour": "red"}, "obstacles[0]: unknown field"),
    ({"position": [1.8, 0.5, 0.3]}, "obstacles[0] (id 'b1') overlaps the start"),
    ({"position": [2.04, 0.21, 0.71], "dimensions": [0.1, 0.1, 0.1]}, "/b1"),
])
def test_bad_obstacle_is_a_clear_error(tmp_path, robot, patch, field):
    doc = yaml.safe_load(yaml.safe_dump(GOOD))
    doc["obstacles"][0].update(patch)
    path = write(tmp_path, doc)
    with pytest.raises(ConfigError) as err:
        Scene.from_yaml(path, robot)
    assert str(path) in str(err.value) and field in str(err.value), str(err.value)


def test_bad_top_level_fields(tmp_path, robot):
    for patch, field in (({"safety_clearance": -1}, "safety_clearance"), ({"obstacels": []}, "obstacels"),
                         ({"start": {"position": [1, 2, 3], "yaw": "x"}}, "start.yaw"),
                         ({"floor": {"z": "low"}}, "floor.z")):
        doc = {**GOOD, **patch}
        path = write(tmp_path, doc)
        with pytest.raises(ConfigError) as err:
            Scene.from_yaml(path, robot)
        assert str(path) in str(err.value) and field in str(err.value), str(err.value)
    with pytest.raises(ConfigError):
        Scene.from_yaml(tmp_path / "missing.yaml", robot)


def test_with_obstacles_and_obstacle_validation(icra):
    extra = icra.with_obstacles([{"id": "box_01", "shape": "sphere", "dimensions": [0.1], "position": [1.8, 0.4, 1.0]},
                                 Obstacle("pole", "cylinder", [1.0, 0.05], [3.0, 3.0, 0.5, 0, 0, 0, 1])])
    assert len(extra.obstacles) == 20 and len(icra.obstacles) == 18
    assert extra.obstacles[18].id == "box_01_2"
    pose = pose_from_xyz_yaw([1.8, 0.4, 1.0], YAW)
    assert icra.state_valid(pose)[0] and not extra.state_valid(pose)[0]
    with pytest.raises(ConfigError):
        Obstacle("x", "box", [1, 1], [0, 0, 0, 0, 0, 0, 1])
    with pytest.raises(ConfigError):
        Obstacle("x", "sphere", [0.1], [0, 0, 0, 0, 0, 0, 2])
