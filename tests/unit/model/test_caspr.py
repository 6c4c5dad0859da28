"""CASPR SCDM import/export (cdpr_model.io.caspr), the robot library and load_robot()."""
from __future__ import annotations

import textwrap

import numpy as np
import pytest

from cdpr_model import ConfigError, RobotModel
from cdpr_model.io.caspr import read_caspr, write_caspr
from cdpr_model.robot_files import available_robots, load_robot

from model_testlib import library_poses, qhull_capacity

LIBRARY = ["cogiro", "ipanema1", "caroca"]


_poses = library_poses


def _same_model(a: RobotModel, b: RobotModel, poses: np.ndarray, tol: float = 1e-12) -> None:
    np.testing.assert_allclose(a.cable_lengths(poses), b.cable_lengths(poses), rtol=0, atol=tol)
    np.testing.assert_allclose(a.wrench_matrix(poses, homogenized=False), b.wrench_matrix(poses, homogenized=False),
                               rtol=0, atol=tol)


def test_library_is_shipped():
    assert set(LIBRARY) | {"icra2021_8cable"} <= set(available_robots())


@pytest.mark.parametrize("name", LIBRARY + ["icra2021_8cable"])
def test_export_import_round_trip_gives_the_same_model(tmp_path, name):
    robot = load_robot(name)
    bodies, cables = write_caspr(robot, tmp_path)
    assert bodies.name == f"{robot.name}_bodies.xml" and cables.name == f"{robot.name}_cables.xml"
    back = read_caspr(bodies, frame=(robot.frame_min, robot.frame_max),
                      overrides={"cable": {"max_speed": robot.cable_max_speed.tolist(),
                                           "max_acceleration": robot.cable_max_acceleration.tolist()}})
    model = back.robot()
    # our anchors are centred on their bounding box, so the import keeps P where it was
    np.testing.assert_allclose(back.joint_offset, 0.0, atol=1e-12)
    _same_model(robot, model, _poses(robot, np.random.default_rng(3), 100))
    np.testing.assert_allclose(model.characteristic_length, robot.characteristic_length, rtol=1e-6)
    assert (model.mass, model.t_min, model.t_max) == (robot.mass, robot.t_min, robot.t_max)
    np.testing.assert_allclose(model.inertia, robot.inertia, atol=1e-12)
    np.testing.assert_allclose(model.center_of_mass, robot.center_of_mass, atol=1e-12)
    np.testing.assert_allclose(model.platform_size, robot.platform_size, atol=1e-12)


BODIES = """<?xml version="1.0" encoding="utf-8"?>
<bodies_system><links display_range="-3 3 -3 3 0 3">
  <link_rigid num="1" name="test platform">
    <joint type="SPATIAL_EULER_XYZ"/>
    <physical>
      <mass>{mass}</mass>
      <com_location>{com}</com_location>
      <end_location>0 0 0</end_location>
      <inertia ref="{ref}"><Ixx>2.0</Ixx><Iyy>3.0</Iyy><Izz>4.0</Izz><Ixy>0.1</Ixy><Ixz>0.0</Ixz><Iyz>-0.2</Iyz></inertia>
    </physical>
    <parent><num>0</num><location>0 0 0</location></parent>
  </link_rigid>{extra_link}
</links></bodies_system>
"""

# 8 cables, a cube frame of side 2 at height 2.5, a 0.3 x 0.3 x 0.2 platform box whose anchor
# box is centred at (0, 0, 0.1) of the joint frame (so P is 0.1 m above the joint origin)
EXITS = [(-1, -1, 2.5), (1, -1, 2.5), (1, 1, 2.5), (-1, 1, 2.5)] * 2
ANCHORS = [(0.15, 0.15, 0.2), (-0.15, 0.15, 0.2), (-0.15, -0.15, 0.2), (0.15, -0.15, 0.2),
           (-0.15, 0.15, 0.0), (-0.15, -0.15, 0.0), (0.15, -0.15, 0.0), (0.15, 0.15, 0.0)]


def _cables_xml(ref: str = "joint", anchors=ANCHORS, fmax=(500.0,) * 8, extra: str = "", set_id: str = "original",
                pulley: bool = False) -> str:
    parts = []
    for i, (a, b) in enumerate(zip(EXITS, anchors)):
        base = (f"<base_rotating_pulley><fixed_location>{a[0]} {a[1]} {a[2]}</fixed_location>"
                "<pulley_radius>0.05</pulley_radius><cable_entry_vector>0 0 1</cable_entry_vector>"
                "</base_rotating_pulley>" if pulley else
                f"<attachment><link>0</link><location>{a[0]} {a[1]} {a[2]}</location></attachment>")
        parts.append(f"""<cable_ideal name="c{i + 1}" attachment_reference="{ref}">
          <properties><force_min>5</force_min><force_max>{fmax[i]}</force_max></properties>
          <attachments>{base}<attachment><link>1</link><location>{b[0]} {b[1]} {b[2]}</location></attachment>{extra if i == 0 else ""}</attachments>
        </cable_ideal>""")
    return (f'<?xml version="1.0"?>\n<cables default_cable_set="{set_id}"><cable_set id="{set_id}">'
            + "".join(parts) + "</cable_set></cables>\n")


