"""Scenes: a robot among obstacles, with collision queries (paper §IV-B, Fig. 4; GJK via python-fcl).

A :class:`Scene` couples a :class:`~cdpr_model.robot.RobotModel` with rigid obstacles
(``shape_msgs/SolidPrimitive`` shapes: box, sphere, cylinder; triangle meshes checked by their
convex parts, :mod:`cdpr_model.meshes`), a floor, a start and a goal.
It answers, for platform poses ``x y z qx qy qz qw`` (ROS order, metres):

* :meth:`Scene.state_valid` — batched, all pairs: cable/obstacle, cable/cable,
  cable/platform, platform/obstacle, platform/frame and floor;
* :meth:`Scene.motion_valid` / :meth:`Scene.motion_valid_batch` — the whole motion
  ``a -> b`` (position lerp + quaternion slerp, see :func:`rotations.interpolate_poses`),
  not samples with gaps: swept convex sets checked exactly with GJK, rotations
  subdivided with a proven deviation bound that is added to the clearance;
* :meth:`Scene.collisions` and :meth:`Scene.clearance` / :meth:`Scene.clearances` —
  which pairs collide and the exact minimum distances per pair class.

With exit pulleys on (``robot.pulleys``) the pose queries (validity, collisions, clearances)
start each cable at its pulley's leaving point at that pose, pose by pose (slower); the motion
checks follow the moving leaving point (swept tetrahedra, an exit-speed bound; docs/collision.md).

This module is the facade: scenario files are parsed by :mod:`cdpr_model.scenario`, the
checks live in :mod:`cdpr_model.collision` (``state``, ``motion``, ``distance`` on a shared
``CollisionModel``). docs/collision.md has the geometry model, the algorithms and guarantees.
"""
from __future__ import annotations

import copy
import math
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence, TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .collision import OVERLAP, Clearance, Collision, CollisionModel  # noqa: F401 (re-exported)
from .collision import distance as _distance
from .collision import jit_motion as _jit_motion
from .collision import state as _state
from .errors import ConfigError, PoseError
from .poses import as_pose_batch
from .robot import RobotModel
from .scenario import SHAPES, Obstacle  # noqa: F401 (re-exported)
from .scenario import (frozen_pose, merge_obstacles, parse_scenario, read_scenario, scenario_file,
                       scenario_names)

