"""Loading a recorded bag: every message decoded from the schemas stored in the MCAP file
(``mcap_ros2``), grouped by topic, plus the small helpers the other review modules share.

No ROS needed. A bag whose recorder was killed is read up to its last complete chunk.
"""
from __future__ import annotations

import json
import math
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable

import numpy as np
from mcap.records import Schema
from mcap_ros2.decoder import DecoderFactory

from cdpr_planner.errors import PLAN_ERROR_NAMES  # noqa: F401 (the one table; re-exported) - light: no numpy/model

from ..bagdir import BagError, is_finalized, iter_raw_messages, mcap_files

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


@dataclass
class Recorded:
    """One decoded message: log time [ns] and the decoded object."""

    t_ns: int
    msg: Any


@dataclass
class BagContents:
    """Everything read from a bag, grouped by topic."""

    path: Path
    finalized: bool
    types: dict[str, str] = field(default_factory=dict)
    messages: dict[str, list[Recorded]] = field(default_factory=lambda: defaultdict(list))
    undecodable: dict[str, str] = field(default_factory=dict)

    def get(self, topic: str) -> list[Recorded]:
        return self.messages.get(topic, [])


def load_bag(bag: str | Path) -> BagContents:
    """Read and decode every message of a bag directory (or a single ``.mcap`` file)."""
    bag = Path(bag)
    if not bag.exists():
        raise BagError(f"{bag} does not exist", code="NOT_A_BAG")
    files = mcap_files(bag)
    contents = BagContents(path=bag if bag.is_dir() else bag.parent, finalized=all(is_finalized(f) for f in files))
    factory = DecoderFactory()
    decoders: dict[str, Any] = {}
    for f in files:
        for m in iter_raw_messages(f):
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
                decoders[m.topic] = dec
            try:
                contents.messages[m.topic].append(Recorded(m.log_time_ns, dec(m.data)))
            except Exception as exc:  # noqa: BLE001
                contents.undecodable[m.topic] = f"decode error: {exc}"
    return contents


def _stamp(header: Any) -> float:
    return float(header.stamp.sec) + 1e-9 * float(header.stamp.nanosec)


def _finite(x: float | None) -> float | None:
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def _stats(values: Iterable[float]) -> dict[str, float | None]:
    a = np.asarray(list(values), dtype=float)
    a = a[np.isfinite(a)]
    if a.size == 0:
        return {"mean": None, "min": None, "max": None}
    return {"mean": float(a.mean()), "min": float(a.min()), "max": float(a.max())}


def _path_length(xyz: np.ndarray) -> float:
    if len(xyz) < 2:
        return 0.0
    return float(np.linalg.norm(np.diff(xyz, axis=0), axis=1).sum())


def _pose_xyz(pose: Any) -> list[float]:
    return [float(pose.position.x), float(pose.position.y), float(pose.position.z)]


def _plan_events(contents: BagContents) -> list[dict[str, Any]]:
    events = []
    for rec in contents.get("/cdpr/plan_events"):
        try:
            doc = json.loads(rec.msg.data)
        except (ValueError, AttributeError):
            continue
        if isinstance(doc, dict):
            events.append(doc)
    return events


def _find(doc: Any, key: str) -> Any:
    """First value of ``key`` anywhere in a nested JSON document (planner events are free-form)."""
    if isinstance(doc, dict):
        if key in doc:
            return doc[key]
        for v in doc.values():
            found = _find(v, key)
            if found is not None:
                return found
    elif isinstance(doc, list):
        for v in doc:
            found = _find(v, key)
            if found is not None:
                return found
    return None


def trajectory_arrays(traj: Any) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """(times (T,) [s], positions (T, m) [m], joint names) of a JointTrajectory message."""
    names = list(traj.joint_names)
    times = np.array([float(p.time_from_start.sec) + 1e-9 * float(p.time_from_start.nanosec)
                      for p in traj.points], dtype=float)
    pos = np.array([list(p.positions) for p in traj.points], dtype=float).reshape(len(traj.points), len(names))
    return times, pos, names