def _write(tmp_path, *, mass=10.0, com="0 0 0.1", ref="com", extra_link="", cables: str | None = None):
    bodies = tmp_path / "t_bodies.xml"
    bodies.write_text(BODIES.format(mass=mass, com=com, ref=ref, extra_link=extra_link))
    (tmp_path / "t_cables.xml").write_text(cables if cables is not None else _cables_xml())
    return bodies


def test_reader_maps_caspr_conventions(tmp_path):
    bodies = _write(tmp_path)
    cm = read_caspr(bodies)                       # cables file found beside the bodies file
    robot = cm.robot()
    assert cm.cable_set == "original" and cm.joint_type == "SPATIAL_EULER_XYZ" and robot.name == "t"
    np.testing.assert_allclose(cm.joint_offset, [0.0, 0.0, -0.1])
    np.testing.assert_allclose(robot.anchor_points, np.array(ANCHORS) - [0.0, 0.0, 0.1])
    np.testing.assert_allclose(robot.exit_points, EXITS)
    np.testing.assert_allclose(robot.platform_size, [0.3, 0.3, 0.2])
    np.testing.assert_allclose(robot.center_of_mass, [0.0, 0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(robot.frame_min, [-1, -1, 0]) and np.testing.assert_allclose(robot.frame_max, [1, 1, 2.5])
    assert (robot.mass, robot.t_min, robot.t_max) == (10.0, 5.0, 500.0)
    np.testing.assert_allclose(robot.inertia, [[2.0, 0.1, 0.0], [0.1, 3.0, -0.2], [0.0, -0.2, 4.0]])
    # a CASPR pose (joint origin q at rotation R) is our pose at q + R (-joint_offset): same lengths
    rot = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])           # 90° about z
    q = np.array([0.2, -0.1, 1.0])
    ours = np.array([*(q + rot @ -cm.joint_offset), 0.0, 0.0, np.sin(np.pi / 4), np.cos(np.pi / 4)])
    caspr_lengths = np.linalg.norm(q + np.array(ANCHORS) @ rot.T - np.array(EXITS), axis=1)
    np.testing.assert_allclose(robot.cable_lengths(ours)[0], caspr_lengths, atol=1e-12)


def test_com_referenced_attachments_and_joint_referenced_inertia(tmp_path):
    com = np.array([0.01, -0.02, 0.05])
    shifted = [tuple(np.array(b) - com) for b in ANCHORS]               # attachments given from the CoM
    bodies = _write(tmp_path, com=" ".join(map(str, com)), ref="joint", cables=_cables_xml("com", shifted))
    robot = read_caspr(bodies).robot()
    np.testing.assert_allclose(robot.anchor_points, np.array(ANCHORS) - [0.0, 0.0, 0.1], atol=1e-12)
    np.testing.assert_allclose(robot.center_of_mass, com - [0.0, 0.0, 0.1], atol=1e-12)
    i_joint = np.array([[2.0, 0.1, 0.0], [0.1, 3.0, -0.2], [0.0, -0.2, 4.0]])
    expected = i_joint - 10.0 * (com @ com * np.eye(3) - np.outer(com, com))    # parallel axes, by hand
    np.testing.assert_allclose(robot.inertia, expected, atol=1e-12)


def test_pulley_cable_sets_and_conservative_bounds(tmp_path):
    fmax = (500.0,) * 7 + (400.0,)
    bodies = _write(tmp_path, cables=_cables_xml(pulley=True, fmax=fmax, set_id="pulleys"))
    cm = read_caspr(bodies, cable_set="pulleys")
    assert len(cm.pulleys) == 8 and cm.pulleys[3].radius == 0.05 and cm.pulleys[3].cable == 3
    np.testing.assert_allclose(cm.robot().exit_points, EXITS)
    pul = cm.robot().pulleys                          # the robot plans on the pulley kinematics
    np.testing.assert_allclose(pul.radii, 0.05) and np.testing.assert_allclose(pul.axes, np.tile([0, 0, 1.0], (8, 1)))
    plain = read_caspr(bodies.parent / "t_bodies.xml", cable_set="pulleys").robot().with_pulleys(None)
    pose = np.array([0.1, -0.2, 1.0, 0, 0, 0, 1.0])
    assert np.all(cm.robot().cable_lengths(pose) > plain.cable_lengths(pose))
    assert cm.robot().t_max == 400.0 and "differ" in cm.description["notes"][0]


