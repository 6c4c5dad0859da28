"""Robot state -> the content of a Foxglove 3-D scene and of the plottable channels (no ROS).

Everything here returns plain dicts laid out as Foxglove's JSON schemas
(``foxglove.SceneUpdate``: ``entities`` of ``SceneEntity`` with ``cubes``, ``spheres``,
``cylinders``, ``lines``; timestamps ``{sec, nsec}``; colours ``{r, g, b, a}`` in 0..1), so the
same content can be sent as JSON or converted to the SDK's typed messages
(:mod:`cdpr_bringup.viz.convert`). Units: metres, newtons, seconds; poses ``[x y z qx qy qz qw]``
in the base frame.

Entities (ids are stable: each update replaces the previous entity of the same id):

=====================  ===========================================================  ==========
id                     content                                                      sent
=====================  ===========================================================  ==========
``frame``              the 12 edges of the frame box (line list)                    static
``exit_points``        one sphere per exit point a_i                                static
``obstacle/<id>``      one box / sphere / cylinder per obstacle                     static
``platform``           the platform box at the current pose                         each pose
``cables``             a_i -> b_i segments, coloured by tension (slack -> red)      each pose
``executed_trail/<k>`` platform-centre positions visited since the trajectory start, in chunks each pose
                       of ``trail_chunk`` points (only the growing chunk is resent)
``planned_path``       the planned platform-centre path                             per plan
``workspace``          a workspace boundary mesh (triangle list, translucent), from on subscribe
                       ``workspace_map --3d``'s STL/PLY (viz_node ``workspace_mesh``)
=====================  ===========================================================  ==========
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Any, Iterable, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cdpr_model.errors import CdprError

# Foxglove LinePrimitive types (foxglove.LinePrimitive.type)
LINE_STRIP, LINE_LOOP, LINE_LIST = 0, 1, 2

Color = tuple[float, float, float, float]

FRAME_COLOR: Color = (0.6, 0.6, 0.6, 1.0)
EXIT_COLOR: Color = (0.1, 0.3, 0.9, 1.0)
PLATFORM_COLOR: Color = (0.95, 0.6, 0.1, 0.9)
OBSTACLE_COLOR: Color = (0.55, 0.4, 0.25, 0.75)
PATH_COLOR: Color = (0.1, 0.75, 0.2, 1.0)
TRAIL_COLOR: Color = (0.95, 0.45, 0.05, 1.0)
SLACK_COLOR: Color = (1.0, 0.0, 0.0, 1.0)          # t < t_min: slack cable
OVER_TENSION_COLOR: Color = (1.0, 0.0, 1.0, 1.0)   # t > t_max
LOW_TENSION_COLOR: Color = (0.55, 0.85, 1.0, 1.0)  # t = t_min
HIGH_TENSION_COLOR: Color = (0.0, 0.1, 0.55, 1.0)  # t = t_max
UNKNOWN_TENSION_COLOR: Color = (0.5, 0.5, 0.5, 1.0)
WORKSPACE_COLOR: Color = (0.2, 0.75, 0.35, 0.25)   # translucent: the robot stays visible inside


class VizError(CdprError):
    """Input the view cannot show (wrong shapes, non-finite poses, unknown obstacle shapes)."""

    code = "VIZ_BAD_INPUT"


@dataclass(frozen=True)
class ObstacleShape:
    """One obstacle as drawn: ``kind`` box | sphere | cylinder, ``size`` the full extents along the
    shape's x, y, z [m] (sphere: 2r, 2r, 2r; cylinder: 2r, 2r, height; axis = local z)."""

    id: str
    kind: str
    size: tuple[float, float, float]
    pose: tuple[float, float, float, float, float, float, float]

    def __post_init__(self) -> None:
        if self.kind not in ("box", "sphere", "cylinder"):
            raise VizError(f"obstacle {self.id!r}: unknown shape {self.kind!r} (box, sphere, cylinder)")
        if len(self.size) != 3 or not all(math.isfinite(v) and v > 0 for v in self.size):
            raise VizError(f"obstacle {self.id!r}: size must be 3 positive lengths, got {list(self.size)}")
        if len(self.pose) != 7 or not all(math.isfinite(v) for v in self.pose):
            raise VizError(f"obstacle {self.id!r}: pose must be 7 finite numbers, got {list(self.pose)}")

    @classmethod
    def from_primitive(cls, id: str, kind: str, dimensions: Sequence[float], pose: ArrayLike) -> "ObstacleShape":
        """From SolidPrimitive-style dimensions (box [x, y, z]; sphere [r]; cylinder [height, r])."""
        d = [float(v) for v in dimensions]
        need = {"box": 3, "sphere": 1, "cylinder": 2}.get(kind)
        if need is None:
            raise VizError(f"obstacle {id!r}: unknown shape {kind!r} (box, sphere, cylinder)")
        if len(d) < need:
            raise VizError(f"obstacle {id!r}: a {kind} needs {need} dimensions, got {d}")
        size = {"box": lambda: (d[0], d[1], d[2]), "sphere": lambda: (2 * d[0],) * 3,
                "cylinder": lambda: (2 * d[1], 2 * d[1], d[0])}[kind]()
        q = [float(v) for v in np.asarray(pose, dtype=np.float64).reshape(7)]
        return cls(str(id), kind, size, (q[0], q[1], q[2], q[3], q[4], q[5], q[6]))


