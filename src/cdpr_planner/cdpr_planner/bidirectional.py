"""Bidirectional growth for completeness (``goal_tree: true``; not in the paper).

The paper's AFG-RRT* grows one tree from the start. Where the goal sits at the end of a narrow
passage in position × yaw (``icra2021``: goal (0.3, 0.3, 2.6), yaw 0 is reached only through a
~0.1 m wide "chimney" at yaw 0), the start tree's steps toward AFG samples, whose yaw offsets are
spread over (−π, π), rarely line up with the passage, and the search stalls next to the goal.

:class:`GoalTreeConnect` adds a second :class:`~cdpr_planner.search.RrtStarSearch` rooted at the
goal — the same algorithm with start and goal swapped (its AFG centres on the start) — grown one
iteration after each iteration of the start tree (RRT-Connect's idea, Kuffner & LaValle 2000).
After each pair of iterations the newest node of each tree is joined, when within
``connect_distance`` (pose metric) of the other tree's nearest node, by a straight edge with the
planner's own checks (γC ≥ threshold every ``edge_resolution``, the motion validator). A join
grafts the goal tree's path (join node → … → goal) onto the start tree as verified nodes, with
their cost-to-come (the edge cost is symmetric), so the start tree now holds the exact goal and
everything after the search (anytime improvement, try_goal, post-processing and the dense
re-check) runs unchanged.

The hook in :class:`~cdpr_planner.search.RrtStarSearch` is ``after_step`` (called once per
iteration of :meth:`~cdpr_planner.search.RrtStarSearch.run`).

End points at a contact. The motion validator is conservative by up to ``motion_tolerance``
(a Lipschitz margin that grows with the motion's length), so a requested start or goal whose
clearance is within a few mm of the safety clearance (``icra2021`` query 30: cable/platform
clearance 0.2 mm) has every motion of a few cm rejected although the states along it are valid,
while 1 cm motions pass. With ``goal_tree`` both searches use :class:`EndpointSplitValidity`: a
rejected motion that starts or ends exactly at the start or the goal is re-checked as the same
motion (lerp + slerp is split exactly at its own fractions) in pieces of at most
``edge_resolution`` (motions up to ``max_step`` long); it is accepted when every piece is. Post-processing re-checks the path in
``check_step`` pieces anyway.
"""
from __future__ import annotations

import copy
from typing import cast

import numpy as np
from numpy.typing import NDArray

from cdpr_model.rotations import pose_motion

from .config import PlannerConfig
from .interfaces import Objective, Sampler
from .search import RrtStarSearch
from .transition import edge_fractions
from .validity import ValidityModel

__all__ = ["EndpointSplitValidity", "GoalTreeConnect"]


class EndpointSplitValidity(ValidityModel):
    """A :class:`ValidityModel` (same validators, same counters) whose motion check re-checks a
    rejected motion touching one of ``endpoints`` in pieces of at most ``piece`` (pose metric)."""

    endpoints: NDArray[np.float64]
    piece: float
    max_length: float

    @classmethod
    def wrap(cls, vm: ValidityModel, endpoints: NDArray[np.float64], piece: float,
             max_length: float = 0.3) -> "EndpointSplitValidity":
        out = cast(EndpointSplitValidity, copy.copy(vm))   # shares the validators and the Counters object
        out.__class__ = cls
        out.endpoints = np.asarray(endpoints, dtype=np.float64).reshape(-1, 7)
        out.piece = float(piece)
        out.max_length = float(max_length)
        return out

    def motions_valid(self, starts: NDArray[np.float64], ends: NDArray[np.float64]) -> NDArray[np.bool_]:
        ok = super().motions_valid(starts, ends)
        if ok.all():
            return ok
        touch = np.zeros(ok.shape[0], dtype=bool)
        for e in self.endpoints:
            touch |= np.all(starts == e, axis=1) | np.all(ends == e, axis=1)
        for k in np.flatnonzero(~ok & touch):
            fr, length = edge_fractions(starts[k], ends[k], self.piece, self.angle_weight)
            if fr.size <= 2 or length > self.max_length:
                continue
            pts = pose_motion(starts[k], ends[k], fr)
            ok[k] = bool(np.all(super().motions_valid(pts[:-1], pts[1:])))
        return ok


