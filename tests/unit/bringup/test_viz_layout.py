"""config/foxglove/cdpr_layout.json: a well-formed Foxglove layout whose panels name what the
live view serves and what a recorded bag holds (the plot paths exist in both)."""
from __future__ import annotations

import json
import re
from pathlib import Path

from cdpr_bringup.viz.scene import JSON_CHANNELS, SCENE_TOPIC, SCHEMAS

REPO = Path(__file__).resolve().parents[3]
LAYOUT = REPO / "config" / "foxglove" / "cdpr_layout.json"
MSG_FILES = {"cdpr_interfaces/msg/Margins": REPO / "src/cdpr_interfaces/msg/Margins.msg",
             "cdpr_interfaces/msg/ControllerStatus": REPO / "src/cdpr_interfaces/msg/ControllerStatus.msg",
             "sensor_msgs/msg/JointState": REPO / ".venv/share/sensor_msgs/msg/JointState.msg"}


def _leaves(tree):
    if isinstance(tree, str):
        return [tree]
    return _leaves(tree["first"]) + _leaves(tree["second"])


def _msg_fields(path: Path) -> set[str]:
    out = set()
    for line in path.read_text().splitlines():
        parts = line.split("#", 1)[0].split()
        if len(parts) >= 2 and "=" not in line.split("#", 1)[0]:     # "type name", not a constant
            out.add(parts[1])
    return out


def test_layout_panels_and_tree_agree():
    d = json.loads(LAYOUT.read_text())
    assert sorted(_leaves(d["layout"])) == sorted(d["configById"])
    kinds = sorted(k.split("!")[0] for k in d["configById"])
    assert kinds == ["3D", "Plot", "Plot", "Plot"]
    topics = d["configById"]["3D!cdpr"]["topics"]
    assert topics[SCENE_TOPIC]["visible"] and topics["/cdpr/scene"]["visible"]   # live view / recorded bag
    assert d["configById"]["3D!cdpr"]["followTf"] == "cdpr_base"


def test_every_plot_path_is_served_live_and_recorded_in_bags():
    d = json.loads(LAYOUT.read_text())
    paths = [p["value"] for k, c in d["configById"].items() if k.startswith("Plot!") for p in c["paths"]]
    assert {"/cdpr/margins.capacity", "/cdpr/margins.dexterity"} <= set(paths)          # γC, γD
    assert {f"/cdpr/joint_states.effort[{k}]" for k in range(8)} <= set(paths)          # tensions
    assert "/viz/tracking_error.max" in paths and "/cdpr/controller_status.tracking_error_max" in paths
    for value in paths:
        m = re.fullmatch(r"(/[\w/]+)\.(\w+)(\[\d+\])?", value)
        assert m, value
        topic, field = m.group(1), m.group(2)
        schema = JSON_CHANNELS[topic]                       # the live view serves it ...
        assert field in SCHEMAS[schema]["properties"], value
        if topic.startswith("/cdpr/"):                      # ... and a bag has it under the same path
            assert field in _msg_fields(MSG_FILES[schema]), value
