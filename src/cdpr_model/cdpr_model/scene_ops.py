"""One scene, owned and versioned: add / remove / move / replace-all, all or nothing (docs/collision.md#scene-operations).

:class:`VersionedScene` holds the current :class:`~cdpr_model.scene.Scene` and its version
(1 = the scenario as loaded). :meth:`VersionedScene.apply` takes a request — a list of
:class:`SceneOperation` — applies the operations in order to a copy of the obstacles and,
only when every one is applied, makes the copy the scene (version + 1); otherwise nothing
changes and each operation's :class:`SceneCode` says why (the refused ones their reason, the
others ``NOT_APPLIED``). Codes and operation numbers are those of
``cdpr_interfaces/srv/ApplyScene`` and ``msg/SceneOperation``; this module imports no ROS.

A refused operation leaves the copy as it was, so later operations of the request are judged
against the operations applied before them. ADD and MOVE (and REPLACE_ALL's obstacle) are
refused when the obstacle would collide with the platform or a cable at the platform's current
pose (the scene's own collision rule: closer than ``safety_clearance``). The new scene shares
the robot half of the collision model and every unchanged obstacle's bodies
(:meth:`Scene.replace_obstacles`), so one moved box costs microseconds, a new mesh its convex
decomposition once (:mod:`cdpr_model.meshes`). A subscriber rebuilds the same scene from the
owner's message with :meth:`VersionedScene.adopt`.
"""
from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field
from enum import IntEnum
from typing import Any, Mapping, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import CdprError, ConfigError
from .meshes import MeshError
from .scenario import Obstacle
from .scene import Scene

Array = NDArray[np.float64]


class SceneOp(IntEnum):
    """``cdpr_interfaces/msg/SceneOperation`` operations."""

    ADD = 1
    REMOVE = 2
    MOVE = 3
    REPLACE_ALL = 4


class SceneCode(IntEnum):
    """Per-operation codes of ``cdpr_interfaces/srv/ApplyScene``."""

    APPLIED = 0
    UNKNOWN_ID = 1
    DUPLICATE_ID = 2
    MALFORMED_SHAPE = 3
    MALFORMED_MESH = 4
    OVERLAPS_PLATFORM = 5
    OVERLAPS_CABLE = 6
    UNKNOWN_OPERATION = 7
    NOT_APPLIED = 8
    INTERNAL_ERROR = 9


@dataclass(frozen=True)
class SceneOperation:
    """One change. ``obstacle`` (ADD, REPLACE_ALL): an :class:`Obstacle` or a scenario-file entry
    (``{id, shape, dimensions, position, orientation}`` or ``{id, mesh: {vertices, triangles},
    ...}``), parsed here so that a bad one gets its code; ``id`` (REMOVE, MOVE; for ADD the
    obstacle's own id is used when empty); ``pose`` (MOVE): ``(7,)`` ``x y z qx qy qz qw``
    (an all-zero quaternion = identity). ``error``: a problem the caller found while converting
    the operation (e.g. a message's mesh over the triangle cap, refused before it is copied); the
    operation is refused with the code of that error (``MeshError``: ``MALFORMED_MESH``)."""

    operation: int
    id: str = ""
    obstacle: Obstacle | Mapping[str, Any] | None = None
    pose: ArrayLike | None = None
    error: CdprError | None = None

    @classmethod
    def add(cls, obstacle: Obstacle | Mapping[str, Any]) -> "SceneOperation":
        return cls(SceneOp.ADD, obstacle=obstacle)

    @classmethod
    def remove(cls, oid: str) -> "SceneOperation":
        return cls(SceneOp.REMOVE, id=oid)

    @classmethod
    def move(cls, oid: str, pose: ArrayLike) -> "SceneOperation":
        return cls(SceneOp.MOVE, id=oid, pose=pose)

    @classmethod
    def replace_all(cls, obstacle: Obstacle | Mapping[str, Any] | None = None) -> "SceneOperation":
        return cls(SceneOp.REPLACE_ALL, obstacle=obstacle)


@dataclass(frozen=True)
class ApplyResult:
    """The answer to a request: ``applied`` (every operation was), the ``version`` after it,
    one code and message per operation, the ids whose geometry is new (``changed``: added,
    moved or replaced — what a trajectory valid before must be re-checked against) and the
    ``removed`` ids; ``seconds`` the time the request took."""

    applied: bool
    version: int
    codes: tuple[int, ...]
    messages: tuple[str, ...]
    changed: tuple[str, ...] = ()
    removed: tuple[str, ...] = ()
    seconds: float = 0.0