class GoalTreeConnect:
    """A goal-rooted tree grown alongside ``forward`` and joined to it (see the module doc).

    ``sampler`` draws the goal tree's candidates (its "goal" is the start). ``connects``: join
    attempts made; ``joined``: whether a join succeeded.
    """

    def __init__(self, forward: RrtStarSearch, config: PlannerConfig, vm: ValidityModel, objective: Objective,
                 sampler: Sampler, start_m: tuple[float, float], goal_m: tuple[float, float]):
        self.fw = forward
        self.cfg = config
        self.vm = vm
        self.obj = objective
        start = forward.tree.poses[0].copy()
        self.rev = RrtStarSearch(config, vm, objective, sampler, forward.goal.copy(), start, goal_m, start_m)
        self._seen = [1, 1]                # tree sizes (n) already offered for a join: forward, goal tree
        self.connects = 0
        self.joined = False

    # ------------------------------------------------------------------ the hook
    def __call__(self, fw: RrtStarSearch) -> None:
        """One goal-tree iteration, then join attempts (``after_step`` of the start tree)."""
        if fw.goal_index >= 0 and not fw.cfg.search.anytime:
            return
        rev = self.rev
        if rev.goal_index < 0:
            rev.step()
            if rev.goal_index >= 0:        # the goal tree reached the start region itself: graft once
                self._graft(0, int(rev.tree.parent[rev.goal_index]))
                return
        for which, (a, b) in enumerate(((fw, rev), (rev, fw))):
            n_a = a.tree.n
            if n_a > self._seen[which]:
                new = n_a - 1
                self._seen[which] = n_a
                if not a.tree.alive[new]:
                    continue
                m = self._join(a, new, b)
                if m >= 0:
                    if which == 0:
                        self._graft(new, m)
                    else:
                        self._graft(m, new)
                    if fw.goal_index >= 0:
                        return

    # ------------------------------------------------------------------ pieces
    def _join(self, a: RrtStarSearch, node: int, b: RrtStarSearch) -> int:
        """The nearest node of ``b`` that ``a``'s ``node`` joins by a valid straight edge, or −1."""
        cfg = self.cfg
        d = b.tree.distances(a.tree.poses[node], cfg.space.angle_weight)
        m = int(np.argmin(d))
        if not np.isfinite(d[m]) or d[m] > cfg.search.connect_distance:
            return -1
        self.connects += 1
        return m if self._edge_ok(a.tree.poses[node], b.tree.poses[m], a, node) else -1

    def _edge_ok(self, p: NDArray[np.float64], q: NDArray[np.float64], tree_of_p: RrtStarSearch, node: int) -> bool:
        t = tree_of_p.tree
        _, _, (e,), _ = self.vm.star_edges(p[None], t.capacity[node:node + 1], t.dexterity[node:node + 1], q)
        if not e.margins_ok:
            return False
        return bool(self.vm.motion_valid(p, q))

    def _graft(self, n: int, m: int) -> None:
        """Join start-tree node ``n`` to goal-tree node ``m`` (the edge n → m is valid): copy the
        goal tree's path m → … → goal onto the start tree (verified) and set its goal node."""
        fw, rev = self.fw, self.rev
        if fw.lazy:
            fw.verify(np.asarray(fw.tree.path_to(n), dtype=np.int64))
            rev.verify(np.asarray(rev.tree.path_to(m), dtype=np.int64))
            if not (fw.tree.alive[n] and rev.tree.alive[m]):
                return
        rt = rev.tree
        chain = rt.path_to(m)[::-1]                 # m, parent(m), ..., 0 (the goal)
        p = fw.tree.poses[n]
        _, _, (e,), _ = self.vm.star_edges(p[None], fw.tree.capacity[n:n + 1], fw.tree.dexterity[n:n + 1],
                                           rt.poses[m], poses=True)
        assert e.poses is not None
        cost = float(fw.tree.cost[n]) + self.obj.motion_cost(e.poses, e.arc, e.margins())
        total = cost + float(rt.cost[m])            # the goal tree's cost-to-come is the cost-to-goal
        if fw.goal_index >= 0 and total >= fw.tree.cost[fw.goal_index]:
            return
        prev = n
        for i, k in enumerate(chain):
            if i > 0:
                # the edge cost is symmetric: the goal tree's edge k -> chain[i-1] costs the difference
                cost += float(rt.cost[chain[i - 1]] - rt.cost[k])
            last = k == 0
            if last and fw.goal_index >= 0:
                fw.tree.reparent(fw.goal_index, prev, cost, True)
                break
            prev = fw.tree.add(rt.poses[k], prev, cost, float(rt.capacity[k]), float(rt.dexterity[k]), True)
            if last:
                fw.goal_index = prev
        self.joined = True
