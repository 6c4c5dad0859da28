"""Robot description and kinematics of a cable-driven parallel robot (paper §II).

Loop closure (eq. 1): ``a_i + l_i u_i - R b_i - p = 0``, so the cable vector from exit point
A_i to anchor B_i is ``p + R b_i - a_i``, its length is ``l_i`` and ``u_i`` its unit vector.
Wrench matrix (eq. 3), homogenized by the characteristic length r:

    W = [ u_1 ... u_m ; (1/r) (R b_1) x u_1 ... (1/r) (R b_m) x u_m ]

with equilibrium (eq. 2) ``W t = w_e``, ``w_e`` the external (here: gravity) wrench
``[f; tau / r]`` applied to the platform, expressed in F_b about the platform's reference point.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import minimize_scalar

from . import margins as _margins  # one way: margins computes from the WrenchModel alone
from .errors import CdprError, ConfigError, PoseError
from .errors import SingularPoseError as SingularPoseError    # re-exported (its home is errors)
from .margins import MarginSet
from .margins import NO_MARGIN as _NO_MARGIN
from .paths import config_path, read_yaml
from .poses import as_pose_batch
from .pulleys import Pulleys
from .rotations import rotation_matrices
from .wrench_model import MAX_POSE_OFFSET as MAX_POSE_OFFSET      # re-exported
from .wrench_model import MIN_CABLE_LENGTH as MIN_CABLE_LENGTH    # re-exported
from .wrench_model import MOTIONS, WrenchModel

Array = NDArray[np.float64]

# Physical sanity caps of a robot description (checked by RobotModel on construction, so YAML,
# CASPR and code-built robots alike; docs/robot_model.md). Beyond them a value is a typo or a
# hostile file: the weight of a 1e308 kg platform overflows to inf and every margin to NaN, and
# 100,000 cables take a minute and most of a GB to load.
#: Most cables a robot may have (m); the fewest is n + 1 = 7.
MAX_CABLES = 64
#: Largest platform mass [kg].
MAX_MASS = 1e6
#: Largest |coordinate| of an exit point, anchor, frame corner or centre of mass, and largest
#: platform side, frame side and characteristic length [m].
MAX_LENGTH = 1e4
#: Smallest platform side [m] (a platform is a body, not a point).
MIN_PLATFORM_SIZE = 1e-6
#: Largest tension bound t_max [N] and largest |component| of a task wrench [N, N m].
MAX_TENSION = 1e9
MAX_WRENCH = 1e12
#: Largest gravity [m/s^2], cable radius [m], cable speed [m/s] and acceleration [m/s^2] limits.
MAX_GRAVITY = 100.0
MAX_CABLE_RADIUS = 1.0
MAX_CABLE_SPEED = 1e3
MAX_CABLE_ACCELERATION = 1e5
#: Largest |entry| of the inertia matrix [kg m^2].
MAX_INERTIA = 1e15
#: Largest robot YAML file [bytes] read (a 64-cable file is ~10 KB): refused before parsing.
MAX_ROBOT_FILE_BYTES = 1024 * 1024


def _array(doc: dict[str, Any], key: str, shape: tuple[int | None, ...], source: str) -> NDArray[np.float64]:
    try:
        arr: NDArray[np.float64] = np.asarray(doc[key], dtype=np.float64)
    except KeyError:
        raise ConfigError(f"{source}: missing field '{key}'") from None
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{source}: field '{key}' is not numeric: {exc}") from None
    if len(shape) != arr.ndim or any(s is not None and s != a for s, a in zip(shape, arr.shape)):
        raise ConfigError(f"{source}: field '{key}' must have shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ConfigError(f"{source}: field '{key}' contains NaN or inf")
    return arr


def _scalar(doc: dict[str, Any], key: str, name: str, source: str, default: float | None = None) -> float:
    if key not in doc or doc[key] is None:
        if default is None:
            raise ConfigError(f"{source}: missing field '{name}'")
        return float(default)
    try:
        val = float(doc[key])
    except (TypeError, ValueError):
        raise ConfigError(f"{source}: field '{name}' must be a number, got {doc[key]!r}") from None
    if not math.isfinite(val):
        raise ConfigError(f"{source}: field '{name}' is NaN or inf")
    return val


def _per_cable(value: Any, m: int, key: str, source: str, cap: float) -> NDArray[np.float64]:
    try:
        arr: NDArray[np.float64] = np.broadcast_to(np.asarray(value, dtype=np.float64), (m,)).copy()
    except (TypeError, ValueError):
        raise ConfigError(f"{source}: field '{key}' must be a number or a list of {m} numbers") from None
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise ConfigError(f"{source}: field '{key}' must be positive and finite, got {arr.tolist()}")
    _at_most(arr, cap, key, source)
    return arr


def _at_most(value: Any, cap: float, key: str, source: str, unit: str = "") -> None:
    """ConfigError unless every |entry| of ``value`` (finite, already checked) is <= ``cap``."""
    arr = np.abs(np.asarray(value, dtype=np.float64))
    if arr.size and not float(arr.max()) <= cap:
        raise ConfigError(f"{source}: field '{key}' is physically implausible: |value| {float(arr.max()):.6g}"
                          f"{unit} exceeds the cap {cap:g}{unit} (cdpr_model.robot; docs/robot_model.md)")


def _cable_count(m: int, source: str) -> None:
    if m > MAX_CABLES:
        raise ConfigError(f"{source}: fields 'exit_points'/'anchor_points': {m} cables, more than the "
                          f"cap of {MAX_CABLES} (MAX_CABLES)")


@dataclass(frozen=True, eq=False)
class RobotModel:
    """A CDPR with ``m`` cables driving a 6-DoF platform.

    All arrays are read-only numpy arrays. Units: m, kg, N, s.
    """

    name: str
    exit_points: NDArray[np.float64]          # (m, 3) a_i in F_b
    anchor_points: NDArray[np.float64]        # (m, 3) b_i in F_p
    t_min: float
    t_max: float
    mass: float
    platform_size: NDArray[np.float64]        # (3,) box lengths in F_p
    inertia: NDArray[np.float64]              # (3, 3) about the CoM, in F_p
    center_of_mass: NDArray[np.float64]       # (3,) in F_p
    frame_min: NDArray[np.float64]            # (3,) workspace box, F_b
    frame_max: NDArray[np.float64]
    cable_radius: float = 0.002
    cable_max_speed: NDArray[np.float64] = field(default_factory=lambda: np.full(8, 0.5))
    cable_max_acceleration: NDArray[np.float64] = field(default_factory=lambda: np.full(8, 1.0))
    gravity: float = 9.81
    reference_pose: NDArray[np.float64] | None = None
    characteristic_length_override: float | None = None
    #: Task wrench polytope vertices (k, 6) in raw units [N, N m]; None = the platform's weight.
    task_wrench_vertices: NDArray[np.float64] | None = None
    source: str = "<memory>"
    #: Swivelling exit pulleys (entry points = ``exit_points``); None = point exits (the paper's model).
    pulleys: Pulleys | None = None
    #: The platform's motion (``cdpr_model.wrench_model.MOTIONS``): "spatial" (6 DoF), "planar_xy"
    #: (x, y, rotation about z; also planar_yz, planar_xz) or "translational_xy" (x, y).
    motion: str = "spatial"
    #: Planar motions: the coordinate [m] of P along the plane's normal (poses must keep it).
    plane_offset: float = 0.0
    #: What the margins compute from (built by __post_init__; see :attr:`wrench_model`).
    _wrench: WrenchModel = field(init=False, repr=False)

    def __post_init__(self) -> None:
        src = self.source
        m = self.exit_points.shape[0]
        if self.exit_points.shape != (m, 3) or self.anchor_points.shape != (m, 3):
            raise ConfigError(f"{src}: fields 'exit_points' and 'anchor_points' must both be (m, 3) with the same m")
        for name in ("exit_points", "anchor_points"):
            if not np.all(np.isfinite(getattr(self, name))):
                raise ConfigError(f"{src}: field '{name}' contains NaN or inf")
        mo = MOTIONS.get(self.motion) if isinstance(self.motion, str) else None
        if mo is None:
            raise ConfigError(f"{src}: field 'motion' must be one of {', '.join(MOTIONS)}, got {self.motion!r}")
        if not math.isfinite(self.plane_offset):
            raise ConfigError(f"{src}: field 'plane_offset' must be finite, got {self.plane_offset}")
        if m < mo.dof:
            raise ConfigError(f"{src}: fields 'exit_points'/'anchor_points': a {mo.dof}-DoF platform ({mo.name}) "
                              f"needs m >= n = {mo.dof} cables (m = n: suspended, held taut by gravity; "
                              f"m >= n + 1 for full constraint), got m = {m}")
        _cable_count(m, src)
        _at_most(self.exit_points, MAX_LENGTH, "exit_points", src, " m")
        _at_most(self.anchor_points, MAX_LENGTH, "anchor_points", src, " m")
        if not (math.isfinite(self.t_min) and math.isfinite(self.t_max)) or not (0 <= self.t_min < self.t_max):
            raise ConfigError(f"{src}: fields 'tension.min'/'tension.max' must satisfy 0 <= t_min < t_max, "
                              f"got t_min={self.t_min}, t_max={self.t_max}")
        _at_most(self.t_max, MAX_TENSION, "tension.max", src, " N")
        if not (math.isfinite(self.mass) and self.mass > 0):
            raise ConfigError(f"{src}: field 'platform.mass' must be positive and finite, got {self.mass}")
        _at_most(self.mass, MAX_MASS, "platform.mass", src, " kg")
        if not (math.isfinite(self.gravity) and self.gravity >= 0):
            raise ConfigError(f"{src}: field 'gravity' must be finite and >= 0, got {self.gravity}")
        _at_most(self.gravity, MAX_GRAVITY, "gravity", src, " m/s^2")
        if np.shape(self.platform_size) != (3,) or not np.all(np.isfinite(self.platform_size)) \
                or np.any(np.asarray(self.platform_size) <= 0):
            raise ConfigError(f"{src}: field 'platform.size' must be 3 positive lengths, got {np.asarray(self.platform_size).tolist()}")
        if np.any(np.asarray(self.platform_size) < MIN_PLATFORM_SIZE):
            raise ConfigError(f"{src}: field 'platform.size' is physically implausible: a side is below "
                              f"{MIN_PLATFORM_SIZE:g} m, got {np.asarray(self.platform_size).tolist()}")
        _at_most(self.platform_size, MAX_LENGTH, "platform.size", src, " m")
        for name, key in (("center_of_mass", "platform.center_of_mass"), ("frame_min", "frame.min"),
                          ("frame_max", "frame.max")):
            val = np.asarray(getattr(self, name), dtype=np.float64)
            if val.shape != (3,) or not np.all(np.isfinite(val)):
                raise ConfigError(f"{src}: field '{key}' must be 3 finite numbers, got {val.tolist()}")
            _at_most(val, MAX_LENGTH, key, src, " m")
        inertia = np.asarray(self.inertia, dtype=np.float64)
        if inertia.shape != (3, 3) or not np.all(np.isfinite(inertia)):
            raise ConfigError(f"{src}: field 'platform.inertia' must be a finite 3 x 3 matrix")
        _at_most(inertia, MAX_INERTIA, "platform.inertia", src, " kg m^2")
        if np.any(np.asarray(self.frame_max) <= np.asarray(self.frame_min)):
            raise ConfigError(f"{src}: field 'frame.max' must exceed 'frame.min' on every axis")
        if not (math.isfinite(self.cable_radius) and self.cable_radius >= 0):
            raise ConfigError(f"{src}: field 'cable.radius' must be finite and >= 0, got {self.cable_radius}")
        _at_most(self.cable_radius, MAX_CABLE_RADIUS, "cable.radius", src, " m")
        for name, cap in (("cable_max_speed", MAX_CABLE_SPEED), ("cable_max_acceleration", MAX_CABLE_ACCELERATION)):
            object.__setattr__(self, name, _per_cable(getattr(self, name), m, name.replace("cable_", "cable."), src,
                                                      cap))
        if self.reference_pose is None:
            centre = 0.5 * (self.frame_min + self.frame_max)
            object.__setattr__(self, "reference_pose", np.array([*centre, 0.0, 0.0, 0.0, 1.0]))
        else:
            try:
                ref = as_pose_batch(self.reference_pose)
            except PoseError as exc:
                raise ConfigError(f"{src}: field 'reference_pose': {exc}") from None
            if ref.shape[0] != 1:
                raise ConfigError(f"{src}: field 'reference_pose' must be one pose [x y z qx qy qz qw]")
            object.__setattr__(self, "reference_pose", ref[0])
        # The default task wrench is the weight; its moment about P turns with the platform when
        # the centre of mass is off P, so it is then evaluated per pose.
        pose_dependent_task = self.task_wrench_vertices is None and bool(np.any(np.asarray(self.center_of_mass) != 0.0))
        if self.task_wrench_vertices is None:
            weight = self.weight_wrench()
            object.__setattr__(self, "task_wrench_vertices", weight[None, :])
        else:
            tw = np.asarray(self.task_wrench_vertices, dtype=np.float64)
            if tw.ndim != 2 or tw.shape[1] != 6 or tw.shape[0] < 1 or not np.all(np.isfinite(tw)):
                raise ConfigError(f"{src}: field 'task_wrenches' must be a finite (k, 6) list, got shape {tw.shape}")
            _at_most(tw, MAX_WRENCH, "task_wrenches", src)
        for name in ("exit_points", "anchor_points", "platform_size", "inertia", "center_of_mass",
                     "frame_min", "frame_max", "cable_max_speed", "cable_max_acceleration",
                     "reference_pose", "task_wrench_vertices"):
            arr = np.array(getattr(self, name), dtype=np.float64)
            arr.flags.writeable = False
            object.__setattr__(self, name, arr)
        r = self.characteristic_length_override
        if r is None:
            r = characteristic_length_by_isotropy(self.exit_points, self.anchor_points, cast(Array, self.reference_pose),
                                                  None if mo.spatial else mo.rows)
        elif not (math.isfinite(r) and 0 < r <= MAX_LENGTH):
            raise ConfigError(f"{src}: field 'characteristic_length' must be positive and at most "
                              f"{MAX_LENGTH:g} m, got {r}")
        if self.pulleys is not None:
            if not isinstance(self.pulleys, Pulleys) or self.pulleys.entry_points.shape != (m, 3) \
                    or not np.array_equal(self.pulleys.entry_points, self.exit_points):
                raise ConfigError(f"{src}: field 'pulleys' must describe the m exit points' pulleys")
        object.__setattr__(self, "_wrench", self._build_wrench_model(float(r), pose_dependent_task))

    def _build_wrench_model(self, r: float, pose_dependent_task: bool) -> WrenchModel:
        """The :class:`WrenchModel` of this robot (r already validated)."""
        task = np.array(self.task_wrench_vertices, dtype=np.float64)
        task[:, 3:] /= r
        return WrenchModel(
            exit_points=self.exit_points, anchor_points=self.anchor_points, characteristic_length=r,
            t_min=self.t_min, t_max=self.t_max, task_wrenches=task, pose_dependent_task=pose_dependent_task,
            weight_force=np.array([0.0, 0.0, -self.mass * self.gravity]), center_of_mass=self.center_of_mass,
            frame_min=self.frame_min, frame_max=self.frame_max, pulleys=self.pulleys, motion=self.motion,
            plane_offset=float(self.plane_offset))

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_yaml(cls, path: str | Path) -> "RobotModel":
        """Load and validate a robot description (see ``config/robot/icra2021_8cable.yaml``)."""
        return cls.from_dict(read_yaml(path, "robot file", max_bytes=MAX_ROBOT_FILE_BYTES), source=str(Path(path)))

    @classmethod
    def from_dict(cls, doc: Any, *, source: str = "<dict>") -> "RobotModel":
        if not isinstance(doc, dict):
            raise ConfigError(f"{source}: a robot description must be a mapping")
        src = source
        exit_points = _array(doc, "exit_points", (None, 3), src)
        anchor_points = _array(doc, "anchor_points", (None, 3), src)
        if exit_points.shape[0] != anchor_points.shape[0]:
            raise ConfigError(f"{src}: {exit_points.shape[0]} exit_points but {anchor_points.shape[0]} anchor_points")
        m = exit_points.shape[0]
        _cable_count(m, src)              # before any per-cable work
        frame = doc.get("frame") or {}
        platform = doc.get("platform") or {}
        tension = doc.get("tension") or {}
        cable = doc.get("cable") or {}
        size = _array(platform, "size", (3,), src + ": platform")
        for section, key in ((frame, "frame"), (platform, "platform"), (tension, "tension"), (cable, "cable")):
            if not isinstance(section, dict):
                raise ConfigError(f"{src}: field '{key}' must be a mapping")
        mass = _scalar(platform, "mass", "platform.mass", src)
        t_min = _scalar(tension, "min", "tension.min", src)
        t_max = _scalar(tension, "max", "tension.max", src)
        if platform.get("inertia") is None:
            a, b, c = size
            inertia = mass / 12.0 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b])
        else:
            inertia = _array(platform, "inertia", (3, 3), src + ": platform")
        com = (_array(platform, "center_of_mass", (3,), src + ": platform") if "center_of_mass" in platform
               else np.zeros(3))
        fmin = _array(frame, "min", (3,), src + ": frame") if "min" in frame else exit_points.min(axis=0) * 0
        fmax = _array(frame, "max", (3,), src + ": frame") if "max" in frame else exit_points.max(axis=0)
        pulleys = _pulleys(doc.get("pulleys"), exit_points, src)
        tw = doc.get("task_wrenches")
        task = None if tw is None else _array(doc, "task_wrenches", (None, 6), src)
        r = doc.get("characteristic_length")
        ref = doc.get("reference_pose")
        return cls(
            name=str(doc.get("name", Path(source).stem)),
            exit_points=exit_points,
            anchor_points=anchor_points,
            t_min=t_min,
            t_max=t_max,
            mass=mass,
            platform_size=size,
            inertia=inertia,
            center_of_mass=com,
            frame_min=fmin,
            frame_max=fmax,
            cable_radius=_scalar(cable, "radius", "cable.radius", src, 0.002),
            cable_max_speed=cable.get("max_speed", 0.5),
            cable_max_acceleration=cable.get("max_acceleration", 1.0),
            gravity=_scalar(doc, "gravity", "gravity", src, 9.81),
            reference_pose=None if ref is None else np.asarray(ref, dtype=np.float64),
            characteristic_length_override=None if r is None else _scalar(doc, "characteristic_length",
                                                                          "characteristic_length", src),
            task_wrench_vertices=task,
            source=src,
            pulleys=pulleys,
            motion=str(doc.get("motion") or "spatial"),
            plane_offset=_scalar(doc, "plane_offset", "plane_offset", src, 0.0),
        )

    def with_pulleys(self, pulleys: Pulleys | None) -> "RobotModel":
        """The same robot with the given exit pulleys (None: point exits, the paper's model)."""
        return replace(self, pulleys=pulleys)

    @classmethod
    def default(cls) -> "RobotModel":
        """The paper's 8-cable suspended prototype (reconstructed layout)."""
        return cls.from_yaml(config_path("robot", "icra2021_8cable.yaml"))

    # ------------------------------------------------------------------ properties
    @property
    def num_cables(self) -> int:
        return int(self.exit_points.shape[0])

    @property
    def dof(self) -> int:
        """Degrees of freedom n of the platform (6 spatial, 3 planar, 2 translational)."""
        return MOTIONS[self.motion].dof

    @property
    def planar(self) -> bool:
        """Whether the platform moves in a plane (``motion`` other than "spatial")."""
        return not MOTIONS[self.motion].spatial

    @property
    def wrench_model(self) -> WrenchModel:
        """The robot's :class:`~cdpr_model.wrench_model.WrenchModel`: what the margins compute from."""
        return self._wrench

    @property
    def characteristic_length(self) -> float:
        """r [m], a property of the robot (not of the pose); see :func:`characteristic_length_by_isotropy`."""
        return self._wrench.characteristic_length

    @property
    def position_limit(self) -> float:
        """Largest distance [m] of a pose's position beyond the frame box (``MAX_POSE_OFFSET`` diagonals)."""
        return self._wrench.position_limit

    @property
    def min_cable_length(self) -> float:
        """Cables shorter than this [m] make a pose singular (``MIN_CABLE_LENGTH``)."""
        return self._wrench.min_cable_length

    @property
    def cable_names(self) -> list[str]:
        return [f"cable_{i + 1}" for i in range(self.num_cables)]

    def weight_wrench(self) -> NDArray[np.float64]:
        """Raw gravity wrench on the platform [N, N m] about its reference point, F_b (β = 0)."""
        f = np.array([0.0, 0.0, -self.mass * self.gravity])
        tau = np.cross(self.center_of_mass, f)
        return np.concatenate([f, tau])

    def homogenized_task_wrenches(self) -> NDArray[np.float64]:
        """Task wrench vertices ``(k, 6)`` as ``[f; tau / r]`` (units of N), at β = 0."""
        w = np.array(self.task_wrench_vertices, dtype=np.float64)
        w[:, 3:] /= self.characteristic_length
        return w

    def homogenized_task_wrenches_at(self, poses: ArrayLike) -> tuple[NDArray[np.float64], bool]:
        """Task wrenches for poses: ``((k, 6), False)`` if pose-independent, else ``((N, k, 6), True)``.

        Only the default task (the weight) with the centre of mass off the reference point
        depends on the pose: its moment is ``(R c) × f``.
        """
        return self._wrench.task_wrenches_at(poses)

    @property
    def pose_dependent_task(self) -> bool:
        """Whether the task wrench turns with the platform (the weight, centre of mass off P)."""
        return self._wrench.pose_dependent_task

    @property
    def capacity_normalization(self) -> float:
        """γC^max = 2 r t_max, the paper's normalization of the capacity margin (§V-A)."""
        return 2.0 * self.characteristic_length * self.t_max

    # ------------------------------------------------------------------ kinematics
    def checked_poses(self, poses: ArrayLike) -> NDArray[np.float64]:
        """:func:`as_pose_batch` plus the range check: a position farther than ``MAX_POSE_OFFSET``
        frame diagonals from the frame box raises :class:`PoseOutOfRangeError` (a PoseError)."""
        return self._wrench.checked_poses(poses)

    def anchor_positions(self, poses: ArrayLike) -> NDArray[np.float64]:
        """World positions of the anchors B_i: ``(N, m, 3)`` = p + R b_i."""
        p = self.checked_poses(poses)
        rot = rotation_matrices(p[:, 3:])
        return cast(Array, p[:, None, :3] + np.einsum("nij,mj->nmi", rot, self.anchor_points))

    def cable_lengths(self, poses: ArrayLike) -> NDArray[np.float64]:
        """Cable lengths l_i [m] by loop closure (eq. 1): ``(N, m)``."""
        return self._wrench.cable_geometry(self.checked_poses(poses)).lengths

    def cable_directions(self, poses: ArrayLike) -> NDArray[np.float64]:
        """Unit vectors u_i from A_i (with pulleys: the leaving point C_i) to B_i in F_b: ``(N, m, 3)``."""
        geo = self._wrench.cable_geometry(self.checked_poses(poses))
        return cast(Array, (geo.vectors / geo.spans[:, None, :]).transpose(0, 2, 1))

    def wrench_matrix(self, poses: ArrayLike, *, homogenized: bool = True) -> NDArray[np.float64]:
        """Wrench matrix W (eq. 3): ``(N, 6, m)``; moment rows divided by r when ``homogenized``."""
        return self._wrench.wrench_matrix(self.checked_poses(poses), homogenized)

    def jacobian(self, poses: ArrayLike) -> NDArray[np.float64]:
        """Kinematic Jacobian J = Wᵀ (eq. 9): ``(N, m, 6)``."""
        return cast(Array, self.wrench_matrix(poses).transpose(0, 2, 1))

    def inside_frame(self, poses: ArrayLike) -> NDArray[np.bool_]:
        """Whether the platform's reference point lies inside the frame box: ``(N,)``."""
        p = as_pose_batch(poses)
        return cast(NDArray[np.bool_], np.all((p[:, :3] >= self.frame_min) & (p[:, :3] <= self.frame_max), axis=1))

    # ------------------------------------------------------------------ margins (paper §III)
    def capacity_margin(self, poses: ArrayLike, normalized: bool = True, wrench_space: str = "full", *,
                        tension_margin: ArrayLike = 0.0) -> NDArray[np.float64]:
        """γC by the Hyperplane Shifting Method: ``(N,)``; with ``tension_margin`` δ [N] (a number
        or one per pose) γC of the narrowed band [t_min + δ, t_max − δ]. See :mod:`cdpr_model.margins`."""
        return _margins.capacity_margin(self._wrench, poses, normalized=normalized, wrench_space=wrench_space,
                                        tension_margin=tension_margin)

    def dexterity_margin(self, poses: ArrayLike) -> NDArray[np.float64]:
        """γD = 1/κ(J), J = Wᵀ: ``(N,)``."""
        return _margins.dexterity_margin(self._wrench, poses)

    def margins(self, poses: ArrayLike, wrench_space: str = "full", *,
                tension_margin: ArrayLike = _NO_MARGIN) -> MarginSet:
        """γC (normalized and raw) and γD at once, sharing the wrench matrices; with
        ``tension_margin`` δ [N] also ``band_capacity_raw``, γC of the band [t_min + δ, t_max − δ]
        from the same facets (the other fields stay those of the full band)."""
        if tension_margin is _NO_MARGIN:                     # the common call: no band, fewest steps
            return _margins.margins(self._wrench, poses, wrench_space)
        return _margins.margins(self._wrench, poses, wrench_space, tension_margin=tension_margin)


def _pulleys(doc: Any, exit_points: NDArray[np.float64], src: str) -> Pulleys | None:
    """The optional ``pulleys:`` section: ``{radius: ρ | [ρ_i], axis: [x, y, z] | [[...], ...],
    enabled: true}``; the entry points are the exit points. None when absent or not enabled."""
    if doc is None:
        return None
    if not isinstance(doc, dict) or set(doc) - {"radius", "axis", "enabled"} or "radius" not in doc:
        raise ConfigError(f"{src}: field 'pulleys' must be a mapping with 'radius' and optional 'axis', 'enabled'")
    if not bool(doc.get("enabled", True)):
        return None
    m = exit_points.shape[0]
    try:
        radius = np.broadcast_to(np.asarray(doc["radius"], dtype=np.float64), (m,))
        axis = np.broadcast_to(np.asarray(doc.get("axis", [0.0, 0.0, 1.0]), dtype=np.float64), (m, 3))
        return Pulleys.build(exit_points, axis, radius)
    except (ValueError, TypeError, CdprError) as exc:
        raise ConfigError(f"{src}: field 'pulleys': {exc}") from None


def characteristic_length_by_isotropy(exit_points: NDArray[np.float64], anchor_points: NDArray[np.float64],
                                      reference_pose: NDArray[np.float64],
                                      rows: tuple[int, ...] | None = None) -> float:
    """Characteristic length r [m] by the paper's isotropy condition at ``reference_pose``.

    The paper takes r at the minimum Euclidean (Frobenius) distance between ``W Wᵀ`` and the
    diagonal matrix of its eigenvalues made equal, i.e. the isotropic matrix ``s I``. With the
    best ``s = tr(W Wᵀ)/6`` for each r, we minimize the scale-free distance
    ``‖W Wᵀ / s − I‖_F`` over r in [1e-3, 10] m (bounded scalar search; the function is smooth
    and unimodal in log r for every layout we tried). ``rows``: a planar robot's DoF rows of W
    (the same distance on those rows; without a moment row, r is irrelevant and 1 m is returned).
    """
    pose = as_pose_batch(reference_pose)[0]
    rot = rotation_matrices(pose[None, 3:])[0]
    rb = anchor_points @ rot.T
    vec = pose[:3] + rb - exit_points
    u = vec / np.linalg.norm(vec, axis=1, keepdims=True)
    mom = np.cross(rb, u)
    keep = list(range(6)) if rows is None else list(rows)
    if max(keep) < 3:
        return 1.0

    def distance(log_r: float) -> float:
        w = np.vstack([u.T, mom.T / math.exp(log_r)])[keep]
        mm = w @ w.T
        s = np.trace(mm) / len(keep)
        return float(np.linalg.norm(mm / s - np.eye(len(keep))))

    res = minimize_scalar(distance, bounds=(math.log(1e-3), math.log(10.0)), method="bounded",
                          options={"xatol": 1e-10})
    return float(math.exp(res.x))