# visualization_msgs/Marker types of model_node's obstacle markers (ns "obstacles") -> shape
MARKER_SHAPES = {1: "box", 2: "sphere", 3: "cylinder"}   # CUBE, SPHERE, CYLINDER


def obstacle_from_marker(marker_id: str, marker_type: int, scale: Sequence[float], pose: ArrayLike) -> ObstacleShape:
    """An obstacle marker of ``/cdpr/scene`` (scale = full extents, as model_node writes them)."""
    kind = MARKER_SHAPES.get(int(marker_type))
    if kind is None:
        raise VizError(f"obstacle marker {marker_id!r}: type {marker_type} is not CUBE, SPHERE or CYLINDER")
    s = [float(v) for v in scale]
    if len(s) != 3:
        raise VizError(f"obstacle marker {marker_id!r}: scale needs 3 values, got {s}")
    q = [float(v) for v in as_pose(pose)]
    return ObstacleShape(str(marker_id), kind, (s[0], s[1], s[2]), (q[0], q[1], q[2], q[3], q[4], q[5], q[6]))


# ------------------------------------------------------------------------------ small helpers
def stamp(t: float) -> dict[str, int]:
    """Seconds -> ``{sec, nsec}`` (nsec in 0..999 999 999)."""
    if not math.isfinite(t):
        raise VizError(f"timestamp must be finite, got {t}")
    ns = int(round(t * 1e9))
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def ros_stamp(t: float) -> dict[str, int]:
    """Seconds -> ``{sec, nanosec}`` (the spelling of builtin_interfaces/Time, for the mirrors)."""
    s = stamp(t)
    return {"sec": s["sec"], "nanosec": s["nsec"]}


def color(c: Sequence[float]) -> dict[str, float]:
    return {"r": float(c[0]), "g": float(c[1]), "b": float(c[2]), "a": float(c[3])}


def point(p: Sequence[float]) -> dict[str, float]:
    return {"x": float(p[0]), "y": float(p[1]), "z": float(p[2])}


def pose_dict(pose: Sequence[float]) -> dict[str, dict[str, float]]:
    return {"position": point(pose[:3]),
            "orientation": {"x": float(pose[3]), "y": float(pose[4]), "z": float(pose[5]), "w": float(pose[6])}}


IDENTITY = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)


