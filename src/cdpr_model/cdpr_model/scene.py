"""Scenarios and collision checking for a CDPR (paper §IV-B, Fig. 4): GJK via python-fcl.

A :class:`Scene` couples a :class:`~cdpr_model.robot.RobotModel` with rigid obstacles
(``shape_msgs/SolidPrimitive`` shapes: box, sphere, cylinder), a floor, a start and a goal.
It answers, for platform poses ``x y z qx qy qz qw`` (ROS order, metres):

* :meth:`Scene.state_valid` — batched, all pairs: cable/obstacle, cable/cable,
  cable/platform, platform/obstacle, platform/frame and floor;
* :meth:`Scene.motion_valid` / :meth:`Scene.motion_valid_batch` — the whole motion
  ``a -> b`` (position lerp + quaternion slerp, see :func:`geometry.interpolate_poses`),
  not samples with gaps: swept convex sets checked exactly with GJK, rotations
  subdivided with a proven deviation bound that is added to the clearance;
* :meth:`Scene.collisions` and :meth:`Scene.clearance` / :meth:`Scene.clearances` —
  which pairs collide and the exact minimum distances per pair class.

Geometry model (docs/collision.md has the full statement and the guarantees):

* cable i = segment A_i -> B_i (exit point to anchor) with radius ``robot.cable_radius``;
* platform = box ``robot.platform_size`` centred at the pose;
* a pair *collides* when the distance between the bodies' surfaces is below
  ``safety_clearance``; the floor allows resting contact (penetration up to
  ``contact_tolerance``), and the platform must stay inside the frame box;
* cables that share an end point (two cables per anchor on the paper's robot) are
  compared beyond ``shared_end_exclusion`` from that point; a cable is compared with the
  platform beyond ``anchor_exclusion`` from its own anchor.

Speed: a vectorized numpy broad phase (slab, separating-axis and bounding-sphere tests,
exact-conservative) decides almost every pair; FCL's GJK is called only for pairs in the
thin shell where the broad phase cannot decide, on FCL objects built once and moved.
Cable/cable distances use the closed-form segment distance (exact, vectorized). One-pose
``state_valid`` and ``motion_valid`` have dedicated paths (``_state_one``, ``_motion_one``):
same tests and answers as the batch code, with per-scene constants, small fixed-size arrays
and early returns, since a single query costs the number of numpy calls, not the flops.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Sequence

import fcl
import numpy as np
import yaml
from numpy.typing import ArrayLike, NDArray

from . import geometry as geo
from .errors import ConfigError, PoseError
from .paths import config_path
from .poses import QUATERNION_TOLERANCE, as_pose_batch, rotation_matrices, yaw_quaternion
from .robot import RobotModel

Array = NDArray[np.float64]

SHAPES: dict[str, int] = {"box": 3, "sphere": 1, "cylinder": 2}
"""Supported shapes and their number of ``dimensions`` (SolidPrimitive conventions)."""
_SOLID_PRIMITIVE_TYPES = {1: "box", 2: "sphere", 3: "cylinder"}   # shape_msgs/SolidPrimitive.type
_KIND = {"box": 0, "sphere": 1, "cylinder": 2}

#: Value reported by clearance functions when two bodies overlap (interpenetrate) [m].
OVERLAP = -1.0
#: Number of poses processed per vectorized chunk (bounds temporary memory).
_CHUNK = 1024

_TOP_KEYS = {"name", "description", "reconstruction", "safety_clearance", "floor", "collision",
             "start", "goal", "obstacles"}
_OBSTACLE_KEYS = {"id", "shape", "dimensions", "position", "orientation", "yaw"}
_POSE_KEYS = {"position", "orientation", "yaw"}


# ============================================================================ data classes
@dataclass(frozen=True, eq=False)
class Obstacle:
    """A rigid obstacle in the base frame.

    ``dimensions`` follow ``shape_msgs/SolidPrimitive``: box ``[x, y, z]`` full lengths,
    sphere ``[radius]``, cylinder ``[height, radius]`` (axis = local z). ``pose`` is the
    shape's centre and orientation ``(7,)`` ``x y z qx qy qz qw``. Units: metres.
    """

    id: str
    shape: str
    dimensions: Array
    pose: Array

    def __post_init__(self) -> None:
        shape = str(self.shape).lower()
        if shape not in SHAPES:
            raise ConfigError(f"obstacle '{self.id}': unknown shape '{self.shape}' "
                              f"(supported: {', '.join(SHAPES)})")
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
        return rotation_matrices(self.pose[None, 3:])[0]

    @property
    def half_extents(self) -> Array:
        """Half extents ``(3,)`` [m] of the obstacle's bounding box in its own frame."""
        d = self.dimensions
        if self.shape == "box":
            return 0.5 * d
        if self.shape == "sphere":
            return np.full(3, d[0])
        return np.array([d[1], d[1], 0.5 * d[0]])

    @property
    def bounding_radius(self) -> float:
        """Radius [m] of a sphere about the centre containing the obstacle."""
        if self.shape == "sphere":
            return float(self.dimensions[0])
        return float(np.linalg.norm(self.half_extents))

    def fcl_geometry(self) -> fcl.CollisionGeometry:
        d = self.dimensions
        if self.shape == "box":
            return fcl.Box(float(d[0]), float(d[1]), float(d[2]))
        if self.shape == "sphere":
            return fcl.Sphere(float(d[0]))
        return fcl.Cylinder(float(d[1]), float(d[0]))

    def with_id(self, new_id: str) -> "Obstacle":
        return Obstacle(new_id, self.shape, self.dimensions, self.pose)

    @classmethod
    def from_dict(cls, doc: Any, *, where: str = "obstacle", default_id: str = "obstacle") -> "Obstacle":
        """Build from a scenario-file entry; errors name ``where`` (e.g. ``file: obstacles[3]``)."""
        if not isinstance(doc, dict):
            raise ConfigError(f"{where}: an obstacle must be a mapping, got {type(doc).__name__}")
        unknown = set(doc) - _OBSTACLE_KEYS
        if unknown:
            raise ConfigError(f"{where}: unknown field(s) {sorted(unknown)} (allowed: {sorted(_OBSTACLE_KEYS)})")
        oid = str(doc.get("id", default_id))
        shape = doc.get("shape")
        if isinstance(shape, int) and not isinstance(shape, bool):
            shape = _SOLID_PRIMITIVE_TYPES.get(shape, shape)
        if not isinstance(shape, str) or shape.lower() not in SHAPES:
            raise ConfigError(f"{where}.shape: unknown shape {shape!r} (supported: {', '.join(SHAPES)})")
        shape = shape.lower()
        dims = _float_list(doc.get("dimensions"), f"{where}.dimensions", SHAPES[shape])
        if np.any(dims <= 0):
            raise ConfigError(f"{where}.dimensions: must be positive for a {shape}, got {dims.tolist()}")
        pose = _pose_from_doc(doc, where)
        return cls(oid, shape, dims, pose)


@dataclass(frozen=True)
class Collision:
    """A colliding pair: body names (``cable_3``, ``platform``, an obstacle id, ``floor``,
    ``frame``) and the distance between their surfaces [m] (``-1`` = the bodies overlap;
    for ``floor``/``frame`` the signed distance, negative = outside)."""

    first: str
    second: str
    distance: float

    @property
    def label(self) -> str:
        return f"{self.first}/{self.second}"


@dataclass(frozen=True)
class Clearance:
    """Minimum surface distances [m] per pair class (floats, or ``(N,)`` arrays for batches).

    A value ``>= 0`` is the exact distance between surfaces; ``-1`` means two bodies of the
    class overlap; ``inf`` means the class is empty (e.g. no obstacles). ``platform_frame``
    is the signed distance of the platform to the floor and frame walls (0 = resting contact,
    negative = penetration by that much).
    """

    cable_obstacle: Any
    platform_obstacle: Any
    cable_cable: Any
    cable_platform: Any
    platform_frame: Any

    @property
    def minimum(self) -> Any:
        """Smallest of the body-pair clearances (excluding ``platform_frame``)."""
        return np.minimum.reduce([np.asarray(self.cable_obstacle), np.asarray(self.platform_obstacle),
                                  np.asarray(self.cable_cable), np.asarray(self.cable_platform)])


# ============================================================================ file parsing helpers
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


def _pose_from_doc(doc: dict, where: str) -> Array:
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


def _positive(doc: dict, key: str, default: float, where: str, *, allow_zero: bool = True) -> float:
    value = doc.get(key, default)
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{where}.{key}: expected a number, got {value!r}") from None
    if not math.isfinite(out) or out < 0 or (out == 0 and not allow_zero):
        raise ConfigError(f"{where}.{key}: must be a finite number {'>=' if allow_zero else '>'} 0, got {value!r}")
    return out


