"""AFG-RRT* (paper §IV, Algorithm 1) with margin-based costs, post-processing and timing.

One iteration (an *iteration* is one sample drawn, accepted or not, as in the paper's Table II):

1. X_rand from the AFG sampler (or uniform), rejected until inside the frame, collision-free and
   γC ≥ threshold (bounded tries, batched so the checks are vectorized);
2. X_nearest by the pose metric d = ‖Δp‖ + w·Δθ (vectorized over the tree arrays);
3. X_new = Transition(X_nearest, X_rand, λ) (eqs. 12–13); steps shorter than ``min_step`` are
   stretched to it (never past X_rand) and longer than ``max_step`` shortened, because with
   λ = 0.05 a sample close to the tree would otherwise add millimetre steps that cost checks and
   nodes without exploring;
4. choose-parent among the neighbours within D_N (and X_nearest), sorted by the lazy lower
   bound cost(X) + η·d; an edge is evaluated (margins along it, then the motion validator) only
   while the bound can still beat the best parent found;
5. rewire the neighbours through X_new, lazily again; a rewired node's subtree costs are updated;
6. if X_new is in the goal region (‖Δp‖ < ε and Δθ < δ) connect it to the exact goal pose by a
   checked edge. First-solution mode stops there (the paper); anytime mode keeps improving until
   the time or iteration limit, and the goal node gets rewired like any other.

Every run stops at ``time_limit`` or ``max_iterations``. All randomness comes from one
``numpy.random.Generator`` seeded by the request: a seeded run is bit-for-bit reproducible
(the time limit only decides *when* to stop, never what is computed).
"""
from __future__ import annotations

import math
import time
from typing import Any, Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cdpr_model.poses import tilt_of

from .afg import AfgSampler
from .config import OBJECTIVES, PlannerConfig
from .cost import Objective
from .errors import PlanErrorCode
from .postprocess import PostprocessError, smooth_path
from .result import PlannerStats, PlanResult, TreeSnapshot
from .timing import time_parameterize
from .transition import pose_distance, rotation_angle, transition
from .validity import EdgeEval, MarginFn, MotionFn, StateFn, ValidityModel

ProgressFn = Callable[[dict], None]


class _Tree:
    """Growable arrays of nodes: poses, parent, cost-to-come, margins, children lists."""

    def __init__(self, capacity: int = 1024):
        self.poses = np.empty((capacity, 7))
        self.parent = np.full(capacity, -1, dtype=np.int64)
        self.cost = np.empty(capacity)
        self.capacity = np.empty(capacity)
        self.dexterity = np.empty(capacity)
        self.children: list[list[int]] = []
        self.n = 0

    def _grow(self) -> None:
        cap = self.poses.shape[0] * 2
        for name in ("poses", "parent", "cost", "capacity", "dexterity"):
            old = getattr(self, name)
            new = np.empty((cap,) + old.shape[1:], dtype=old.dtype)
            new[: self.n] = old[: self.n]
            setattr(self, name, new)

    def add(self, pose: NDArray[np.float64], parent: int, cost: float, cap: float, dex: float) -> int:
        if self.n == self.poses.shape[0]:
            self._grow()
        i = self.n
        self.poses[i] = pose
        self.parent[i] = parent
        self.cost[i] = cost
        self.capacity[i] = cap
        self.dexterity[i] = dex
        self.children.append([])
        if parent >= 0:
            self.children[parent].append(i)
        self.n += 1
        return i

    def reparent(self, node: int, new_parent: int, new_cost: float) -> None:
        old = int(self.parent[node])
        if old >= 0:
            self.children[old].remove(node)
        self.parent[node] = new_parent
        self.children[new_parent].append(node)
        delta = new_cost - self.cost[node]
        stack = [node]
        while stack:                      # propagate the cost change to the whole subtree
            k = stack.pop()
            self.cost[k] += delta
            stack.extend(self.children[k])

    def path_to(self, node: int) -> list[int]:
        out = []
        while node >= 0:
            out.append(node)
            node = int(self.parent[node])
        return out[::-1]

    def snapshot(self, goal: int, rewires: int) -> TreeSnapshot:
        n = self.n
        return TreeSnapshot(self.poses[:n].copy(), self.parent[:n].copy(), self.cost[:n].copy(), goal, rewires)