def as_pose(pose: ArrayLike) -> NDArray[np.float64]:
    """(7,) finite pose with a unit quaternion (an all-zero quaternion means identity; one that is
    unit within 1e-9 is kept as it is, others are normalized)."""
    p = np.asarray(pose, dtype=np.float64).reshape(-1)
    if p.shape != (7,) or not np.all(np.isfinite(p)):
        raise VizError(f"a pose is 7 finite numbers [x y z qx qy qz qw], got {p.tolist()}")
    n = float(np.linalg.norm(p[3:]))
    if n == 0.0:
        return np.concatenate([p[:3], [0.0, 0.0, 0.0, 1.0]])
    if abs(n - 1.0) <= 1e-9:
        return p            # shown exactly as received
    return np.concatenate([p[:3], p[3:] / n])


def tension_color(t: float, t_min: float, t_max: float) -> Color:
    """Colour of a cable under tension ``t`` [N]: red when slack (t < t_min), magenta above t_max,
    and from light blue (t_min) to dark blue (t_max) in between; grey when unknown (NaN)."""
    if not math.isfinite(t):
        return UNKNOWN_TENSION_COLOR
    if t < t_min:
        return SLACK_COLOR
    if t > t_max:
        return OVER_TENSION_COLOR
    s = (t - t_min) / (t_max - t_min) if t_max > t_min else 1.0
    lo, hi = LOW_TENSION_COLOR, HIGH_TENSION_COLOR
    return tuple(float(lo[k] + s * (hi[k] - lo[k])) for k in range(4))  # type: ignore[return-value]


def frame_edges(frame_min: ArrayLike, frame_max: ArrayLike) -> NDArray[np.float64]:
    """(12, 2, 3): the edges of the axis-aligned box [frame_min, frame_max]."""
    lo, hi = np.asarray(frame_min, dtype=np.float64), np.asarray(frame_max, dtype=np.float64)
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    edges = [(i, j) for i in range(8) for j in range(i + 1, 8) if np.count_nonzero(corners[i] != corners[j]) == 1]
    return np.array([[corners[i], corners[j]] for i, j in edges])


def line(kind: int, points: Iterable[Sequence[float]], thickness: float, c: Color | None = None,
         colors: Sequence[Color] | None = None) -> dict[str, Any]:
    return {"type": kind, "pose": pose_dict(IDENTITY), "thickness": float(thickness), "scale_invariant": False,
            "points": [point(p) for p in points], "color": color(c or (1.0, 1.0, 1.0, 1.0)),
            "colors": [color(x) for x in colors] if colors else [], "indices": []}


def entity(eid: str, frame_id: str, t: float, **primitives: Any) -> dict[str, Any]:
    out: dict[str, Any] = {"timestamp": stamp(t), "frame_id": frame_id, "id": eid, "lifetime": {"sec": 0, "nsec": 0},
                           "frame_locked": False, "metadata": []}
    for key in ("arrows", "cubes", "spheres", "cylinders", "lines", "triangles", "texts", "models"):
        out[key] = list(primitives.pop(key, []))
    if "metadata" in primitives:
        out["metadata"] = [{"key": str(k), "value": str(v)} for k, v in primitives.pop("metadata")]
    if primitives:
        raise TypeError(f"unknown entity fields {sorted(primitives)}")
    return out