class _Refused(Exception):
    def __init__(self, code: SceneCode, message: str):
        super().__init__(message)
        self.code = code


@dataclass
class VersionedScene:
    """The current scene and its version (see the module doc); safe to share between threads:
    :attr:`scene` is an immutable snapshot, :meth:`apply` and :meth:`adopt` swap it atomically."""

    initial: Scene
    version: int = 1
    _scene: Scene = field(init=False, repr=False)
    _lock: threading.Lock = field(init=False, repr=False, default_factory=threading.Lock)

    def __post_init__(self) -> None:
        self._scene = self.initial

    @property
    def scene(self) -> Scene:
        """The current scene (an immutable snapshot)."""
        return self._scene

    @property
    def obstacles(self) -> list[Obstacle]:
        return list(self._scene.obstacles)

    def snapshot(self) -> tuple[Scene, int]:
        """The scene and its version, read together."""
        with self._lock:
            return self._scene, self.version

    def apply(self, operations: Sequence[SceneOperation], *, platform_pose: ArrayLike | None = None) -> ApplyResult:
        """Apply a request all or nothing (see the module doc). ``platform_pose`` ``(7,)``: the
        platform's current pose for the overlap refusals (None: not checked). An empty request
        changes nothing (same version)."""
        t0 = time.perf_counter()
        pose = None if platform_pose is None else np.asarray(platform_pose, dtype=np.float64).reshape(7)
        with self._lock:
            base = self._scene
            current: dict[str, Obstacle] = {o.id: o for o in base.obstacles}
            codes: list[int] = []
            messages: list[str] = []
            for k, op in enumerate(operations):
                try:
                    self._one(k, op, current, base, pose)
                    codes.append(int(SceneCode.APPLIED))
                    messages.append("")
                except _Refused as exc:
                    codes.append(int(exc.code))
                    messages.append(f"operations[{k}]: {exc}")
                except Exception as exc:  # noqa: BLE001 - a bug must refuse the request, not half-apply it
                    codes.append(int(SceneCode.INTERNAL_ERROR))
                    messages.append(f"operations[{k}]: internal error: {type(exc).__name__}: {exc}")
            applied = all(c == SceneCode.APPLIED for c in codes)
            if not applied:
                codes = [int(SceneCode.NOT_APPLIED) if c == SceneCode.APPLIED else c for c in codes]
                messages = [("not applied: another operation of the request was refused" if c == SceneCode.NOT_APPLIED
                             else m) for c, m in zip(codes, messages)]
                return ApplyResult(False, self.version, tuple(codes), tuple(messages),
                                   seconds=time.perf_counter() - t0)
            before = {o.id: o for o in base.obstacles}
            changed = tuple(i for i, o in current.items() if before.get(i) is not o)
            removed = tuple(i for i in before if i not in current)
            if operations:
                self._scene = base.replace_obstacles(list(current.values()))
                self.version += 1
            return ApplyResult(True, self.version, tuple(codes), tuple(messages), changed, removed,
                               time.perf_counter() - t0)

    def adopt(self, obstacles: Sequence[Obstacle], version: int) -> tuple[str, ...]:
        """Make ``obstacles`` the scene at ``version`` (a subscriber rebuilding the owner's scene
        from its message). Obstacles equal to current ones keep their cached bodies. Returns the
        ids whose geometry is new."""
        with self._lock:
            before = {o.id: o for o in self._scene.obstacles}
            kept = [before[o.id] if o.id in before and same_obstacle(o, before[o.id]) else o for o in obstacles]
            self._scene = self._scene.replace_obstacles(kept)
            self.version = int(version)
            return tuple(o.id for o in kept if before.get(o.id) is not o)

    # ------------------------------------------------------------------ one operation
    def _one(self, k: int, op: SceneOperation, current: dict[str, Obstacle], base: Scene,
             pose: Array | None) -> None:
        if op.error is not None:
            code = SceneCode.MALFORMED_MESH if isinstance(op.error, MeshError) else SceneCode.MALFORMED_SHAPE
            raise _Refused(code, str(op.error))
        try:
            kind = SceneOp(int(op.operation))
        except (ValueError, TypeError):
            raise _Refused(SceneCode.UNKNOWN_OPERATION, f"unknown operation {op.operation!r} "
                           "(ADD=1, REMOVE=2, MOVE=3, REPLACE_ALL=4)") from None
        if kind == SceneOp.REPLACE_ALL:
            current.clear()
            if op.obstacle is None or not _obstacle_id(op):
                return
            ob = self._parsed(k, op)
            self._check_overlap(base, ob, pose)
            current[ob.id] = ob
            return
        oid = _obstacle_id(op)
        if not oid:
            raise _Refused(SceneCode.UNKNOWN_OPERATION, f"{kind.name} needs an obstacle id")
        if kind == SceneOp.ADD:
            if oid in current:
                raise _Refused(SceneCode.DUPLICATE_ID, f"ADD: the scene already has an obstacle '{oid}'")
            ob = self._parsed(k, op)
            self._check_overlap(base, ob, pose)
            current[oid] = ob
        elif kind == SceneOp.REMOVE:
            if oid not in current:
                raise _Refused(SceneCode.UNKNOWN_ID, f"REMOVE: no obstacle '{oid}' in the scene")
            del current[oid]
        else:
            if oid not in current:
                raise _Refused(SceneCode.UNKNOWN_ID, f"MOVE: no obstacle '{oid}' in the scene")
            try:
                moved = current[oid].with_pose(_pose(op.pose))
            except CdprError as exc:
                raise _Refused(SceneCode.MALFORMED_SHAPE, f"MOVE '{oid}': bad pose: {exc}") from None
            self._check_overlap(base, moved, pose)
            current[oid] = moved

    @staticmethod
    def _parsed(k: int, op: SceneOperation) -> Obstacle:
        ob = op.obstacle
        try:
            if isinstance(ob, Obstacle):
                return ob
            if not isinstance(ob, Mapping):
                raise ConfigError(f"expected an obstacle, got {type(ob).__name__}")
            doc = dict(ob)
            doc["id"] = _obstacle_id(op)
            return Obstacle.from_dict(doc, where=f"obstacle '{doc['id']}'")
        except MeshError as exc:
            raise _Refused(SceneCode.MALFORMED_MESH, str(exc)) from None
        except CdprError as exc:
            raise _Refused(SceneCode.MALFORMED_SHAPE, str(exc)) from None

    @staticmethod
    def _check_overlap(base: Scene, ob: Obstacle, pose: Array | None) -> None:
        if pose is None:
            return
        hits = [h for h in base.replace_obstacles([ob]).collisions(pose) if ob.id in (h.first, h.second)]
        plat = [h for h in hits if "platform" in (h.first, h.second)]
        if plat:
            raise _Refused(SceneCode.OVERLAPS_PLATFORM, f"'{ob.id}' would collide with the platform at its current "
                           f"pose {np.round(pose[:3], 4).tolist()} ({_distance(plat[0].distance)})")
        if hits:
            raise _Refused(SceneCode.OVERLAPS_CABLE, f"'{ob.id}' would collide with {hits[0].first} at the platform's "
                           f"current pose ({_distance(hits[0].distance)}; pairs: {', '.join(h.label for h in hits)})")


