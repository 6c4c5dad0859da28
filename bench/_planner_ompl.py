"""OMPL peers (RRTstar, InformedRRTstar, BITstar from PyPI `ompl`) on our model, for bench_table2.

Same problem as AFG-RRT*: our validity (frame + `Scene.state_valid` + γC ≥ 0, γC of the
timing's tension band with the TOPP-RA timing: `cdpr_planner.validity.search_band`), our motion
model and checks, our margin cost; only the search differs.

* **Space**: R⁴ = (x, y, z, w·β) with w = `angle_weight` (0.25 m/rad) so OMPL's Euclidean
  metric ≈ our pose metric; β ∈ [−π, π] as a real (no wrap). R⁴ and not R³×SO(2) because
  InformedRRTstar/BITstar reject compound spaces (see /work/shared/notes/ompl-python.md), and
  it is the same space for all three peers. Poses are yaw-only (the paper's mode).
* **State validity**: a Python callable: frame bounds (the space bounds), `Scene.state_valid`,
  then γC ≥ threshold (`cdpr_model.margins`, one pose per call: OMPL asks one state at a time).
* **Motion validity**: a custom `ob.MotionValidator` (the bindings allow it): the R⁴ segment is
  the motion lerp(position) + linear β; pieces with |Δβ| ≤ π/2 are exactly our lerp + shortest
  slerp motions, so it calls `Scene.motion_valid_batch` on those pieces, plus γC ≥ threshold at
  `edge_resolution` (1 cm) along it — exactly the checks AFG-RRT* makes on an edge.
* **Objective**: an `ob.OptimizationObjective` subclass: `motionCost` = our edge cost
  (`cdpr_planner.make_objective`: ∫(γ_max − γ) ds + η L on the same 1 cm samples, cached per edge),
  `stateCost` = γ_max − γ (deficit rate), `motionCostHeuristic` = η·d (our admissible bound).
  The cost threshold is +inf: **first-solution mode**, plus a termination condition that
  polls `bestCost()` (exactSolnPlannerTerminationCondition does not stop RRTstar/BITstar).
* **Goal**: OMPL's goal state with threshold ε (0.15, R⁴ distance); the path is then joined to
  the exact goal pose by a checked motion (as AFG-RRT* does), else the run counts as failed.
* Post-processing and timing: our `smooth_path` + `time_parameterize`, the same as AFG-RRT*,
  so "end-to-end" means the same thing for every planner.
* **Seeds**: `ou.RNG.setSeed(seed)` before any OMPL RNG exists, so one trial per fresh process.
* **Times**: ``planning_time`` (wall) and ``planning_cpu_s`` (this process's CPU) of ``solve``
  alone; the model's first-call caches are warmed before it (one margin, state and motion call).
* **Anytime** (``anytime=True``, bench_convergence): the cost threshold is 0 (never met), the
  termination condition is the time limit only, and every call of it records ``bestCost()``
  when it changed: ``cost_history`` = [(t [s], cost)]. ``goal_threshold`` (default ε) sets the
  goal state's tolerance; ``clock="cpu"`` makes the time limit and the history's times this
  process's CPU time (``time.process_time``) instead of wall time; bench_convergence uses 1e-9 (the exact goal, as AFG-RRT*'s costs are
  those of paths ending at the exact goal). ``postprocess=False`` skips smoothing and timing.
* **Scenes**: ``scenario`` is a spec of ``bench/_scenes.py`` (a scenario name or ``clutter:SEED``).
"""
from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

PEERS = ("RRTstar", "InformedRRTstar", "BITstar")


def ompl_available() -> str:
    """'' when the `ompl` package is installed, else the reason. Does not import it: the
    parent of the trial processes must not touch OMPL's RNG before they fork."""
    import importlib.util
    if importlib.util.find_spec("ompl") is None:
        return "the `ompl` package is not installed (pip install -r requirements/bench.txt)"
    return ""


def ompl_version() -> str:
    from importlib.metadata import PackageNotFoundError, version
    try:
        return version("ompl")
    except PackageNotFoundError:
        return "?"


