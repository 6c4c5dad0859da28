"""The AFG-RRT* search (paper §IV, Algorithm 1): the loop only searches.

One iteration (an *iteration* is one valid X_rand popped from the sample queue — or one round
of ``sample_max_tries`` candidates without a valid one — whether or not it adds a node: the loop
count of Algorithm 1, as in the paper's Table II), :meth:`RrtStarSearch.step`:

1. X_rand from the AFG sampler (or uniform), rejected until inside the frame, collision-free and
   γC ≥ threshold. The sampler does not depend on the tree, so candidates are drawn and checked
   ``sample_batch`` at a time (one collision call, one margin call) and queued (:class:`SampleQueue`);
2. X_nearest by the pose metric d = ‖Δp‖ + w·Δθ (over the tree arrays, :meth:`Tree.distances`);
3. X_new = Transition(X_nearest, X_rand, λ) (eqs. 12–13, :meth:`RrtStarSearch.steer`); steps
   shorter than ``min_step`` are stretched to it (never past X_rand) and longer than
   ``max_step`` shortened, because with λ = 0.05 a sample close to the tree would otherwise add
   millimetre steps that cost checks and nodes without exploring. X_new must be collision-free
   (one state check);
4. choose-parent among the neighbours within D_N (and X_nearest): γC/γD at X_new and along every
   candidate edge (``edge_resolution``) in ONE margin call
   (:meth:`~cdpr_planner.validity.ValidityModel.star_edges`); edges with γC < threshold anywhere
   are out; the parent is the candidate of least cost-to-come + motion cost under the objective;
5. rewire the neighbours through X_new when that lowers their cost (subtree costs updated,
   :meth:`RrtStarSearch.rewire`);
6. if X_new is in the goal region (‖Δp‖ < ε and Δθ < δ) connect it to the exact goal pose by a
   checked edge (:meth:`RrtStarSearch.try_goal`). First-solution mode stops there (the paper);
   anytime mode keeps improving until the time or iteration limit, and the goal node gets
   rewired like any other.

Motion (collision) checks of edges. ``lazy_motion_checks=False`` (Algorithm 1 literally): the
cheapest parent is motion-checked at insertion (then the others, in one batch, if it fails) and
the rewire edges in one batch. ``True`` (default): insertion edges are queued and motion-checked
``motion_check_batch`` at a time, and all unchecked edges of a path before the goal is joined
to it (:meth:`RrtStarSearch.verify`); an edge that fails prunes its subtree (those nodes are
dropped; nothing else changes). Rewires replace checked edges, so before one X_new's path is
checked and the rewire motions are checked in one batch (both modes): a goal path, once
accepted, stays fully checked. On the default scenario < 1 % of edges between valid states
fail, so this keeps the search of the eager mode while paying the motion validator's per-call
overhead once per batch. The returned raw path is always fully motion-checked.

Edge-cost screening (``edge_cost_screening: true``, default; not in the paper). Most of the
search's time is the margins of step 4's candidate edges (γC/γD every ``edge_resolution``), yet
an edge only matters if it could be the cheapest parent or rewire a neighbour. With an objective
of the built-in deficit form (:class:`~cdpr_planner.interfaces.DeficitCost`) and lazy motion
checks, every candidate first gets bounds on its cost: the two-point trapezoid of the deficit
rate at its ends (the node's cached margins and X_new's) ± ``edge_cost_slack``·L². Only the
candidates these bounds leave undecided get their margins (usually in the one margin call that
also gives X_new's): those whose lower bound does not exceed the best exact total, and the
neighbours the best parent could improve. The rest would lose both tests, so the tree is the
full star's: on ``icra2021`` seeds 1–100 of Table II's three planners and on the test worlds it
is bit-identical (``tests/unit/planner/test_edge_screening.py``), with ~40 % fewer margin
evaluations in the search. The bound is an estimate, not a proof: the two-point estimate
differed from the 1 cm trapezoid by at most 0.24·L² over 11,669 edges of ``icra2021`` (slack
1.0·L²: ×4). ``edge_cost_screening: false`` evaluates every candidate edge (Algorithm 1
literally, as before).

Every run stops at ``time_limit`` or ``max_iterations`` (or ``should_stop()``). All randomness
comes from one ``numpy.random.Generator`` seeded by the request: a seeded run is bit-for-bit
reproducible (the time limit only decides *when* to stop, never what is computed).

:class:`RrtStarSearch` holds the tree, the goal node, the edges still to motion-check and the
counters, so a reader (or a test) can drive the search one iteration at a time, OMPL-style
(``Planner::solve`` + a termination condition). The ``search`` stage
(:class:`cdpr_planner.stages.search.Search`) builds one per request; what runs before and
after it is the rest of :mod:`cdpr_planner.stages`.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np
from numpy.typing import NDArray

from .config import PlannerConfig
from .interfaces import Objective, Sampler
from .tree import Tree
from .validity import EdgeEval, ValidityModel

#: ``progress(info)`` with ``iterations``, ``tree_size``, ``solutions_found``, ``best_cost``, ``elapsed`` [s]
ProgressFn = Callable[[dict[str, Any]], None]


class SampleQueue:
    """Valid X_rand candidates drawn and checked in batches (one collision + one margin call).

    The AFG law does not depend on the tree, so candidates can be drawn ahead; a seeded run
    stays reproducible because the draws happen in the same order whatever the timing.
    """

    def __init__(self, sampler: Sampler, vm: ValidityModel, batch: int, max_tries: int):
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
            cand = np.asarray(self.sampler.draw(k), dtype=np.float64)
            tries += k
            self.drawn += k
            ok, _, _ = self.vm.check_states(cand)
            self._rows = cand[ok]
            self._next = 0
        row: NDArray[np.float64] = self._rows[self._next]
        self._next += 1
        return row


@dataclass
class SearchOutcome:
    """What :meth:`RrtStarSearch.run` returns."""

    tree: Tree
    goal_index: int          # -1 when the goal was not reached
    iterations: int
    rewires: int
    elapsed: float           # [s]
    solutions: int = 0       # times a better path to the goal was found


class RrtStarSearch:
    """One search: ``RrtStarSearch(cfg, vm, objective, sampler, start, goal, start_m, goal_m).run(...)``.

    ``start_m``/``goal_m`` = (γC, γD) at the end points (already checked valid). State:
    ``tree``, ``goal_index``, ``pending`` (lazy mode: nodes whose edge is not motion-checked
    yet), ``iterations``, ``rewires``.
    """

    def __init__(self, config: PlannerConfig, vm: ValidityModel, objective: Objective, sampler: Sampler,
                 start: NDArray[np.float64], goal: NDArray[np.float64],
                 start_m: tuple[float, float], goal_m: tuple[float, float]):
        self.cfg = config
        self.search_cfg = config.search
        self.angle_weight = config.space.angle_weight
        self.vm = vm
        self.obj = objective
        self.goal = goal
        self._goal_list = [float(v) for v in goal]
        self.goal_m = (float(goal_m[0]), float(goal_m[1]))
        self.lazy = config.search.lazy_motion_checks
        #: edge-cost screening (module doc): the objective's compiled cost, when it is on
        self._screen = (objective.compiled() if config.search.edge_cost_screening and self.lazy else None)
        self.backend = vm.backend
        self.tree = Tree(backend=self.backend)
        self.tree.add(start, -1, 0.0, float(start_m[0]), float(start_m[1]), True)
        self.queue = SampleQueue(sampler, vm, config.sampling.sample_batch, config.sampling.sample_max_tries)
        self.goal_index = -1
        self.pending: list[int] = []
        self.iterations = 0
        self.rewires = 0
        self.solutions = 0       # times run() saw the goal's cost improve (a first path counts)
        #: called after every iteration of :meth:`run` (e.g. :class:`cdpr_planner.bidirectional.GoalTreeConnect`)
        self.after_step: Callable[["RrtStarSearch"], None] | None = None

    # ------------------------------------------------------------------ pieces
    def in_goal_region(self, pose: NDArray[np.float64]) -> bool:
        """‖p − p_goal‖ < ε and the rotation angle to the goal's < δ (scalar math: one pose)."""
        cfg = self.search_cfg
        x, y, z, qx, qy, qz, qw = pose.tolist()
        gx, gy, gz, hx, hy, hz, hw = self._goal_list
        if not math.sqrt((x - gx) ** 2 + (y - gy) ** 2 + (z - gz) ** 2) < cfg.goal_tolerance:
            return False
        d = min(abs(qx * hx + qy * hy + qz * hz + qw * hw), 1.0)
        return 2.0 * math.acos(d) < cfg.goal_angle_tolerance

    def steer(self, x_rand: NDArray[np.float64]) -> tuple[int, NDArray[np.float64] | None]:
        """Step 2-3: X_nearest and X_new = Transition(X_nearest, X_rand) (None if X_rand is a node)."""
        cfg = self.search_cfg
        d_all = self.tree.distances(x_rand, self.angle_weight)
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
        return nearest, self.backend.transition(self.tree.poses[nearest], x_rand, frac)

    def verify(self, nodes: NDArray[np.int64]) -> None:
        """Lazy mode: motion-check the edges into ``nodes`` in one batch; prune the subtree
        below each edge that fails (the goal may go with it)."""
        tree = self.tree
        todo = nodes[tree.alive[nodes] & ~tree.verified[nodes]]
        if todo.size == 0:
            return
        ok = self.vm.motions_valid(tree.poses[tree.parent[todo]], tree.poses[todo])
        tree.verified[todo[ok]] = True
        for k in todo[~ok]:
            if tree.alive[k]:
                tree.prune(int(k))
        if self.goal_index >= 0 and not tree.alive[self.goal_index]:
            self.goal_index = -1

    def try_goal(self, node: int) -> None:
        """Step 6: join ``node`` to the exact goal when it is in the goal region and that
        improves the goal's cost (the path is fully motion-checked first)."""
        tree, vm, goal = self.tree, self.vm, self.goal
        if node == self.goal_index or not self.in_goal_region(tree.poses[node]):
            return
        gc, gd = self.goal_m
        _, _, (e,), _ = vm.star_edges(tree.poses[node][None], tree.capacity[node:node + 1],
                                      tree.dexterity[node:node + 1], goal, poses=True)
        e.capacity[-1], e.dexterity[-1] = gc, gd
        e.margins_ok = bool(np.all(e.capacity >= vm.capacity_threshold)) and e.band_ok   # band: validity.py
        assert e.poses is not None
        e.cost = self.obj.motion_cost(e.poses, e.arc, e.margins())
        c = tree.cost[node] + e.cost
        if not e.margins_ok or (self.goal_index >= 0 and c >= tree.cost[self.goal_index]):
            return
        if self.lazy:
            # the path to the goal must be fully checked before it is accepted
            self.verify(np.asarray(tree.path_to(node), dtype=np.int64))
            if not tree.alive[node]:
                return
        if not vm.edge_collision_free(e, tree.poses[node], goal):
            return
        if self.goal_index < 0:
            self.goal_index = tree.add(goal, node, c, gc, gd, True)
        else:
            tree.reparent(self.goal_index, node, c, True)

    def first_valid(self, edges: dict[int, EdgeEval], order: list[tuple[float, int]],
                    x_new: NDArray[np.float64]) -> tuple[int, float]:
        """Eager mode: the cheapest parent whose motion to X_new is valid, checking the
        cheapest first and then the rest in one batch. ``(-1, inf)`` when none is."""
        tree, vm = self.tree, self.vm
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

    def rewire(self, new: int, best_parent: int, best_cost: float, near: NDArray[np.int64],
               edges: dict[int, EdgeEval]) -> None:
        """Step 5: rewire the neighbours through X_new (the edge cost is symmetric). A rewire
        replaces a checked edge, so in lazy mode X_new's own path is checked first and the
        rewire motions in both modes (one batch): a goal path, once fully checked, stays so."""
        tree = self.tree
        x_new = tree.poses[new]
        todo = [(best_cost + edges[k].cost, k) for k in map(int, near)
                if k in edges and k != best_parent and k != 0
                and best_cost + edges[k].cost < tree.cost[k]]
        if todo and self.lazy:
            self.verify(np.asarray(tree.path_to(new), dtype=np.int64))
            if not tree.alive[new]:
                todo = []
        if todo:
            ks = np.array([k for _, k in todo])
            free = self.vm.motions_valid(np.repeat(x_new[None], ks.size, axis=0), tree.poses[ks])
            todo = [r for r, f in zip(todo, free) if f]
        for c, k in todo:
            if c < tree.cost[k]:            # an earlier rewire in this loop may have lowered it
                tree.reparent(k, new, c, True)
                self.rewires += 1

    def _screened_star(self, cand: NDArray[np.int64], near: NDArray[np.int64], d_new_all: NDArray[np.float64],
                       x_new: NDArray[np.float64], nearest: int
                       ) -> tuple[float, float, dict[int, EdgeEval]] | None:
        """Step 4 with edge-cost screening (``edge_cost_screening``, module doc): only the
        candidate edges whose cost could decide choose-parent or a rewire get their margins.

        Each candidate edge j → X_new (length L) gets bounds on its exact cost: the two-point
        trapezoid estimate from the margins at its ends (the node's cached ones, X_new's) ±
        ``edge_cost_slack``·L². The first margin call takes the candidates that the estimate with
        X_new's deficit rate *predicted* by X_nearest's could make decisive; it also gives X_new's
        margins, and further calls take every candidate the exact bounds leave undecided: one
        whose lower bound does not exceed the best exact total found (it could be the parent),
        or a neighbour that the best parent could improve (a rewire). The others lose both
        tests by their bounds, so the tree is the full star's. None: X_new is not valid."""
        tree, vm, dc = self.tree, self.vm, self._screen
        assert dc is not None
        gm, wc, wd, eta = dc.gamma_max, dc.capacity_weight, dc.dexterity_weight, dc.length_weight
        kappa = self.search_cfg.edge_cost_slack
        js: list[int] = cand.tolist()
        n = len(js)
        lengths = d_new_all[cand]
        ls: list[float] = lengths.tolist()
        cs: list[float] = tree.cost[cand].tolist()
        v_src = [max(gm - wc * c - wd * d, 0.0) for c, d in zip(tree.capacity[cand].tolist(),
                                                                   tree.dexterity[cand].tolist())]
        n_near = near.shape[0]                          # cand = near (+ X_nearest when outside D_N)
        rewirable = [i < n_near and j != 0 for i, j in enumerate(js)]
        done = [False] * n
        edges: dict[int, EdgeEval] = {}
        at = {j: i for i, j in enumerate(js)}
        c_new = d_new = math.nan
        first = True

        def bounds(v_new: float) -> tuple[list[float], float]:
            """Lower bounds of the edge costs for X_new's deficit rate ``v_new``, and the least
            upper bound of a total cost-to-come through a candidate."""
            lo, best = [], math.inf
            for c, length, v in zip(cs, ls, v_src):
                e = (0.5 * (v + v_new) + eta) * length
                s = kappa * length * length + 1e-9 * (1.0 + e)
                lo.append(e - s)
                best = min(best, c + e + s)
            return lo, best

        def undecided(lo: list[float], best: float) -> list[int]:
            """Candidates not evaluated yet that could be the parent (lower bound ≤ the best
            total) or be rewired through X_new reached at the best total."""
            return [i for i in range(n) if not done[i]
                    and (cs[i] + lo[i] <= best or (rewirable[i] and best + lo[i] < cs[i]))]

        # round 1: X_new's deficit rate predicted by X_nearest's, the least upper bound as the best
        lo, best = bounds(v_src[at[nearest]])
        todo = undecided(lo, best)
        while todo:
            idx = np.asarray(todo, dtype=np.int64)
            src = cand[idx]
            c_t, d_t, evals, _ = vm.star_edges(tree.poses[src], tree.capacity[src], tree.dexterity[src], x_new,
                                               objective=self.obj, lengths=lengths[idx])
            for i, e in zip(todo, evals):
                done[i] = True
                if e.margins_ok:
                    edges[js[i]] = e
            if first:
                first = False
                c_new, d_new = c_t, d_t
                if c_new < vm.capacity_threshold:
                    return None                 # the full star rejects X_new
                if not (math.isfinite(c_new) and math.isfinite(d_new)):
                    lo = [-math.inf] * n        # no bounds: every candidate gets its margins
                else:
                    lo = bounds(max(gm - wc * c_new - wd * d_new, 0.0))[0]
            best = min((cs[at[j]] + e.cost for j, e in edges.items()), default=math.inf)
            todo = undecided(lo, best)
        return c_new, d_new, edges

    # ------------------------------------------------------------------ one iteration
    def step(self) -> None:
        """One iteration of Algorithm 1 (one valid X_rand popped, or a failed sampling round)."""
        cfg, vm, tree = self.search_cfg, self.vm, self.tree
        self.iterations += 1
        # 1. a valid X_rand (frame, collision, γC; drawn and checked in batches)
        x_rand = self.queue.pop()
        if x_rand is None:
            return
        # 2-3. X_nearest, X_new; the frame is convex and both ends are inside, so X_new is too
        nearest, x_new = self.steer(x_rand)
        if x_new is None or not vm.collision_free(x_new[None])[0]:
            return
        # 4. neighbours; margins of X_new and of every candidate edge in one call
        d_new_all = tree.distances(x_new, self.angle_weight)
        near = np.flatnonzero(d_new_all <= cfg.neighbor_radius)
        cand = near if np.any(near == nearest) else np.append(near, nearest)
        if self._screen is None or cand.shape[0] < 2:      # screening cannot spare a single edge
            c_new, d_new, evals, _ = vm.star_edges(tree.poses[cand], tree.capacity[cand], tree.dexterity[cand],
                                                   x_new, objective=self.obj, lengths=d_new_all[cand])
            if c_new < vm.capacity_threshold:
                return
            edges = {int(j): e for j, e in zip(cand, evals) if e.margins_ok}   # costs filled in by star_edges
        else:
            screened = self._screened_star(cand, near, d_new_all, x_new, nearest)
            if screened is None:
                return
            c_new, d_new, edges = screened
        if not edges:
            return
        order = sorted((float(tree.cost[j] + e.cost), j) for j, e in edges.items())
        # choose parent: the cheapest candidate whose motion is valid (lazy: the cheapest)
        if self.lazy:
            best_cost, best_parent = order[0]
        else:
            best_parent, best_cost = self.first_valid(edges, order, x_new)
            if best_parent < 0:
                return
        new = tree.add(x_new, best_parent, best_cost, c_new, d_new, not self.lazy)
        if self.lazy:
            self.pending.append(new)
        # 5. rewire
        self.rewire(new, best_parent, best_cost, near, edges)
        # 6. goal region
        self.try_goal(new)
        if self.lazy and len(self.pending) >= cfg.motion_check_batch:
            # a periodic batch keeps a bad edge from carrying a large subtree for long
            self.verify(np.asarray(self.pending, dtype=np.int64))
            self.pending.clear()

    # ------------------------------------------------------------------ the loop
    def best_cost(self) -> float:
        return float(self.tree.cost[self.goal_index]) if self.goal_index >= 0 else math.inf

    def run(self, time_limit: float, anytime: bool, progress: ProgressFn | None = None,
            should_stop: Callable[[], bool] | None = None) -> SearchOutcome:
        """Grow the tree until a solution (``anytime``: until the limit), ``time_limit`` [s],
        ``max_iterations`` or ``should_stop()``. ``progress`` gets a dict about twice a second
        (:data:`ProgressFn`) and a last one with ``done: True``."""
        cfg = self.search_cfg
        t0 = time.perf_counter()
        next_progress = t0 + 0.5
        self.try_goal(0)
        best = self.best_cost()
        self.solutions += best < math.inf
        while self.goal_index < 0 or anytime:
            now = time.perf_counter()
            if self.iterations >= cfg.max_iterations or now - t0 >= time_limit:
                break
            if should_stop is not None and should_stop():
                break
            if progress is not None and now >= next_progress:
                next_progress = now + 0.5
                progress(self.progress_info(now - t0))
            self.step()
            if self.after_step is not None:
                self.after_step(self)
            cost = self.best_cost()
            self.solutions += cost < best
            best = cost
        elapsed = time.perf_counter() - t0
        if progress is not None:
            progress({**self.progress_info(elapsed), "done": True})
        return SearchOutcome(self.tree, self.goal_index, self.iterations, self.rewires, elapsed, self.solutions)

    def progress_info(self, elapsed: float) -> dict[str, Any]:
        """The search's progress now (the keys of :data:`ProgressFn`)."""
        return {"iterations": self.iterations, "tree_size": self.tree.size, "solutions_found": self.solutions,
                "best_cost": self.best_cost(), "elapsed": elapsed}
