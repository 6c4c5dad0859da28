"""Planning-scene messages <-> the library's scene (node layer: imports ROS message types).

* :func:`operations_from_msgs`: ``cdpr_interfaces/SceneOperation[]`` -> :class:`~cdpr_model.scene_ops.SceneOperation`
  (obstacles as documents, validated by the library so that each bad one gets its code; a mesh
  over the caps is refused here, before its triangles are copied);
* :func:`obstacle_to_msg` / :func:`obstacle_from_msg`: ``cdpr_interfaces/Obstacle`` (primitive or
  ``shape_msgs/Mesh``) <-> :class:`~cdpr_model.scenario.Obstacle`;
* :func:`planning_scene_msg` / :func:`obstacles_from_planning_scene`: the complete scene on
  ``/cdpr/planning_scene`` (``cdpr_interfaces/PlanningScene``), and back — what a node needs to
  rebuild the owner's scene (:meth:`~cdpr_model.scene_ops.VersionedScene.adopt`);
* :func:`obstacle_markers`: the obstacles as ``visualization_msgs/Marker`` (meshes as
  TRIANGLE_LIST in their own namespace) plus a text marker with the scene version.
"""
from __future__ import annotations

import weakref
from typing import Any, Iterable, Sequence

import numpy as np
from geometry_msgs.msg import Point, Pose
from shape_msgs.msg import Mesh, MeshTriangle, SolidPrimitive
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker

from cdpr_interfaces.msg import Obstacle as ObstacleMsg
from cdpr_interfaces.msg import PlanningScene

from .errors import CdprError
from .meshes import MAX_TRIANGLES, MAX_VERTICES, MeshError, TriangleMesh
from .scenario import Obstacle
from .scene_ops import SceneOperation

#: meshes with more triangles are drawn by the faces of their convex parts (a republished marker
#: array stays small: /cdpr/scene is resent at publish_rate while the platform moves)
MARKER_TRIANGLES = 20_000
_TYPES = {"box": SolidPrimitive.BOX, "sphere": SolidPrimitive.SPHERE, "cylinder": SolidPrimitive.CYLINDER}
#: marker namespaces: primitives (read by viz_node), meshes, the version text
NS_OBSTACLES, NS_MESHES, NS_VERSION = "obstacles", "obstacle_meshes", "scene_version"
_MSG_CACHE: "weakref.WeakKeyDictionary[Obstacle, Any]" = weakref.WeakKeyDictionary()
_MESH_CACHE: "weakref.WeakKeyDictionary[TriangleMesh, Any]" = weakref.WeakKeyDictionary()


def pose_list(pose: Pose) -> list[float]:
    """geometry_msgs/Pose -> [x, y, z, qx, qy, qz, qw] (all-zero quaternion kept: the library
    reads it as identity)."""
    p, q = pose.position, pose.orientation
    return [float(p.x), float(p.y), float(p.z), float(q.x), float(q.y), float(q.z), float(q.w)]


def set_pose(pose: Pose, arr: Sequence[float] | np.ndarray) -> None:
    pose.position = Point(x=float(arr[0]), y=float(arr[1]), z=float(arr[2]))
    pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w = (float(v) for v in arr[3:7])