def _path_length(poses: NDArray[np.float64]) -> float:
    if poses.shape[0] < 2:
        return 0.0
    return float(np.sum(np.linalg.norm(np.diff(poses[:, :3], axis=0), axis=1)))


class AfgRrtStar:
    """The AFG-RRT* planner: ``AfgRrtStar(robot, scene, config).plan(start, goal, seed=...)``.

    ``robot``: a :class:`cdpr_model.RobotModel`; ``scene``: a :class:`cdpr_model.Scene` (or
    anything with ``state_valid``/``motion_valid``, or None when both callables are given).
    ``state_validity(poses (N,7)) -> (N,) bool`` and ``motion_validity(a, b) -> bool`` check
    collisions; ``margin_function(poses) -> MarginSet`` gives γC (normalized) and γD.
    """

    def __init__(self, robot: Any, scene: Any = None, config: PlannerConfig | None = None, *,
                 state_validity: StateFn | None = None, motion_validity: MotionFn | None = None,
                 margin_function: MarginFn | None = None):
        self.robot = robot
        self.scene = scene
        self.config = config if config is not None else PlannerConfig()
        if state_validity is None:
            if scene is None:
                raise ValueError("AfgRrtStar needs a scene or a state_validity callable")
            state_validity = scene.state_valid
        if motion_validity is None:
            if scene is None:
                raise ValueError("AfgRrtStar needs a scene or a motion_validity callable")
            motion_validity = scene.motion_valid
        self._state_fn = state_validity
        self._motion_fn = motion_validity
        # a batched motion check is used by post-processing when the default scene offers one
        self._motion_batch_fn = (getattr(scene, "motion_valid_batch", None)
                                 if scene is not None and motion_validity == getattr(scene, "motion_valid", None) else None)
        self._margin_fn = margin_function if margin_function is not None else robot.margins

    # ------------------------------------------------------------------ request checks
    def _parse_pose(self, pose: ArrayLike, which: str) -> tuple[NDArray[np.float64] | None, str]:
        cfg = self.config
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
        if cfg.rotation_mode == "yaw":
            tilt = float(tilt_of(arr)[0])
            if tilt > cfg.tilt_tolerance:
                return None, (f"{which} orientation tilts the platform by {tilt:.4g} rad about x/y; "
                              f"rotation_mode 'yaw' allows rotation about z only")
            # drop the residual x/y components so every node is an exact z rotation
            q = np.array([0.0, 0.0, arr[5], arr[6]])
            arr[3:] = q / np.linalg.norm(q)
        return arr, ""

    def _check_endpoints(self, start: NDArray[np.float64], goal: NDArray[np.float64],
                         vm: ValidityModel) -> tuple[PlanErrorCode, str, tuple]:
        names = (("start", start, PlanErrorCode.START_OUTSIDE_FRAME, PlanErrorCode.START_IN_COLLISION,
                  PlanErrorCode.START_NOT_WRENCH_FEASIBLE),
                 ("goal", goal, PlanErrorCode.GOAL_OUTSIDE_FRAME, PlanErrorCode.GOAL_IN_COLLISION,
                  PlanErrorCode.GOAL_NOT_WRENCH_FEASIBLE))
        both = np.stack([start, goal])
        inside = vm.inside_frame(both)
        for k, (name, pose, code, _, _) in enumerate(names):
            if not inside[k]:
                return code, (f"{name} position {pose[:3].round(4).tolist()} is outside the frame "
                              f"{vm.lo.tolist()}..{vm.hi.tolist()} m"), ()
        free = vm.collision_free(both)
        for k, (name, pose, _, code, _) in enumerate(names):
            if not free[k]:
                detail = ""
                if self.scene is not None and hasattr(self.scene, "collisions"):
                    try:
                        labels = [c.label for c in self.scene.collisions(pose)]
                        detail = f": {', '.join(labels[:6])}"
                    except Exception:   # the detail is a courtesy; the verdict stands
                        detail = ""
                return code, f"{name} pose {pose[:3].round(4).tolist()} is in collision{detail}", ()
        cap, dex = vm.margins(both)
        for k, (name, pose, _, _, code) in enumerate(names):
            if not (cap[k] >= vm.capacity_threshold):
                return code, (f"{name} pose {pose[:3].round(4).tolist()} is outside the wrench-feasible "
                              f"workspace (γC = {cap[k]:.4g} < {vm.capacity_threshold:g})"), ()
        return PlanErrorCode.SUCCESS, "", (cap, dex)

    # ------------------------------------------------------------------ the search
    def _edge(self, vm: ValidityModel, obj: Objective, tree: _Tree, i: int, pose: NDArray[np.float64],
              cap: float, dex: float) -> EdgeEval:
        e = vm.edge_margins(tree.poses[i], pose, (tree.capacity[i], tree.dexterity[i], cap, dex))
        e.cost = obj.edge_cost(e.arc, e.capacity, e.dexterity)
        return e

    def _sample_and_steer(self, vm: ValidityModel, obj: Objective, tree: _Tree, sampler: AfgSampler):
        """Steps 1-3: a valid X_rand, X_nearest, X_new and the margins of the edge to X_new.

        Returns ``(x_new, nearest, edge, γC_new, γD_new)`` or None when this iteration adds
        nothing (no valid sample within the tries, or X_new / its margins invalid). The margin
        checks of X_rand, X_new and the edge share one call (computed speculatively).
        """
        cfg = self.config
        tries = 0
        while tries < cfg.sample_max_tries:
            k = min(cfg.sample_batch, cfg.sample_max_tries - tries)
            cand = sampler.draw(k)
            tries += k
            idx = np.flatnonzero(vm.inside_frame(cand))
            if idx.size:
                idx = idx[vm.collision_free(cand[idx])]
            for i in idx:
                x_rand = cand[i]
                n = tree.n
                d_all = pose_distance(tree.poses[:n], x_rand, cfg.angle_weight)
                nearest = int(np.argmin(d_all))
                dist = float(d_all[nearest])
                x_new = None
                if dist > 1e-12:
                    frac = cfg.transition_ratio
                    step = frac * dist
                    if step < cfg.min_step:
                        frac = min(1.0, cfg.min_step / dist)
                    elif cfg.max_step and step > cfg.max_step:
                        frac = cfg.max_step / dist
                    x_new = transition(tree.poses[nearest], x_rand, frac)
                    if not (vm.inside_frame(x_new[None])[0] and vm.collision_free(x_new[None])[0]):
                        x_new = None
                if x_new is None:
                    c, _ = vm.margins(x_rand[None])
                    if c[0] >= vm.capacity_threshold:
                        return None                  # valid sample, but no valid step from it
                    continue
                edge_list = [(tree.poses[nearest], x_new, (tree.capacity[nearest], tree.dexterity[nearest],
                                                           0.0, 0.0))]
                evals, (c, d) = vm.edges_margins(edge_list, np.stack([x_rand, x_new]))
                if c[0] < vm.capacity_threshold:
                    continue                         # X_rand not wrench feasible: reject, draw on
                if c[1] < vm.capacity_threshold:
                    return None
                e = evals[0]
                e.capacity[-1], e.dexterity[-1] = c[1], d[1]
                e.margins_ok = bool(np.all(e.capacity >= vm.capacity_threshold))
                e.cost = obj.edge_cost(e.arc, e.capacity, e.dexterity)
                return x_new, nearest, e, float(c[1]), float(d[1])
        return None

    def _search(self, start, goal, start_m, goal_m, vm: ValidityModel, obj: Objective,
                rng: np.random.Generator, time_limit: float, anytime: bool,
                progress: ProgressFn | None, should_stop: Callable[[], bool] | None):
        cfg = self.config
        w = cfg.angle_weight
        tree = _Tree()
        tree.add(start, -1, 0.0, float(start_m[0]), float(start_m[1]))
        sampler = AfgSampler(vm.lo, vm.hi, goal, cfg, rng)
        goal_idx = -1
        rewires = 0
        iterations = 0
        t0 = time.perf_counter()
        next_progress = t0 + 0.5
        gc, gd = float(goal_m[0]), float(goal_m[1])

        def in_goal_region(pose: NDArray[np.float64]) -> bool:
            return (float(np.linalg.norm(pose[:3] - goal[:3])) < cfg.goal_tolerance
                    and float(rotation_angle(pose[3:], goal[3:])) < cfg.goal_angle_tolerance)

        def try_goal(node: int) -> None:
            nonlocal goal_idx
            if node == goal_idx or not in_goal_region(tree.poses[node]):
                return
            e = self._edge(vm, obj, tree, node, goal, gc, gd)
            c = tree.cost[node] + e.cost
            if not e.margins_ok or (goal_idx >= 0 and c >= tree.cost[goal_idx]):
                return
            if not vm.edge_collision_free(e, tree.poses[node], goal):
                return
            if goal_idx < 0:
                goal_idx = tree.add(goal, node, c, gc, gd)
            else:
                tree.reparent(goal_idx, node, c)

        try_goal(0)
        while goal_idx < 0 or anytime:
            now = time.perf_counter()
            if iterations >= cfg.max_iterations or now - t0 >= time_limit:
                break
            if should_stop is not None and should_stop():
                break
            if progress is not None and now >= next_progress:
                next_progress = now + 0.5
                progress({"iterations": iterations, "tree_size": tree.n,
                          "best_cost": float(tree.cost[goal_idx]) if goal_idx >= 0 else math.inf,
                          "elapsed": now - t0})
            iterations += 1
            step_out = self._sample_and_steer(vm, obj, tree, sampler)
            if step_out is None:
                continue
            x_new, nearest, e_near, c_new, d_new = step_out
            # 4. choose parent (lazy), margins of every edge that may matter in one call
            n = tree.n
            d_new_all = pose_distance(tree.poses[:n], x_new, w)
            neighbours = np.flatnonzero(d_new_all <= cfg.neighbor_radius)
            neighbours = neighbours[neighbours != nearest]
            bounds = tree.cost[neighbours] + obj.lower_bound(d_new_all[neighbours])
            near_cost = tree.cost[nearest] + e_near.cost if e_near.margins_ok else math.inf
            lb_new = min(near_cost, float(bounds.min()) if bounds.size else math.inf)
            parent_cand = bounds < near_cost
            rewire_cand = (lb_new + obj.lower_bound(d_new_all[neighbours]) < tree.cost[neighbours]) \
                & (neighbours != 0)
            todo = neighbours[parent_cand | rewire_cand]
            edges: dict[int, EdgeEval] = {nearest: e_near}
            if todo.size:
                evals, _ = vm.edges_margins(
                    [(tree.poses[j], x_new, (tree.capacity[j], tree.dexterity[j], c_new, d_new)) for j in todo])
                for j, e in zip(todo, evals):
                    e.cost = obj.edge_cost(e.arc, e.capacity, e.dexterity)
                    edges[int(j)] = e
            order = sorted(((tree.cost[j] + e.cost, j) for j, e in edges.items() if e.margins_ok))
            best_parent, best_cost = -1, math.inf
            for c, j in order:
                if vm.edge_collision_free(edges[j], tree.poses[j], x_new):
                    best_parent, best_cost = j, float(c)
                    break
            if best_parent < 0:
                continue
            new = tree.add(x_new, best_parent, best_cost, c_new, d_new)
            # 5. rewire (lazy); the new node's cost is final here
            for k in neighbours[rewire_cand]:
                k = int(k)
                e = edges.get(k)
                if k == best_parent or e is None or not e.margins_ok:
                    continue
                c = best_cost + e.cost                      # the edge cost is symmetric
                if c >= tree.cost[k]:
                    continue
                if not vm.edge_collision_free(e, tree.poses[k], x_new):
                    continue
                tree.reparent(k, new, c)
                rewires += 1
            # 6. goal region
            try_goal(new)
        elapsed = time.perf_counter() - t0
        if progress is not None:
            progress({"iterations": iterations, "tree_size": tree.n,
                      "best_cost": float(tree.cost[goal_idx]) if goal_idx >= 0 else math.inf,
                      "elapsed": elapsed, "done": True})
        return tree, goal_idx, iterations, rewires, elapsed

    # ------------------------------------------------------------------ public API
    def plan(self, start: ArrayLike, goal: ArrayLike, *, seed: int | None = None,
             time_limit: float | None = None, objective: str | None = None,
             anytime: bool | None = None, progress: ProgressFn | None = None,
             should_stop: Callable[[], bool] | None = None) -> PlanResult:
        """Plan start → goal (poses ``(7,)`` x y z qx qy qz qw) and time the result.

        ``seed``: None or 0 draws a random seed (reported in ``stats.seed``, as in PlanPath);
        ``time_limit`` [s], ``objective`` and ``anytime`` default to the config. ``progress`` is
        called about twice a second with ``{iterations, tree_size, best_cost, elapsed}``;
        ``should_stop()`` returning True aborts the search (treated like the time limit).
        Never raises for bad input: failures come back as ``error_code`` + ``message``.
        """
        t_start = time.perf_counter()
        cfg = self.config
        stats = PlannerStats()
        if seed is None or int(seed) == 0:
            seed = int(np.random.SeedSequence().entropy % (2 ** 32 - 1)) + 1
        stats.seed = int(seed)
        objective = cfg.objective if not objective else str(objective)
        stats.objective = objective
        time_limit = cfg.time_limit if not time_limit else float(time_limit)
        anytime = cfg.anytime if anytime is None else bool(anytime)
        try:
            return self._plan(start, goal, stats, objective, time_limit, anytime, progress,
                              should_stop, t_start)
        except Exception as exc:  # the API promises a result, never an exception
            stats.total_time = time.perf_counter() - t_start
            return PlanResult.failure(PlanErrorCode.INTERNAL_ERROR,
                                      f"internal error: {type(exc).__name__}: {exc}", stats)

    def _plan(self, start_in, goal_in, stats: PlannerStats, objective: str, time_limit: float,
              anytime: bool, progress, should_stop, t_start: float) -> PlanResult:
        cfg = self.config

        def fail(code: PlanErrorCode, msg: str, **kw: Any) -> PlanResult:
            stats.total_time = time.perf_counter() - t_start
            return PlanResult.failure(code, msg, stats, **kw)

        start, msg = self._parse_pose(start_in, "start")
        if start is None:
            return fail(PlanErrorCode.MALFORMED_REQUEST, msg)
        goal, msg = self._parse_pose(goal_in, "goal")
        if goal is None:
            return fail(PlanErrorCode.MALFORMED_REQUEST, msg)
        if not (math.isfinite(time_limit) and time_limit > 0):
            return fail(PlanErrorCode.MALFORMED_REQUEST, f"time_limit must be positive, got {time_limit}")
        if objective not in OBJECTIVES:
            return fail(PlanErrorCode.UNKNOWN_OBJECTIVE,
                        f"unknown objective {objective!r}; expected one of {', '.join(OBJECTIVES)}")
        obj = Objective(objective, cfg.length_weight)
        vm = ValidityModel(self.robot.frame_min, self.robot.frame_max, self._state_fn, self._motion_fn,
                           self._margin_fn, capacity_threshold=cfg.capacity_threshold,
                           angle_weight=cfg.angle_weight, edge_resolution=cfg.edge_resolution,
                           motion_valid_batch=self._motion_batch_fn)
        code, msg, end_margins = self._check_endpoints(start, goal, vm)
        if code != PlanErrorCode.SUCCESS:
            return fail(code, msg)
        cap, dex = end_margins
        rng = np.random.default_rng(stats.seed)
        tree, goal_idx, iterations, rewires, planning_time = self._search(
            start, goal, (cap[0], dex[0]), (cap[1], dex[1]), vm, obj, rng, time_limit, anytime,
            progress, should_stop)
        stats.iterations = iterations
        stats.tree_size = tree.n
        stats.planning_time = planning_time
        snapshot = tree.snapshot(goal_idx, rewires)

        def counters() -> None:
            stats.state_checks = vm.counters.state_checks
            stats.motion_checks = vm.counters.motion_checks
            stats.margin_evaluations = vm.counters.margin_evaluations

        if goal_idx < 0:
            counters()
            why = "time limit" if planning_time >= time_limit else "iteration limit or stop request"
            return fail(PlanErrorCode.NO_PATH_FOUND,
                        f"no path found within the {why} ({iterations} iterations, {planning_time:.3g} s, "
                        f"tree of {tree.n} nodes)", tree=snapshot)
        raw = tree.poses[tree.path_to(goal_idx)].copy()
        stats.best_cost = float(tree.cost[goal_idx])
        stats.raw_path_nodes = raw.shape[0]
        stats.raw_path_length = _path_length(raw)
        t1 = time.perf_counter()
        try:
            smoothed = smooth_path(raw, vm, rotation_mode=cfg.rotation_mode, angle_weight=cfg.angle_weight,
                                   check_step=cfg.check_step, output_step=cfg.output_step,
                                   max_refinements=cfg.max_refinements, do_shortcut=cfg.shortcut,
                                   do_spline=cfg.spline)
        except PostprocessError as exc:
            counters()
            stats.postprocess_time = time.perf_counter() - t1
            return fail(PlanErrorCode.POSTPROCESS_FAILED, f"post-processing failed: {exc}",
                        raw_path=raw, tree=snapshot)
        path = smoothed.poses
        margins = vm.margin_set(path)
        stats.postprocess_time = time.perf_counter() - t1
        stats.smoothed_path_nodes = int(smoothed.knot_indices.size)
        stats.path_length = _path_length(path)
        capv = np.asarray(margins.capacity, dtype=np.float64)
        dexv = np.asarray(margins.dexterity, dtype=np.float64)
        stats.mean_capacity, stats.min_capacity = float(capv.mean()), float(capv.min())
        stats.mean_dexterity, stats.min_dexterity = float(dexv.mean()), float(dexv.min())
        stats.mean_global_index = float((capv + dexv).mean())
        t2 = time.perf_counter()
        trajectory = time_parameterize(self.robot, path, rate=cfg.trajectory_rate,
                                       speed_scale=cfg.speed_scale, acceleration_scale=cfg.acceleration_scale,
                                       angle_weight=cfg.angle_weight)
        stats.timing_time = time.perf_counter() - t2
        stats.trajectory_duration = trajectory.duration
        self._clearance_stats(path, stats)
        counters()
        stats.total_time = time.perf_counter() - t_start
        return PlanResult(success=True, error_code=int(PlanErrorCode.SUCCESS),
                          message=(f"path found: {iterations} iterations, {raw.shape[0]} raw nodes, "
                                   f"{smoothed.knot_indices.size} knots, {stats.path_length:.3f} m, "
                                   f"{trajectory.duration:.2f} s trajectory"),
                          raw_path=raw, smoothed_path=path, trajectory=trajectory, margins=margins,
                          stats=stats, knots=raw[smoothed.knot_indices], tree=snapshot)

    def _clearance_stats(self, path: NDArray[np.float64], stats: PlannerStats, max_poses: int = 100) -> None:
        """Minimum clearances along (a subsample of) the smoothed path, when the scene offers them."""
        scene = self.scene
        if scene is None or not hasattr(scene, "clearances"):
            return
        idx = np.unique(np.linspace(0, path.shape[0] - 1, min(max_poses, path.shape[0])).astype(int))
        try:
            cl = scene.clearances(path[idx])
        except Exception:   # statistics only; a scene without distance queries still plans
            return
        for name, attr in (("min_cable_obstacle_clearance", "cable_obstacle"),
                           ("min_platform_obstacle_clearance", "platform_obstacle"),
                           ("min_cable_cable_clearance", "cable_cable")):
            vals = np.asarray(getattr(cl, attr, np.nan), dtype=np.float64)
            if vals.size:
                setattr(stats, name, float(np.min(vals)))
