"""Stage ``check``: the request → a :class:`~.base.PlanRequest`, or the PlanPath code that refuses it.

In order (the first failure answers):

1. start and goal: 7 finite numbers, a unit quaternion (``quaternion_tolerance``; then
   normalized), in yaw mode no tilt about x/y beyond ``tilt_tolerance`` (then the residual x/y
   components are dropped, so every node is an exact z rotation) → MALFORMED_REQUEST;
2. ``time_limit`` > 0 → MALFORMED_REQUEST;
3. the objective: a name of the registry (:func:`cdpr_planner.objectives.make_objective`, with
   η = ``length_weight``) or an :class:`~cdpr_planner.interfaces.Objective` → UNKNOWN_OBJECTIVE;
4. both ends inside the frame → START/GOAL_OUTSIDE_FRAME, collision-free (the scene's collision
   labels in the message) → START/GOAL_IN_COLLISION, γC ≥ ``capacity_threshold`` →
   START/GOAL_NOT_WRENCH_FEASIBLE;
5. with the TOPP-RA timing, both ends can be held at rest inside the timing's tension band
   (the band is narrower than γC ≥ 0's [t_min, t_max]) → START/GOAL_NOT_WRENCH_FEASIBLE:
   refused before searching, not after it at timing. When the validity model has the band
   (:attr:`~cdpr_planner.validity.ValidityModel.banded`, the default) this is its own test,
   γC_δ ≥ ``capacity_threshold`` from the same margin call as step 4 (no second check); else
   (a caller's margin function, or γC in the task wrench space, which does not hold roll and
   pitch) the timing's rest check :func:`cdpr_planner.timing.rest_excess`.

Settings: :class:`~cdpr_planner.config.RequestConfig` (+ ``space.rotation_mode``,
``validity.capacity_threshold``, the timing's band).
"""
from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cdpr_model.poses import rounded
from cdpr_model.rotations import tilt_of

from ..config import RequestConfig
from ..errors import PlanErrorCode
from ..interfaces import Objective
from ..objectives import make_objective, objective_names
from ..timing import rest_excess
from .base import PlanContext, PlanQuery, PlanRequest, StageFailure

__all__ = ["RequestCheck", "RequestConfig", "parse_pose"]

Pose = NDArray[np.float64]


def parse_pose(pose: ArrayLike, which: str, cfg: RequestConfig, rotation_mode: str) -> tuple[Pose | None, str]:
    """``(pose (7,), "")`` normalized, or ``(None, why)`` for a malformed one (step 1)."""
    try:
        arr = np.asarray(pose, dtype=np.float64)
    except (TypeError, ValueError):
        return None, f"{which} pose is not numeric"
    if arr.shape != (7,):
        return None, f"{which} pose must have 7 values [x y z qx qy qz qw], got shape {arr.shape}"
    if not np.all(np.isfinite(arr)):
        return None, f"{which} pose contains NaN or inf: {arr.tolist()}"
    norm = float(np.linalg.norm(arr[3:]))
    if abs(norm - 1.0) > cfg.quaternion_tolerance:
        return None, (f"{which} orientation is not a unit quaternion (norm {norm:.6g}, "
                      f"tolerance {cfg.quaternion_tolerance:g})")
    arr = arr.copy()
    arr[3:] /= norm
    if rotation_mode == "yaw":
        tilt = float(tilt_of(arr)[0])
        if tilt > cfg.tilt_tolerance:
            return None, (f"{which} orientation tilts the platform by {tilt:.4g} rad about x/y; "
                          f"rotation_mode 'yaw' allows rotation about z only")
        # drop the residual x/y components so every node is an exact z rotation
        q = np.array([0.0, 0.0, arr[5], arr[6]])
        arr[3:] = q / np.linalg.norm(q)
    return arr, ""