def mesh_arrays(mesh: Mesh, where: str) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (V, 3), triangles (F, 3)) of a shape_msgs/Mesh; over the caps: MeshError
    without copying."""
    nt, nv = len(mesh.triangles), len(mesh.vertices)
    if nt > MAX_TRIANGLES:
        raise MeshError(f"{where}: {nt} triangles, more than the cap of {MAX_TRIANGLES} "
                        "(cdpr_model.meshes.MAX_TRIANGLES); simplify the mesh")
    if nv > MAX_VERTICES:
        raise MeshError(f"{where}: {nv} vertices, more than the cap of {MAX_VERTICES}")
    verts = np.array([(p.x, p.y, p.z) for p in mesh.vertices], dtype=np.float64).reshape(nv, 3)
    tris = np.array([np.asarray(t.vertex_indices, dtype=np.int64) for t in mesh.triangles],
                    dtype=np.int64).reshape(nt, 3)
    return verts, tris


def obstacle_doc(msg: ObstacleMsg, where: str = "obstacle") -> dict[str, Any]:
    """A cdpr_interfaces/Obstacle as a scenario-file entry (validated by ``Obstacle.from_dict``):
    a mesh when ``mesh`` has triangles or vertices (a mesh with vertices but no triangles is a
    malformed mesh, not a request for the primitive), else the primitive. Raises MeshError over
    the caps."""
    doc: dict[str, Any] = {"id": str(msg.id)}
    p = pose_list(msg.pose)
    doc["position"], doc["orientation"] = p[:3], p[3:]
    if len(msg.mesh.triangles) > 0 or len(msg.mesh.vertices) > 0:
        verts, tris = mesh_arrays(msg.mesh, where)
        doc["mesh"] = {"vertices": verts, "triangles": tris}
    else:
        doc["shape"] = int(msg.shape.type)
        doc["dimensions"] = [float(v) for v in msg.shape.dimensions]
    return doc


def obstacle_from_msg(msg: ObstacleMsg, where: str = "obstacle") -> Obstacle:
    """A cdpr_interfaces/Obstacle -> a validated Obstacle (raises CdprError / MeshError)."""
    return Obstacle.from_dict(obstacle_doc(msg, where), where=where)


def operations_from_msgs(ops: Iterable[Any]) -> list[SceneOperation]:
    """cdpr_interfaces/SceneOperation[] -> library operations (see the module doc)."""
    out = []
    for k, op in enumerate(ops):
        kind, ob = int(op.operation), op.obstacle
        where = f"obstacle '{ob.id}'"
        if kind == 3:                                             # MOVE: only the id and the pose
            out.append(SceneOperation(kind, id=str(ob.id), pose=pose_list(ob.pose)))
            continue
        if kind == 2:
            out.append(SceneOperation(kind, id=str(ob.id)))
            continue
        try:
            doc = obstacle_doc(ob, where) if (kind != 4 or ob.id) else None
        except CdprError as exc:
            out.append(SceneOperation(kind, id=str(ob.id), error=exc))
            continue
        out.append(SceneOperation(kind, id=str(ob.id), obstacle=doc))
    return out


def obstacle_to_msg(ob: Obstacle) -> ObstacleMsg:
    """An Obstacle -> cdpr_interfaces/Obstacle (a mesh as shape_msgs/Mesh; cached per obstacle)."""
    got = _MSG_CACHE.get(ob)
    if got is not None:
        return got
    msg = ObstacleMsg()
    msg.id = ob.id
    set_pose(msg.pose, ob.pose)
    if ob.mesh is not None:
        mesh = _MESH_CACHE.get(ob.mesh)
        if mesh is None:                                      # a moved mesh keeps its message
            mesh = Mesh(vertices=[Point(x=x, y=y, z=z) for x, y, z in ob.mesh.vertices.tolist()],
                        triangles=[MeshTriangle(vertex_indices=t) for t in ob.mesh.triangles.astype(np.uint32)])
            _MESH_CACHE[ob.mesh] = mesh
        msg.mesh = mesh
    else:
        msg.shape.type = _TYPES[ob.shape]
        msg.shape.dimensions = [float(v) for v in ob.dimensions]
    _MSG_CACHE[ob] = msg
    return msg


def planning_scene_msg(obstacles: Sequence[Obstacle], version: int, *, scenario: str, robot: str,
                       frame_id: str, stamp: Any) -> PlanningScene:
    """The complete scene as cdpr_interfaces/PlanningScene."""
    msg = PlanningScene()
    msg.header.frame_id = frame_id
    msg.header.stamp = stamp
    msg.version = int(version)
    msg.scenario = str(scenario)
    msg.robot = str(robot)
    msg.obstacles = [obstacle_to_msg(o) for o in obstacles]
    return msg


def obstacles_from_planning_scene(msg: PlanningScene,
                                  cache: dict[str, tuple[Any, Obstacle]] | None = None) -> list[Obstacle]:
    """Every obstacle of a PlanningScene message (raises CdprError on a malformed one). With a
    ``cache`` (id -> (message, obstacle), kept by the caller between messages) an obstacle whose
    message equals the previous one is not parsed again (a subscriber's next version costs only
    what changed); the cache is updated to this message."""
    out = []
    seen: dict[str, tuple[Any, Obstacle]] = {}
    for k, o in enumerate(msg.obstacles):
        hit = cache.get(str(o.id)) if cache is not None else None
        ob = hit[1] if hit is not None and hit[0] == o else obstacle_from_msg(o, f"planning_scene.obstacles[{k}] ('{o.id}')")
        seen[str(o.id)] = (o, ob)
        out.append(ob)
    if cache is not None:
        cache.clear()
        cache.update(seen)
    return out


def obstacle_markers(obstacles: Sequence[Obstacle], version: int, *, frame_id: str, stamp: Any,
                     label_at: Sequence[float]) -> list[Marker]:
    """Obstacle markers: primitives in ns ``obstacles`` (CUBE / SPHERE / CYLINDER, ``text`` = id),
    meshes in ns ``obstacle_meshes`` (TRIANGLE_LIST in the obstacle's frame, ``text`` = id) and a
    TEXT_VIEW_FACING ``scene v<version>`` at ``label_at`` in ns ``scene_version``."""
    kinds = {"box": Marker.CUBE, "sphere": Marker.SPHERE, "cylinder": Marker.CYLINDER}
    colour = ColorRGBA(r=0.5, g=0.35, b=0.2, a=0.7)
    out = []
    n_prim = n_mesh = 0
    for ob in obstacles:
        m = Marker()
        m.header.frame_id, m.header.stamp = frame_id, stamp
        m.action = Marker.ADD
        set_pose(m.pose, ob.pose)
        m.color = colour
        m.text = ob.id
        if ob.mesh is not None:
            m.ns, m.id, m.type = NS_MESHES, n_mesh, Marker.TRIANGLE_LIST
            n_mesh += 1
            m.scale.x = m.scale.y = m.scale.z = 1.0
            m.points = _triangle_points(ob.mesh)
        else:
            m.ns, m.id, m.type = NS_OBSTACLES, n_prim, kinds[ob.shape]
            n_prim += 1
            d = [float(v) for v in ob.dimensions]
            if ob.shape == "box":
                m.scale.x, m.scale.y, m.scale.z = d
            elif ob.shape == "sphere":
                m.scale.x = m.scale.y = m.scale.z = 2.0 * d[0]
            else:                                             # cylinder: (height, radius)
                m.scale.x = m.scale.y = 2.0 * d[1]
                m.scale.z = d[0]
        out.append(m)
    text = Marker()
    text.header.frame_id, text.header.stamp = frame_id, stamp
    text.ns, text.id, text.type, text.action = NS_VERSION, 0, Marker.TEXT_VIEW_FACING, Marker.ADD
    set_pose(text.pose, [*label_at[:3], 0.0, 0.0, 0.0, 1.0])
    text.scale.z = 0.15
    text.color = ColorRGBA(r=1.0, g=1.0, b=1.0, a=1.0)
    text.text = f"scene v{int(version)}"
    out.append(text)
    return out


_POINTS_CACHE: "weakref.WeakKeyDictionary[TriangleMesh, list[Point]]" = weakref.WeakKeyDictionary()


def _triangle_points(mesh: TriangleMesh) -> list[Point]:
    """The TRIANGLE_LIST points of a mesh (cached): its triangles, or above
    :data:`MARKER_TRIANGLES` the faces of its convex parts (what the checks use)."""
    got = _POINTS_CACHE.get(mesh)
    if got is None:
        if mesh.num_triangles <= MARKER_TRIANGLES:
            corners = mesh.triangle_corners()
        else:
            corners = np.concatenate([p.vertices[p.faces] for p in mesh.parts if p.faces.size])
        got = [Point(x=x, y=y, z=z) for x, y, z in corners.reshape(-1, 3).tolist()]
        _POINTS_CACHE[mesh] = got
    return got
