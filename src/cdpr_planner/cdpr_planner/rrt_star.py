"""AFG-RRT* (paper §IV, Algorithm 1) with margin-based costs, post-processing and timing.

One iteration (an *iteration* is one sample drawn, accepted or not, as in the paper's Table II):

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
    """Growable arrays of nodes: poses, parent, cost-to-come, margins, children lists.

    ``verified[k]``: the edge parent → k passed the motion validator (always True for the
    root and in eager mode). ``alive[k]`` is False once k was pruned (its edge, or one above
    it, failed a deferred motion check); pruned nodes are never reused.
    """

    _ARRAYS = ("poses", "parent", "cost", "capacity", "dexterity", "verified", "alive")

    def __init__(self, capacity: int = 1024):
        self.poses = np.empty((capacity, 7))
        self.parent = np.full(capacity, -1, dtype=np.int64)
        self.cost = np.empty(capacity)
        self.capacity = np.empty(capacity)
        self.dexterity = np.empty(capacity)
        self.verified = np.zeros(capacity, dtype=bool)
        self.alive = np.zeros(capacity, dtype=bool)
        self.children: list[list[int]] = []
        self.n = 0
        self.pruned = 0

    def _grow(self) -> None:
        cap = self.poses.shape[0] * 2
        for name in self._ARRAYS:
            old = getattr(self, name)
            new = np.zeros((cap,) + old.shape[1:], dtype=old.dtype)
            new[: self.n] = old[: self.n]
            setattr(self, name, new)

    def add(self, pose: NDArray[np.float64], parent: int, cost: float, cap: float, dex: float,
            verified: bool) -> int:
        if self.n == self.poses.shape[0]:
            self._grow()
        i = self.n
        self.poses[i] = pose
        self.parent[i] = parent
        self.cost[i] = cost
        self.capacity[i] = cap
        self.dexterity[i] = dex
        self.verified[i] = verified
        self.alive[i] = True
        self.children.append([])
        if parent >= 0:
            self.children[parent].append(i)
        self.n += 1
        return i

    def distances(self, pose: NDArray[np.float64], w: float) -> NDArray[np.float64]:
        """Pose-metric distance of every node to ``pose``; inf for pruned nodes."""
        d = pose_distance(self.poses[: self.n], pose, w)
        if self.pruned:
            d[~self.alive[: self.n]] = math.inf
        return d

    def reparent(self, node: int, new_parent: int, new_cost: float, verified: bool = True) -> None:
        old = int(self.parent[node])
        if old >= 0:
            self.children[old].remove(node)
        self.parent[node] = new_parent
        self.verified[node] = verified
        self.children[new_parent].append(node)
        delta = new_cost - self.cost[node]
        stack = [node]
        while stack:                      # propagate the cost change to the whole subtree
            k = stack.pop()
            self.cost[k] += delta
            stack.extend(self.children[k])

    def prune(self, node: int) -> None:
        """Remove ``node`` and its subtree (the edge into ``node`` is invalid)."""
        parent = int(self.parent[node])
        if parent >= 0:
            self.children[parent].remove(node)
        stack = [node]
        while stack:
            k = stack.pop()
            if self.alive[k]:
                self.alive[k] = False
                self.pruned += 1
            stack.extend(self.children[k])
            self.children[k] = []

    def path_to(self, node: int) -> list[int]:
        out = []
        while node >= 0:
            out.append(node)
            node = int(self.parent[node])
        return out[::-1]

    @property
    def size(self) -> int:
        return self.n - self.pruned

    def snapshot(self, goal: int, rewires: int) -> TreeSnapshot:
        """The live nodes, renumbered in insertion order (parents remapped)."""
        n = self.n
        keep = np.flatnonzero(self.alive[:n])
        new_index = np.full(n, -1, dtype=np.int64)
        new_index[keep] = np.arange(keep.size)
        par = self.parent[keep]
        parents = np.where(par >= 0, new_index[np.maximum(par, 0)], -1)
        g = int(new_index[goal]) if goal >= 0 else -1
        return TreeSnapshot(self.poses[keep].copy(), parents, self.cost[keep].copy(), g, rewires)


class _SampleQueue:
    """Valid X_rand candidates drawn and checked in batches (one collision + one margin call).

    The AFG law does not depend on the tree, so candidates can be drawn ahead; a seeded run
    stays reproducible because the draws happen in the same order whatever the timing.
    """

    def __init__(self, sampler: AfgSampler, vm: ValidityModel, batch: int, max_tries: int):
        self.sampler = sampler
        self.vm = vm
        self.batch = batch
        self.max_tries = max_tries
        self._rows: NDArray[np.float64] = np.empty((0, 7))
        self._next = 0
        self.drawn = 0

    def pop(self) -> NDArray[np.float64] | None:
        """The next valid sample, or None after ``max_tries`` candidates without one."""
        tries = 0
        while self._next >= self._rows.shape[0]:
            if tries >= self.max_tries:
                return None
            k = min(self.batch, self.max_tries - tries)
            cand = self.sampler.draw(k)
            tries += k
            self.drawn += k
            ok, _, _ = self.vm.check_states(cand)
            self._rows = cand[ok]
            self._next = 0
        row = self._rows[self._next]
        self._next += 1
        return row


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
    def _steer(self, tree: _Tree, x_rand: NDArray[np.float64]) -> tuple[int, NDArray[np.float64] | None]:
        """Step 2-3: X_nearest and X_new = Transition(X_nearest, X_rand) (None if X_rand is a node)."""
        cfg = self.config
        d_all = tree.distances(x_rand, cfg.angle_weight)
        nearest = int(np.argmin(d_all))
        dist = float(d_all[nearest])
        if dist <= 1e-12:
            return nearest, None
        frac = cfg.transition_ratio
        step = frac * dist
        if step < cfg.min_step:
            frac = min(1.0, cfg.min_step / dist)
        elif cfg.max_step and step > cfg.max_step:
            frac = cfg.max_step / dist
        return nearest, transition(tree.poses[nearest], x_rand, frac)

    def _search(self, start, goal, start_m, goal_m, vm: ValidityModel, obj: Objective,
                rng: np.random.Generator, time_limit: float, anytime: bool,
                progress: ProgressFn | None, should_stop: Callable[[], bool] | None):
        cfg = self.config
        w = cfg.angle_weight
        lazy = cfg.lazy_motion_checks
        tree = _Tree()
        tree.add(start, -1, 0.0, float(start_m[0]), float(start_m[1]), True)
        sampler = AfgSampler(vm.lo, vm.hi, goal, cfg, rng)
        queue = _SampleQueue(sampler, vm, cfg.sample_batch, cfg.sample_max_tries)
        goal_idx = -1
        rewires = 0
        iterations = 0
        t0 = time.perf_counter()
        next_progress = t0 + 0.5
        gc, gd = float(goal_m[0]), float(goal_m[1])

        def in_goal_region(pose: NDArray[np.float64]) -> bool:
            return (float(np.linalg.norm(pose[:3] - goal[:3])) < cfg.goal_tolerance
                    and float(rotation_angle(pose[3:], goal[3:])) < cfg.goal_angle_tolerance)

        pending: list[int] = []                # lazy mode: nodes whose edge is not motion-checked yet

        def verify(nodes: NDArray[np.int64]) -> None:
            """Lazy mode: motion-check the edges into ``nodes`` in one batch; prune the subtree
            below each edge that fails (the goal may go with it)."""
            nonlocal goal_idx
            todo = nodes[tree.alive[nodes] & ~tree.verified[nodes]]
            if todo.size == 0:
                return
            ok = vm.motions_valid(tree.poses[tree.parent[todo]], tree.poses[todo])
            tree.verified[todo[ok]] = True
            for k in todo[~ok]:
                if tree.alive[k]:
                    tree.prune(int(k))
            if goal_idx >= 0 and not tree.alive[goal_idx]:
                goal_idx = -1

        def try_goal(node: int) -> None:
            nonlocal goal_idx
            if node == goal_idx or not in_goal_region(tree.poses[node]):
                return
            _, _, (e,), _ = vm.star_edges(tree.poses[node][None], tree.capacity[node:node + 1],
                                          tree.dexterity[node:node + 1], goal)
            e.capacity[-1], e.dexterity[-1] = gc, gd
            e.margins_ok = bool(np.all(e.capacity >= vm.capacity_threshold))
            e.cost = obj.edge_cost(e.arc, e.capacity, e.dexterity)
            c = tree.cost[node] + e.cost
            if not e.margins_ok or (goal_idx >= 0 and c >= tree.cost[goal_idx]):
                return
            if lazy:
                # the path to the goal must be fully checked before it is accepted
                verify(np.asarray(tree.path_to(node), dtype=np.int64))
                if not tree.alive[node]:
                    return
            if not vm.edge_collision_free(e, tree.poses[node], goal):
                return
            if goal_idx < 0:
                goal_idx = tree.add(goal, node, c, gc, gd, True)
            else:
                tree.reparent(goal_idx, node, c, True)

        try_goal(0)
        while goal_idx < 0 or anytime:
            now = time.perf_counter()
            if iterations >= cfg.max_iterations or now - t0 >= time_limit:
                break
            if should_stop is not None and should_stop():
                break
            if progress is not None and now >= next_progress:
                next_progress = now + 0.5
                progress({"iterations": iterations, "tree_size": tree.size,
                          "best_cost": float(tree.cost[goal_idx]) if goal_idx >= 0 else math.inf,
                          "elapsed": now - t0})
            iterations += 1
            # 1. a valid X_rand (frame, collision, γC; drawn and checked in batches)
            x_rand = queue.pop()
            if x_rand is None:
                continue
            # 2-3. X_nearest, X_new; the frame is convex and both ends are inside, so X_new is too
            nearest, x_new = self._steer(tree, x_rand)
            if x_new is None or not vm.collision_free(x_new[None])[0]:
                continue
            # 4. neighbours; margins of X_new and of every candidate edge in one call
            d_new_all = tree.distances(x_new, w)
            near = np.flatnonzero(d_new_all <= cfg.neighbor_radius)
            cand = near if np.any(near == nearest) else np.append(near, nearest)
            c_new, d_new, evals, _ = vm.star_edges(tree.poses[cand], tree.capacity[cand],
                                                   tree.dexterity[cand], x_new)
            if c_new < vm.capacity_threshold:
                continue
            edges: dict[int, EdgeEval] = {}
            for j, e in zip(cand, evals):
                if e.margins_ok:
                    e.cost = obj.edge_cost(e.arc, e.capacity, e.dexterity)
                    edges[int(j)] = e
            if not edges:
                continue
            order = sorted((float(tree.cost[j] + e.cost), j) for j, e in edges.items())
            # choose parent: the cheapest candidate whose motion is valid (lazy: the cheapest)
            best_parent, best_cost = -1, math.inf
            if lazy:
                best_cost, best_parent = order[0]
            else:
                best_parent, best_cost = self._first_valid(vm, tree, edges, order, x_new)
                if best_parent < 0:
                    continue
            new = tree.add(x_new, best_parent, best_cost, c_new, d_new, not lazy)
            if lazy:
                pending.append(new)
            # 5. rewire the neighbours through X_new (the edge cost is symmetric). A rewire
            # replaces a checked edge, so in lazy mode X_new's own path is checked first and the
            # rewire motions in both modes (one batch): a goal path, once fully checked, stays so.
            rewire = [(best_cost + edges[k].cost, k) for k in map(int, near)
                      if k in edges and k != best_parent and k != 0
                      and best_cost + edges[k].cost < tree.cost[k]]
            if rewire and lazy:
                verify(np.asarray(tree.path_to(new), dtype=np.int64))
                if not tree.alive[new]:
                    rewire = []
            if rewire:
                ks = np.array([k for _, k in rewire])
                free = vm.motions_valid(np.repeat(x_new[None], ks.size, axis=0), tree.poses[ks])
                rewire = [r for r, f in zip(rewire, free) if f]
            for c, k in rewire:
                if c < tree.cost[k]:            # an earlier rewire in this loop may have lowered it
                    tree.reparent(k, new, c, True)
                    rewires += 1
            # 6. goal region
            try_goal(new)
            if lazy and len(pending) >= cfg.motion_check_batch:
                # a periodic batch keeps a bad edge from carrying a large subtree for long
                verify(np.asarray(pending, dtype=np.int64))
                pending.clear()
        elapsed = time.perf_counter() - t0
        if progress is not None:
            progress({"iterations": iterations, "tree_size": tree.size,
                      "best_cost": float(tree.cost[goal_idx]) if goal_idx >= 0 else math.inf,
                      "elapsed": elapsed, "done": True})
        return tree, goal_idx, iterations, rewires, elapsed

    @staticmethod
    def _first_valid(vm: ValidityModel, tree: _Tree, edges: dict[int, EdgeEval],
                     order: list[tuple[float, int]], x_new: NDArray[np.float64]) -> tuple[int, float]:
        """Eager mode: the cheapest parent whose motion to X_new is valid, checking the
        cheapest first and then the rest in one batch. ``(-1, inf)`` when none is."""
        c0, j0 = order[0]
        if vm.edge_collision_free(edges[j0], tree.poses[j0], x_new):
            return j0, c0
        rest = np.array([j for _, j in order[1:]], dtype=np.int64)
        if rest.size == 0:
            return -1, math.inf
        free = vm.motions_valid(tree.poses[rest], np.repeat(x_new[None], rest.size, axis=0))
        for (c, j), f in zip(order[1:], free):
            if f:
                return j, c
        return -1, math.inf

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

    def _clearance_stats(self, path: NDArray[np.float64], stats: PlannerStats, max_poses: int = 40) -> None:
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