class RequestCheck:
    """The ``check`` stage (module doc)."""

    def run(self, ctx: PlanContext, query: PlanQuery) -> PlanRequest:
        cfg = ctx.config
        start, msg = parse_pose(query.start, "start", cfg.request, cfg.space.rotation_mode)
        if start is None:
            raise StageFailure(PlanErrorCode.MALFORMED_REQUEST, msg)
        goal, msg = parse_pose(query.goal, "goal", cfg.request, cfg.space.rotation_mode)
        if goal is None:
            raise StageFailure(PlanErrorCode.MALFORMED_REQUEST, msg)
        if not (math.isfinite(query.time_limit) and query.time_limit > 0):
            raise StageFailure(PlanErrorCode.MALFORMED_REQUEST, f"time_limit must be positive, got {query.time_limit}")
        objective = self.objective(ctx, query.objective)
        cap, dex = self.check_endpoints(ctx, start, goal)
        return PlanRequest(start=start, goal=goal, objective=objective,
                           start_margins=(float(cap[0]), float(dex[0])), goal_margins=(float(cap[1]), float(dex[1])),
                           seed=query.seed, time_limit=float(query.time_limit), anytime=query.anytime)

    @staticmethod
    def objective(ctx: PlanContext, objective: str | Objective) -> Objective:
        """Step 3: the request's objective."""
        if isinstance(objective, Objective):
            return objective
        names = objective_names()
        if objective not in names:
            raise StageFailure(PlanErrorCode.UNKNOWN_OBJECTIVE,
                               f"unknown objective {objective!r}; expected one of {', '.join(names)}")
        return make_objective(objective, ctx.config.request.length_weight)

    @staticmethod
    def check_endpoints(ctx: PlanContext, start: Pose, goal: Pose) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Steps 4-5; the margins (γC, γD) at [start, goal]."""
        vm = ctx.validity
        names = (("start", start, PlanErrorCode.START_OUTSIDE_FRAME, PlanErrorCode.START_IN_COLLISION,
                  PlanErrorCode.START_NOT_WRENCH_FEASIBLE),
                 ("goal", goal, PlanErrorCode.GOAL_OUTSIDE_FRAME, PlanErrorCode.GOAL_IN_COLLISION,
                  PlanErrorCode.GOAL_NOT_WRENCH_FEASIBLE))
        both = np.stack([start, goal])
        inside = vm.inside_frame(both)
        for k, (name, pose, code, _, _) in enumerate(names):
            if not inside[k]:
                raise StageFailure(code, f"{name} position {rounded(pose[:3])} is outside the frame "
                                         f"{vm.lo.tolist()}..{vm.hi.tolist()} m")
        free = vm.collision_free(both)
        for k, (name, pose, _, code, _) in enumerate(names):
            if not free[k]:
                detail = ""
                scene = ctx.scene
                if scene is not None and hasattr(scene, "collisions"):
                    try:
                        labels = [c.label for c in scene.collisions(pose)]
                        detail = f": {', '.join(labels[:6])}"
                    except Exception:   # the detail is a courtesy; the verdict stands
                        detail = ""
                raise StageFailure(code, f"{name} pose {rounded(pose[:3])} is in collision{detail}")
        cap, dex, gate = vm.margins_gate(both)
        for k, (name, pose, _, _, code) in enumerate(names):
            if not (cap[k] >= vm.capacity_threshold):
                raise StageFailure(code, f"{name} pose {rounded(pose[:3])} is outside the wrench-feasible "
                                         f"workspace (γC = {cap[k]:.4g} < {vm.capacity_threshold:g})")
        if vm.banded:
            # the validity margin is γC of the timing's band: its test is the rest check
            robot = ctx.robot
            margin = vm.tension_margin
            for k, (name, pose, _, _, code) in enumerate(names):
                if not (gate[k] >= vm.capacity_threshold):
                    lo, hi = robot.t_min + margin, robot.t_max - margin
                    raise StageFailure(code, (
                        f"{name} pose {rounded(pose[:3])} cannot be held at rest with tensions in "
                        f"[{lo:g}, {hi:g}] N (the timing's band: tension_margin {margin:g} N off "
                        f"[{robot.t_min:g}, {robot.t_max:g}] N; γC of the band = {gate[k]:.4g} < "
                        f"{vm.capacity_threshold:g}), although γC = {cap[k]:.4g}"))
        if ctx.config.timing.method == "toppra" and not (vm.banded and ctx.config.validity.wrench_space == "full"):
            # the trajectory is rest to rest inside the timing's tension band, which is narrower
            # than γC >= 0's [t_min, t_max]: refuse an end the band cannot hold before searching
            robot = ctx.robot
            margin, _ = ctx.config.tension_margins(robot)
            excess = rest_excess(robot, both, margin)
            for k, (name, pose, _, _, code) in enumerate(names):
                if excess[k] > 0:
                    lo, hi = robot.t_min + margin, robot.t_max - margin
                    raise StageFailure(code, (
                        f"{name} pose {rounded(pose[:3])} cannot be held at rest with tensions in "
                        f"[{lo:g}, {hi:g}] N (the timing's band: tension_margin {margin:g} N off "
                        f"[{robot.t_min:g}, {robot.t_max:g}] N), although γC = {cap[k]:.4g}"))
        return cap, dex