def _rotation_z_to(u: Array) -> Array:
    """A rotation matrix whose third column is the unit vector ``u`` (capsules are symmetric)."""
    if u[2] < 0:
        u = -u
    x, y, z = u
    k = 1.0 / (1.0 + z)
    return np.array([
        [1.0 - k * x * x, -k * x * y, x],
        [-k * x * y, 1.0 - k * y * y, y],
        [-x, -y, z],
    ])


def _rotation(pose: Array) -> Array:
    """Rotation matrix (3, 3) of one pose's unit quaternion (scalar math: no batch overhead)."""
    x, y, z, w = pose[3:].tolist()
    xx, yy, zz, xy, xz, yz, wx, wy, wz = x * x, y * y, z * z, x * y, x * z, y * z, w * x, w * y, w * z
    return np.array([[1 - 2 * (yy + zz), 2 * (xy - wz), 2 * (xz + wy)],
                     [2 * (xy + wz), 1 - 2 * (xx + zz), 2 * (yz - wx)],
                     [2 * (xz - wy), 2 * (yz + wx), 1 - 2 * (xx + yy)]])


_ONES3 = np.ones(3)
_T9 = np.linspace(0.0, 1.0, 9)     # coarse cable/cable samples along a motion


def _skew(w: Array) -> Array:
    """Cross-product matrix: ``_skew(w) @ x == w × x``."""
    x, y, z = w.tolist()
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def _relative_rotation(a: Array, b: Array) -> tuple[float, Array]:
    """Angle [rad] and unit world axis (3,) taking pose a's orientation to b's (as
    :func:`geometry.relative_rotation`, scalar math)."""
    x1, y1, z1, w1 = b[3:].tolist()
    x2, y2, z2, w2 = (-a[3:6]).tolist() + [float(a[6])]
    rx = w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2
    ry = w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2
    rz = w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2
    rw = w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2
    if rw < 0.0:
        rx, ry, rz, rw = -rx, -ry, -rz, -rw
    s = math.sqrt(rx * rx + ry * ry + rz * rz)
    angle = 2.0 * math.atan2(s, min(max(rw, -1.0), 1.0))
    if s > 1e-12:
        return angle, np.array([rx / s, ry / s, rz / s])
    return angle, np.array([0.0, 0.0, 1.0])


