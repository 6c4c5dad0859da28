"""Robot description loading and validation, and the default robot's start and goal."""
from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest
import yaml

from cdpr_model import ConfigError, RobotModel
from cdpr_model.paths import config_path
from cdpr_model.poses import pose_from_xyz_yaw

DEFAULT_FILE = config_path("robot", "icra2021_8cable.yaml")


def _doc():
    return yaml.safe_load(DEFAULT_FILE.read_text())


def _write(tmp_path: Path, doc, name="robot.yaml") -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(doc) if not isinstance(doc, str) else doc)
    return path


def test_default_robot_matches_paper():
    robot = RobotModel.default()
    assert robot.num_cables == 8
    np.testing.assert_allclose(robot.frame_max - robot.frame_min, [3.67, 4.24, 2.76])
    np.testing.assert_allclose(robot.platform_size, [0.28, 0.28, 0.20])
    assert robot.mass == 5.6 and robot.t_min == 1.0 and robot.t_max == 86.0
    assert robot.cable_names == [f"cable_{i}" for i in range(1, 9)]
    # Exit points on the frame's top; anchors on the platform box.
    assert np.all(robot.exit_points[:, 2] == 2.76)
    assert np.all(np.abs(robot.anchor_points) <= robot.platform_size / 2 + 1e-12)
    assert 0.05 < robot.characteristic_length < 1.0
    assert robot.capacity_normalization == pytest.approx(2 * robot.characteristic_length * 86.0)


def test_paper_start_and_goal_are_wrench_feasible():
    robot = RobotModel.default()
    poses = pose_from_xyz_yaw(np.array([[1.8, 0.4, 0.1], [1.8, 3.6, 0.1]]))
    assert robot.inside_frame(poses).all()
    ms = robot.margins(poses)
    assert ms.wrench_feasible.all() and np.all(ms.capacity > 0.02), ms
    # and the platform does not stick out of the frame: the box half-size fits above the floor
    assert np.all(poses[:, 2] - robot.platform_size[2] / 2 >= -1e-12)


def test_from_yaml_roundtrip(tmp_path):
    robot = RobotModel.from_yaml(_write(tmp_path, _doc()))
    ref = RobotModel.default()
    np.testing.assert_array_equal(robot.exit_points, ref.exit_points)
    assert robot.characteristic_length == ref.characteristic_length


def _mutate(path_keys, value):
    doc = copy.deepcopy(_doc())
    d = doc
    for k in path_keys[:-1]:
        d = d[k]
    d[path_keys[-1]] = value
    return doc


BAD = [
    (("exit_points",), [[0, 0]] * 8, "exit_points"),                              # wrong shape
    (("anchor_points",), [[0, 0, 0]] * 7, "anchor_points"),                       # count mismatch
    (("exit_points",), [[0.0, 0.0, float("nan")]] + [[1, 1, 1]] * 7, "exit_points"),   # NaN
    (("platform", "mass"), float("nan"), "platform.mass"),
    (("platform", "mass"), -1.0, "platform.mass"),
    (("platform", "size"), [0.28, 0.28], "size"),
    (("tension", "min"), 86.0, "tension"),                                         # t_min >= t_max
    (("tension", "max"), 0.5, "tension"),
    (("tension", "max"), "lots", "tension.max"),
    (("tension", "min"), float("inf"), "tension.min"),
    (("cable", "max_speed"), [0.5, 0.5], "cable.max_speed"),
    (("characteristic_length",), -0.2, "characteristic_length"),
    (("reference_pose",), [1, 2, 3, 0, 0, 0, 0], "reference_pose"),               # zero quaternion
    (("platform", "center_of_mass"), [0, 0], "center_of_mass"),
]


@pytest.mark.parametrize("keys,value,field", BAD, ids=[f"{'.'.join(k)}-{i}" for i, (k, _, _) in enumerate(BAD)])
def test_bad_robot_files_raise_config_error_naming_file_and_field(tmp_path, keys, value, field):
    path = _write(tmp_path, _mutate(keys, value))
    with pytest.raises(ConfigError) as err:
        RobotModel.from_yaml(path)
    assert str(path) in str(err.value) and field in str(err.value)
    assert err.value.code == "BAD_CONFIG"


def test_too_few_cables(tmp_path):
    doc = _doc()
    doc["exit_points"] = doc["exit_points"][:6]
    doc["anchor_points"] = doc["anchor_points"][:6]
    assert RobotModel.from_yaml(_write(tmp_path, doc)).num_cables == 6     # m = n: suspended, fine
    doc["exit_points"] = doc["exit_points"][:5]
    doc["anchor_points"] = doc["anchor_points"][:5]
    path = _write(tmp_path, doc)
    with pytest.raises(ConfigError, match="needs m >= n = 6 cables .* got m = 5") as err:
        RobotModel.from_yaml(path)
    assert str(path) in str(err.value)
    doc.update(motion="planar_xy", exit_points=doc["exit_points"][:2], anchor_points=doc["anchor_points"][:2])
    with pytest.raises(ConfigError, match="3-DoF platform .planar_xy. needs m >= n = 3"):
        RobotModel.from_yaml(_write(tmp_path, doc))
    doc["motion"] = "helical"
    with pytest.raises(ConfigError, match="field 'motion' must be one of spatial, planar_xy"):
        RobotModel.from_yaml(_write(tmp_path, doc))


def test_missing_and_malformed_files(tmp_path):
    with pytest.raises(ConfigError, match="not found"):
        RobotModel.from_yaml(tmp_path / "nope.yaml")
    with pytest.raises(ConfigError, match="not valid YAML"):
        RobotModel.from_yaml(_write(tmp_path, "exit_points: [1, 2\n"))
    with pytest.raises(ConfigError, match="mapping"):
        RobotModel.from_yaml(_write(tmp_path, "- 1\n- 2\n"))
    doc = _doc()
    del doc["tension"]["max"]
    with pytest.raises(ConfigError, match="tension.max"):
        RobotModel.from_yaml(_write(tmp_path, doc))