Array = NDArray[np.float64]
T = TypeVar("T")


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

    ``model`` is the :class:`~cdpr_model.collision.CollisionModel` the queries run on (bodies
    as arrays, FCL objects); ``fcl_calls`` counts its narrow-phase calls.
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
        self.start = None if start is None else frozen_pose(start, "start")
        self.goal = None if goal is None else frozen_pose(goal, "goal")
        self.model = CollisionModel(
            robot, obstacles, safety_clearance=self.safety_clearance, floor_z=self.floor_z,
            contact_tolerance=self.contact_tolerance, shared_end_exclusion=self.shared_end_exclusion,
            anchor_exclusion=self.anchor_exclusion, motion_tolerance=self.motion_tolerance,
            cable_platform_clearance=self.cable_platform_clearance)

    @property
    def fcl_calls(self) -> int:
        """Number of narrow-phase (GJK) calls so far (settable, e.g. reset to 0 by benchmarks)."""
        return self.model.fcl_calls

    @fcl_calls.setter
    def fcl_calls(self, value: int) -> None:
        self.model.fcl_calls = int(value)

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_dict(cls, doc: Any, robot: RobotModel, *, source: str = "<dict>", validate: bool = True) -> "Scene":
        """Build from a parsed scenario document (schema: docs/collision.md)."""
        meant_for = doc.get("robot") if isinstance(doc, dict) else None
        if meant_for is not None and str(meant_for) != robot.name:
            raise ConfigError(f"{source}: this scenario is for robot '{meant_for}' (its poses are in that robot's "
                              f"frame), not for '{robot.name}'; set robot_file: {meant_for}",
                              code="SCENARIO_ROBOT_MISMATCH")
        scene = cls(robot, **parse_scenario(doc, source))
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
        return cls.from_dict(read_scenario(path), robot, source=str(Path(path)), validate=validate)

    @staticmethod
    def available() -> list[str]:
        """Names of the scenarios in ``config/scenarios``."""
        return scenario_names()

    @classmethod
    def load(cls, name: str, robot: RobotModel) -> "Scene":
        """The scenario ``config/scenarios/<name>.yaml``; ``ConfigError(code="UNKNOWN_SCENARIO")`` if absent."""
        return cls.from_yaml(scenario_file(name), robot)

    @classmethod
    def default(cls, robot: RobotModel | None = None) -> "Scene":
        """The paper's cluttered 18-box scene (reconstruction), scenario ``icra2021``."""
        return cls.load("icra2021", robot if robot is not None else RobotModel.default())

    def with_obstacles(self, extra: Iterable[Obstacle | dict[str, Any]]) -> "Scene":
        """A new scene with ``extra`` obstacles added (e.g. PlanPath ``extra_obstacles``).

        Start/goal are *not* required to be free (the caller reports that); ids already in
        use get a ``_2``, ``_3``... suffix.
        """
        return self.replace_obstacles(merge_obstacles(self.obstacles, extra))

    def replace_obstacles(self, obstacles: Sequence[Obstacle]) -> "Scene":
        """The same scene (robot, parameters, start, goal) with exactly ``obstacles`` (unique ids).

        Cheap: the collision model's robot half is shared and only the obstacles' bodies are
        rebuilt (from per-obstacle caches: a moved mesh keeps its convex parts), see
        :meth:`~cdpr_model.collision.CollisionModel.with_obstacles`.
        """
        obstacles = list(obstacles)
        ids = [o.id for o in obstacles]
        if len(set(ids)) != len(ids):
            dup = sorted({i for i in ids if ids.count(i) > 1})
            raise ConfigError(f"{self.source}: duplicate obstacle id(s) {dup}")
        out = copy.copy(self)
        out.obstacles = obstacles
        out.model = self.model.with_obstacles(obstacles)
        return out

    def subset(self, ids: Iterable[str]) -> "Scene":
        """The same scene with only the obstacles whose id is in ``ids`` (e.g. those a scene
        change added or moved: what a trajectory valid before the change must be checked against)."""
        keep = set(ids)
        return self.replace_obstacles([o for o in self.obstacles if o.id in keep])

    def obstacle(self, oid: str) -> Obstacle | None:
        """The obstacle with id ``oid``, or None."""
        return next((o for o in self.obstacles if o.id == oid), None)

    def __repr__(self) -> str:
        return f"Scene(name={self.name!r}, obstacles={len(self.obstacles)}, robot={self.robot.name!r})"

    # ------------------------------------------------------------------ queries
    def _per_pose(self, poses: Array, query: Callable[[CollisionModel, Array], T]) -> list[T]:
        """Exit pulleys: ``query(model, pose)`` for each pose on the model whose cables start at
        that pose's leaving points (GJK calls counted on :attr:`model`)."""
        g = self.model
        exits = g.cable_exits(poses)
        assert exits is not None                  # only called for a robot with pulleys
        out = []
        for pose, c in zip(poses, exits):
            sub = g.at_exits(c)
            out.append(query(sub, pose))
            g.fcl_calls = sub.fcl_calls          # the copy started from this counter
        return out

    def state_valid(self, poses: ArrayLike) -> NDArray[np.bool_]:
        """Whether each pose is free of every collision: ``(N,)`` bool (batched, all pairs)."""
        if self.robot.pulleys is not None:
            return np.array(self._per_pose(as_pose_batch(poses), _state.state_valid_one), dtype=bool)
        one = _state.single_pose(poses)
        if one is not None:
            return np.array([_state.state_valid_one_fast(self.model, one)])
        return _state.states_valid_fast(self.model, as_pose_batch(poses))

    def motion_valid(self, pose_a: ArrayLike, pose_b: ArrayLike) -> bool:
        """Whether the whole motion ``a -> b`` (lerp + slerp) is collision-free (see docs)."""
        a = _state.single_pose(pose_a)
        b = _state.single_pose(pose_b)
        if a is None or b is None:
            return bool(self.motion_valid_batch(pose_a, pose_b)[0])
        return _jit_motion.motion_valid_one_fast(self.model, a, b)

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
        return _jit_motion.motions_valid_fast(self.model, a, b)

    def collisions(self, pose: ArrayLike) -> list[Collision]:
        """All colliding pairs at one pose (labels like ``cable_3/box_07``), with distances."""
        p = as_pose_batch(pose)
        if p.shape[0] != 1:
            raise PoseError(f"collisions() takes one pose, got {p.shape[0]}; use state_valid for batches")
        if self.robot.pulleys is not None:
            return self._per_pose(p, _distance.collisions)[0]
        return _distance.collisions(self.model, p[0])

    def clearance(self, pose: ArrayLike) -> Clearance:
        """Exact minimum surface distances [m] per pair class at one pose (see :class:`Clearance`)."""
        p = as_pose_batch(pose)
        if p.shape[0] != 1:
            raise PoseError(f"clearance() takes one pose, got {p.shape[0]}; use clearances for batches")
        if self.robot.pulleys is not None:
            return self._per_pose(p, _distance.clearance)[0]
        return _distance.clearance(self.model, p[0])

    def min_clearances(self, poses: ArrayLike) -> dict[str, float]:
        """Minima over ``poses`` of the cable–obstacle, platform–obstacle and cable–cable
        clearances [m] (the minima of :meth:`clearances`, with far fewer GJK calls)."""
        p = as_pose_batch(poses)
        if self.robot.pulleys is not None:
            rows = self._per_pose(p, lambda g, q: _distance.min_clearances(g, q[None]))
            keys = ("cable_obstacle", "platform_obstacle", "cable_cable")
            return {k: min((r[k] for r in rows), default=math.inf) for k in keys}
        return _distance.min_clearances(self.model, p)

    def clearances(self, poses: ArrayLike) -> Clearance:
        """:meth:`clearance` for each pose: fields are ``(N,)`` arrays."""
        p = as_pose_batch(poses)
        rows = (self._per_pose(p, _distance.clearance) if self.robot.pulleys is not None
                else [_distance.clearance(self.model, q) for q in p])
        names = ("cable_obstacle", "platform_obstacle", "cable_cable", "cable_platform", "platform_frame")
        return Clearance(**{f: np.array([getattr(x, f) for x in rows]) for f in names})
