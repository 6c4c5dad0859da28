"""The wrench model of a CDPR: everything the margins are computed from, and nothing else.

:class:`WrenchModel` is a small frozen record that :class:`cdpr_model.robot.RobotModel` builds
once (``robot.wrench_model``) and that :mod:`cdpr_model.margins` reads: the exit points a_i and
anchors b_i, the characteristic length r, the tension bounds, the homogenized task wrenches (and
whether they turn with the platform), the frame box that bounds acceptable positions, and the
optional exit pulleys. It also holds the kinematics the wrench matrix needs (loop closure, eq.
1; W, eq. 3), so that ``RobotModel``'s kinematic methods and the margins share one
implementation, and the dependency points one way: ``robot → wrench_model ← margins``
(``tests/unit/test_import_graph.py``).

Wrench matrix (eq. 3), homogenized by r: ``W = [u_i ; (R b_i × u_i)/r]``, u_i the unit vector
from A_i (with pulleys: the leaving point C_i) to B_i.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Protocol, Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import CdprError, PoseError, PoseOutOfRangeError, SingularPoseError
from .poses import as_pose_batch
from .pulleys import Pulleys
from .rotations import rotation_matrices

Array = NDArray[np.float64]

#: Cable shorter than this [m] is a degenerate configuration (anchor at its exit point).
MIN_CABLE_LENGTH = 1e-6
#: A platform position farther than this many frame diagonals from the frame box is rejected
#: (PoseOutOfRangeError): beyond the frame by orders of magnitude, such numbers are malformed
#: input, and near |x| ~ 1e154 squaring them overflows.
MAX_POSE_OFFSET = 1e3

_YZX, _ZXY = np.array([1, 2, 0]), np.array([2, 0, 1])


@dataclass(frozen=True)
class Motion:
    """How the platform can move: its DoF ``dof``, the rows of the homogenized wrench
    ``[fx, fy, fz, mx/r, my/r, mz/r]`` those DoF balance (``rows``; the joint of a planar robot
    takes the others), and for planar motions the axis normal to the plane (``normal``) and
    whether the platform turns about it (``rotates``)."""

    name: str
    rows: tuple[int, ...]
    normal: int | None = None
    rotates: bool = True

    @property
    def dof(self) -> int:
        return len(self.rows)

    @property
    def spatial(self) -> bool:
        return self.normal is None


#: The platform motions a robot may have (``motion:`` of a robot file): 6-DoF spatial; planar
#: in the x–y, y–z or x–z plane with the rotation about the plane's normal (CASPR PLANAR_XY, …:
#: 3 DoF, 3-D wrench space); translational in the x–y plane (CASPR P_XY: 2 DoF, forces only).
MOTIONS: dict[str, Motion] = {
    "spatial": Motion("spatial", (0, 1, 2, 3, 4, 5)),
    "planar_xy": Motion("planar_xy", (0, 1, 5), normal=2),
    "planar_yz": Motion("planar_yz", (1, 2, 3), normal=0),
    "planar_xz": Motion("planar_xz", (0, 2, 4), normal=1),
    "translational_xy": Motion("translational_xy", (0, 1), normal=2, rotates=False),
}
#: A planar robot's pose may leave its plane, or turn about another axis, by this much [m, -].
PLANAR_TOLERANCE = 1e-6


def motion_of(name: str) -> Motion:
    """The :class:`Motion` called ``name``, or a CdprError ``BAD_MOTION``."""
    try:
        return MOTIONS[name]
    except (KeyError, TypeError):
        raise CdprError(f"motion must be one of {', '.join(MOTIONS)}, got {name!r}", code="BAD_MOTION") from None


@dataclass(frozen=True)
class CableGeometry:
    """Cable geometry of N checked poses (component-major, like W): ``rb`` = R b_i ``(N, 3, m)``,
    the straight spans A_i → B_i (with pulleys C_i → B_i) ``vectors (N, 3, m)``, the cable
    lengths ``(N, m)`` (with pulleys: arc + span) and the span lengths ``(N, m)``."""

    rb: Array
    vectors: Array
    lengths: Array
    spans: Array


@dataclass(frozen=True, eq=False)
class WrenchModel:
    """What the margins of a robot need (all arrays read-only; units m, N).

    ``task_wrenches`` are the vertices ``(k, 6)`` of the task wrench polytope in homogenized
    units ``[f; τ/r]`` at the reference orientation; when ``pose_dependent_task`` (the default
    task, the weight, with the centre of mass off the reference point) the moment turns with
    the platform and :meth:`task_wrenches_at` evaluates ``(R c) × f`` per pose from
    ``weight_force`` f and ``center_of_mass`` c.
    """

    exit_points: Array              # (m, 3) a_i in F_b
    anchor_points: Array            # (m, 3) b_i in F_p
    characteristic_length: float    # r [m]
    t_min: float
    t_max: float
    task_wrenches: Array            # (k, 6) homogenized, at β = 0
    pose_dependent_task: bool
    weight_force: Array             # (3,) f [N] of the weight (used when pose_dependent_task)
    center_of_mass: Array           # (3,) c in F_p
    frame_min: Array                # (3,) frame box, F_b
    frame_max: Array
    pulleys: Pulleys | None = None
    #: the platform's motion (:data:`MOTIONS`); planar robots compute margins on its rows
    motion: str = "spatial"
    #: planar motions: the coordinate of P along the plane's normal [m]
    plane_offset: float = 0.0
    _anchors_t: Array = field(init=False, repr=False)    # b_i as (3, m), contiguous
    _exits_t: Array = field(init=False, repr=False)      # a_i as (3, m), contiguous

    def __post_init__(self) -> None:
        if not (math.isfinite(self.t_min) and math.isfinite(self.t_max) and self.t_min < self.t_max):
            raise CdprError(f"tension bounds must be finite with t_min < t_max, got {self.t_min}, {self.t_max}",
                            code="BAD_TENSION_BOUNDS")
        for name in ("exit_points", "anchor_points", "task_wrenches", "weight_force", "center_of_mass",
                     "frame_min", "frame_max"):
            arr = np.array(getattr(self, name), dtype=np.float64)
            arr.flags.writeable = False
            object.__setattr__(self, name, arr)
        motion_of(self.motion)
        object.__setattr__(self, "_anchors_t", np.ascontiguousarray(self.anchor_points.T))
        object.__setattr__(self, "_exits_t", np.ascontiguousarray(self.exit_points.T))

    # ------------------------------------------------------------------ sizes and scales
    @property
    def num_cables(self) -> int:
        return int(self.exit_points.shape[0])

    @property
    def motion_info(self) -> Motion:
        """The platform's :class:`Motion`."""
        return MOTIONS[self.motion]

    @property
    def dof_rows(self) -> tuple[int, ...] | None:
        """Rows of W that a planar robot's margins use (None: spatial, all six)."""
        mo = MOTIONS[self.motion]
        return None if mo.spatial else mo.rows

    @property
    def position_limit(self) -> float:
        """Largest distance [m] of a pose's position beyond the frame box (``MAX_POSE_OFFSET`` diagonals)."""
        return MAX_POSE_OFFSET * float(np.linalg.norm(self.frame_max - self.frame_min))

    @property
    def min_cable_length(self) -> float:
        """Cables shorter than this [m] make a pose singular (``MIN_CABLE_LENGTH``)."""
        return MIN_CABLE_LENGTH

    @property
    def capacity_normalization(self) -> float:
        """γC^max = 2 r t_max, the paper's normalization of the capacity margin (§V-A)."""
        return 2.0 * self.characteristic_length * self.t_max

    def narrowed(self, delta: float) -> "WrenchModel":
        """The same model with the tension band [t_min + δ, t_max − δ] (a CdprError
        ``BAD_TENSION_MARGIN`` unless 0 ≤ δ < (t_max − t_min)/2)."""
        check_tension_margin(delta, self.t_min, self.t_max)
        return replace(self, t_min=self.t_min + delta, t_max=self.t_max - delta)

    # ------------------------------------------------------------------ kinematics
    def checked_poses(self, poses: ArrayLike) -> Array:
        """:func:`cdpr_model.poses.as_pose_batch` plus the range check: a position farther than
        ``MAX_POSE_OFFSET`` frame diagonals from the frame box raises :class:`PoseOutOfRangeError`."""
        p = as_pose_batch(poses)
        limit = self.position_limit
        out = np.maximum(self.frame_min - p[:, :3], p[:, :3] - self.frame_max).max(axis=1)
        if out.size and not out.max() <= limit:
            i = int(np.argmax(out))
            raise PoseOutOfRangeError(
                f"pose {i}: position {p[i, :3].tolist()} is far outside the frame "
                f"(more than {limit:.3g} m beyond it, {MAX_POSE_OFFSET:g} frame diagonals)")
        if self.motion != "spatial":
            self._check_planar(p)
        return p

    def _check_planar(self, p: Array) -> None:
        """PoseError unless every pose lies in the plane of a planar robot and turns only about
        its normal (a translational robot: not at all), to ``PLANAR_TOLERANCE``."""
        mo = MOTIONS[self.motion]
        assert mo.normal is not None
        off = np.abs(p[:, mo.normal] - self.plane_offset)
        others = [3 + k for k in range(3) if k != mo.normal or not mo.rotates]
        tilt = np.abs(p[:, others]).max(axis=1)
        bad = ~((off <= PLANAR_TOLERANCE) & (tilt <= PLANAR_TOLERANCE))
        if bad.any():
            i = int(np.argmax(bad))
            axis = "xyz"[mo.normal]
            turn = f"turn only about {axis}" if mo.rotates else "not turn"
            raise PoseError(f"pose {i}: a {mo.name} robot's pose must have {axis} = {self.plane_offset:g} m and "
                            f"{turn}; got {p[i].tolist()}")

    def cable_geometry(self, p: Array) -> CableGeometry:
        """R b_i, the cable spans, lengths and span lengths of poses ``p`` from :meth:`checked_poses`.

        With pulleys the span starts at the moving leaving point C_i and the length adds the
        wrapped arc (:mod:`cdpr_model.pulleys`); without, spans and lengths are the same.
        A cable of (almost) zero length raises :class:`SingularPoseError`.
        """
        rb = rotation_matrices(p[:, 3:]) @ self._anchors_t                    # R b_i
        if self.pulleys is not None:
            try:
                geo = self.pulleys.geometry((rb + p[:, :3, None]).transpose(0, 2, 1))
            except CdprError as exc:
                raise SingularPoseError(str(exc)) from None
            return CableGeometry(rb, np.ascontiguousarray(geo.vectors.transpose(0, 2, 1)), geo.lengths, geo.spans)
        vec = rb + (p[:, :3, None] - self._exits_t)
        lengths = np.sqrt(np.einsum("nim,nim->nm", vec, vec))
        if lengths.size and not lengths.min() >= MIN_CABLE_LENGTH:
            n, i = np.argwhere(~(lengths >= MIN_CABLE_LENGTH))[0]
            raise SingularPoseError(
                f"pose {int(n)}: anchor B_{int(i) + 1} coincides with exit point A_{int(i) + 1}; "
                "cable direction undefined")
        return CableGeometry(rb, vec, lengths, lengths)

    def wrench_matrix(self, p: Array, homogenized: bool = True) -> Array:
        """Wrench matrix W (eq. 3) ``(N, 6, m)`` of poses ``p`` from :meth:`checked_poses`;
        moment rows divided by r when ``homogenized``."""
        geo = self.cable_geometry(p)
        rb, vec, spans = geo.rb, geo.vectors, geo.spans
        W = np.empty((vec.shape[0], 6, vec.shape[2]))
        u = np.divide(vec, spans[:, None, :], out=W[:, :3])
        # (R b_i) × u_i, component by component
        mom = rb[:, _YZX] * u[:, _ZXY] - rb[:, _ZXY] * u[:, _YZX]
        if homogenized:
            mom *= 1.0 / self.characteristic_length
        W[:, 3:] = mom
        return W

    def task_wrenches_at(self, poses: ArrayLike) -> tuple[Array, bool]:
        """Task wrenches for poses: ``((k, 6), False)`` if pose-independent, else ``((N, k, 6), True)``.

        Only the default task (the weight) with the centre of mass off the reference point
        depends on the pose: its moment is ``(R c) × f``.
        """
        if not self.pose_dependent_task:
            return np.array(self.task_wrenches, dtype=np.float64), False
        p = as_pose_batch(poses)
        rot = rotation_matrices(p[:, 3:])
        f = self.weight_force
        tau = np.cross(rot @ self.center_of_mass, f)
        w = np.concatenate([np.broadcast_to(f, tau.shape), tau / self.characteristic_length], axis=1)
        return w[:, None, :], True


