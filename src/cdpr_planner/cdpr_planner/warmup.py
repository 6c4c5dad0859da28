"""One warm-up for a long-running process (planner_node): everything the first plan would
otherwise compile or import, now.

:func:`warm_up` loads toppra (it imports matplotlib: ≈ 0.5-1 s), compiles or loads from numba's
on-disk cache the margin kernels for ``robot`` (both wrench spaces), the collision broad phases
(states, motions) for ``scene`` and the planner's own kernels (:func:`cdpr_planner.backend.warm_up`:
nothing when the numpy backend is selected). Each part reports its seconds.
"""
from __future__ import annotations

import time

from cdpr_model.collision import jit as collision_jit
from cdpr_model.collision import jit_motion as motion_jit
from cdpr_model.margins import jit as margins_jit
from cdpr_model.robot import RobotModel
from cdpr_model.scene import Scene

from .backend import warm_up as warm_up_backend
from .timing import preload as preload_timing

__all__ = ["warm_up"]


def warm_up(robot: RobotModel | None = None, scene: Scene | None = None) -> dict[str, float]:
    """Warm up the planner (and the model's kernels for ``robot`` / ``scene``); seconds per part."""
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
    return out
