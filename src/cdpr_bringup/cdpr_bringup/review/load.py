"""Loading a recorded bag: every readable message decoded from the schemas stored in the MCAP
file (``mcap_ros2``), grouped by topic, with what reading it found (:mod:`cdpr_bringup.bagread`:
messages expected by the file's summary, read, lost, damage), and the topics and codes a run's
bag is expected to hold.

No ROS needed. A bag whose recorder was killed is read up to its last complete chunk; a damaged
one through its chunk index (or from the next whole chunk on), and the loss is counted.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

from mcap.records import Schema
from mcap_ros2.decoder import DecoderFactory

from cdpr_planner.errors import PLAN_ERROR_NAMES  # noqa: F401 (the one table; re-exported) - light: no numpy/model

from ..bagread import read_bag
from .common import BagContents, Recorded, trajectory_arrays

__all__ = ["BagContents", "CONTROLLER_STATES", "EXPECTED_TOPICS", "PLAN_ERROR_NAMES", "Recorded", "load_bag",
           "trajectory_arrays"]

EXPECTED_TOPICS = {
    "/cdpr/plan_events": "std_msgs/msg/String",
    "/cdpr/planned_path": "nav_msgs/msg/Path",
    "/cdpr/cable_trajectory": "trajectory_msgs/msg/JointTrajectory",
    "/cdpr/joint_states": "sensor_msgs/msg/JointState",
    "/cdpr/platform_pose": "geometry_msgs/msg/PoseStamped",
    "/cdpr/controller_status": "cdpr_interfaces/msg/ControllerStatus",
    "/cdpr/margins": "cdpr_interfaces/msg/Margins",
    "/cdpr/cable_lengths": "sensor_msgs/msg/JointState",
    "/cdpr/scene": "visualization_msgs/msg/MarkerArray",
    "/clock": "rosgraph_msgs/msg/Clock",
    "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
}

CONTROLLER_STATES = {0: "IDLE", 1: "RUNNING", 2: "SUCCEEDED", 3: "FAULTED"}


def load_bag(bag: str | Path) -> BagContents:
    """Read and decode every readable message of a bag directory (or a single ``.mcap`` file);
    ``BagContents.checks`` says what could not be read. Raises BagError (NOT_A_BAG, CORRUPT_BAG)
    when nothing of it is an MCAP file."""
    read = read_bag(bag)
    contents = BagContents(path=read.path, finalized=read.finalized, checks=read.files)
    factory = DecoderFactory()
    decoders: dict[str, Any] = {}
    for m in read.messages:
        contents.types.setdefault(m.topic, m.msgtype)
        if m.topic in contents.undecodable:
            continue
        dec = decoders.get(m.topic)
        if dec is None:
            try:
                # the factory caches decoders by schema id: one id per topic keeps them apart
                dec = factory.decoder_for("cdr", Schema(id=len(decoders) + 1, name=m.msgtype,
                                                        encoding="ros2msg", data=m.schema_text.encode()))
            except Exception as exc:  # noqa: BLE001 - a foreign schema must not stop the review
                contents.undecodable[m.topic] = f"no decoder: {exc}"
                continue
            if dec is None:
                contents.undecodable[m.topic] = "no decoder for its schema"
                continue
            decoders[m.topic] = dec
        try:
            contents.messages[m.topic].append(Recorded(m.log_time_ns, dec(m.data)))
        except Exception as exc:  # noqa: BLE001
            contents.undecodable[m.topic] = f"decode error: {exc}"
    return contents