def run_peer(planner_name: str, seed: int, time_limit: float, scenario: str, objective: str = "combined",
             anytime: bool = False, goal_threshold: float | None = None, postprocess: bool = True,
             clock: str = "wall") -> dict:
    """One seeded OMPL trial (call in a fresh process). Returns the bench row."""
    from ompl import base as ob, geometric as og, util as ou

    import cdpr_model.margins as mg
    from cdpr_model import RobotModel
    from cdpr_model.poses import yaw_quaternion
    from _scenes import load_scene
    from cdpr_planner import PlannerConfig, StateMargins, ValidityModel, make_objective, smooth_path, time_parameterize
    from cdpr_planner.postprocess import PostprocessError, furthest_valid
    from cdpr_planner.timing import TimingInfeasibleError
    from cdpr_planner.transition import edge_fractions, interpolate
    from cdpr_planner.validity import search_band

    ou.setLogLevel(ou.LOG_ERROR)
    ou.RNG.setSeed(int(seed))
    robot = RobotModel.default()
    scene = load_scene(scenario, robot)
    cfg = PlannerConfig()
    w = cfg.angle_weight
    thr = cfg.capacity_threshold
    obj = make_objective(objective, cfg.length_weight)
    # the planner's validity: γC of the timing's band when the timing is TOPP-RA (issue 22)
    band = search_band(cfg, robot)
    norm = robot.wrench_model.capacity_normalization
    counters = {"state_checks": 0, "motion_checks": 0, "margin_evaluations": 0, "cost_calls": 0}

    def to_pose(s) -> np.ndarray:
        return np.concatenate([[s[0], s[1], s[2]], yaw_quaternion(s[3] / w)])

    def gamma_c(poses: np.ndarray) -> np.ndarray:
        """The validity margin: γC, or γC of the timing's band [t_min + δ, t_max − δ]."""
        counters["margin_evaluations"] += poses.shape[0]
        c = mg.capacity_margin(robot, poses, tension_margin=band) if band else mg.capacity_margin(robot, poses)
        return np.asarray(c, dtype=float)

    space = ob.RealVectorStateSpace(4)
    bounds = ob.RealVectorBounds(4)
    for i in range(3):
        bounds.setLow(i, float(robot.frame_min[i]))
        bounds.setHigh(i, float(robot.frame_max[i]))
    bounds.setLow(3, -math.pi * w)
    bounds.setHigh(3, math.pi * w)
    space.setBounds(bounds)
    si = ob.SpaceInformation(space)

    def state_valid(s) -> bool:
        counters["state_checks"] += 1
        p = to_pose(s)[None]
        if not si.satisfiesBounds(s):
            return False
        if not bool(scene.state_valid(p)[0]):
            return False
        return bool(gamma_c(p)[0] >= thr)

    def motion_pieces(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """R⁴ segment a → b (x y z w·β) as pose pairs with |Δβ| ≤ π/2 (shortest slerp = linear β)."""
        n = max(1, int(math.ceil(abs(b[3] - a[3]) / w / (math.pi / 2))))
        t = np.linspace(0.0, 1.0, n + 1)
        pts = a[None] + t[:, None] * (b - a)[None]
        poses = np.concatenate([pts[:, :3], yaw_quaternion(pts[:, 3] / w)], axis=1)
        return poses[:-1], poses[1:]

    def edge_samples(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Poses along the R⁴ segment every ≤ edge_resolution (pose metric) and their arc [m]."""
        s0, s1 = motion_pieces(a, b)
        pts, arc, base = [], [], 0.0
        for k, (pa, pb) in enumerate(zip(s0, s1)):
            fr, length = edge_fractions(pa, pb, cfg.edge_resolution, w)
            fr = fr if k == 0 else fr[1:]
            pts.append(interpolate(pa, pb, fr))
            arc.append(base + fr * length)
            base += length
        return np.concatenate(pts), np.concatenate(arc)

    cache: dict[tuple, tuple[bool, float]] = {}

    def edge_eval(s1, s2) -> tuple[bool, float]:
        a = np.array([s1[i] for i in range(4)])
        b = np.array([s2[i] for i in range(4)])
        key = (tuple(a), tuple(b)) if tuple(a) <= tuple(b) else (tuple(b), tuple(a))
        hit = cache.get(key)
        if hit is not None:
            return hit
        poses, arc = edge_samples(a, b)
        counters["margin_evaluations"] += poses.shape[0]
        ms = mg.margins(robot, poses, tension_margin=band) if band else mg.margins(robot, poses)
        cap = np.asarray(ms.capacity, dtype=float)
        ok = bool(np.all(np.asarray(ms.band_capacity_raw, dtype=float) / norm >= thr)) if band else bool(np.all(cap >= thr))
        cost = obj.motion_cost(poses, arc, StateMargins(cap, np.asarray(ms.dexterity, dtype=float)))
        cache[key] = (ok, cost)
        return ok, cost

    class MotionValidator(ob.MotionValidator):
        def checkMotion(self, s1, s2, *args):
            counters["motion_checks"] += 1
            ok, _ = edge_eval(s1, s2)
            if not ok:
                return False
            a = np.array([s1[i] for i in range(4)])
            b = np.array([s2[i] for i in range(4)])
            p0, p1 = motion_pieces(a, b)
            return bool(np.all(scene.motion_valid_batch(p0, p1)))

    class MarginObjective(ob.OptimizationObjective):
        def stateCost(self, s):
            ms = mg.margins(robot, to_pose(s)[None])
            return ob.Cost(float(max(0.0, obj.gamma_max - obj.index(ms.capacity, ms.dexterity)[0])))

        def motionCost(self, s1, s2):
            counters["cost_calls"] += 1
            return ob.Cost(float(edge_eval(s1, s2)[1]))

        def motionCostHeuristic(self, s1, s2):
            return ob.Cost(float(obj.lower_bound(si.distance(s1, s2))))

    si.setStateValidityChecker(state_valid)
    mv = MotionValidator(si)
    si.setMotionValidator(mv)
    si.setup()
    pdef = ob.ProblemDefinition(si)
    start, goal = si.allocState(), si.allocState()
    for st, pose in ((start, scene.start), (goal, scene.goal)):
        yaw = 2.0 * math.atan2(pose[5], pose[6])
        for i, v in enumerate([pose[0], pose[1], pose[2], w * yaw]):
            st[i] = float(v)
    pdef.setStartAndGoalStates(start, goal, cfg.goal_tolerance if goal_threshold is None else goal_threshold)
    objective_o = MarginObjective(si) if objective != "length" else ob.PathLengthOptimizationObjective(si)
    # first-solution mode: any solution satisfies; anytime: none does (costs are > 0)
    objective_o.setCostThreshold(ob.Cost(0.0 if anytime else math.inf))
    pdef.setOptimizationObjective(objective_o)
    planner = getattr(og, planner_name)(si)
    planner.setProblemDefinition(pdef)
    planner.setup()

    # warm the model's first-call caches outside the timed solve (AfgRrtStar's benches warm up too)
    mg.margins(robot, np.stack([scene.start, scene.goal]))
    scene.state_valid(scene.start[None])
    scene.motion_valid_batch(scene.start[None], scene.goal[None])
    t0, c0 = time.perf_counter(), time.process_time()
    history: list[tuple[float, float]] = []
    tick = time.process_time if clock == "cpu" else time.perf_counter
    k0 = tick()

    def stop() -> bool:
        now = tick()
        c = planner.bestCost().value()
        if math.isfinite(c) and (not history or c < history[-1][1]):
            history.append((now - k0, float(c)))
        return now - k0 >= time_limit or (not anytime and math.isfinite(c))

    ptc = ob.PlannerTerminationCondition(stop)
    status = planner.solve(ptc)
    solve_time, solve_cpu = time.perf_counter() - t0, time.process_time() - c0
    row: dict[str, Any] = {"variant": f"ompl_{planner_name}", "seed": int(seed), "success": False,
                           "planning_time": solve_time, "planning_cpu_s": solve_cpu, "status": str(status),
                           "cost_history": history,
                           **counters}
    if not pdef.hasExactSolution():
        row.update(error_code=10, message=f"OMPL {planner_name}: no exact solution ({status}) in {time_limit:g} s",
                   time_s=time.perf_counter() - t0)
        return row
    path = pdef.getSolutionPath()
    states = np.array([[path.getState(k)[i] for i in range(4)] for k in range(path.getStateCount())])
    # the R⁴ path as poses, split where |Δβ| > π/2 so each piece is one of our motions
    pieces = [motion_pieces(a, b) for a, b in zip(states[:-1], states[1:])]
    raw = np.concatenate([pieces[0][0][:1]] + [p1 for _, p1 in pieces])
    raw[0] = scene.start
    if not postprocess:
        final = float(planner.bestCost().value())
        if not history or final < history[-1][1]:
            history.append((tick() - k0, final))
        row.update(success=True, error_code=0, message="ok", time_s=time.perf_counter() - t0,
                   best_cost=final, raw_path_nodes=int(raw.shape[0]),
                   raw_path_length=float(np.sum(np.linalg.norm(np.diff(raw[:, :3], axis=0), axis=1))),
                   goal_gap=float(np.linalg.norm(raw[-1, :3] - scene.goal[:3])),
                   iterations=int(planner.numIterations()) if hasattr(planner, "numIterations") else -1)
        return row
    vm = ValidityModel.from_model(robot, scene, capacity_threshold=thr, angle_weight=w,
                                  edge_resolution=cfg.edge_resolution, tension_margin=band)
    if not np.allclose(raw[-1], scene.goal):
        if furthest_valid(vm, raw[-1][None], scene.goal) != 0:
            row.update(error_code=10, message=f"OMPL {planner_name}: the goal-region state cannot join the exact goal",
                       time_s=time.perf_counter() - t0)
            return row
        raw = np.concatenate([raw, scene.goal[None]])
    t1 = time.perf_counter()
    try:
        sm = smooth_path(raw, vm, rotation_mode=cfg.rotation_mode, angle_weight=w, check_step=cfg.check_step,
                         output_step=cfg.output_step, max_refinements=cfg.max_refinements)
    except PostprocessError as exc:
        row.update(error_code=11, message=f"post-processing failed: {exc}", time_s=time.perf_counter() - t0)
        return row
    post = time.perf_counter() - t1
    t2 = time.perf_counter()
    try:
        traj = time_parameterize(robot, sm.poses, rate=cfg.trajectory_rate, speed_scale=cfg.speed_scale,
                                 acceleration_scale=cfg.acceleration_scale, angle_weight=w)
    except TimingInfeasibleError as exc:
        # OMPL's path may pass where γC >= 0 (its validity) but the timing's tension band cannot
        # hold the platform at rest: a failed run (TIMING_INFEASIBLE, as our planner reports it), not a crash
        row.update(error_code=13, message=f"timing failed: {exc}", time_s=time.perf_counter() - t0)
        return row
    timing = time.perf_counter() - t2
    total = time.perf_counter() - t0
    row["cpu_s"] = time.process_time() - c0
    ms = mg.margins(robot, sm.poses)
    cap, dex = np.asarray(ms.capacity, dtype=float), np.asarray(ms.dexterity, dtype=float)
    from cdpr_model.path_means import path_means   # arc-length means, as the planner's (issue 22)
    gc, gd, gg = path_means(sm.poses, np.column_stack([cap, dex, cap + dex])).by_length
    raw_len = float(np.sum(np.linalg.norm(np.diff(raw[:, :3], axis=0), axis=1)))
    row.update(success=True, error_code=0, message="ok", time_s=total, iterations=int(planner.numIterations())
               if hasattr(planner, "numIterations") else -1,
               gamma_c=float(gc), gamma_d=float(gd), gamma=float(gg),
               min_capacity=float(cap.min()),
               path_length=float(np.sum(np.linalg.norm(np.diff(sm.poses[:, :3], axis=0), axis=1))),
               raw_path_length=raw_len, raw_path_nodes=int(raw.shape[0]), duration=float(traj.duration),
               postprocess_time=post, timing_time=timing, best_cost=float(planner.bestCost().value()),
               smoothed_path=sm.poses)
    return row
