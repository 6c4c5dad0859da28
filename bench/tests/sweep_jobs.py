"""Tiny deterministic sweep jobs for the backend tests (importable by Ray workers: bench/tests
is put on their PYTHONPATH by the test)."""
from __future__ import annotations

import os

_STATE: dict = {}
#: keys of a planner row that depend on wall time, not on the seed
TIMING_KEYS = ("time_s", "cpu_s", "planning_time", "postprocess_time", "timing_time", "pid")


def init(scenario: str) -> None:
    from cdpr_model import RobotModel
    from cdpr_model.scene import Scene
    robot = RobotModel.default()
    _STATE["robot"], _STATE["scene"] = robot, Scene.load(scenario, robot)
    _STATE["inits"] = _STATE.get("inits", 0) + 1


def plan(job: tuple[str, int]) -> dict:
    """One first-solution AfgRrtStar plan (deterministic per seed: the time limit is never hit)."""
    import time
    from cdpr_planner import AfgRrtStar, PlannerConfig
    sampler, seed = job
    robot, scene = _STATE["robot"], _STATE["scene"]
    t0 = time.perf_counter()
    res = AfgRrtStar(robot, scene, PlannerConfig(sampler=sampler, time_limit=120.0)).plan(
        scene.start, scene.goal, seed=seed)
    st = res.stats
    return {"sampler": sampler, "seed": seed, "success": bool(res.success), "iterations": int(st.iterations),
            "tree_size": int(st.tree_size), "best_cost": float(st.best_cost), "path_length": float(st.path_length),
            "raw_path_nodes": int(st.raw_path_nodes), "motion_checks": int(st.motion_checks),
            "time_s": time.perf_counter() - t0, "planning_time": float(st.planning_time), "pid": os.getpid(),
            "inits": _STATE["inits"]}


def square(x: int) -> dict:
    return {"x": x, "y": x * x, "pid": os.getpid()}


def slow(x: float) -> float:
    import time
    time.sleep(x)
    return x
