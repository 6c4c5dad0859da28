"""One warm-up for a long-running process (planner_node): everything the first plan would
otherwise compile or import, now.

:func:`warm_up` loads toppra (it imports matplotlib: ≈ 0.5-1 s), compiles or loads from numba's
on-disk cache the margin kernels for ``robot`` (both wrench spaces), the collision broad phases
(states, motions) for ``scene`` and the planner's own kernels (:func:`cdpr_planner.backend.warm_up`:
nothing when the numpy backend is selected), the path optimizer's clearance kernel, and then (``plan``,
with both ``robot`` and ``scene``) runs one whole request of the scene's own start → goal with the
default configuration: every stage after the search (shortcut, spline, optimizer with SLSQP,
dense re-check, TOPP-RA, statistics) has then run once in this process, so the first real
request pays no first-call cost (issue 24: a fresh planner_node's first answer took 1.47 s, 1.11 s
of it post-processing). Each part reports its seconds; the exercise never raises.
"""
from __future__ import annotations

import time

from cdpr_model.collision import jit as collision_jit
from cdpr_model.collision import jit_motion as motion_jit
from cdpr_model.margins import jit as margins_jit
from cdpr_model.robot import RobotModel
from cdpr_model.scene import Scene

from .backend import current
from .backend import warm_up as warm_up_backend
from .kernels import proxy_kernel
from .timing import preload as preload_timing

__all__ = ["warm_up"]


def warm_up(robot: RobotModel | None = None, scene: Scene | None = None, plan: bool = True) -> dict[str, float]:
    """Warm up the planner (and the model's kernels for ``robot`` / ``scene``); seconds per part
    (``exercise``: the whole request of the module doc, ``plan`` and both models given)."""
    out: dict[str, float] = {}
    t0 = time.perf_counter()
    preload_timing()
    out["timing"] = time.perf_counter() - t0
    if robot is not None:
        out["margins"] = float(margins_jit.warm_up(robot))
    if scene is not None:
        out["collision"] = float(collision_jit.warm_up(scene))
        out["motion"] = float(motion_jit.warm_up(scene))
    out["planner"] = warm_up_backend()
    if current().name == "numba":
        t0 = time.perf_counter()
        proxy_kernel()
        out["optimizer"] = time.perf_counter() - t0
    if plan and robot is not None and scene is not None:
        out["exercise"] = _exercise(robot, scene)
    return out


def _exercise(robot: RobotModel, scene: Scene) -> float:
    """One seeded default request start → goal of ``scene`` (2 s search budget); its result is
    dropped, a failure ignored (the point is the code that ran). Seconds."""
    from .config import PlannerConfig
    from .rrt_star import AfgRrtStar
    t0 = time.perf_counter()
    start, goal = getattr(scene, "start", None), getattr(scene, "goal", None)
    if start is None or goal is None:
        return 0.0
    try:
        AfgRrtStar(robot, scene, PlannerConfig(time_limit=2.0)).plan(start, goal, seed=0)
    except Exception:  # noqa: BLE001 - a warm-up never stops a node; the real request will report
        pass
    return time.perf_counter() - t0
