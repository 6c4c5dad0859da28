"""The controller's scene watch (docs/controller.md#scene-watch): after a scene change, is the
rest of the running trajectory still valid, and how hard must the platform stop?

ROS-free. :func:`check_remaining` checks the trajectory's planned poses from the current
instant on against the obstacles the change added or moved
(:func:`cdpr_model.path_validity.remaining_valid`: the compiled swept checks, only the poses
and motions a changed obstacle can reach). :func:`choose_stop` picks the stop for an invalid
verdict:

* the **decelerating stop** (``ControllerSimulation.stop()``: the remaining path re-timed to
  rest, :func:`.stopping.path_stop`) when it ends, in trajectory time, before the first invalid
  instant by at least :data:`CONTACT_GUARD` of the time left (the path stop of duration ``T``
  ends at ``t_now + T/2``);
* else the **hardest stop that keeps the tensions in bounds**: the longest path stop that ends
  before ``t_now + (1 - CONTACT_GUARD) (t_contact - t_now)`` and whose feed-forward tensions are
  inside ``[t_min, t_max]`` at every sample (:func:`.stopping.stop_feedforward`: in the band
  ``[t_min + margin, t_max - margin]`` where it has a solution);
  when no stop that short keeps the tensions in bounds, the shortest one that does
  (``avoids_contact`` False: the collision monitor still stops the platform on contact).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Iterable

import numpy as np
from numpy.typing import NDArray

from cdpr_model import RobotModel
from cdpr_model.errors import CdprError
from cdpr_model.path_validity import remaining_valid

from .stopping import MIN_STOP_TIME, path_stop, sample_reference, stop_duration, stop_feedforward

#: Fraction of the time left before the first invalid instant kept free at the end of a stop.
CONTACT_GUARD = 0.2
#: Stop durations tried between the contact bound and the decelerating stop's.
STOP_CANDIDATES = 8

Array = NDArray[np.float64]


@dataclass(frozen=True)
class SceneVerdict:
    """Outcome of :func:`check_remaining`: ``valid``; the first invalid instant of the remaining
    trajectory (``contact_time`` [s] in trajectory time, ``contact_index`` the pose or motion
    start, ``contact_position`` the platform centre there), ``obstacle`` (the changed obstacle
    in the pair), ``pair`` and ``reason``; ``start_index`` the pose the check began at and
    ``seconds`` the time it took."""

    valid: bool
    start_index: int
    contact_time: float = math.nan
    contact_index: int = 0
    contact_position: tuple[float, float, float] | None = None
    obstacle: str = ""
    pair: str = ""
    reason: str = ""
    seconds: float = 0.0

    def describe(self, version: int) -> str:
        """The SCENE_CHANGED text: which obstacle, where, when."""
        if self.valid:
            return f"scene v{version}: the remaining trajectory is valid"
        where = "" if self.contact_position is None else \
            f" at platform centre [{', '.join(f'{v:.3f}' for v in self.contact_position)}]"
        return (f"scene v{version}: obstacle '{self.obstacle or '?'}' is on the remaining trajectory{where}, "
                f"t = {self.contact_time:.3f} s of the trajectory (point {self.contact_index}): {self.reason}")


@dataclass(frozen=True)
class StopChoice:
    """The stop :func:`choose_stop` picked: ``cap`` [s] for ``ControllerSimulation.stop(cap=...)``
    (None: the decelerating stop), its ``duration`` [s], ``kind`` (``"decelerating"`` or
    ``"hard"``), whether it ends before the contact (``avoids_contact``) and keeps the tensions in
    bounds (``tensions_in_bounds``), and the decelerating stop's duration for comparison."""

    cap: float | None
    duration: float
    kind: str
    avoids_contact: bool
    tensions_in_bounds: bool
    default_duration: float


def warm_up(scene: object) -> float:
    """Run :func:`check_remaining` once on a probe (a box on a short motion from the scene's
    start) so that its compiled kernels are loaded before the first real change (the first call
    in a process costs ~1 s, later ones milliseconds). Returns the seconds it took."""
    from cdpr_model.scenario import Obstacle
    t0 = time.perf_counter()
    start = getattr(scene, "start", None)
    a = np.asarray(start if start is not None else [1.8, 0.4, 0.1, 0.0, 0.0, 0.0, 1.0], dtype=np.float64)
    for reach in (0.05, 1.0):            # a pose in contact; then free poses and a motion through the box
        b = a.copy()
        b[0] += reach
        pts = np.stack([a, b]) if reach < 0.5 else np.stack([a, *np.linspace(a, b, 9)[1:]])
        probe = Obstacle.from_dict({"id": "__warm_up__", "shape": "box", "dimensions": [0.05, 0.05, 0.05],
                                    "position": (0.5 * (a[:3] + b[:3])).tolist()}, where="warm-up")
        probe_scene = scene.replace_obstacles([*scene.obstacles, probe])  # type: ignore[attr-defined]
        check_remaining(probe_scene, pts, np.arange(len(pts), dtype=np.float64), (probe.id,), 0.0)
    return time.perf_counter() - t0


