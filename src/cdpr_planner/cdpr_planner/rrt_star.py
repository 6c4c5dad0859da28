"""AFG-RRT* (paper §IV, Algorithm 1) with margin-based costs, post-processing and timing.

One iteration (an *iteration* is one valid X_rand popped from the sample queue — or one round
of ``sample_max_tries`` candidates without a valid one — whether or not it adds a node: the loop
count of Algorithm 1, as in the paper's Table II):

1. X_rand from the AFG sampler (or uniform), rejected until inside the frame, collision-free and
   γC ≥ threshold. The sampler does not depend on the tree, so candidates are drawn and checked
   ``sample_batch`` at a time (one collision call, one margin call) and queued;
2. X_nearest by the pose metric d = ‖Δp‖ + w·Δθ (vectorized over the tree arrays);
3. X_new = Transition(X_nearest, X_rand, λ) (eqs. 12–13); steps shorter than ``min_step`` are
   stretched to it (never past X_rand) and longer than ``max_step`` shortened, because with
   λ = 0.05 a sample close to the tree would otherwise add millimetre steps that cost checks and
   nodes without exploring. X_new must be collision-free (one state check);
4. choose-parent among the neighbours within D_N (and X_nearest): γC/γD at X_new and along every
   candidate edge (``edge_resolution``) in ONE margin call; edges with γC < threshold anywhere
   are out; the parent is the candidate of least cost-to-come + edge cost;
5. rewire the neighbours through X_new when that lowers their cost (subtree costs updated);
6. if X_new is in the goal region (‖Δp‖ < ε and Δθ < δ) connect it to the exact goal pose by a
   checked edge. First-solution mode stops there (the paper); anytime mode keeps improving until
   the time or iteration limit, and the goal node gets rewired like any other.

Motion (collision) checks of edges. ``lazy_motion_checks=False`` (Algorithm 1 literally): the
cheapest parent is motion-checked at insertion (then the others, in one batch, if it fails) and
the rewire edges in one batch. ``True`` (default): insertion edges are queued and motion-checked
``motion_check_batch`` at a time, and all unchecked edges of a path before the goal is joined
to it; an edge that fails prunes its subtree (those nodes are dropped; nothing else changes).
Rewires replace checked edges, so before one X_new's path is checked and the rewire motions are
checked in one batch (both modes): a goal path, once accepted, stays fully checked. On the
default scenario < 1 % of edges between valid states fail, so this keeps the search of the
eager mode while paying the motion validator's per-call overhead once per batch. The returned
raw path is always fully motion-checked.

Every run stops at ``time_limit`` or ``max_iterations``. All randomness comes from one
``numpy.random.Generator`` seeded by the request: a seeded run is bit-for-bit reproducible
(the time limit only decides *when* to stop, never what is computed).

The pieces are OMPL-style seams (:mod:`cdpr_planner.interfaces`): a ``StateValidator`` and a
``MotionValidator`` (collisions), an ``Objective`` (:mod:`cdpr_planner.objectives`), a
``Sampler`` (:mod:`cdpr_planner.samplers`); the loop itself is
:class:`cdpr_planner.search.RrtStarSearch`, post-processing :mod:`cdpr_planner.postprocess`
and :mod:`cdpr_planner.optimize`.
"""
from __future__ import annotations

import functools
import math
import time
from typing import Any, Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cdpr_model.poses import rounded
from cdpr_model.rotations import tilt_of

from .config import OBJECTIVES, PlannerConfig
from .errors import PlanErrorCode
from .guards import Budget, hold_if_still, path_clearances, timing_grid, timing_poses
from .interfaces import (MotionValidator, Objective, SamplerFactory, StateValidator, as_motion_validator,
                         as_state_validator)
from .objectives import make_objective
from .optimize import ClearanceProxy, optimize_path
from .postprocess import PostprocessError, SmoothedPath, smooth_path
from .result import PlannerStats, PlanResult
from .bidirectional import EndpointSplitValidity, GoalTreeConnect
from .samplers import make_sampler
from .search import ProgressFn, RrtStarSearch, SampleQueue
from .timing import TimingInfeasibleError, rest_excess, time_parameterize
from .tree import Tree
from .validity import MarginFn, MotionFn, StateFn, ValidityModel

_Tree = Tree                 # historical names (tests spy on the tree's methods)
_SampleQueue = SampleQueue


def _path_length(poses: NDArray[np.float64]) -> float:
    if poses.shape[0] < 2:
        return 0.0
    return float(np.sum(np.linalg.norm(np.diff(poses[:, :3], axis=0), axis=1)))