# ------------------------------------------------------------------------------ the scene
class SceneBuilder:
    """Builds the scene of one robot; keeps the executed trail between poses.

    Args:
        robot: a :class:`cdpr_model.RobotModel` (exit points, anchors, platform size, tension bounds).
        frame_id: frame of every entity (the base frame).
        trail_max_points: the trail keeps about this many most recent positions (whole chunks:
            the oldest chunk is deleted when a new one would exceed it).
        trail_min_step: a position is added to the trail once it is this far from the last one [m].
        trail_chunk: positions per trail entity; each pose update resends only the growing chunk,
            so its cost does not grow with the trail.
    """

    def __init__(self, robot: Any, frame_id: str = "cdpr_base", trail_max_points: int = 5000,
                 trail_min_step: float = 0.002, trail_chunk: int = 100) -> None:
        if trail_chunk < 2 or trail_max_points < trail_chunk or not trail_min_step >= 0:
            raise VizError(f"need trail_chunk >= 2, trail_max_points >= trail_chunk and trail_min_step >= 0, "
                           f"got {trail_chunk}, {trail_max_points}, {trail_min_step}")
        self.robot = robot
        self.frame_id = frame_id
        self.trail_min_step = float(trail_min_step)
        self.trail_chunk = int(trail_chunk)
        self._max_chunks = max(1, int(trail_max_points) // self.trail_chunk)
        self._chunks: deque[list[tuple[float, float, float]]] = deque()
        self._first_chunk = 0                  # id number of _chunks[0]
        self._deleted: list[str] = []          # entity ids to delete with the next update
        self._dirty: set[int] = set()          # chunk numbers changed since they were last sent
        self._last_t: float | None = None
        self._obstacle_ids: set[str] = set()

    # .................................................................. static part
    def static_update(self, obstacles: Sequence[ObstacleShape], t: float) -> dict[str, Any]:
        """Frame, exit points and obstacles; deletes obstacles of an earlier call that are gone."""
        robot, fid = self.robot, self.frame_id
        edges = frame_edges(robot.frame_min, robot.frame_max)
        ents = [
            entity("frame", fid, t, lines=[line(LINE_LIST, edges.reshape(-1, 3), 0.01, FRAME_COLOR)]),
            entity("exit_points", fid, t, spheres=[
                {"pose": pose_dict((*a, 0.0, 0.0, 0.0, 1.0)), "size": point((0.04, 0.04, 0.04)), "color": color(EXIT_COLOR)}
                for a in np.asarray(robot.exit_points, dtype=np.float64)],
                metadata=[(n, np.round(a, 4).tolist()) for n, a in zip(robot.cable_names, robot.exit_points)]),
        ]
        ids = set()
        for ob in obstacles:
            prim = {"pose": pose_dict(ob.pose), "size": point(ob.size), "color": color(OBSTACLE_COLOR)}
            key = {"box": "cubes", "sphere": "spheres", "cylinder": "cylinders"}[ob.kind]
            if ob.kind == "cylinder":
                prim.update(bottom_scale=1.0, top_scale=1.0)
            ents.append(entity(f"obstacle/{ob.id}", fid, t, **{key: [prim]}, metadata=[("shape", ob.kind)]))
            ids.add(ob.id)
        gone = sorted(self._obstacle_ids - ids)
        self._obstacle_ids = ids
        deletions = [{"timestamp": stamp(t), "type": 0, "id": f"obstacle/{i}"} for i in gone]  # 0 = MATCHING_ID
        return {"deletions": deletions, "entities": ents}

    # .................................................................. per pose
    # .................................................................. trail
    @property
    def trail(self) -> list[tuple[float, float, float]]:
        """The positions of the trail, oldest first."""
        out: list[tuple[float, float, float]] = []
        for i, chunk in enumerate(self._chunks):
            out.extend(chunk if i == 0 else chunk[1:])
        return out

    def _trail_id(self, i: int) -> str:
        return f"executed_trail/{self._first_chunk + i}"

    def _trail_entity(self, i: int, t: float) -> dict[str, Any]:
        return entity(self._trail_id(i), self.frame_id, t, lines=[line(LINE_STRIP, self._chunks[i], 0.008, TRAIL_COLOR)])

    def _trail_add(self, pos: tuple[float, float, float]) -> bool:
        if self._chunks and math.dist(self._chunks[-1][-1], pos) < self.trail_min_step:
            return False
        if self._chunks and len(self._chunks[-1]) < self.trail_chunk:
            self._chunks[-1].append(pos)
        else:
            self._chunks.append(([self._chunks[-1][-1]] if self._chunks else []) + [pos])   # continuous line
            if len(self._chunks) > self._max_chunks:
                self._deleted.append(self._trail_id(0))
                self._dirty.discard(self._first_chunk)
                self._chunks.popleft()
                self._first_chunk += 1
        self._dirty.add(self._first_chunk + len(self._chunks) - 1)
        return True

    def _take_deletions(self, t: float) -> list[dict[str, Any]]:
        out = [{"timestamp": stamp(t), "type": 0, "id": i} for i in self._deleted]   # 0 = MATCHING_ID
        self._deleted = []
        return out

    def reset_trail(self) -> None:
        """Forget the trail (its entities are deleted with the next update)."""
        self._deleted += [self._trail_id(i) for i in range(len(self._chunks))]
        self._first_chunk += len(self._chunks)
        self._chunks.clear()
        self._dirty.clear()
        self._last_t = None

    def trail_update(self, t: float) -> dict[str, Any]:
        """Every chunk of the trail (for a client that just subscribed)."""
        self._dirty.clear()
        return {"deletions": self._take_deletions(t),
                "entities": [self._trail_entity(i, t) for i in range(len(self._chunks)) if len(self._chunks[i]) >= 2]}

    def cable_colors(self, tensions: Sequence[float] | None) -> list[Color]:
        m = self.robot.num_cables
        if tensions is None or len(tensions) != m:
            return [UNKNOWN_TENSION_COLOR] * m
        return [tension_color(float(x), float(self.robot.t_min), float(self.robot.t_max)) for x in tensions]

    def observe(self, pose: ArrayLike, t: float) -> NDArray[np.float64]:
        """Record ``pose`` (time ``t`` [s]) in the trail without building entities (for poses
        between two scene updates); a time earlier than the previous one restarts the trail."""
        p = as_pose(pose)
        if self._last_t is not None and t < self._last_t:
            self.reset_trail()
        self._last_t = t
        self._trail_add((float(p[0]), float(p[1]), float(p[2])))
        return p

    def pose_update(self, pose: ArrayLike, t: float, tensions: Sequence[float] | None = None) -> dict[str, Any]:
        """:meth:`observe`, then platform, cables and the trail chunks changed since the last
        update; ``tensions`` [N] in cable order (None or a wrong length: grey cables)."""
        p = self.observe(pose, t)
        robot, fid = self.robot, self.frame_id
        anchors = np.asarray(robot.anchor_positions(p), dtype=np.float64).reshape(-1, 3)
        exits = np.asarray(robot.exit_points, dtype=np.float64)
        colors = self.cable_colors(tensions)
        seg_points = [q.tolist() for a, b in zip(exits, anchors) for q in (a, b)]
        seg_colors = [c for c in colors for _ in (0, 1)]
        meta = [("pose", np.round(p, 6).tolist())]
        if tensions is not None and len(tensions) == robot.num_cables:
            meta += [(n, f"{float(x):.2f} N") for n, x in zip(robot.cable_names, tensions)]
        ents = [
            entity("platform", fid, t, cubes=[{"pose": pose_dict(p.tolist()), "size": point(robot.platform_size),
                                              "color": color(PLATFORM_COLOR)}], metadata=meta),
            entity("cables", fid, t, lines=[line(LINE_LIST, seg_points, max(2 * float(robot.cable_radius), 0.004),
                                                 colors=seg_colors)]),
        ]
        for n in sorted(self._dirty):
            i = n - self._first_chunk
            if 0 <= i < len(self._chunks) and len(self._chunks[i]) >= 2:
                ents.append(self._trail_entity(i, t))
        self._dirty.clear()
        return {"deletions": self._take_deletions(t), "entities": ents}

    # .................................................................. per plan
    def path_update(self, positions: ArrayLike, t: float) -> dict[str, Any]:
        """The planned platform-centre path (N, 3) as a line strip; empty = delete it."""
        pts = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
        if not np.all(np.isfinite(pts)):
            raise VizError("planned path positions must be finite")
        if len(pts) < 2:
            return {"deletions": [{"timestamp": stamp(t), "type": 0, "id": "planned_path"}], "entities": []}
        return {"deletions": [], "entities": [entity("planned_path", self.frame_id, t,
                                                     lines=[line(LINE_STRIP, pts, 0.01, PATH_COLOR)])]}


    def workspace_update(self, vertices: ArrayLike, faces: ArrayLike, t: float,
                         c: Color = WORKSPACE_COLOR) -> dict[str, Any]:
        """A workspace boundary as one triangle list (``vertices (V, 3)`` [m], ``faces (F, 3)``
        indices into them), entity ``workspace``; no faces = delete it."""
        return {"deletions": [] if np.size(faces) else [{"timestamp": stamp(t), "type": 0, "id": "workspace"}],
                "entities": [entity("workspace", self.frame_id, t, triangles=[triangle_list(vertices, faces, c)],
                                    metadata=[("faces", int(np.shape(faces)[0]))])] if np.size(faces) else []}


def triangle_list(vertices: ArrayLike, faces: ArrayLike, c: Color) -> dict[str, Any]:
    """A Foxglove ``TriangleListPrimitive``: the vertices once, the faces as an index list."""
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces)
    if v.ndim != 2 or v.shape[1] != 3 or not np.all(np.isfinite(v)):
        raise VizError(f"workspace mesh: vertices must be finite (V, 3), got shape {v.shape}")
    if f.ndim != 2 or f.shape[1] != 3 or (f.size and (f.min() < 0 or f.max() >= v.shape[0])) \
            or not np.issubdtype(f.dtype, np.integer):
        raise VizError(f"workspace mesh: faces must be (F, 3) indices into the {v.shape[0]} vertices")
    return {"pose": pose_dict(IDENTITY), "points": [point(p) for p in v], "color": color(c), "colors": [],
            "indices": f.ravel().astype(int).tolist()}