def start_index(times: Array, t_now: float) -> int:
    """The last knot at or before ``t_now`` (the motion under way starts there)."""
    i = int(np.searchsorted(np.asarray(times, dtype=np.float64), float(t_now), side="right")) - 1
    return min(max(i, 0), max(len(times) - 1, 0))


def check_remaining(scene: object, poses: Array, times: Array, changed_ids: Iterable[str],
                    t_now: float) -> SceneVerdict:
    """Is the trajectory ``poses (N, 7)`` at ``times (N,)`` still valid from ``t_now`` on in
    ``scene`` (a :class:`cdpr_model.scene.Scene`), whose obstacles ``changed_ids`` are new?"""
    t0 = time.perf_counter()
    ids = tuple(changed_ids)
    i0 = start_index(times, t_now)
    if not ids or len(poses) == 0:
        return SceneVerdict(True, i0, seconds=time.perf_counter() - t0)
    r = remaining_valid(scene, poses, ids, start_index=i0, times=times)  # type: ignore[arg-type]
    if r.valid:
        return SceneVerdict(True, i0, seconds=time.perf_counter() - t0)
    k = int(r.first_invalid_index)
    when = float(r.first_invalid_time) if math.isfinite(r.first_invalid_time) else float(times[k])
    pos = np.asarray(poses[k, :3], dtype=np.float64)
    if r.at == "motion" and k + 1 < len(poses) and times[k + 1] > times[k]:
        f = (when - times[k]) / (times[k + 1] - times[k])
        pos = poses[k, :3] + f * (poses[k + 1, :3] - poses[k, :3])
    names = [s for s in r.pair.split("/") if s in ids] if r.pair else []
    obstacle = names[0] if names else next((i for i in ids if i in r.reason), ids[0] if len(ids) == 1 else "")
    return SceneVerdict(False, i0, when, k, (float(pos[0]), float(pos[1]), float(pos[2])), obstacle, r.pair,
                        r.reason, time.perf_counter() - t0)


def choose_stop(robot: RobotModel, times: Array, positions: Array, velocities: Array, accelerations: Array,
                poses: Array, t_now: float, t_contact: float, *, stop_time: float, dt: float,
                tension_ref: Array, margin: float, gravity: bool = True, inertial: bool = True) -> StopChoice:
    """The stop for a trajectory whose first invalid instant is ``t_contact`` (module doc).
    ``tension_ref (m,)``: the feed-forward tensions where the stop begins; ``margin`` [N] the
    band margin the controller's feed-forward keeps; ``stop_time`` / ``dt`` the controller's."""
    _, rates, _ = sample_reference(times, positions, velocities, accelerations, float(t_now))
    default = stop_duration(rates[0], robot.cable_max_acceleration, stop_time)
    left = float(t_contact) - float(t_now)
    if not math.isfinite(left) or t_now + 0.5 * default <= t_now + (1.0 - CONTACT_GUARD) * left:
        return StopChoice(None, default, "decelerating", True, True, default)
    bound = max(2.0 * (1.0 - CONTACT_GUARD) * max(left, 0.0), MIN_STOP_TIME)
    grid = np.unique(np.geomspace(MIN_STOP_TIME, max(default, MIN_STOP_TIME * 1.0001), STOP_CANDIDATES))
    short = [float(T) for T in grid if T <= bound] or [MIN_STOP_TIME]
    longer = [float(T) for T in grid if T > bound]

    def feasible(T: float) -> bool:
        try:
            ref = path_stop(robot, times, positions, velocities, accelerations, poses, t_now, T, dt)
            return bool(np.all(stop_feedforward(robot, ref, tension_ref, margin, gravity=gravity,
                                                inertial=inertial).feasible))
        except (CdprError, ValueError, np.linalg.LinAlgError):
            return False

    for T in sorted(short, reverse=True):         # the gentlest stop that still ends before contact
        if feasible(T):
            return StopChoice(T, T, "hard", True, True, default)
    for T in longer:                               # else the hardest stop that keeps the tensions in bounds
        if feasible(T):
            return StopChoice(T, T, "hard", False, True, default)
    T = short[0]
    return StopChoice(T, T, "hard", True, False, default)
