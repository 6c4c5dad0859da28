"""Scenario files: loading, validation errors, and the properties the icra2021 reconstruction must have."""
from __future__ import annotations

import numpy as np
import pytest
import yaml

import collision_oracle as orc
from cdpr_model import ConfigError, Obstacle, Scene, pose_from_xyz_yaw
from cdpr_model.geometry import interpolate_poses
from cdpr_model.paths import config_path
from cdpr_model.robot_files import load_robot

YAW = 0.0     # the paper plans at constant yaw 0 between these poses
BOX = 0.445


def test_available_and_load(robot):
    names = Scene.available()
    assert {"icra2021", "empty", "narrow_passage"} <= set(names)
    for name in names:
        meant_for = yaml.safe_load(config_path("scenarios", name + ".yaml").read_text()).get("robot")
        sc = Scene.load(name, load_robot(meant_for) if meant_for else robot)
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


# ------------------------------------------------------------------ narrow_passage
WALL_Y, WALL_T = 2.12, 0.10                       # wall slab y in [2.07, 2.17]
WINDOW_X, WINDOW_Z = (0.78, 2.86), (0.98, 1.52)   # the only opening
# hand-made path at x = 1.8, yaw 0: (y, z) in the middle of the free band of heights
PASSAGE = [[0.4, 0.1], [0.5, 0.181], [0.6, 0.214], [0.7, 0.245], [0.8, 0.31], [0.9, 0.384], [1.0, 0.456],
           [1.1, 0.528], [1.2, 0.601], [1.3, 0.673], [1.4, 0.746], [1.5, 0.819], [1.6, 0.89], [1.7, 0.964],
           [1.8, 1.036], [1.9, 1.108], [2.0, 1.151], [2.1, 1.181], [2.2, 1.163], [2.3, 1.131], [2.4, 1.065],
           [2.5, 0.993], [2.6, 0.919], [2.7, 0.848], [2.8, 0.775], [2.9, 0.703], [3.0, 0.63], [3.1, 0.558],
           [3.2, 0.485], [3.3, 0.413], [3.4, 0.34], [3.5, 0.268], [3.6, 0.1]]


def slab_crossings(robot, pose):
    """Independent of the library: points where the cables cross the wall's two faces (plane
    intersections of the segments exit point -> anchor, anchors from the oracle's rotation)."""
    R = orc.quat_to_matrix(pose[3:])
    B = pose[:3] + robot.anchor_points @ R.T
    pts = []
    for face in (WALL_Y - WALL_T / 2, WALL_Y + WALL_T / 2):
        for a, b in zip(robot.exit_points, B):
            t = (face - b[1]) / (a[1] - b[1])
            if 0.0 <= t <= 1.0:
                pts.append(b + t * (a - b))
    return np.array(pts)


@pytest.fixture(scope="module")
def narrow(robot):
    return Scene.load("narrow_passage", robot)


def test_narrow_passage_wall_is_closed_except_the_window(narrow):
    """Points of the wall slab below its top are inside a board unless they are in the window."""
    x, z = np.meshgrid(np.linspace(0.013, 3.657, 90), np.linspace(0.011, 2.39, 60))
    pts = np.stack([x.ravel(), np.full(x.size, WALL_Y + 0.031), z.ravel()], axis=1)
    inside = np.zeros(len(pts), dtype=bool)
    for ob in narrow.obstacles:
        inside |= orc.shape_distance(pts, ob.shape, ob.dimensions, ob.pose) == 0.0
    in_window = ((pts[:, 0] > WINDOW_X[0]) & (pts[:, 0] < WINDOW_X[1])
                 & (pts[:, 2] > WINDOW_Z[0]) & (pts[:, 2] < WINDOW_Z[1]))
    np.testing.assert_array_equal(inside, ~in_window)


def test_narrow_passage_has_a_path_through_the_window(narrow, robot):
    wps, dense = waypoint_path([[1.8, y, z] for y, z in PASSAGE])
    assert all(narrow.motion_valid(a, b) for a, b in zip(wps[:-1], wps[1:]))
    assert np.all(robot.capacity_margin(dense) > 0)
    # the independent reason: every cable crossing the wall does it inside the window
    r = robot.cable_radius
    for pose in dense[::7]:
        pts = slab_crossings(robot, pose)
        assert len(pts) >= 4
        assert np.all((pts[:, 0] - r > WINDOW_X[0]) & (pts[:, 0] + r < WINDOW_X[1]))
        assert np.all((pts[:, 2] - r > WINDOW_Z[0]) & (pts[:, 2] + r < WINDOW_Z[1]))


def test_narrow_passage_is_narrow(narrow, robot):
    """Only a few centimetres of height are free in front of the wall, and the cables fill
    most of the window there; the same path 6 cm lower or higher collides."""
    wps, _ = waypoint_path([[1.8, y, z] for y, z in PASSAGE])
    for dz, board in ((-0.06, "wall_low"), (0.06, "wall_high")):
        moved = wps.copy()
        moved[3:-3, 2] += dz
        assert not all(narrow.motion_valid(a, b) for a, b in zip(moved[:-1], moved[1:]))
        bottleneck = moved[PASSAGE.index([1.9, 1.108])]
        labels = {h.label for h in narrow.collisions(bottleneck)}
        assert labels and all(lab.endswith("/" + board) for lab in labels), labels
    # at y = 1.9 the four far cables span (independent crossing points) most of the window height
    pose = pose_from_xyz_yaw([1.8, 1.9, 1.108], YAW)
    pts = slab_crossings(robot, pose)
    span = np.ptp(pts[:, 2]) + 2 * (robot.cable_radius + narrow.safety_clearance)
    assert 0.8 * (WINDOW_Z[1] - WINDOW_Z[0]) < span < WINDOW_Z[1] - WINDOW_Z[0]
    zs = np.arange(0.9, 1.4, 0.005)
    free = narrow.state_valid(pose_from_xyz_yaw(np.stack([np.full(zs.size, 1.8), np.full(zs.size, 1.9), zs], 1), YAW))
    assert 0.02 < np.ptp(zs[free]) < 0.12
    # the platform cannot rise before it moves forward: the far cables then hit the top board
    assert not narrow.motion_valid(narrow.start, pose_from_xyz_yaw([1.8, 0.4, 0.4], YAW))
    assert {h.label.split("/")[1] for h in narrow.collisions(pose_from_xyz_yaw([1.8, 0.4, 0.4], YAW))} == {"wall_high"}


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
