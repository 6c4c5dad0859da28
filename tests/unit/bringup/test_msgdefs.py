"""Schema builder: checked against rosbags' own Jazzy type store (an independent implementation)."""
from __future__ import annotations

import re
from pathlib import Path

import pytest
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from cdpr_bringup.msgdefs import (SEPARATOR, MessageDefinitionError, MessageDefinitionSource,
                                  normalize_type_name)

REPO = Path(__file__).resolve().parents[3]

STD_TYPES = [
    "sensor_msgs/msg/JointState", "geometry_msgs/msg/PoseStamped", "nav_msgs/msg/Path",
    "trajectory_msgs/msg/JointTrajectory", "visualization_msgs/msg/MarkerArray",
    "diagnostic_msgs/msg/DiagnosticArray", "rosgraph_msgs/msg/Clock", "std_msgs/msg/String",
]
CDPR_TYPES = ["cdpr_interfaces/msg/Margins", "cdpr_interfaces/msg/ControllerStatus",
              "cdpr_interfaces/msg/PlannerStats", "cdpr_interfaces/msg/Obstacle"]

JAZZY = get_typestore(Stores.ROS2_JAZZY)


def _sections(text: str) -> dict[str, str]:
    """Split a ros2msg schema into {type name: text}; first section keyed ''."""
    out: dict[str, str] = {}
    for i, chunk in enumerate(text.split(SEPARATOR + "\n")):
        if i == 0:
            out[""] = chunk
            continue
        first, _, rest = chunk.partition("\n")
        m = re.fullmatch(r"MSG: (\S+)", first)
        assert m, f"section {i} does not start with 'MSG: pkg/Name': {first!r}"
        out[m.group(1)] = rest
    return out


@pytest.fixture(scope="module")
def source() -> MessageDefinitionSource:
    return MessageDefinitionSource(extra_dirs=[REPO / "src"])


@pytest.mark.parametrize("msgtype", STD_TYPES)
def test_std_type_dependencies_and_hash_match_rosbags(source, msgtype):
    d = source.definition(msgtype)
    ours = _sections(d.text)
    theirs = _sections(JAZZY.generate_msgdef(msgtype, ros_version=2)[0])
    # Same set of nested types as rosbags derives from its own type store.
    assert set(ours) == set(theirs)
    assert {normalize_type_name(k) for k in ours if k} == set(d.dependencies)
    # The RIHS01 hash read from the installed description equals rosbags' computed one.
    assert d.type_hash == JAZZY.hash_rihs01(msgtype)
    assert d.type_hash.startswith("RIHS01_") and len(d.type_hash) == 7 + 64


@pytest.mark.parametrize("msgtype", STD_TYPES + CDPR_TYPES)
def test_schema_parses_to_same_fields_as_original_msg_files(source, msgtype):
    """Each section of the schema, parsed by rosbags, gives the fields of that type's .msg file."""
    d = source.definition(msgtype)
    secs = _sections(d.text)
    for name, text in secs.items():
        full = normalize_type_name(name) if name else msgtype
        parsed = get_types_from_msg(text, full)
        file_text = source.find_file(full).read_text()
        expected = get_types_from_msg(file_text, full)
        assert parsed == expected
        if full in JAZZY.fielddefs:  # std types: also equal to rosbags' shipped definitions
            assert [f[0] for f in parsed[full][1]] == [f[0] for f in JAZZY.fielddefs[full][1]]


def test_cdpr_type_nested_std_types(source):
    d = source.definition("cdpr_interfaces/msg/Obstacle")
    assert set(d.dependencies) == {"shape_msgs/msg/SolidPrimitive", "geometry_msgs/msg/Polygon",
                                   "shape_msgs/msg/Mesh", "shape_msgs/msg/MeshTriangle",
                                   "geometry_msgs/msg/Point32", "geometry_msgs/msg/Pose",
                                   "geometry_msgs/msg/Point", "geometry_msgs/msg/Quaternion"}
    assert d.text.count(SEPARATOR) == len(d.dependencies)


def test_type_name_forms():
    assert normalize_type_name("std_msgs/String") == "std_msgs/msg/String"
    assert normalize_type_name("std_msgs/msg/String") == "std_msgs/msg/String"
    assert normalize_type_name("Margins", current_package="cdpr_interfaces") == "cdpr_interfaces/msg/Margins"
    with pytest.raises(MessageDefinitionError):
        normalize_type_name("cdpr_interfaces/srv/PlanPath")
    with pytest.raises(MessageDefinitionError):
        normalize_type_name("")


def test_unknown_type_is_a_clear_error(tmp_path):
    src = MessageDefinitionSource(prefixes=[tmp_path], extra_dirs=[])
    with pytest.raises(MessageDefinitionError) as err:
        src.definition("nope_msgs/msg/Nothing")
    assert err.value.code == "MSGDEF_NOT_FOUND"
    assert "nope_msgs/msg/Nothing.msg" in str(err.value)


def test_recursive_definition_rejected(tmp_path):
    d = tmp_path / "share" / "loop_msgs" / "msg"
    d.mkdir(parents=True)
    (d / "A.msg").write_text("B b\n")
    (d / "B.msg").write_text("A a\n")
    src = MessageDefinitionSource(prefixes=[tmp_path], extra_dirs=[])
    with pytest.raises(MessageDefinitionError, match="recursive"):
        src.definition("loop_msgs/msg/A")