def load_mesh(path: str) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Vertices and faces of an STL/PLY mesh file (trimesh), or a VizError naming the file."""
    import trimesh
    try:
        mesh = trimesh.load(path, force="mesh")
    except Exception as exc:           # trimesh raises many kinds (missing file, bad format, ...)
        raise VizError(f"cannot read the workspace mesh {path!r}: {exc}") from None
    faces = np.asarray(getattr(mesh, "faces", np.zeros((0, 3))), dtype=np.int64)
    if faces.shape[0] == 0:
        raise VizError(f"the workspace mesh {path!r} has no triangles")
    return np.asarray(getattr(mesh, "vertices"), dtype=np.float64), faces


# ------------------------------------------------------------------------------ tracking error
class TrackingError:
    """Geometric cable-length tracking error: planned cable lengths at the trajectory time minus
    the straight-line lengths ‖a_i − b_i‖ of the executed pose [m].

    ``set_trajectory(times, lengths)`` with ``times`` [s from the start], ``lengths`` (N, m);
    ``start_time`` is the time (same clock as the poses) at which the trajectory started.
    Beyond its ends the trajectory holds its first / last point.
    """

    def __init__(self, robot: Any) -> None:
        self.robot = robot
        self.times: NDArray[np.float64] | None = None
        self.lengths: NDArray[np.float64] | None = None
        self.start_time: float | None = None

    def set_trajectory(self, times: ArrayLike, lengths: ArrayLike) -> None:
        t = np.asarray(times, dtype=np.float64).reshape(-1)
        ln = np.asarray(lengths, dtype=np.float64)
        m = self.robot.num_cables
        if t.size == 0 or ln.shape != (t.size, m) or not (np.all(np.isfinite(t)) and np.all(np.isfinite(ln))) \
                or np.any(np.diff(t) < 0):
            raise VizError(f"a trajectory needs N non-decreasing finite times and (N, {m}) finite lengths, "
                           f"got times {t.shape}, lengths {ln.shape}")
        self.times, self.lengths, self.start_time = t, ln, None

    def planned_lengths(self, t: float) -> NDArray[np.float64] | None:
        if self.times is None or self.lengths is None or self.start_time is None:
            return None
        tau = float(np.clip(t - self.start_time, self.times[0], self.times[-1]))
        k = int(np.searchsorted(self.times, tau, side="right")) - 1
        k = min(max(k, 0), len(self.times) - 1)
        if k == len(self.times) - 1 or self.times[k + 1] == self.times[k]:
            return self.lengths[k].copy()
        w = (tau - self.times[k]) / (self.times[k + 1] - self.times[k])
        return (1.0 - w) * self.lengths[k] + w * self.lengths[k + 1]

    def error(self, pose: ArrayLike, t: float) -> NDArray[np.float64] | None:
        """Per-cable error [m] at time ``t``, or None while no started trajectory is known."""
        planned = self.planned_lengths(t)
        if planned is None:
            return None
        actual = np.asarray(self.robot.cable_lengths(as_pose(pose)), dtype=np.float64).reshape(-1)
        return planned - actual


def tracking_payload(err: NDArray[np.float64], t: float, frame_id: str) -> dict[str, Any]:
    e = np.asarray(err, dtype=np.float64)
    return {"header": {"stamp": ros_stamp(t), "frame_id": frame_id}, "max": float(np.max(np.abs(e))),
            "rms": float(np.sqrt(np.mean(e * e))), "cables": [float(v) for v in e]}


# ------------------------------------------------------------------------------ JSON schemas
def _obj(props: dict[str, Any]) -> dict[str, Any]:
    return {"type": "object", "properties": props}


_NUM = {"type": "number"}
_HEADER = _obj({"stamp": _obj({"sec": {"type": "integer"}, "nanosec": {"type": "integer"}}),
                "frame_id": {"type": "string"}})
_NUMS = {"type": "array", "items": _NUM}

SCHEMAS: dict[str, dict[str, Any]] = {
    # the JSON mirrors carry the field names of the ROS messages, so one layout's plot paths
    # (/cdpr/margins.capacity, /cdpr/joint_states.effort[0], ...) work live and on a bag
    "cdpr_interfaces/msg/Margins": _obj({"header": _HEADER, "capacity": _NUM, "capacity_raw": _NUM,
                                         "dexterity": _NUM, "global_index": _NUM,
                                         "wrench_feasible": {"type": "boolean"}, "wrench_space": {"type": "string"}}),
    "sensor_msgs/msg/JointState": _obj({"header": _HEADER, "name": {"type": "array", "items": {"type": "string"}},
                                        "position": _NUMS, "velocity": _NUMS, "effort": _NUMS}),
    "cdpr_interfaces/msg/ControllerStatus": _obj({
        "header": _HEADER, "state": {"type": "integer"}, "state_name": {"type": "string"}, "progress": _NUM,
        "sim_time": _NUM, "tracking_error_rms": _NUM, "tracking_error_max": _NUM, "min_tension": _NUM,
        "max_tension": _NUM, "active_faults": {"type": "array", "items": {"type": "string"}}}),
    "cdpr_viz/TrackingError": _obj({"header": _HEADER, "max": _NUM, "rms": _NUM, "cables": _NUMS}),
}

SCENE_TOPIC = "/viz/scene"
TRACKING_TOPIC = "/viz/tracking_error"
JSON_CHANNELS: dict[str, str] = {
    # served topic -> schema name (a key of SCHEMAS); the /cdpr/ ones mirror the ROS topic of that name
    "/cdpr/margins": "cdpr_interfaces/msg/Margins",
    "/cdpr/joint_states": "sensor_msgs/msg/JointState",
    "/cdpr/controller_status": "cdpr_interfaces/msg/ControllerStatus",
    TRACKING_TOPIC: "cdpr_viz/TrackingError",
}