class AfgRrtStar:
    """The AFG-RRT* planner: ``AfgRrtStar(robot, scene, config).plan(start, goal, seed=...)``.

    ``robot``: a :class:`cdpr_model.RobotModel`; ``scene``: a :class:`cdpr_model.Scene` (or
    anything with ``state_valid``/``motion_valid``, or None when both validators are given).
    Seams (:mod:`cdpr_planner.interfaces`), each optional:

    * ``state_validator``: a :class:`StateValidator` (or ``state_validity(poses (N,7)) -> (N,)
      bool``), collisions only; default ``scene.state_valid``;
    * ``motion_validator``: a :class:`MotionValidator` (or ``motion_validity(a, b) -> bool``);
      default ``scene.motion_valid`` batched by ``scene.motion_valid_batch``;
    * ``margin_function(poses) -> MarginSet`` gives γC (normalized) and γD; default ``robot.margins``
      in ``config.wrench_space``;
    * ``sampler_factory(frame_min, frame_max, goal, config, rng) -> Sampler``; default
      :func:`cdpr_planner.samplers.make_sampler` (``config.sampler``: afg | uniform).

    The objective is chosen per request: ``plan(..., objective="combined" | an Objective)``.
    """

    def __init__(self, robot: Any, scene: Any = None, config: PlannerConfig | None = None, *,
                 state_validity: StateFn | StateValidator | None = None,
                 motion_validity: MotionFn | MotionValidator | None = None,
                 margin_function: MarginFn | None = None,
                 state_validator: StateValidator | None = None,
                 motion_validator: MotionValidator | None = None,
                 sampler_factory: SamplerFactory | None = None):
        self.robot = robot
        self.scene = scene
        self.config = config if config is not None else PlannerConfig()
        state = state_validator if state_validator is not None else state_validity
        motion = motion_validator if motion_validator is not None else motion_validity
        if state is None:
            if scene is None:
                raise ValueError("AfgRrtStar needs a scene or a state validator")
            state = scene.state_valid
        if motion is None:
            if scene is None:
                raise ValueError("AfgRrtStar needs a scene or a motion validator")
            # the scene's batched motion check serves every batch (lazy edges, shortcut, re-check)
            motion = as_motion_validator(scene.motion_valid, getattr(scene, "motion_valid_batch", None))
        self.state_validator: StateValidator = as_state_validator(state)
        self.motion_validator: MotionValidator = as_motion_validator(motion)
        if margin_function is None:
            ws = getattr(self.config, "wrench_space", "full")
            margin_function = robot.margins if ws == "full" else functools.partial(robot.margins, wrench_space=ws)
        self._margin_fn = margin_function
        self.sampler_factory: SamplerFactory = sampler_factory if sampler_factory is not None else make_sampler
        self._proxy: ClearanceProxy | None = None     # the optimizer's clearance stand-in (built lazily)

    def validity_model(self) -> ValidityModel:
        """The frame + collision + γC model this planner checks states and edges with."""
        cfg = self.config
        return ValidityModel(self.robot.frame_min, self.robot.frame_max, self.state_validator,
                             self.motion_validator, self._margin_fn,
                             capacity_threshold=cfg.capacity_threshold, angle_weight=cfg.angle_weight,
                             edge_resolution=cfg.edge_resolution)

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
                return code, (f"{name} position {rounded(pose[:3])} is outside the frame "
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
                return code, f"{name} pose {rounded(pose[:3])} is in collision{detail}", ()
        cap, dex = vm.margins(both)
        for k, (name, pose, _, _, code) in enumerate(names):
            if not (cap[k] >= vm.capacity_threshold):
                return code, (f"{name} pose {rounded(pose[:3])} is outside the wrench-feasible "
                              f"workspace (γC = {cap[k]:.4g} < {vm.capacity_threshold:g})"), ()
        if self.config.timing_method == "toppra":
            # the trajectory is rest to rest inside the timing's tension band, which is narrower
            # than γC >= 0's [t_min, t_max]: refuse an end the band cannot hold before searching
            margin, _ = self.config.tension_margins(self.robot)
            excess = rest_excess(self.robot, both, margin)
            for k, (name, pose, _, _, code) in enumerate(names):
                if excess[k] > 0:
                    lo, hi = self.robot.t_min + margin, self.robot.t_max - margin
                    return code, (f"{name} pose {rounded(pose[:3])} cannot be held at rest with tensions in "
                                  f"[{lo:g}, {hi:g}] N (the timing's band: tension_margin {margin:g} N off "
                                  f"[{self.robot.t_min:g}, {self.robot.t_max:g}] N), although γC = {cap[k]:.4g}"), ()
        return PlanErrorCode.SUCCESS, "", (cap, dex)

    # ------------------------------------------------------------------ public API
    def plan(self, start: ArrayLike, goal: ArrayLike, *, seed: int | None = None,
             time_limit: float | None = None, objective: str | Objective | None = None,
             anytime: bool | None = None, progress: ProgressFn | None = None,
             should_stop: Callable[[], bool] | None = None) -> PlanResult:
        """Plan start → goal (poses ``(7,)`` x y z qx qy qz qw) and time the result.

        ``seed``: None or 0 draws a random seed (reported in ``stats.seed``, as in PlanPath);
        ``time_limit`` [s], ``objective`` (a name in ``OBJECTIVES`` or an :class:`Objective`
        instance) and ``anytime`` default to the config. ``progress`` is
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
        if not isinstance(objective, Objective):
            objective = cfg.objective if not objective else str(objective)
        stats.objective = objective.name if isinstance(objective, Objective) else objective
        time_limit = cfg.time_limit if not time_limit else float(time_limit)
        anytime = cfg.anytime if anytime is None else bool(anytime)
        try:
            return self._plan(start, goal, stats, objective, time_limit, anytime, progress,
                              should_stop, t_start)
        except Exception as exc:  # the API promises a result, never an exception
            stats.total_time = time.perf_counter() - t_start
            return PlanResult.failure(PlanErrorCode.INTERNAL_ERROR,
                                      f"internal error: {type(exc).__name__}: {exc}", stats)

    def _plan(self, start_in, goal_in, stats: PlannerStats, objective: str | Objective, time_limit: float,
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
        if isinstance(objective, Objective):
            obj = objective
        elif objective not in OBJECTIVES:
            return fail(PlanErrorCode.UNKNOWN_OBJECTIVE,
                        f"unknown objective {objective!r}; expected one of {', '.join(OBJECTIVES)}")
        else:
            obj = make_objective(objective, cfg.length_weight)
        vm = self.validity_model()
        code, msg, end_margins = self._check_endpoints(start, goal, vm)
        if code != PlanErrorCode.SUCCESS:
            return fail(code, msg)
        cap, dex = end_margins
        rng = np.random.default_rng(stats.seed)
        sampler = self.sampler_factory(vm.lo, vm.hi, goal, cfg, rng)
        if cfg.goal_tree:   # end points at a contact: see cdpr_planner.bidirectional
            vm = EndpointSplitValidity.wrap(vm, np.stack([start, goal]), cfg.edge_resolution, cfg.max_step or 0.3)
        search = RrtStarSearch(cfg, vm, obj, sampler, start, goal, (cap[0], dex[0]), (cap[1], dex[1]))
        if cfg.goal_tree:   # bidirectional growth (not in the paper): cdpr_planner.bidirectional
            rev_sampler = self.sampler_factory(vm.lo, vm.hi, start, cfg, np.random.default_rng(rng.integers(2**63)))
            search.after_step = GoalTreeConnect(search, cfg, vm, obj, rev_sampler, (cap[0], dex[0]), (cap[1], dex[1]))
        out = search.run(time_limit, anytime, progress, should_stop)
        tree, goal_idx, iterations, rewires, planning_time = (out.tree, out.goal_index, out.iterations,
                                                              out.rewires, out.elapsed)
        stats.iterations = iterations
        stats.tree_size = tree.size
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
                        f"tree of {tree.size} nodes)", tree=snapshot)
        raw = tree.poses[tree.path_to(goal_idx)].copy()
        stats.best_cost = float(tree.cost[goal_idx])
        stats.raw_path_nodes = raw.shape[0]
        stats.raw_path_length = _path_length(raw)
        t1 = time.perf_counter()
        budget = Budget(cfg.postprocess_time_limit, should_stop)   # guards.py: bounded answer time
        try:
            smoothed = smooth_path(raw, budget.wrap(vm), objective=obj, **self._smooth_kwargs())
        except PostprocessError as exc:
            counters()
            stats.postprocess_time = time.perf_counter() - t1
            return fail(PlanErrorCode.POSTPROCESS_FAILED, f"post-processing failed: {exc}",
                        raw_path=raw, tree=snapshot)
        knots = raw[smoothed.knot_indices]
        if cfg.optimize and obj.shapes_path and not budget.expired():
            smoothed, knots = self._optimized(smoothed, knots, vm, obj, stats)
        path = timing_grid(smoothed.poses, cfg.angle_weight)   # a tiny move: >= 3 timing poses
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
        margin, speed_margin = cfg.tension_margins(self.robot)     # relative to the robot's t_max
        try:
            trajectory = time_parameterize(self.robot, timing_poses(path, cfg.angle_weight), rate=cfg.trajectory_rate,
                                           speed_scale=cfg.speed_scale, acceleration_scale=cfg.acceleration_scale,
                                           angle_weight=cfg.angle_weight, method=cfg.timing_method,
                                           tension_margin=margin, speed_margin=speed_margin,
                                           smoothing_time=cfg.timing_smoothing, grid_step=cfg.timing_grid_step)
        except TimingInfeasibleError as exc:
            counters()
            stats.timing_time = time.perf_counter() - t2
            return fail(PlanErrorCode.TIMING_INFEASIBLE, f"timing failed: {exc}", raw_path=raw, tree=snapshot)
        trajectory = hold_if_still(trajectory, cfg.trajectory_rate)   # a zero move: a 2-sample hold
        stats.timing_time = time.perf_counter() - t2
        stats.trajectory_duration = trajectory.duration
        clearance_note = self._clearance_stats(path, stats, budget)
        counters()
        stats.total_time = time.perf_counter() - t_start
        return PlanResult(success=True, error_code=int(PlanErrorCode.SUCCESS),
                          message=(f"path found: {iterations} iterations, {raw.shape[0]} raw nodes, "
                                   f"{smoothed.knot_indices.size} knots, {stats.path_length:.3f} m, "
                                   f"{trajectory.duration:.2f} s trajectory{clearance_note}"),
                          raw_path=raw, smoothed_path=path, trajectory=trajectory, margins=margins,
                          stats=stats, knots=knots, tree=snapshot)

    def _smooth_kwargs(self) -> dict[str, Any]:
        cfg = self.config
        return dict(rotation_mode=cfg.rotation_mode, angle_weight=cfg.angle_weight, check_step=cfg.check_step,
                    output_step=cfg.output_step, max_refinements=cfg.max_refinements,
                    do_shortcut=cfg.shortcut, do_spline=cfg.spline)

    def _optimized(self, smoothed: SmoothedPath, knots: NDArray[np.float64], vm: ValidityModel,
                   obj: Objective, stats: PlannerStats) -> tuple[SmoothedPath, NDArray[np.float64]]:
        """The optimizer's best candidate that passes the exact dense re-check, else the input."""
        cfg = self.config
        if self._proxy is None and ClearanceProxy.available(self.robot, self.scene):
            self._proxy = ClearanceProxy(self.robot, self.scene)
        opt = optimize_path(smoothed.poses, vm, obj, knots=knots, clearance=self._proxy or None,
                            length_slack=cfg.optimize_length_slack,
                            length_weight=cfg.optimize_length_weight, n_waypoints=cfg.optimize_waypoints,
                            probe_step=cfg.optimize_probe_step, max_iterations=cfg.optimize_max_iterations,
                            capacity_margin=cfg.optimize_capacity_margin, rotation_mode=cfg.rotation_mode,
                            angle_weight=cfg.angle_weight)
        stats.optimizer_iterations = opt.iterations
        kwargs = self._smooth_kwargs()
        kwargs.update(do_shortcut=False, max_refinements=0)
        for cand in opt.candidates:
            try:
                checked = smooth_path(cand, vm, **kwargs)
            except PostprocessError:
                continue
            if checked.linear_segments:      # the spline failed somewhere: not the optimized curve
                continue
            stats.optimized = True
            return checked, cand[checked.knot_indices]
        return smoothed, knots

    def _clearance_stats(self, path: NDArray[np.float64], stats: PlannerStats, budget: Budget) -> str:
        """Minimum clearances over every pose of the smoothed path, when the scene offers them
        (within the post-processing budget; a note for the message when it ran out)."""
        try:
            mins, done = path_clearances(self.scene, path, budget)
        except Exception:   # statistics only; a scene without distance queries still plans
            return ""
        for name, value in mins.items():
            setattr(stats, name, value)
        if 0 < done < path.shape[0]:
            return f" (clearance statistics over the first {done} of {path.shape[0]} poses: time budget)"
        return ""