@pytest.mark.parametrize("kind, needle", [
    ("two links", "multi-link"),
    ("routed cable", "intermediate"),
    ("spherical joint", "joint type"),
    ("passive spring", "passive spring has no actuated tension"),
    ("unknown set", "available: original"),
    ("link 2", "only base (0) and platform (1)"),
    ("bad number", "expected 3 finite numbers"),
    ("missing file", "not found"),
    ("not xml", "not valid XML"),
    ("six cables less one", "needs m >= n = 6 cables"),
])
def test_unsupported_models_are_clear_errors(tmp_path, kind, needle):
    link2 = ('<link_rigid num="2" name="arm"><joint type="R_X"/><physical><mass>1</mass>'
             '<com_location>0 0 0</com_location><inertia ref="com"><Ixx>1</Ixx><Iyy>1</Iyy><Izz>1</Izz></inertia>'
             '</physical><parent><num>1</num><location>0 0 0</location></parent></link_rigid>')
    routed = "<attachment><link>0</link><location>0 0 3</location></attachment>"
    kwargs: dict = {}
    if kind == "two links":
        bodies = _write(tmp_path, extra_link=link2)
    elif kind == "routed cable":
        bodies = _write(tmp_path, cables=_cables_xml(extra=routed))
    elif kind == "spherical joint":
        bodies = _write(tmp_path)
        bodies.write_text(bodies.read_text().replace("SPATIAL_EULER_XYZ", "S_EULER_XYZ"))
    elif kind == "passive spring":
        bodies = _write(tmp_path, cables=_cables_xml().replace("cable_ideal", "cable_passive_linear_spring", 2))
    elif kind == "unknown set":
        bodies = _write(tmp_path)
        kwargs = {"cable_set": "nope"}
    elif kind == "link 2":
        bodies = _write(tmp_path, cables=_cables_xml().replace("<link>1</link>", "<link>2</link>", 1))
    elif kind == "bad number":
        bodies = _write(tmp_path, cables=_cables_xml().replace("-1 -1 2.5", "-1 -1", 1))
    elif kind == "missing file":
        bodies = tmp_path / "none_bodies.xml"
    elif kind == "not xml":
        bodies = _write(tmp_path, cables="<cables><oops")
    else:
        xml = _cables_xml()

        def drop_first(text: str) -> str:
            first = text.index("<cable_ideal")
            return text[:first] + text[text.index("</cable_ideal>") + len("</cable_ideal>"):]
        six = drop_first(drop_first(xml))
        assert read_caspr(_write(tmp_path, cables=six)).robot().num_cables == 6       # m = n = 6 is fine ...
        bodies = _write(tmp_path, cables=drop_first(six))                             # ... 5 is not
    with pytest.raises(ConfigError) as err:
        read_caspr(bodies, **kwargs).robot()
    assert needle in str(err.value), str(err.value)


def test_load_robot_forms(tmp_path):
    default = load_robot("")
    assert default.name == "icra2021_8cable" and load_robot(None).name == default.name
    assert load_robot("cogiro").name == "cogiro"
    bodies = _write(tmp_path)
    assert load_robot(f"caspr:{bodies}").num_cables == 8
    assert load_robot(f"caspr:{bodies},{tmp_path / 't_cables.xml'}#original").name == "t"
    from cdpr_model.paths import config_path
    assert load_robot(str(config_path("robot", "caroca.yaml"))).name == "caroca"
    with pytest.raises(ConfigError, match="unknown robot 'nope'.*cogiro"):
        load_robot("nope")
    with pytest.raises(ConfigError, match="caspr:<bodies.xml>"):
        load_robot("caspr:a,b,c")


@pytest.mark.parametrize("name", LIBRARY)
def test_library_capacity_matches_the_qhull_oracle(name):
    robot = load_robot(name)
    rng = np.random.default_rng(11)
    poses = _poses(robot, rng, 6, max_angle=0.0)          # yaw 0: the task wrench is the weight at β = 0
    W = robot.wrench_matrix(poses)
    tasks = robot.homogenized_task_wrenches()
    oracle = np.array([qhull_capacity(W[i], tasks, robot.t_min, robot.t_max) for i in range(poses.shape[0])])
    got = robot.margins(poses).capacity_raw
    np.testing.assert_allclose(got, oracle, rtol=1e-9, atol=1e-9 * robot.t_max)

# CASPR's own files are not shipped (read-only source, not ours to copy): the check against them
# is scripts/check_caspr.py (run by hand on a darwinlau/CASPR checkout; docs/robot_model.md).