# ============================================================================ the scene
class Scene:
    """Obstacles, floor, start and goal around a robot, with collision queries (see module doc).

    Treat as immutable: :meth:`with_obstacles` returns a new scene. Parameters [m]:

    ``safety_clearance``: surface distance below which a pair collides (obstacle pairs and
    cable/cable). ``cable_platform_clearance``: the same for a cable and the platform body
    (default 0: no penetration; cables anchored at corners run millimetres from a face).
    ``floor_z`` / ``contact_tolerance``: the floor height and the penetration allowed for
    resting contact with the floor and the frame walls. ``shared_end_exclusion``: length
    along two cables from their shared end point that is not compared. ``anchor_exclusion``:
    length along a cable from its anchor that is not compared with the platform.
    ``motion_tolerance``: bound on the extra clearance demanded by the motion checks
    (rotation subdivision and cable/cable sampling), see docs/collision.md.
    """

    def __init__(self, robot: RobotModel, obstacles: Sequence[Obstacle] = (), *, name: str = "scene",
                 description: str = "", start: ArrayLike | None = None, goal: ArrayLike | None = None,
                 safety_clearance: float = 0.005, floor_z: float | None = None,
                 contact_tolerance: float = 1e-3, shared_end_exclusion: float = 0.05,
                 anchor_exclusion: float = 0.05, motion_tolerance: float = 0.002,
                 cable_platform_clearance: float = 0.0, reconstruction: bool = False, source: str = "<memory>"):
        self.robot = robot
        self.name = str(name)
        self.description = str(description)
        self.reconstruction = bool(reconstruction)
        self.source = str(source)
        for key, val in (("safety_clearance", safety_clearance), ("contact_tolerance", contact_tolerance),
                         ("shared_end_exclusion", shared_end_exclusion), ("anchor_exclusion", anchor_exclusion),
                         ("cable_platform_clearance", cable_platform_clearance)):
            if not (math.isfinite(val) and val >= 0):
                raise ConfigError(f"{source}: {key} must be a finite number >= 0, got {val}")
        if not (math.isfinite(motion_tolerance) and motion_tolerance > 0):
            raise ConfigError(f"{source}: motion_tolerance must be > 0, got {motion_tolerance}")
        self.safety_clearance = float(safety_clearance)
        self.floor_z = float(robot.frame_min[2] if floor_z is None else floor_z)
        self.contact_tolerance = float(contact_tolerance)
        self.shared_end_exclusion = float(shared_end_exclusion)
        self.anchor_exclusion = float(anchor_exclusion)
        # A cable leaves its anchor on a platform corner and may run along a face at a few mm:
        # its own body gets a separate (default: zero, i.e. no penetration) clearance.
        self.cable_platform_clearance = float(cable_platform_clearance)
        self.motion_tolerance = float(motion_tolerance)
        obstacles = list(obstacles)
        ids = [o.id for o in obstacles]
        dup = sorted({i for i in ids if ids.count(i) > 1})
        if dup:
            raise ConfigError(f"{source}: duplicate obstacle id(s) {dup}")
        self.obstacles: list[Obstacle] = obstacles
        self.start = None if start is None else self._frozen_pose(start, "start")
        self.goal = None if goal is None else self._frozen_pose(goal, "goal")
        self._build()

    # ------------------------------------------------------------------ construction
    @staticmethod
    def _frozen_pose(p: ArrayLike, what: str) -> Array:
        try:
            out = as_pose_batch(p)[0]
        except PoseError as exc:
            raise ConfigError(f"{what}: {exc}") from None
        out.flags.writeable = False
        return out

    def _build(self) -> None:
        rb = self.robot
        self._m = rb.num_cables
        self._r = float(rb.cable_radius)
        self._A = np.array(rb.exit_points, dtype=np.float64)
        self._b = np.array(rb.anchor_points, dtype=np.float64)
        self._hp = 0.5 * np.array(rb.platform_size, dtype=np.float64)
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=np.float64)
        self._corners = signs * self._hp                                    # (8, 3) platform frame
        self._rho_p = float(np.linalg.norm(self._hp))                      # platform points' max |x_b|
        self._rho_b = np.linalg.norm(self._b, axis=1)                      # (m,) anchors' |b_i|
        # Cable pairs and shared end points.
        ii, kk = np.triu_indices(self._m, 1)
        self._pi, self._pk = ii, kk
        self._shared_b = np.all(np.abs(self._b[ii] - self._b[kk]) < 1e-9, axis=1)
        self._shared_a = np.all(np.abs(self._A[ii] - self._A[kk]) < 1e-9, axis=1)
        # Obstacles: local frames for the broad phase, FCL objects for the narrow phase.
        obs = self.obstacles
        k = len(obs)
        self._K = k
        self._oR = np.array([o.rotation for o in obs]).reshape(k, 3, 3)
        self._oc = np.array([o.pose[:3] for o in obs]).reshape(k, 3)
        self._oh = np.array([o.half_extents for o in obs]).reshape(k, 3)
        self._orad = np.array([o.bounding_radius for o in obs]).reshape(k)
        self._okind = np.array([_KIND[o.shape] for o in obs], dtype=int).reshape(k)
        self._is_box = self._okind == 0
        self._is_sphere = self._okind == 1
        self._osph_r = np.where(self._is_sphere, np.array([o.dimensions[0] for o in obs]).reshape(k), 0.0)
        self._A_loc = np.einsum("mkc,kcd->mkd", self._A[:, None, :] - self._oc[None], self._oR)  # (m, K, 3)
        self._fcl_obs = [fcl.CollisionObject(o.fcl_geometry(), fcl.Transform(o.rotation, o.pose[:3])) for o in obs]
        self._cap = fcl.Capsule(0.0, 1.0)            # a bare segment; radii are added to thresholds
        self._cap_obj = fcl.CollisionObject(self._cap)
        self._plat_obj = fcl.CollisionObject(fcl.Box(*map(float, rb.platform_size)))
        self._plat_local = fcl.CollisionObject(fcl.Box(*map(float, rb.platform_size)))   # at identity
        self._dreq = fcl.DistanceRequest()
        self._dres = fcl.DistanceResult()
        self._dres.min_distance = -math.inf          # never updated: we only use the return value
        self.fcl_calls = 0                           # narrow-phase counter (for benchmarks/profiling)
        self._build_fast()

    def _build_fast(self) -> None:
        """Constants of the single-pose / single-motion paths (``_state_one``, ``_motion_one``).

        A single query is dominated by the fixed cost of each numpy call (~0.3-2 µs on these
        tiny arrays), so everything that does not depend on the pose is computed here once.
        """
        m, r, c = self._m, self._r, self.safety_clearance
        lo = np.array(self.robot.frame_min, dtype=np.float64)
        lo[2] = self.floor_z
        self._lo_tol = lo - self.contact_tolerance
        self._hi_tol = np.array(self.robot.frame_max, dtype=np.float64) + self.contact_tolerance
        # Cable/cable by the Gram form of Ericson's closest points (segments A_i + s d_i with
        # A fixed): every dot product comes from two (m, m) matrix products, no (P, 3) temporaries.
        ii, kk = self._pi, self._pk
        self._cc_lean = not bool(np.any(self._shared_a | self._shared_b))
        self._cc_ig = np.concatenate([ii * m + ii, kk * m + kk, ii * m + kk])                  # a, e, b in G
        self._cc_ix = np.concatenate([ii * m + ii, ii * m + kk, kk * m + ii, kk * m + kk])     # in X
        self._cc_rr = np.sum((self._A[ii] - self._A[kk]) ** 2, axis=1)                # (P,)
        self._cc_need2 = (c + 2.0 * r) ** 2
        # Cable/obstacle bounding spheres: centre-to-segment distance by |OA - t d|^2.
        K = self._K
        self._OA = self._oc[None, :, :] - self._A[:, None, :]                           # (m, K, 3)
        self._OA2 = np.sum(self._OA ** 2, axis=2)                                        # (m, K)
        self._sph_thr2 = np.where(self._is_sphere, (self._osph_r + r + c) ** 2, -1.0).reshape(K)
        self._near_thr2 = np.where(self._is_sphere, -1.0, (self._orad + r + c) ** 2).reshape(K)
        self._plat_thr2 = ((self._rho_p + self._orad + c) ** 2).reshape(K)
        self._cp_half = self._hp + r + self.cable_platform_clearance

    def _cc_sqdist(self, dB: Array, sel: NDArray[np.intp] | None = None) -> Array:
        """Squared distances (..., P) between the cable segments A_i -> A_i + dB_i [m^2].

        Only valid when no two cables share an end point and no cable is degenerate (the
        caller checks ``_cc_lean`` and the lengths). ``sel`` restricts to some pairs.
        """
        m = self._m
        lead = dB.shape[:-2]
        G = (dB @ np.swapaxes(dB, -1, -2)).reshape(lead + (m * m,))                    # d_i . d_k
        X = (dB.reshape(-1, 3) @ self._A.T).reshape(lead + (m * m,))                   # d_i . A_k
        if sel is None:
            ig, ix, rr, P = self._cc_ig, self._cc_ix, self._cc_rr, self._pi.size
        else:
            P = sel.size
            ig = self._cc_ig.reshape(3, -1)[:, sel].ravel()
            ix = self._cc_ix.reshape(4, -1)[:, sel].ravel()
            rr = self._cc_rr[sel]
        g = G[..., ig]
        x = X[..., ix]
        a, e, b = g[..., :P], g[..., P:2 * P], g[..., 2 * P:]
        cc = x[..., :P] - x[..., P:2 * P]                   # d_i . (A_i - A_k)
        f = x[..., 2 * P:3 * P] - x[..., 3 * P:]            # d_k . (A_i - A_k)
        ae = a * e
        denom = ae - b * b
        num = b * f - cc * e
        par = denom <= 1e-12 * ae                           # parallel: any s is a closest point, take 0
        if par.any():
            s = np.where(par, 0.0, np.minimum(np.maximum(num / np.where(par, 1.0, denom), 0.0), 1.0))
        else:
            s = np.minimum(np.maximum(num / denom, 0.0), 1.0)
        t = (b * s + f) / e
        out = (t < 0.0) | (t > 1.0)
        t = np.minimum(np.maximum(t, 0.0), 1.0)
        s = np.where(out, np.minimum(np.maximum((b * t - cc) / a, 0.0), 1.0), s)
        # |(A_i - A_k) + s d_i - t d_k|^2 expanded (terms ~10 m^2: error ~1e-14 m^2, i.e. 1e-12 m here)
        return np.maximum(rr + s * (s * a + 2.0 * cc) - t * (2.0 * f - t * e + 2.0 * s * b), 0.0)

    @classmethod
    def from_dict(cls, doc: Any, robot: RobotModel, *, source: str = "<dict>", validate: bool = True) -> "Scene":
        """Build from a parsed scenario document (schema: docs/collision.md)."""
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
        bad = set(coll) - {"shared_end_exclusion", "anchor_exclusion", "motion_tolerance", "cable_platform_clearance"}
        if bad:
            raise ConfigError(f"{src}: collision: unknown field(s) {sorted(bad)}")
        if set(floor) - {"z", "contact_tolerance"}:
            raise ConfigError(f"{src}: floor: unknown field(s) {sorted(set(floor) - {'z', 'contact_tolerance'})}")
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
        obstacles = [Obstacle.from_dict(o, where=f"{src}: obstacles[{i}]", default_id=f"obstacle_{i + 1:02d}")
                     for i, o in enumerate(raw_obs)]
        poses = {}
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
        scene = cls(
            robot, obstacles,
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
        if validate:
            scene._validate_endpoints()
        return scene

    def _validate_endpoints(self) -> None:
        """Start and goal must be free (obstacles overlapping them are configuration errors)."""
        ids = {o.id: i for i, o in enumerate(self.obstacles)}
        for key in ("start", "goal"):
            pose = getattr(self, key)
            if pose is None:
                continue
            # Only the scenario's own content is blamed: obstacles, floor and frame. Robot
            # self-contacts (cable/cable, cable/platform) at the start belong to the robot model.
            hits = [h for h in self.collisions(pose) if h.first in ids or h.second in ids
                    or h.second in ("floor", "frame")]
            if not hits:
                continue
            code = "START_IN_COLLISION" if key == "start" else "GOAL_IN_COLLISION"
            blamed = [h for h in hits if h.second in ids or h.first in ids]
            if blamed:
                h = blamed[0]
                oid = h.second if h.second in ids else h.first
                raise ConfigError(
                    f"{self.source}: obstacles[{ids[oid]}] (id '{oid}') overlaps the {key} pose "
                    f"{pose[:3].tolist()}: {', '.join(x.label for x in blamed)}", code=code)
            raise ConfigError(f"{self.source}: {key} pose {pose[:3].tolist()} is in collision: "
                              f"{', '.join(x.label for x in hits)}", code=code)

    @classmethod
    def from_yaml(cls, path: str | Path, robot: RobotModel, *, validate: bool = True) -> "Scene":
        """Load and validate a scenario file; errors name the file and the field."""
        path = Path(path)
        try:
            doc = yaml.safe_load(path.read_text())
        except FileNotFoundError:
            raise ConfigError(f"scenario file not found: {path}", code="UNKNOWN_SCENARIO") from None
        except yaml.YAMLError as exc:
            raise ConfigError(f"{path}: not valid YAML: {exc}") from None
        return cls.from_dict(doc, robot, source=str(path), validate=validate)

    @staticmethod
    def available() -> list[str]:
        """Names of the scenarios in ``config/scenarios``."""
        return sorted(p.stem for p in config_path("scenarios").glob("*.yaml"))

    @classmethod
    def load(cls, name: str, robot: RobotModel) -> "Scene":
        """The scenario ``config/scenarios/<name>.yaml``; ``ConfigError(code="UNKNOWN_SCENARIO")`` if absent."""
        names = cls.available()
        if name not in names:
            raise ConfigError(f"unknown scenario '{name}'; available: {', '.join(names) or '(none)'}",
                              code="UNKNOWN_SCENARIO")
        return cls.from_yaml(config_path("scenarios", f"{name}.yaml"), robot)

    @classmethod
    def default(cls, robot: RobotModel | None = None) -> "Scene":
        """The paper's cluttered 18-box scene (reconstruction), scenario ``icra2021``."""
        return cls.load("icra2021", robot if robot is not None else RobotModel.default())

    def with_obstacles(self, extra: Iterable[Obstacle | dict]) -> "Scene":
        """A new scene with ``extra`` obstacles added (e.g. PlanPath ``extra_obstacles``).

        Start/goal are *not* required to be free (the caller reports that); ids already in
        use get a ``_2``, ``_3``... suffix.
        """
        new = list(self.obstacles)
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
        return Scene(self.robot, new, name=self.name, description=self.description, start=self.start,
                     goal=self.goal, safety_clearance=self.safety_clearance, floor_z=self.floor_z,
                     contact_tolerance=self.contact_tolerance, shared_end_exclusion=self.shared_end_exclusion,
                     anchor_exclusion=self.anchor_exclusion, motion_tolerance=self.motion_tolerance,
                     cable_platform_clearance=self.cable_platform_clearance, reconstruction=self.reconstruction, source=self.source)

    def __repr__(self) -> str:
        return f"Scene(name={self.name!r}, obstacles={len(self.obstacles)}, robot={self.robot.name!r})"

    # ------------------------------------------------------------------ narrow phase (FCL / GJK)
    def _segment_distance(self, a: Array, b: Array, obj: fcl.CollisionObject) -> float:
        """GJK distance [m] between the segment ``a -> b`` and an FCL object (0 if they meet)."""
        d = b - a
        length = float(np.linalg.norm(d))
        self._cap.lz = length
        self._cap_obj.setTransform(fcl.Transform(_rotation_z_to(d / length), 0.5 * (a + b)))
        self.fcl_calls += 1
        return max(float(fcl.distance(self._cap_obj, obj, self._dreq, self._dres)), 0.0)

    def _convex_distance(self, verts: Array, obj: fcl.CollisionObject) -> float:
        """GJK distance [m] between the convex hull of ``verts`` and an FCL object (0 if they meet)."""
        hull = fcl.CollisionObject(fcl.Convex(np.ascontiguousarray(verts, dtype=np.float64), 0, []))
        self.fcl_calls += 1
        return max(float(fcl.distance(hull, obj, self._dreq, self._dres)), 0.0)

    def _platform_distance(self, pose: Array, rot: Array, obj: fcl.CollisionObject) -> float:
        self._plat_obj.setTransform(fcl.Transform(rot, pose[:3]))
        self.fcl_calls += 1
        return max(float(fcl.distance(self._plat_obj, obj, self._dreq, self._dres)), 0.0)

    # ------------------------------------------------------------------ per-state geometry
    def _geometry(self, poses: Array):
        rot = rotation_matrices(poses[:, 3:])
        B = poses[:, None, :3] + np.einsum("nij,mj->nmi", rot, self._b)              # (N, m, 3)
        return rot, B

    def _cable_ends_excluded(self, A: Array, B: Array):
        """Cable/cable segments (N, P, 3) x 4 with the shared-end neighbourhoods removed.

        Returns p1, q1, p2, q2 and a mask of pairs that cannot collide (a cable shorter
        than the exclusion length)."""
        e = self.shared_end_exclusion
        i, k = self._pi, self._pk
        Ai, Bi, Ak, Bk = A[..., i, :], B[..., i, :], A[..., k, :], B[..., k, :]
        vi, vk = Ai - Bi, Ak - Bk                                                       # anchor -> exit
        li = np.linalg.norm(vi, axis=-1)
        lk = np.linalg.norm(vk, axis=-1)
        ui, uk = vi / li[..., None], vk / lk[..., None]
        sb, sa = self._shared_b, self._shared_a
        Bi = np.where(sb[:, None], Bi + e * ui, Bi)
        Bk = np.where(sb[:, None], Bk + e * uk, Bk)
        Ai = np.where(sa[:, None], Ai - e * ui, Ai)
        Ak = np.where(sa[:, None], Ak - e * uk, Ak)
        need = (sb.astype(int) + sa.astype(int)) * e
        void = (li <= need) | (lk <= need)
        return Bi, Ai, Bk, Ak, void

    def _cable_cable_gap(self, A: Array, B: Array) -> Array:
        """Surface distance between cable pairs (..., P) [m], shared ends excluded (inf if void)."""
        p1, q1, p2, q2, void = self._cable_ends_excluded(A, B)
        d = geo.segment_segment_distance(p1, q1, p2, q2) - 2.0 * self._r
        return np.where(void, np.inf, d)

    def _platform_cables(self, poses: Array, rot: Array):
        """Cables in the platform frame, anchor neighbourhood removed: (N, m, 3) start/end, void mask."""
        Ap = np.einsum("nji,nmj->nmi", rot, self._A[None] - poses[:, None, :3])       # R^T (A - p)
        v = Ap - self._b[None]
        length = np.linalg.norm(v, axis=-1)
        e = self.anchor_exclusion
        start = self._b[None] + (e / np.maximum(length, 1e-12))[..., None] * v
        return start, Ap, length <= e

    def _frame_gap(self, corners_world: Array) -> Array:
        """Signed distance (N,) of the platform corners to floor and frame walls [m] (inside > 0)."""
        lo = self.robot.frame_min.copy()
        lo[2] = self.floor_z
        gap_lo = corners_world - lo
        gap_hi = self.robot.frame_max - corners_world
        return np.minimum(gap_lo.min(axis=(-2, -1)), gap_hi.min(axis=(-2, -1)))

    # ------------------------------------------------------------------ state validity
    def state_valid(self, poses: ArrayLike) -> NDArray[np.bool_]:
        """Whether each pose is free of every collision: ``(N,)`` bool (batched, all pairs)."""
        one = self._single_pose(poses)
        if one is not None:
            return np.array([self._state_one(one)])
        p = as_pose_batch(poses)
        out = np.empty(p.shape[0], dtype=bool)
        for s in range(0, p.shape[0], _CHUNK):
            out[s:s + _CHUNK] = self._state_valid_chunk(p[s:s + _CHUNK])
        return out

    def _state_valid_chunk(self, poses: Array) -> NDArray[np.bool_]:
        n = poses.shape[0]
        c, r = self.safety_clearance, self._r
        rot, B = self._geometry(poses)
        corners = poses[:, None, :3] + np.einsum("nij,cj->nci", rot, self._corners)      # (N, 8, 3)
        valid = self._frame_gap(corners) >= -self.contact_tolerance
        # Cable/cable: exact closed form.
        valid &= np.all(self._cc_gaps(B) >= c, axis=1)
        # Cable/platform, platform frame: slab test on the box inflated by r + c, GJK on survivors.
        cp0, cp1, cvoid = self._platform_cables(poses, rot)
        cand_cp = geo.segments_overlap_aabb(cp0, cp1, self._hp + r + self.cable_platform_clearance) & ~cvoid & valid[:, None]
        work: list[tuple] = []
        if self._K:
            # Cable/obstacle. Bounding spheres first (rotation-free, all pairs), then, for the few
            # pairs left, slab tests in the obstacle's frame: inflated by r + c (candidates) and
            # bare (a box met by the segment itself collides).
            dc = geo.point_segment_distance(self._oc[None, None], self._A[None, :, None], B[:, :, None])
            if np.any(self._is_sphere):
                sph_hit = self._is_sphere & (dc - self._osph_r < r + c)
                valid &= ~np.any(sph_hit, axis=(1, 2))
            near = (dc <= self._orad + r + c) & ~self._is_sphere & valid[:, None, None]
            qn, qi, qk = np.nonzero(near)
            Bl = np.einsum("qc,qcd->qd", B[qn, qi] - self._oc[qk], self._oR[qk])
            Al = self._A_loc[qi, qk]
            keep = geo.segments_overlap_aabb(Al, Bl, self._oh[qk] + r + c)
            hit = keep & self._is_box[qk]
            hit[hit] = geo.segments_overlap_aabb(Al[hit], Bl[hit], self._oh[qk[hit]])
            valid[qn[hit]] = False
            keep &= ~hit
            cand = (qn[keep], qi[keep], qk[keep])
            # Platform/obstacle: AABB of the platform corners in the obstacle frame.
            pn, pk = np.nonzero(np.linalg.norm(poses[:, None, :3] - self._oc, axis=2)
                                <= self._rho_p + self._orad + c)
            cl = np.einsum("nqc,ncd->nqd", corners[pn] - self._oc[pk][:, None], self._oR[pk])  # (q, 8, 3)
            pcand = np.zeros((n, self._K), dtype=bool)
            pcand[pn, pk] = geo.boxes_aabb_overlap(cl.min(axis=1), cl.max(axis=1), self._oh[pk] + c)
            if np.any(self._is_sphere):
                cs = np.einsum("nji,nkj->nki", rot, self._oc[None] - poses[:, None, :3])   # centres, F_p
                sd = geo.point_box_distance(cs, self._hp) - self._osph_r
                valid &= ~np.any(self._is_sphere & (sd < c), axis=1)
                pcand &= ~self._is_sphere
            pcand &= valid[:, None]
            work = [("cable", *ix) for ix in zip(*cand)]
            work += [("platform", *ix) for ix in zip(*np.nonzero(pcand))]
        work += [("cp", *ix) for ix in zip(*np.nonzero(cand_cp))]
        if work:
            self._narrow_states(poses, rot, B, cp0, cp1, work, valid)
        return valid

    # ------------------------------------------------------------------ single-pose fast path
    @staticmethod
    def _single_pose(p: ArrayLike) -> Array | None:
        """A validated ``(7,)`` pose (unit quaternion), or None when ``p`` is not one pose.

        Same acceptance and normalisation as :func:`as_pose_batch`, without its array
        machinery; anything it would reject is handed to it for the error message.
        """
        arr = np.asarray(p, dtype=np.float64)
        if arr.shape == (1, 7):
            arr = arr[0]
        elif arr.shape != (7,):
            return None
        x = arr.tolist()
        norm = math.sqrt(x[3] * x[3] + x[4] * x[4] + x[5] * x[5] + x[6] * x[6])
        if not (math.isfinite(sum(x)) and abs(norm - 1.0) <= QUATERNION_TOLERANCE):
            return as_pose_batch(arr)[0]          # raises PoseError, or handles an overflowing sum
        out = arr.copy()
        out[3:] /= norm
        return out

    def _state_one(self, pose: Array) -> bool:
        """:meth:`state_valid` of one validated pose: the same tests as ``_state_valid_chunk``,
        cheapest and most often failing first, each a few calls on small fixed-size arrays."""
        c, r = self.safety_clearance, self._r
        pos = pose[:3]
        rot = _rotation(pose)
        # Frame and floor: the box's extreme corners are p -/+ |R| h.
        ext = np.abs(rot) @ self._hp
        if (pos - ext < self._lo_tol).any() or (pos + ext > self._hi_tol).any():
            return False
        B = self._b @ rot.T + pos                                                 # (m, 3)
        dB = B - self._A
        work: list[tuple] = []
        if self._K:
            # Cable/obstacle: distance from each obstacle centre to each cable.
            len2 = np.einsum("mc,mc->m", dB, dB)[:, None]
            proj = np.einsum("mkc,mc->mk", self._OA, dB)
            t = np.minimum(np.maximum(proj / len2, 0.0), 1.0)
            dist2 = self._OA2 - t * (2.0 * proj - t * len2)                       # (m, K)
            if (dist2 < self._sph_thr2).any():                                     # spheres: exact
                return False
            near = dist2 <= self._near_thr2
            if near.any():
                qi, qk = np.nonzero(near)
                Bl = np.einsum("qc,qcd->qd", B[qi] - self._oc[qk], self._oR[qk])
                Al = self._A_loc[qi, qk]
                keep = geo.segments_overlap_aabb(Al, Bl, self._oh[qk] + r + c)
                hit = keep & self._is_box[qk]
                if hit.any() and geo.segments_overlap_aabb(Al[hit], Bl[hit], self._oh[qk[hit]]).any():
                    return False                  # the bare segment meets a box
                work += [("cable", 0, int(i), int(k)) for i, k in zip(qi[keep], qk[keep])]
            # Platform/obstacle: bounding spheres, then corners' AABB in the obstacle frame.
            dpo = pos - self._oc
            pk = np.nonzero(np.einsum("kc,kc->k", dpo, dpo) <= self._plat_thr2)[0]
            if pk.size:
                sph = self._is_sphere[pk]
                if sph.any():
                    ks = pk[sph]
                    cs = (self._oc[ks] - pos) @ rot                                 # centres in F_p
                    if (geo.point_box_distance(cs, self._hp) - self._osph_r[ks] < c).any():
                        return False
                    pk = pk[~sph]
                if pk.size:
                    corners = self._corners @ rot.T + pos
                    cl = np.einsum("qc,kcd->kqd", corners, self._oR[pk]) - np.einsum(
                        "kc,kcd->kd", self._oc[pk], self._oR[pk])[:, None]
                    pc = geo.boxes_aabb_overlap(cl.min(axis=1), cl.max(axis=1), self._oh[pk] + c)
                    work += [("platform", 0, int(k)) for k in pk[pc]]
        # Cable/platform (platform frame): face-separation first, slab test on the rest.
        Ap = (self._A - pos) @ rot                                                # R^T (A - p)
        v = Ap - self._b
        length = np.sqrt(np.einsum("mc,mc->m", v, v))
        cp0 = self._b + (self.anchor_exclusion / np.maximum(length, 1e-12))[:, None] * v
        h = self._cp_half
        sep = ((np.minimum(cp0, Ap) > h) | (np.maximum(cp0, Ap) < -h)).any(axis=1) | (length <= self.anchor_exclusion)
        if not sep.all():
            ic = np.nonzero(~sep)[0]
            ic = ic[geo.segments_overlap_aabb(cp0[ic], Ap[ic], h)]
            work += [("cp", 0, int(i)) for i in ic]
        # Cable/cable: exact closed form.
        if self._cc_lean and float(np.einsum("mc,mc->m", dB, dB).min()) > 1e-12:
            if self._cc_sqdist(dB).min() < self._cc_need2:
                return False
        elif not np.all(self._cable_cable_gap(self._A, B) >= c):
            return False
        if work:
            valid = np.ones(1, dtype=bool)
            self._narrow_states(pose[None], rot[None], B[None], cp0[None], Ap[None], work, valid)
            return bool(valid[0])
        return True

    def _narrow_states(self, poses, rot, B, cp0, cp1, work, valid) -> None:
        """FCL/GJK on the broad-phase survivors; stops early per pose once invalid."""
        c, r = self.safety_clearance, self._r
        for item in work:
            kind, nidx = item[0], item[1]
            if not valid[nidx]:
                continue
            if kind == "cable":
                _, _, i, k = item
                d = self._segment_distance(self._A[i], B[nidx, i], self._fcl_obs[k]) - r
            elif kind == "platform":
                _, _, k = item
                d = self._platform_distance(poses[nidx], rot[nidx], self._fcl_obs[k])
            else:
                _, _, i = item
                d = self._segment_distance(cp0[nidx, i], cp1[nidx, i], self._plat_local) - r + c - self.cable_platform_clearance
            if d < c:
                valid[nidx] = False

    # ------------------------------------------------------------------ collisions and clearance
    def collisions(self, pose: ArrayLike) -> list[Collision]:
        """All colliding pairs at one pose (labels like ``cable_3/box_07``), with distances."""
        p = as_pose_batch(pose)
        if p.shape[0] != 1:
            raise PoseError(f"collisions() takes one pose, got {p.shape[0]}; use state_valid for batches")
        report = self._report(p[0], threshold=self.safety_clearance)
        return [Collision(a, b, d) for a, b, d in report]

    def clearance(self, pose: ArrayLike) -> Clearance:
        """Exact minimum surface distances [m] per pair class at one pose (see :class:`Clearance`)."""
        p = as_pose_batch(pose)
        if p.shape[0] != 1:
            raise PoseError(f"clearance() takes one pose, got {p.shape[0]}; use clearances for batches")
        return self._clearance_one(p[0])

    def clearances(self, poses: ArrayLike) -> Clearance:
        """:meth:`clearance` for each pose: fields are ``(N,)`` arrays."""
        p = as_pose_batch(poses)
        rows = [self._clearance_one(q) for q in p]
        names = ("cable_obstacle", "platform_obstacle", "cable_cable", "cable_platform", "platform_frame")
        return Clearance(**{f: np.array([getattr(x, f) for x in rows]) for f in names})

    def _pair_distances(self, pose: Array, *, prune: float):
        """Surface distances of every pair whose distance may be below ``prune`` [m].

        Yields (first, second, distance, class). Pairs certainly farther than ``prune`` are
        skipped using bounding-sphere lower bounds; ``prune = inf`` computes every pair.
        """
        r = self._r
        poses = pose[None]
        rot, B = self._geometry(poses)
        rot0, B0 = rot[0], B[0]
        names = self.robot.cable_names
        out = []
        # cable/cable
        gaps = self._cable_cable_gap(self._A, B0)
        for q, g in enumerate(gaps):
            out.append((names[self._pi[q]], names[self._pk[q]], float(g), "cable_cable"))
        # cable/platform
        cp0, cp1, cvoid = self._platform_cables(poses, rot)
        for i in range(self._m):
            if cvoid[0, i]:
                continue
            lb = geo.point_segment_distance(np.zeros(3), cp0[0, i], cp1[0, i]) - self._rho_p - r
            if lb < prune:
                d = self._segment_distance(cp0[0, i], cp1[0, i], self._plat_local) - r
                out.append((names[i], "platform", d, "cable_platform"))
        if self._K:
            lbc = geo.point_segment_distance(self._oc[None], self._A[:, None], B0[:, None]) - self._orad - r
            for i, k in zip(*np.nonzero(lbc < prune)):
                d = self._segment_distance(self._A[i], B0[i], self._fcl_obs[k]) - r
                out.append((names[i], self.obstacles[k].id, d, "cable_obstacle"))
            lbp = np.linalg.norm(self._oc - pose[:3], axis=1) - self._orad - self._rho_p
            for k in np.nonzero(lbp < prune)[0]:
                d = self._platform_distance(pose, rot0, self._fcl_obs[k])
                out.append(("platform", self.obstacles[k].id, d, "platform_obstacle"))
        return out, rot0

    def _report(self, pose: Array, *, threshold: float):
        pairs, rot = self._pair_distances(pose, prune=max(threshold, self.cable_platform_clearance) + 1e-9)
        limit = {"cable_platform": self.cable_platform_clearance}
        hits = [(a, b, (OVERLAP if d <= 0 else d)) for a, b, d, cls in pairs if d < limit.get(cls, threshold)]
        corners = pose[:3] + self._corners @ rot.T
        floor_gap = float(corners[:, 2].min() - self.floor_z)
        if floor_gap < -self.contact_tolerance:
            hits.append(("platform", "floor", floor_gap, ))
        lo = self.robot.frame_min
        wall = float(min((corners[:, :2] - lo[:2]).min(), (self.robot.frame_max - corners).min()))
        if wall < -self.contact_tolerance:
            hits.append(("platform", "frame", wall))
        return hits

    def _clearance_one(self, pose: Array) -> Clearance:
        best = {"cable_obstacle": math.inf, "platform_obstacle": math.inf,
                "cable_cable": math.inf, "cable_platform": math.inf}
        # A two-pass branch and bound: exact distances only where the lower bound can beat the best.
        pairs, rot = self._pair_distances(pose, prune=math.inf) if self._K <= 4 else self._pruned_pairs(pose)
        for _, _, d, cls in pairs:
            if d < best[cls]:
                best[cls] = d
        vals = {k: (OVERLAP if v <= 0 else float(v)) for k, v in best.items()}
        corners = pose[:3] + self._corners @ rot.T
        vals["platform_frame"] = float(self._frame_gap(corners[None])[0])
        return Clearance(**vals)

    def _pruned_pairs(self, pose: Array):
        """Exact per-class minima with bounding-sphere pruning (few GJK calls per pose)."""
        r = self._r
        poses = pose[None]
        rot, B = self._geometry(poses)
        rot0, B0 = rot[0], B[0]
        out = []
        gaps = self._cable_cable_gap(self._A, B0)
        out.append(("", "", float(gaps.min()) if gaps.size else math.inf, "cable_cable"))
        cp0, cp1, cvoid = self._platform_cables(poses, rot)
        lb = geo.point_segment_distance(np.zeros(3), cp0[0], cp1[0]) - self._rho_p - r
        lb = np.where(cvoid[0], np.inf, lb)
        out += self._branch_bound(lb, lambda i: self._segment_distance(cp0[0, i], cp1[0, i], self._plat_local) - r,
                                  "cable_platform")
        lbc = (geo.point_segment_distance(self._oc[None], self._A[:, None], B0[:, None]) - self._orad - r).ravel()
        K = self._K
        out += self._branch_bound(
            lbc, lambda q: self._segment_distance(self._A[q // K], B0[q // K], self._fcl_obs[q % K]) - r,
            "cable_obstacle")
        lbp = np.linalg.norm(self._oc - pose[:3], axis=1) - self._orad - self._rho_p
        out += self._branch_bound(lbp, lambda k: self._platform_distance(pose, rot0, self._fcl_obs[k]),
                                  "platform_obstacle")
        return out, rot0

    @staticmethod
    def _branch_bound(lower: Array, exact, cls: str):
        best = math.inf
        for q in np.argsort(lower, kind="stable"):
            if lower[q] >= best:
                break
            best = min(best, exact(int(q)))
            if best <= 0:
                break
        return [("", "", best, cls)]

    # ------------------------------------------------------------------ motion validity
    def motion_valid(self, pose_a: ArrayLike, pose_b: ArrayLike) -> bool:
        """Whether the whole motion ``a -> b`` (lerp + slerp) is collision-free (see docs)."""
        a = self._single_pose(pose_a)
        b = self._single_pose(pose_b)
        if a is None or b is None:
            return bool(self.motion_valid_batch(pose_a, pose_b)[0])
        return self._motion_one(a, b)

    def motion_valid_batch(self, starts: ArrayLike, ends: ArrayLike) -> NDArray[np.bool_]:
        """:meth:`motion_valid` for ``M`` motions at once (vectorized broad phase): ``(M,)`` bool."""
        a = as_pose_batch(starts)
        b = as_pose_batch(ends)
        if a.shape != b.shape:
            if a.shape[0] == 1:
                a = np.repeat(a, b.shape[0], axis=0)
            elif b.shape[0] == 1:
                b = np.repeat(b, a.shape[0], axis=0)
            else:
                raise PoseError(f"starts and ends must have the same number of poses, got {a.shape[0]} and {b.shape[0]}")
        out = np.empty(a.shape[0], dtype=bool)
        step = max(1, _CHUNK // 8)
        for s in range(0, a.shape[0], step):
            out[s:s + step] = self._motions_chunk(a[s:s + step], b[s:s + step])
        return out

    def _subdivide(self, a: Array, b: Array):
        """Split motions into sub-motions with bounded rotation; returns sub-motion data.

        For a sub-motion with rotation angle θ_s about a fixed axis and translation Δp_s,
        every platform point deviates from the straight chord between its end positions by
        at most ρ θ_s² / 8 (ρ = distance to the rotation axis through the platform centre),
        and the exit point seen from the platform by at most (ρ_A θ_s² + 2 θ_s |Δp_s|) / 8.
        The number of sub-motions makes the largest of these <= ``motion_tolerance``.
        """
        tol = self.motion_tolerance
        angle, axis = geo.relative_rotation(a[:, 3:], b[:, 3:])
        dp = np.linalg.norm(b[:, :3] - a[:, :3], axis=1)
        rho_a = np.maximum(np.linalg.norm(self._A[None] - a[:, None, :3], axis=2).max(axis=1),
                           np.linalg.norm(self._A[None] - b[:, None, :3], axis=2).max(axis=1))
        nsub = np.maximum(1, np.ceil(np.sqrt((rho_a * angle ** 2 + 2 * angle * dp) / (8 * tol)) - 1e-12)).astype(int)
        owner = np.repeat(np.arange(a.shape[0]), nsub)
        j = np.concatenate([np.arange(n) for n in nsub])
        f0 = j / nsub[owner]
        f1 = (j + 1) / nsub[owner]
        # Sub-motion end poses on the exact lerp/slerp path (per-row fractions).
        pos0 = a[owner, :3] + f0[:, None] * (b[owner, :3] - a[owner, :3])
        pos1 = a[owner, :3] + f1[:, None] * (b[owner, :3] - a[owner, :3])
        q0 = self._slerp_rows(a[owner, 3:], angle[owner], axis[owner], f0)
        q1 = self._slerp_rows(a[owner, 3:], angle[owner], axis[owner], f1)
        th = angle[owner] / nsub[owner]
        dps = dp[owner] / nsub[owner]
        eps_rot = th ** 2 / 8.0                              # per unit radius
        eps_A = (rho_a[owner] * th ** 2 + 2 * th * dps) / 8.0
        # Half-space deviation of a rotating point along base axis e: ρ θ² |ω × e| / 8.
        perp = np.sqrt(np.clip(1.0 - axis[owner] ** 2, 0.0, 1.0))   # (S, 3) |ω × e_x|, |ω × e_y|, |ω × e_z|
        return (np.concatenate([pos0, q0], 1), np.concatenate([pos1, q1], 1), owner,
                eps_rot, eps_A, perp, angle, dp)

    @staticmethod
    def _slerp_rows(q: Array, angle: Array, axis: Array, frac: Array) -> Array:
        half = 0.5 * angle * frac
        dq = np.concatenate([np.sin(half)[:, None] * axis, np.cos(half)[:, None]], axis=1)
        return geo.quaternion_multiply(dq, q)

    def _motions_chunk(self, a: Array, b: Array) -> NDArray[np.bool_]:
        M = a.shape[0]
        c, r = self.safety_clearance, self._r
        P0, P1, owner, eps_rot, eps_A, perp, angle, dp = self._subdivide(a, b)
        S = P0.shape[0]
        R0, B0 = self._geometry(P0)
        R1, B1 = self._geometry(P1)
        ok_sub = np.ones(S, dtype=bool)
        # Frame and floor: the translated hull's corners are the 16 end corners (half-spaces);
        # rotation adds at most ρ_p θ² |ω × n| / 8 along a wall normal n.
        C0 = P0[:, None, :3] + np.einsum("sij,cj->sci", R0, self._corners)
        C1 = P1[:, None, :3] + np.einsum("sij,cj->sci", R1, self._corners)
        corners = np.concatenate([C0, C1], axis=1)                                     # (S, 16, 3)
        dev = (self._rho_p * eps_rot)[:, None] * perp                                  # (S, 3)
        lo = self.robot.frame_min.copy()
        lo[2] = self.floor_z
        tol = self.contact_tolerance
        ok_sub &= np.all(corners.min(axis=1) - dev >= lo - tol, axis=1)
        ok_sub &= np.all(corners.max(axis=1) + dev <= self.robot.frame_max + tol, axis=1)
        # Cable/platform (platform frame): truncated cable sweeps a convex trapezoid.
        Ap0 = np.einsum("sji,smj->smi", R0, self._A[None] - P0[:, None, :3])
        Ap1 = np.einsum("sji,smj->smi", R1, self._A[None] - P1[:, None, :3])
        l0 = np.linalg.norm(Ap0 - self._b, axis=2)
        l1 = np.linalg.norm(Ap1 - self._b, axis=2)
        lam = self.anchor_exclusion / (np.maximum(l0, l1) + eps_A[:, None])
        quad = np.stack([self._b + lam[..., None] * (Ap0 - self._b), Ap0, Ap1,
                         self._b + lam[..., None] * (Ap1 - self._b)], axis=2)           # (S, m, 4, 3)
        thr_cp = r + self.cable_platform_clearance + eps_A                              # (S,)
        cand_cp = geo.polygons_overlap_aabb(quad, self._hp + thr_cp[:, None, None]) & (lam < 1.0)
        cand_cp &= ok_sub[:, None]
        work: list[tuple] = []
        if self._K:
            # Cable/obstacle: triangle (A_i, B_i(P0), B_i(P1)); prefilter by the bounding sphere.
            eps_b = eps_rot[:, None] * self._rho_b                                      # (S, m)
            thr = r + c + eps_b                                                         # (S, m)
            move = np.linalg.norm(B1 - B0, axis=2)                                      # (S, m)
            dcent = geo.point_segment_distance(self._oc[None, None], self._A[None, :, None], B0[:, :, None])
            near = dcent <= (self._orad + (thr + move)[..., None])                       # (S, m, K)
            near &= ok_sub[:, None, None]
            s_i, m_i, k_i = np.nonzero(near)
            if s_i.size:
                tri = np.stack([self._A[m_i], B0[s_i, m_i], B1[s_i, m_i]], axis=1) - self._oc[k_i][:, None]
                tri = np.einsum("qvc,qcd->qvd", tri, self._oR[k_i])
                thr_q = thr[s_i, m_i]
                cand = geo.polygons_overlap_aabb(tri, self._oh[k_i] + thr_q[:, None])
                hit = cand & self._is_box[k_i] & geo.polygons_overlap_aabb(tri, self._oh[k_i])
                if np.any(hit):
                    ok_sub[s_i[hit]] = False
                keep = cand & ~hit
                work += [("tri", int(s), int(i), int(k), float(t))
                         for s, i, k, t in zip(s_i[keep], m_i[keep], k_i[keep], thr_q[keep])]
            # Platform/obstacle: hull of the 16 corners, AABB in the obstacle frame.
            cl = np.einsum("sqkc,kcd->sqkd", corners[:, :, None, :] - self._oc, self._oR)
            thr_p = c + self._rho_p * eps_rot                                          # (S,)
            pcand = geo.boxes_aabb_overlap(cl.min(axis=1), cl.max(axis=1), self._oh + thr_p[:, None, None])
            pcand &= ok_sub[:, None]
            work += [("hull", int(s), int(k), float(thr_p[s])) for s, k in zip(*np.nonzero(pcand))]
        work += [("quad", int(s), int(i), float(thr_cp[s])) for s, i in zip(*np.nonzero(cand_cp))]
        ok = np.ones(M, dtype=bool)
        np.logical_and.at(ok, owner, ok_sub)
        # Cable/cable: sampled with a Lipschitz margin (cheap, numpy) before any GJK call.
        ok &= self._cable_cable_motion(a, b, angle, dp, ok)
        for item in work:
            kind, s = item[0], item[1]
            if not ok[owner[s]]:
                continue
            if kind == "tri":
                _, _, i, k, t = item
                verts = np.stack([self._A[i], B0[s, i], B1[s, i]])
                if np.linalg.norm(verts[2] - verts[1]) < 1e-9:
                    d = self._segment_distance(verts[0], verts[1], self._fcl_obs[k])
                else:
                    d = self._convex_distance(verts, self._fcl_obs[k])
                bad = d < t
            elif kind == "hull":
                _, _, k, t = item
                d = self._convex_distance(corners[s], self._fcl_obs[k])
                bad = d < t
            else:
                _, _, i, t = item
                d = self._convex_distance(quad[s, i], self._plat_local)
                bad = d < t
            if bad:
                ok[owner[s]] = False
        return ok

    # ------------------------------------------------------------------ single-motion fast path
    def _motion_one(self, a: Array, b: Array) -> bool:
        """:meth:`motion_valid` of one motion between validated poses.

        The same sets, thresholds, sub-motions and cable/cable samples as ``_motions_chunk``
        (so both give the same answers), computed on the ``n + 1`` sub-motion end poses only
        once each, with whole-motion broad phases first: obstacles whose bounding sphere is
        farther than the swept platform's reach (ρ_p from the centre's segment) are dropped,
        quads separated by a platform face skip the separating-axis test.
        """
        tol, c, r = self.motion_tolerance, self.safety_clearance, self._r
        pa, pb = a[:3], b[:3]
        angle, axis = _relative_rotation(a, b)
        delta = pb - pa
        dp = math.sqrt(float(delta @ delta))
        # Sub-motions (same rule as _subdivide).
        if angle > 0.0:
            rho_a = max(float(np.sqrt(((self._A - pa) ** 2) @ _ONES3).max()),
                        float(np.sqrt(((self._A - pb) ** 2) @ _ONES3).max()))
            n = max(1, math.ceil(math.sqrt((rho_a * angle ** 2 + 2 * angle * dp) / (8 * tol)) - 1e-12))
        else:
            rho_a, n = 0.0, 1
        th, dps = angle / n, dp / n
        eps_rot = th * th / 8.0
        eps_A = (rho_a * th * th + 2 * th * dps) / 8.0
        frac = np.arange(n + 1) / n
        P = pa + frac[:, None] * delta                                            # (n+1, 3)
        rot_a = _rotation(a)
        if angle > 0.0:
            # slerp = rotation by φ = angle·f about the fixed axis: Rodrigues on R_a
            K = _skew(axis)
            KR = K @ rot_a
            phi = (angle * frac)[:, None, None]
            R = rot_a + np.sin(phi) * KR + (1.0 - np.cos(phi)) * (K @ KR)             # (n+1, 3, 3)
        else:
            R = np.broadcast_to(rot_a, (n + 1, 3, 3))
        # Frame and floor: extreme corners p -/+ |R| h; rotation adds ρ_p θ² |ω × e| / 8.
        ext = np.abs(R) @ self._hp                                                 # (n+1, 3)
        dev = (self._rho_p * eps_rot) * np.sqrt(np.clip(1.0 - axis * axis, 0.0, 1.0))
        if ((P - ext).min(axis=0) - dev < self._lo_tol).any() or ((P + ext).max(axis=0) + dev > self._hi_tol).any():
            return False
        B = self._b @ np.swapaxes(R, -1, -2) + P[:, None, :]                       # (n+1, m, 3)
        work: list[tuple] = []
        if self._K:
            # Cable/obstacle: triangle (A_i, B_i(s), B_i(s+1)); bounding sphere grown by the motion.
            B0, B1 = B[:-1], B[1:]
            dB0 = B0 - self._A                                                     # (n, m, 3)
            thr = r + c + eps_rot * self._rho_b                                    # (m,)
            mv = B1 - B0
            move = np.sqrt((mv * mv) @ _ONES3)                                     # (n, m)
            len2 = ((dB0 * dB0) @ _ONES3)[..., None]
            proj = (self._OA[None] @ dB0[..., None])[..., 0]                       # (n, m, K)
            t = np.minimum(np.maximum(proj / len2, 0.0), 1.0)
            dist2 = self._OA2 - t * (2.0 * proj - t * len2)
            lim = self._orad + (thr + move)[..., None]
            near = dist2 <= lim * lim
            if near.any():
                s_i, m_i, k_i = np.nonzero(near)
                tri = np.stack([self._A[m_i], B0[s_i, m_i], B1[s_i, m_i]], axis=1) - self._oc[k_i][:, None]
                tri = tri @ self._oR[k_i]
                thr_q = thr[m_i]
                cand = geo.polygons_overlap_aabb(tri, self._oh[k_i] + thr_q[:, None])
                hb = cand & self._is_box[k_i]
                if hb.any() and geo.polygons_overlap_aabb(tri[hb], self._oh[k_i[hb]]).any():
                    return False
                work += [("tri", int(s), int(i), int(k), float(q))
                         for s, i, k, q in zip(s_i[cand], m_i[cand], k_i[cand], thr_q[cand])]
            # Platform/obstacle: every platform point stays within ρ_p of the segment pa -> pb.
            thr_p = c + self._rho_p * eps_rot
            OP = self._oc - pa
            dd = dp * dp
            tt = np.minimum(np.maximum((OP @ delta) / dd, 0.0), 1.0) if dd > 0 else np.zeros(self._K)
            diff = OP - tt[:, None] * delta
            lim_p = self._rho_p + self._orad + thr_p
            pk = np.nonzero((diff * diff) @ _ONES3 <= lim_p * lim_p)[0]
            if pk.size:
                C = self._corners @ np.swapaxes(R, -1, -2) + P[:, None, :]          # (n+1, 8, 3)
                cl = C[None] @ self._oR[pk][:, None] - (self._oc[pk][:, None] @ self._oR[pk])[:, None]
                lo, hi = cl.min(axis=2), cl.max(axis=2)                              # (kp, n+1, 3)
                lo = np.minimum(lo[:, :-1], lo[:, 1:])
                hi = np.maximum(hi[:, :-1], hi[:, 1:])
                pc = geo.boxes_aabb_overlap(lo, hi, self._oh[pk][:, None] + thr_p)   # (kp, n)
                hull = np.concatenate([C[:-1], C[1:]], axis=1)                      # (n, 16, 3)
                work += [("hull", hull[s], int(pk[j]), thr_p) for j, s in zip(*np.nonzero(pc))]
        # Cable/platform (platform frame): the truncated cable sweeps a trapezoid.
        Ap = (self._A - P[:, None, :]) @ R                                          # (n+1, m, 3)
        v = Ap - self._b
        ln = np.sqrt((v * v) @ _ONES3)                                              # (n+1, m)
        lam = (self.anchor_exclusion / (np.maximum(ln[:-1], ln[1:]) + eps_A))[..., None]
        Ap0, Ap1 = Ap[:-1], Ap[1:]
        q0 = self._b + lam * (Ap0 - self._b)
        q3 = self._b + lam * (Ap1 - self._b)
        h = self._hp + (r + self.cable_platform_clearance + eps_A)
        vmin = np.minimum(np.minimum(q0, q3), np.minimum(Ap0, Ap1))
        vmax = np.maximum(np.maximum(q0, q3), np.maximum(Ap0, Ap1))
        sep = ((vmin > h) | (vmax < -h)).any(axis=-1) | (lam[..., 0] >= 1.0)          # (n, m)
        if not sep.all():
            s_i, m_i = np.nonzero(~sep)
            quad = np.stack([q0[s_i, m_i], Ap0[s_i, m_i], Ap1[s_i, m_i], q3[s_i, m_i]], axis=1)
            cand = geo.polygons_overlap_aabb(quad, h)
            thr_cp = r + self.cable_platform_clearance + eps_A
            work += [("quad", quad[j], thr_cp) for j in np.nonzero(cand)[0]]
        # Cable/cable: samples with a Lipschitz margin (same samples as _cable_cable_motion).
        if not self._cable_cable_motion_one(a, b, angle, axis, dp, rot_a):
            return False
        for item in work:
            kind = item[0]
            if kind == "tri":
                _, s, i, k, q = item
                verts = np.stack([self._A[i], B[s, i], B[s + 1, i]])
                if np.linalg.norm(verts[2] - verts[1]) < 1e-9:
                    d = self._segment_distance(verts[0], verts[1], self._fcl_obs[k])
                else:
                    d = self._convex_distance(verts, self._fcl_obs[k])
            elif kind == "hull":
                _, verts, k, q = item
                d = self._convex_distance(verts, self._fcl_obs[k])
            else:
                _, verts, q = item
                d = self._convex_distance(verts, self._plat_local)
            if d < q:
                return False
        return True

    def _cable_cable_motion_one(self, a: Array, b: Array, angle: float, axis: Array, dp: float,
                                rot_a: Array) -> bool:
        """``_cable_cable_motion`` for one motion (same samples, margins and refinement)."""
        v = dp + angle * self._rho_b                                                # (m,)
        if self._shared_a.any() or self._shared_b.any():
            e = self.shared_end_exclusion
            la = self.robot.cable_lengths(a)[0]
            lb = self.robot.cable_lengths(b)[0]
            lmin = np.minimum(la, lb) - 0.5 * v
            shared = self._shared_b | self._shared_a
            L = (v[self._pi] * np.where(shared, 1.0 + e / np.maximum(lmin[self._pi], 1e-3), 1.0)
                 + v[self._pk] * np.where(shared, 1.0 + e / np.maximum(lmin[self._pk], 1e-3), 1.0))
        else:
            L = v[self._pi] + v[self._pk]
        need = self.safety_clearance
        gap = self._gaps_along(a, b, angle, axis, rot_a, _T9)                        # (9, P)
        gmin = gap.min(axis=0)
        if gmin.min() < need:
            return False
        if float(L.max()) <= 0.0:
            return True
        unsure = gmin < need + L * (0.5 / (_T9.size - 1))
        if not unsure.any():
            return True
        nt = int(math.ceil(float(L.max()) / (2.0 * self.motion_tolerance))) + 1
        tt = np.linspace(0.0, 1.0, max(nt, 9))
        pairs = np.nonzero(unsure)[0]
        g = self._gaps_along(a, b, angle, axis, rot_a, tt, pairs)
        return not bool(np.any(g.min(axis=0) < need + L[pairs] * (0.5 / (tt.size - 1))))

    def _gaps_along(self, a: Array, b: Array, angle: float, axis: Array, rot_a: Array, ts: Array,
                    pairs: NDArray[np.intp] | None = None) -> Array:
        """Cable/cable surface distances (T, P) at the fractions ``ts`` of the motion a -> b."""
        P = (a[:3] - self._A)[None] + (ts[:, None] * (b[:3] - a[:3]))[:, None]       # p(t) - A_i
        Rb = self._b @ rot_a.T                                                         # (m, 3)
        if angle > 0.0:
            # R(t) b = Rb + sin φ ω×Rb + (1 - cos φ) ω×(ω×Rb)  (Rodrigues, φ = angle·t)
            Kt = _skew(axis).T
            U1 = Rb @ Kt
            phi = (angle * ts)[:, None, None]
            dB = P + (Rb + np.sin(phi) * U1 + (1.0 - np.cos(phi)) * (U1 @ Kt))
        else:
            dB = P + Rb
        if self._cc_lean and float(((dB * dB) @ _ONES3).min()) > 1e-12:
            return np.sqrt(self._cc_sqdist(dB, pairs)) - 2.0 * self._r
        B = dB + self._A
        gap = self._cable_cable_gap(np.broadcast_to(self._A, B.shape), B)
        return gap if pairs is None else gap[:, pairs]

    def _cable_cable_motion(self, a: Array, b: Array, angle: Array, dp: Array, active: NDArray[np.bool_]):
        """Cable/cable along each motion: samples with a Lipschitz margin (conservative).

        A point of cable i moves at most v_i = |Δp| + θ |b_i| per unit of the motion parameter
        (the shared-end truncation point at most v_i (1 + e / l_min)); so between samples h
        apart the pair distance drops by at most (v_i + v_k) h / 2 below the sampled values.
        A coarse pass with 9 samples decides most pairs; only the rest are resampled so that
        the margin is <= ``motion_tolerance``.
        """
        M = a.shape[0]
        res = np.ones(M, dtype=bool)
        idx = np.nonzero(active)[0]
        if idx.size == 0:
            return res
        a, b, angle, dp = a[idx], b[idx], angle[idx], dp[idx]
        e = self.shared_end_exclusion
        v = dp[:, None] + angle[:, None] * self._rho_b[None]                       # (M', m)
        la = self.robot.cable_lengths(a)
        lb = self.robot.cable_lengths(b)
        lmin = np.minimum(la, lb) - 0.5 * v
        shared = (self._shared_b | self._shared_a)
        fac_i = np.where(shared, 1.0 + e / np.maximum(lmin[:, self._pi], 1e-3), 1.0)
        fac_k = np.where(shared, 1.0 + e / np.maximum(lmin[:, self._pk], 1e-3), 1.0)
        L = v[:, self._pi] * fac_i + v[:, self._pk] * fac_k                          # (M', P)
        need = self.safety_clearance
        static = L.max(axis=1) <= 0.0
        good = np.ones(idx.size, dtype=bool)
        # Coarse pass.
        t = np.linspace(0.0, 1.0, 9)
        gap = self._sampled_gaps(a, b, t)                                             # (M', T, P)
        gmin = gap.min(axis=1)
        margin = L * (0.5 / (t.size - 1))
        good &= np.all(gap.min(axis=1) >= need, axis=1)                              # samples themselves
        unsure = (gmin < need + margin) & ~static[:, None]
        rows = np.nonzero(np.any(unsure, axis=1) & good)[0]
        for q in rows:
            nt = int(math.ceil(L[q].max() / (2.0 * self.motion_tolerance))) + 1
            tt = np.linspace(0.0, 1.0, max(nt, 9))
            pairs = np.nonzero(unsure[q])[0]
            g = self._sampled_gaps(a[q:q + 1], b[q:q + 1], tt)[0][:, pairs]            # (T, p)
            if np.any(g.min(axis=0) < need + L[q, pairs] * (0.5 / (tt.size - 1))):
                good[q] = False
        res[idx] = good
        return res

    def _sampled_gaps(self, a: Array, b: Array, ts: Array) -> Array:
        poses = geo.interpolate_poses(a, b, ts)                                        # (M, T, 7)
        flat = poses.reshape(-1, 7)
        _, B = self._geometry(flat)
        return self._cc_gaps(B).reshape(a.shape[0], ts.size, -1)

    def _cc_gaps(self, B: Array) -> Array:
        """Cable/cable surface distances (N, P) [m] for anchors ``B`` (N, m, 3)."""
        dB = B - self._A
        if self._cc_lean and float(((dB * dB) @ _ONES3).min()) > 1e-12:
            return np.sqrt(self._cc_sqdist(dB)) - 2.0 * self._r
        return self._cable_cable_gap(np.broadcast_to(self._A, B.shape), B)