class HasWrenchModel(Protocol):
    """Anything that carries a wrench model (a :class:`~cdpr_model.robot.RobotModel`)."""

    @property
    def wrench_model(self) -> WrenchModel: ...


#: What the margins functions take: a :class:`WrenchModel` or an object that has one.
WrenchModelSource = Union[WrenchModel, HasWrenchModel]


def wrench_model_of(source: WrenchModelSource) -> WrenchModel:
    """``source`` itself if it is a :class:`WrenchModel`, else its ``wrench_model``."""
    if isinstance(source, WrenchModel):
        return source
    model = source.wrench_model
    if not isinstance(model, WrenchModel):
        raise TypeError(f"expected a WrenchModel or an object with a wrench_model, got {type(source).__name__}")
    return model


def check_tension_margin(delta: float, t_min: float, t_max: float) -> float:
    """δ as a float if 0 ≤ δ < (t_max − t_min)/2 (a non-empty narrowed band), else a CdprError
    ``BAD_TENSION_MARGIN``."""
    try:
        d = float(delta)
    except (TypeError, ValueError):
        raise CdprError(f"tension_margin must be a number [N], got {delta!r}", code="BAD_TENSION_MARGIN") from None
    if not (math.isfinite(d) and 0.0 <= d < 0.5 * (t_max - t_min)):
        raise CdprError(f"tension_margin must satisfy 0 <= delta < (t_max - t_min)/2 = {0.5 * (t_max - t_min):g} N, "
                        f"got {delta!r}", code="BAD_TENSION_MARGIN")
    return d


__all__ = ["CableGeometry", "HasWrenchModel", "MOTIONS", "Motion", "PLANAR_TOLERANCE", "motion_of", "WrenchModel", "WrenchModelSource", "check_tension_margin",
           "wrench_model_of", "MIN_CABLE_LENGTH", "MAX_POSE_OFFSET"]
