"""The dicts of :mod:`cdpr_bringup.viz.scene` -> ``foxglove.messages`` objects (no ROS).

The SDK's typed channels (``foxglove.channels.SceneUpdateChannel``) take these objects and send
them protobuf-encoded with the ``foxglove.SceneUpdate`` schema, which the Foxglove 3-D panel
renders natively.
"""
from __future__ import annotations

from typing import Any

try:  # foxglove-sdk >= 0.17 calls them "messages"; foxglove.schemas is the deprecated alias
    from foxglove import messages as fm
except ImportError:  # pragma: no cover - older SDKs
    from foxglove import schemas as fm  # type: ignore[no-redef]

_LINE_TYPES = {0: fm.LinePrimitiveLineType.LineStrip, 1: fm.LinePrimitiveLineType.LineLoop,
               2: fm.LinePrimitiveLineType.LineList}
_DELETION_TYPES = {0: fm.SceneEntityDeletionType.MatchingId, 1: fm.SceneEntityDeletionType.All}


def _vec(d: dict[str, float]) -> Any:
    return fm.Vector3(x=d["x"], y=d["y"], z=d["z"])


def _pt(d: dict[str, float]) -> Any:
    return fm.Point3(x=d["x"], y=d["y"], z=d["z"])


def _color(d: dict[str, float]) -> Any:
    return fm.Color(r=d["r"], g=d["g"], b=d["b"], a=d["a"])


def _pose(d: dict[str, Any]) -> Any:
    q = d["orientation"]
    return fm.Pose(position=_vec(d["position"]), orientation=fm.Quaternion(x=q["x"], y=q["y"], z=q["z"], w=q["w"]))


def _time(d: dict[str, int]) -> Any:
    return fm.Timestamp(d["sec"], d["nsec"])


def _duration(d: dict[str, int]) -> Any:
    return fm.Duration(d["sec"], d["nsec"])


def _line(d: dict[str, Any]) -> Any:
    return fm.LinePrimitive(type=_LINE_TYPES[d["type"]], pose=_pose(d["pose"]), thickness=d["thickness"],
                            scale_invariant=d["scale_invariant"], points=[_pt(p) for p in d["points"]],
                            color=_color(d["color"]), colors=[_color(c) for c in d["colors"]],
                            indices=list(d["indices"]))


def _sized(cls: Any, d: dict[str, Any], **extra: Any) -> Any:
    return cls(pose=_pose(d["pose"]), size=_vec(d["size"]), color=_color(d["color"]), **extra)


def _triangles(d: dict[str, Any]) -> Any:
    return fm.TriangleListPrimitive(pose=_pose(d["pose"]), points=[_pt(p) for p in d["points"]],
                                    color=_color(d["color"]), colors=[_color(c) for c in d["colors"]],
                                    indices=list(d["indices"]))


def entity(d: dict[str, Any]) -> Any:
    for key in ("arrows", "texts", "models"):
        if d.get(key):
            raise ValueError(f"entity {d['id']!r}: {key} are not converted")
    return fm.SceneEntity(
        timestamp=_time(d["timestamp"]), frame_id=d["frame_id"], id=d["id"], lifetime=_duration(d["lifetime"]),
        frame_locked=d["frame_locked"], metadata=[fm.KeyValuePair(key=m["key"], value=m["value"]) for m in d["metadata"]],
        cubes=[_sized(fm.CubePrimitive, c) for c in d["cubes"]],
        spheres=[_sized(fm.SpherePrimitive, s) for s in d["spheres"]],
        cylinders=[_sized(fm.CylinderPrimitive, c, bottom_scale=c["bottom_scale"], top_scale=c["top_scale"])
                   for c in d["cylinders"]],
        lines=[_line(ln) for ln in d["lines"]],
        triangles=[_triangles(t) for t in d.get("triangles", [])])


def scene_update(d: dict[str, Any]) -> Any:
    """A ``foxglove.messages.SceneUpdate`` from a scene dict."""
    return fm.SceneUpdate(
        deletions=[fm.SceneEntityDeletion(timestamp=_time(x["timestamp"]), type=_DELETION_TYPES[x["type"]], id=x["id"])
                   for x in d["deletions"]],
        entities=[entity(e) for e in d["entities"]])
