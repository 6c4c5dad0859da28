"""The RRT* tree as growable arrays (poses, parents, costs, cached margins, children)."""
from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .backend import Backend, current
from .result import TreeSnapshot

__all__ = ["Tree"]


class Tree:
    """Growable arrays of nodes: poses, parent, cost-to-come, margins, children lists.

    ``verified[k]``: the edge parent → k passed the motion validator (always True for the
    root and in eager mode). ``alive[k]`` is False once k was pruned (its edge, or one above
    it, failed a deferred motion check); pruned nodes are never reused.
    """

    _ARRAYS = ("poses", "parent", "cost", "capacity", "dexterity", "verified", "alive")

    def __init__(self, capacity: int = 1024, backend: Backend | None = None):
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
        #: numba or numpy for :meth:`distances` (taken once, :mod:`cdpr_planner.backend`)
        self.backend: Backend = backend if backend is not None else current()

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
        return self.backend.pose_distances(self.poses, self.n, pose, w, self.alive)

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
        out: list[int] = []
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