def same_obstacle(a: Obstacle, b: Obstacle) -> bool:
    """Same id, shape, dimensions, pose and mesh (by content)."""
    if a.id != b.id or a.shape != b.shape or not np.array_equal(a.pose, b.pose):
        return False
    if a.mesh is not None or b.mesh is not None:
        return a.mesh is not None and b.mesh is not None and a.mesh.digest == b.mesh.digest
    return bool(np.array_equal(a.dimensions, b.dimensions))


def _obstacle_id(op: SceneOperation) -> str:
    if op.id:
        return str(op.id)
    ob = op.obstacle
    if isinstance(ob, Obstacle):
        return ob.id
    if isinstance(ob, Mapping):
        return str(ob.get("id") or "")
    return ""


def _pose(value: ArrayLike | None) -> Array:
    if value is None:
        raise ConfigError("MOVE needs a pose")
    try:
        p = np.array(value, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise ConfigError(f"expected 7 numbers [x y z qx qy qz qw], got {value!r}") from None
    if p.shape != (7,):
        raise ConfigError(f"expected 7 numbers [x y z qx qy qz qw], got {p.size}")
    if np.all(p[3:] == 0.0):
        p[3:] = (0.0, 0.0, 0.0, 1.0)              # all-zero quaternion = identity, as in the messages
    return p


def _distance(d: float) -> str:
    return "overlapping" if d < 0 else f"{d * 1000:.1f} mm apart"
