"""Scenario files -> obstacles, start, goal and the scene's parameters (schema: docs/collision.md).

Pure parsing and validation, no collision code: :class:`Obstacle` (a ``shape_msgs/SolidPrimitive``
box, sphere or cylinder, or a triangle mesh (:mod:`cdpr_model.meshes`), with a pose),
:func:`parse_scenario` (a parsed YAML document -> the
keyword arguments of :class:`cdpr_model.scene.Scene`), :func:`read_scenario` (a file -> a
document), :func:`scenario_names` / :func:`scenario_file` (``config/scenarios``) and
:func:`merge_obstacles` (extra obstacles with unique ids). Errors are :class:`ConfigError`
naming the file and the field.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Sequence

import fcl
import numpy as np
import yaml
from numpy.typing import NDArray

from .errors import ConfigError, PoseError
from .meshes import MeshError, TriangleMesh
from .paths import config_path
from .poses import QUATERNION_TOLERANCE, as_pose_batch
from .rotations import rotation_matrices, yaw_quaternion

Array = NDArray[np.float64]

SHAPES: dict[str, int] = {"box": 3, "sphere": 1, "cylinder": 2}
"""Supported primitive shapes and their number of ``dimensions`` (SolidPrimitive conventions)."""
MESH = "mesh"
"""The shape of a mesh obstacle (``Obstacle.mesh`` holds the triangles; no ``dimensions``)."""
_SOLID_PRIMITIVE_TYPES = {1: "box", 2: "sphere", 3: "cylinder"}   # shape_msgs/SolidPrimitive.type

_TOP_KEYS = {"name", "description", "reconstruction", "safety_clearance", "floor", "collision",
             "start", "goal", "obstacles", "robot"}
_COLLISION_KEYS = {"shared_end_exclusion", "anchor_exclusion", "motion_tolerance", "cable_platform_clearance"}
_FLOOR_KEYS = {"z", "contact_tolerance"}
_OBSTACLE_KEYS = {"id", "shape", "dimensions", "mesh", "position", "orientation", "yaw"}
_MESH_FILE_KEYS = {"file", "scale"}
_MESH_ARRAY_KEYS = {"vertices", "triangles"}
_POSE_KEYS = {"position", "orientation", "yaw"}


@dataclass(frozen=True, eq=False)
class Obstacle:
    """A rigid obstacle in the base frame.

    ``dimensions`` follow ``shape_msgs/SolidPrimitive``: box ``[x, y, z]`` full lengths,
    sphere ``[radius]``, cylinder ``[height, radius]`` (axis = local z). ``pose`` is the
    shape's centre (a mesh: its frame's origin) and orientation ``(7,)`` ``x y z qx qy qz qw``.
    A mesh obstacle has ``shape == "mesh"``, ``mesh`` = its :class:`~cdpr_model.meshes.TriangleMesh`
    (in the obstacle's frame) and no dimensions. Units: metres. Bad values raise
    :class:`ConfigError` (a :class:`~cdpr_model.meshes.MeshError` for the mesh).
    """

    id: str
    shape: str
    dimensions: Array
    pose: Array
    mesh: TriangleMesh | None = None

    def __post_init__(self) -> None:
        shape = str(self.shape).lower()
        if self.mesh is not None or shape == MESH:
            if not isinstance(self.mesh, TriangleMesh):
                raise MeshError(f"obstacle '{self.id}': a mesh obstacle needs a TriangleMesh, got {type(self.mesh).__name__}")
            shape = MESH
            dims = np.zeros(0)
        elif shape not in SHAPES:
            raise ConfigError(f"obstacle '{self.id}': unknown shape '{self.shape}' "
                              f"(supported: {', '.join(SHAPES)}, {MESH})")
        else:
            dims = np.asarray(self.dimensions, dtype=np.float64).reshape(-1)
            if dims.shape != (SHAPES[shape],):
                raise ConfigError(f"obstacle '{self.id}': a {shape} needs {SHAPES[shape]} dimensions, got {dims.tolist()}")
            if not np.all(np.isfinite(dims)) or np.any(dims <= 0):
                raise ConfigError(f"obstacle '{self.id}': dimensions must be positive and finite, got {dims.tolist()}")
        try:
            pose = as_pose_batch(self.pose)[0]
        except PoseError as exc:
            raise ConfigError(f"obstacle '{self.id}': bad pose: {exc}") from None
        dims.flags.writeable = False
        pose.flags.writeable = False
        object.__setattr__(self, "shape", shape)
        object.__setattr__(self, "dimensions", dims)
        object.__setattr__(self, "pose", pose)

    @property
    def rotation(self) -> Array:
        """Rotation matrix ``(3, 3)`` from the obstacle frame to the base frame."""
        rot: Array = rotation_matrices(self.pose[None, 3:])[0]
        return rot

    @property
    def half_extents(self) -> Array:
        """Half extents ``(3,)`` [m] of the obstacle's bounding box in its own frame, centred on
        ``pose`` (a mesh: the largest |coordinate| per axis)."""
        d = self.dimensions
        if self.mesh is not None:
            return np.array(self.mesh.extent)
        if self.shape == "box":
            return 0.5 * d
        if self.shape == "sphere":
            return np.full(3, d[0])
        return np.array([d[1], d[1], 0.5 * d[0]])

    @property
    def bounding_radius(self) -> float:
        """Radius [m] of a sphere about the centre (a mesh: its frame's origin) containing the obstacle."""
        if self.mesh is not None:
            return self.mesh.radius
        if self.shape == "sphere":
            return float(self.dimensions[0])
        return float(np.linalg.norm(self.half_extents))

    def fcl_geometry(self) -> fcl.CollisionGeometry:
        """The FCL shape of a primitive (in the obstacle's own frame) for the GJK narrow phase
        (a mesh is checked by its convex parts: :mod:`cdpr_model.collision.model`)."""
        d = self.dimensions
        if self.shape == "box":
            return fcl.Box(float(d[0]), float(d[1]), float(d[2]))
        if self.shape == "sphere":
            return fcl.Sphere(float(d[0]))
        if self.shape == "cylinder":
            return fcl.Cylinder(float(d[1]), float(d[0]))
        raise ConfigError(f"obstacle '{self.id}': a mesh has no single FCL shape (use its convex parts)")

    def with_id(self, new_id: str) -> "Obstacle":
        return Obstacle(new_id, self.shape, self.dimensions, self.pose, self.mesh)

    def with_pose(self, pose: Any) -> "Obstacle":
        """The same shape (or mesh) at another pose ``(7,)`` (raises :class:`ConfigError`)."""
        return Obstacle(self.id, self.shape, self.dimensions, pose, self.mesh)

    @classmethod
    def from_dict(cls, doc: Any, *, where: str = "obstacle", default_id: str = "obstacle",
                  base_dir: str | Path | None = None) -> "Obstacle":
        """Build from a scenario-file entry; errors name ``where`` (e.g. ``file: obstacles[3]``).

        A mesh entry has ``mesh: {file: <STL/OBJ/PLY>, scale: 1.0}`` (a relative path is taken
        from ``base_dir``, the scenario file's folder) or ``mesh: {vertices: [[x, y, z], ...],
        triangles: [[i, j, k], ...]}``, and no ``dimensions`` (``shape`` absent or ``mesh``).
        """
        if not isinstance(doc, dict):
            raise ConfigError(f"{where}: an obstacle must be a mapping, got {type(doc).__name__}")
        unknown = set(doc) - _OBSTACLE_KEYS
        if unknown:
            raise ConfigError(f"{where}: unknown field(s) {sorted(unknown)} (allowed: {sorted(_OBSTACLE_KEYS)})")
        oid = str(doc.get("id", default_id))
        shape = doc.get("shape")
        if doc.get("mesh") is not None:
            if shape is not None and str(shape).lower() != MESH:
                raise ConfigError(f"{where}: give either a shape or a mesh, not both (shape {shape!r})")
            if doc.get("dimensions") is not None:
                raise ConfigError(f"{where}.dimensions: a mesh obstacle has no dimensions (use mesh.scale)")
            mesh = _mesh_from_doc(doc["mesh"], f"{where}.mesh", base_dir)
            return cls(oid, MESH, np.zeros(0), _pose_from_doc(doc, where), mesh)
        if isinstance(shape, int) and not isinstance(shape, bool):
            shape = _SOLID_PRIMITIVE_TYPES.get(shape, shape)
        if not isinstance(shape, str) or shape.lower() not in SHAPES:
            raise ConfigError(f"{where}.shape: unknown shape {shape!r} (supported: {', '.join(SHAPES)}, or a mesh)")
        shape = shape.lower()
        dims = _float_list(doc.get("dimensions"), f"{where}.dimensions", SHAPES[shape])
        if np.any(dims <= 0):
            raise ConfigError(f"{where}.dimensions: must be positive for a {shape}, got {dims.tolist()}")
        pose = _pose_from_doc(doc, where)
        return cls(oid, shape, dims, pose)


def _mesh_from_doc(doc: Any, where: str, base_dir: str | Path | None) -> TriangleMesh:
    """``{file, scale}`` or ``{vertices, triangles}`` -> a validated mesh (:class:`MeshError`)."""
    if isinstance(doc, TriangleMesh):
        return doc
    if not isinstance(doc, dict):
        raise MeshError(f"{where}: expected a mapping {{file, scale}} or {{vertices, triangles}}")
    keys = set(doc)
    if "file" in keys:
        if keys - _MESH_FILE_KEYS:
            raise MeshError(f"{where}: unknown field(s) {sorted(keys - _MESH_FILE_KEYS)} (allowed: file, scale)")
        path = Path(str(doc["file"]))
        if not path.is_absolute():
            path = Path(base_dir if base_dir is not None else ".") / path
        return TriangleMesh.load(path, scale=doc.get("scale", 1.0), where=where)
    if keys != _MESH_ARRAY_KEYS:
        raise MeshError(f"{where}: expected the fields file (+ scale) or vertices and triangles, got {sorted(keys)}")
    return TriangleMesh.from_arrays(doc["vertices"], doc["triangles"], source=where)


# ============================================================================ documents
def parse_scenario(doc: Any, source: str) -> dict[str, Any]:
    """A parsed scenario document -> keyword arguments of :class:`~cdpr_model.scene.Scene`
    (``obstacles``, ``name``, ``start``, ``goal`` and the collision parameters)."""
    src = source
    if not isinstance(doc, dict):
        raise ConfigError(f"{src}: a scenario must be a mapping")
    unknown = set(doc) - _TOP_KEYS
    if unknown:
        raise ConfigError(f"{src}: unknown field(s) {sorted(unknown)} (allowed: {sorted(_TOP_KEYS)})")
    floor = doc.get("floor") or {}
    coll = doc.get("collision") or {}
    if not isinstance(floor, dict) or not isinstance(coll, dict):
        raise ConfigError(f"{src}: 'floor' and 'collision' must be mappings")
    bad = set(coll) - _COLLISION_KEYS
    if bad:
        raise ConfigError(f"{src}: collision: unknown field(s) {sorted(bad)}")
    if set(floor) - _FLOOR_KEYS:
        raise ConfigError(f"{src}: floor: unknown field(s) {sorted(set(floor) - _FLOOR_KEYS)}")
    floor_z = floor.get("z")
    if floor_z is not None:
        try:
            floor_z = float(floor_z)
        except (TypeError, ValueError):
            raise ConfigError(f"{src}: floor.z: expected a number, got {floor_z!r}") from None
        if not math.isfinite(floor_z):
            raise ConfigError(f"{src}: floor.z: must be finite")
    raw_obs = doc.get("obstacles") or []
    if not isinstance(raw_obs, list):
        raise ConfigError(f"{src}: obstacles: expected a list")
    base_dir = Path(src).parent if src and not src.startswith("<") else None
    obstacles = [Obstacle.from_dict(o, where=f"{src}: obstacles[{i}]", default_id=f"obstacle_{i + 1:02d}",
                                    base_dir=base_dir)
                 for i, o in enumerate(raw_obs)]
    poses: dict[str, Array | None] = {}
    for key in ("start", "goal"):
        entry = doc.get(key)
        if entry is None:
            poses[key] = None
            continue
        if not isinstance(entry, dict):
            raise ConfigError(f"{src}: {key}: expected a mapping {{position, yaw | orientation}}")
        if set(entry) - _POSE_KEYS:
            raise ConfigError(f"{src}: {key}: unknown field(s) {sorted(set(entry) - _POSE_KEYS)}")
        poses[key] = _pose_from_doc(entry, f"{src}: {key}")
    return dict(
        obstacles=obstacles,
        name=str(doc.get("name", Path(src).stem)),
        description=str(doc.get("description", "")),
        start=poses["start"], goal=poses["goal"],
        safety_clearance=_positive(doc, "safety_clearance", 0.005, src),
        floor_z=floor_z,
        contact_tolerance=_positive(floor, "contact_tolerance", 1e-3, f"{src}: floor"),
        shared_end_exclusion=_positive(coll, "shared_end_exclusion", 0.05, f"{src}: collision"),
        anchor_exclusion=_positive(coll, "anchor_exclusion", 0.05, f"{src}: collision"),
        motion_tolerance=_positive(coll, "motion_tolerance", 0.002, f"{src}: collision", allow_zero=False),
        cable_platform_clearance=_positive(coll, "cable_platform_clearance", 0.0, f"{src}: collision"),
        reconstruction=bool(doc.get("reconstruction", False)),
        source=src,
    )


def read_scenario(path: str | Path) -> Any:
    """The parsed YAML document of a scenario file (``UNKNOWN_SCENARIO`` if it does not exist)."""
    path = Path(path)
    try:
        return yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise ConfigError(f"scenario file not found: {path}", code="UNKNOWN_SCENARIO") from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML: {exc}") from None


def scenario_names() -> list[str]:
    """Names of the scenarios in ``config/scenarios``."""
    return sorted(p.stem for p in config_path("scenarios").glob("*.yaml"))


def scenario_file(name: str) -> Path:
    """``config/scenarios/<name>.yaml``; ``ConfigError(code="UNKNOWN_SCENARIO")`` if absent."""
    names = scenario_names()
    if name not in names:
        raise ConfigError(f"unknown scenario '{name}'; available: {', '.join(names) or '(none)'}",
                          code="UNKNOWN_SCENARIO")
    return config_path("scenarios", f"{name}.yaml")


def merge_obstacles(obstacles: Sequence[Obstacle], extra: Iterable[Obstacle | dict[str, Any]]) -> list[Obstacle]:
    """``obstacles`` followed by ``extra`` (obstacles or scenario-file entries); ids already in
    use get a ``_2``, ``_3``... suffix."""
    new = list(obstacles)
    used = {o.id for o in new}
    for n, item in enumerate(extra):
        ob = item if isinstance(item, Obstacle) else Obstacle.from_dict(
            item, where=f"extra_obstacles[{n}]", default_id=f"extra_{n + 1:02d}")
        oid, k = ob.id or f"extra_{n + 1:02d}", 2
        base = oid
        while oid in used:
            oid, k = f"{base}_{k}", k + 1
        used.add(oid)
        new.append(ob if oid == ob.id else ob.with_id(oid))
    return new


def frozen_pose(p: Any, what: str) -> Array:
    """One validated, read-only pose ``(7,)``; errors are :class:`ConfigError` naming ``what``."""
    try:
        out: Array = as_pose_batch(p)[0]
    except PoseError as exc:
        raise ConfigError(f"{what}: {exc}") from None
    out.flags.writeable = False
    return out


# ============================================================================ field helpers
def _float_list(value: Any, where: str, n: int) -> Array:
    if value is None:
        raise ConfigError(f"{where}: missing (expected a list of {n} numbers)")
    try:
        arr = np.asarray(value, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise ConfigError(f"{where}: expected a list of {n} numbers, got {value!r}") from None
    if arr.shape != (n,) or (np.ndim(value) != 1 and n > 1) or isinstance(value, (str, bytes)):
        raise ConfigError(f"{where}: expected a list of {n} numbers, got {value!r}")
    if not np.all(np.isfinite(arr)):
        raise ConfigError(f"{where}: contains NaN or inf: {value!r}")
    return arr


def _pose_from_doc(doc: dict[str, Any], where: str) -> Array:
    pos = _float_list(doc.get("position"), f"{where}.position", 3)
    has_q = doc.get("orientation") is not None
    has_yaw = doc.get("yaw") is not None
    if has_q and has_yaw:
        raise ConfigError(f"{where}: give either 'orientation' or 'yaw', not both")
    if has_q:
        q = _float_list(doc["orientation"], f"{where}.orientation", 4)
        norm = float(np.linalg.norm(q))
        if norm == 0.0:
            q = np.array([0.0, 0.0, 0.0, 1.0])      # all-zero = identity, as in the messages
        elif abs(norm - 1.0) > QUATERNION_TOLERANCE:
            raise ConfigError(f"{where}.orientation: quaternion [qx, qy, qz, qw] must be unit, norm is {norm:.6g}")
        else:
            q = q / norm
    elif has_yaw:
        try:
            yaw = float(doc["yaw"])
        except (TypeError, ValueError):
            raise ConfigError(f"{where}.yaw: expected a number [rad], got {doc['yaw']!r}") from None
        if not math.isfinite(yaw):
            raise ConfigError(f"{where}.yaw: must be finite")
        q = yaw_quaternion(yaw)
    else:
        q = np.array([0.0, 0.0, 0.0, 1.0])
    return np.concatenate([pos, q])


def _positive(doc: dict[str, Any], key: str, default: float, where: str, *, allow_zero: bool = True) -> float:
    value = doc.get(key, default)
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{where}.{key}: expected a number, got {value!r}") from None
    if not math.isfinite(out) or out < 0 or (out == 0 and not allow_zero):
        raise ConfigError(f"{where}.{key}: must be a finite number {'>=' if allow_zero else '>'} 0, got {value!r}")
    return out
