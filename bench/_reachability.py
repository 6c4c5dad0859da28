"""Completeness queries and an independent reachability answer for them (bench_completeness).

* :func:`completeness_queries` — ``n`` goal poses drawn from a seed over the whole frame
  (position uniform in the frame box, yaw uniform in [−π, π)), kept when collision-free
  (``Scene.state_valid``) and wrench feasible (γC ≥ threshold): the query set.
* :func:`grid_reachability` — "is this goal reachable from the start?" answered without the
  planner: a lattice of poses (positions every ``step`` m over the frame × yaw every
  ``yaw_step`` rad) whose nodes are valid states (frame, ``Scene.state_valid``, γC ≥ threshold)
  and whose edges (the 6 axis neighbours and the 2 yaw neighbours) are valid motions: the
  scene's motion validator (``Scene.motion_valid_batch``) plus γC ≥ threshold every
  ``edge_resolution`` along the edge — exactly the checks a planner's edge gets. The exact
  start and goal are joined to lattice nodes of their cell by checked motions. A bidirectional
  breadth-first search from both ends, one batched layer at a time:

  - ``reachable`` — the two searches met: a chain of checked motions start → goal exists (a
    constructive proof; the chain is returned), so a planner failure is a planner defect;
  - ``disconnected`` — one side's connected component was enumerated completely without
    meeting the other: at this resolution the goal is cut off (the component's size and the
    bounding box of its positions are returned as the evidence);
  - ``undecided`` — the node budget ran out first.

Straight lattice edges are lerp (position) or a pure yaw turn (|Δyaw| < π): the same motion model
as the planner's edges (lerp + shortest slerp), so their samples are computed in (x, y, z, yaw).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray


def _yaw_q(yaw: NDArray[np.float64]) -> NDArray[np.float64]:
    yaw = np.asarray(yaw, dtype=float)
    out = np.zeros(yaw.shape + (4,))
    out[..., 2] = np.sin(yaw / 2)
    out[..., 3] = np.cos(yaw / 2)
    return out


def _poses(xyzw: NDArray[np.float64]) -> NDArray[np.float64]:
    """(N, 4) x y z yaw -> (N, 7) poses."""
    return np.concatenate([xyzw[:, :3], _yaw_q(xyzw[:, 3])], axis=1)


def _yaw_of(pose: NDArray[np.float64]) -> float:
    return 2.0 * math.atan2(float(pose[5]), float(pose[6]))


def completeness_queries(robot: Any, scene: Any, n: int = 100, seed: int = 12, *,
                         capacity_threshold: float = 0.0, batch: int = 256) -> NDArray[np.float64]:
    """``(n, 7)`` goal poses: uniform position in the frame box and yaw in [−π, π), kept when
    collision-free and wrench feasible; deterministic per ``seed`` (one batch drawn at a time)."""
    rng = np.random.default_rng(seed)
    lo, hi = np.asarray(robot.frame_min, dtype=float), np.asarray(robot.frame_max, dtype=float)
    out: list[NDArray[np.float64]] = []
    count = 0
    for _ in range(10_000):
        if count >= n:
            break
        xyzw = np.column_stack([lo + rng.random((batch, 3)) * (hi - lo), rng.uniform(-math.pi, math.pi, batch)])
        poses = _poses(xyzw)
        ok = np.asarray(scene.state_valid(poses), dtype=bool)
        if ok.any():
            cap = np.asarray(robot.capacity_margin(poses[ok]), dtype=float)
            keep = poses[ok][cap >= capacity_threshold]
            out.append(keep)
            count += keep.shape[0]
    if count < n:
        raise RuntimeError(f"only {count} valid goal poses found")
    return np.concatenate(out)[:n]


@dataclass
class Reachability:
    verdict: str                     # reachable | disconnected | undecided
    nodes: int                       # lattice nodes visited (both sides)
    motions: int                     # lattice edges motion-checked
    seconds: float
    component: int = 0               # disconnected: size of the enumerated component
    side: str = ""                   # disconnected: which side's component ("start" or "goal")
    bbox: list = field(default_factory=list)   # its positions' bounding box [[x y z]min, max]
    chain: NDArray[np.float64] | None = None   # reachable: poses start -> ... -> goal
    note: str = ""


class _Lattice:
    def __init__(self, robot, scene, step: float, yaw_step: float, thr: float, res: float, w: float):
        self.robot, self.scene = robot, scene
        lo, hi = np.asarray(robot.frame_min, dtype=float), np.asarray(robot.frame_max, dtype=float)
        self.origin = lo + 0.5 * ((hi - lo) - np.floor((hi - lo) / step) * step)
        self.shape = (np.floor((hi - lo) / step).astype(int) + 1)
        self.step, self.A = step, int(round(2 * math.pi / yaw_step))
        self.yaw_step = 2 * math.pi / self.A
        self.thr, self.res, self.w = thr, res, w
        self.lo, self.hi = lo, hi
        self.valid: dict[int, bool] = {}
        self.motions = 0
        nx, ny, nz = (int(v) for v in self.shape)
        self.strides = np.array([ny * nz * self.A, nz * self.A, self.A, 1], dtype=np.int64)

    def key(self, idx: NDArray[np.int64]) -> NDArray[np.int64]:
        return idx @ self.strides

    def idx(self, keys: NDArray[np.int64]) -> NDArray[np.int64]:
        out = np.empty((keys.size, 4), dtype=np.int64)
        r = keys.copy()
        for c in range(4):
            out[:, c], r = np.divmod(r, self.strides[c])
        return out

    def xyzw(self, idx: NDArray[np.int64]) -> NDArray[np.float64]:
        return np.column_stack([self.origin + idx[:, :3] * self.step, idx[:, 3] * self.yaw_step])

    def node_valid(self, keys: NDArray[np.int64]) -> NDArray[np.bool_]:
        todo = np.array([k for k in keys.tolist() if k not in self.valid], dtype=np.int64)
        if todo.size:
            poses = _poses(self.xyzw(self.idx(todo)))
            inside = np.all((poses[:, :3] >= self.lo) & (poses[:, :3] <= self.hi), axis=1)
            ok = inside.copy()
            if ok.any():
                ok[ok] = np.asarray(self.scene.state_valid(poses[ok]), dtype=bool)
            if ok.any():
                ok[ok] = np.asarray(self.robot.capacity_margin(poses[ok]), dtype=float) >= self.thr
            self.valid.update(zip(todo.tolist(), ok.tolist()))
        return np.array([self.valid[k] for k in keys.tolist()], dtype=bool)

    def edges_valid(self, a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.bool_]:
        """(x y z yaw) rows a[k] -> b[k] (|Δyaw| < π): γC along (every res) and the motion validator."""
        m = a.shape[0]
        if m == 0:
            return np.zeros(0, dtype=bool)
        self.motions += m
        length = np.linalg.norm(b[:, :3] - a[:, :3], axis=1) + self.w * np.abs(b[:, 3] - a[:, 3])
        n = int(max(1, math.ceil(float(length.max()) / self.res - 1e-12)))
        t = np.linspace(0.0, 1.0, n + 1)[1:-1]
        ok = np.ones(m, dtype=bool)
        if t.size:
            pts = a[:, None, :] + t[None, :, None] * (b - a)[:, None, :]
            cap = np.asarray(self.robot.capacity_margin(_poses(pts.reshape(-1, 4))), dtype=float).reshape(m, -1)
            ok &= np.all(cap >= self.thr, axis=1)
        if ok.any():
            pa, pb = _poses(a[ok]), _poses(b[ok])
            ok[ok] = np.asarray(self.scene.motion_valid_batch(pa, pb), dtype=bool)
        return ok

    def neighbours(self, keys: NDArray[np.int64]) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """(from_key, to_key) pairs of the 8 lattice neighbours inside the grid."""
        idx = self.idx(keys)
        frm, to = [], []
        for c in range(3):
            for d in (-1, 1):
                j = idx.copy()
                j[:, c] += d
                inside = (j[:, c] >= 0) & (j[:, c] < self.shape[c])
                frm.append(keys[inside])
                to.append(self.key(j[inside]))
        for d in (-1, 1):
            j = idx.copy()
            j[:, 3] = (j[:, 3] + d) % self.A
            frm.append(keys)
            to.append(self.key(j))
        return np.concatenate(frm), np.concatenate(to)

    def attach(self, pose: NDArray[np.float64]) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
        """Lattice nodes of the cell around ``pose`` (2×2×2 corners × the 2 nearest yaws) joined
        to it by a valid motion: their keys and the pose as an (x y z yaw) row."""
        p = np.array([*pose[:3], _yaw_of(pose)])
        base = np.floor((p[:3] - self.origin) / self.step).astype(int)
        a0 = int(math.floor(p[3] / self.yaw_step))
        cands = []
        for dx in (0, 1):
            for dy in (0, 1):
                for dz in (0, 1):
                    for da in (0, 1):
                        ijk = base + (dx, dy, dz)
                        if np.all(ijk >= 0) and np.all(ijk < self.shape):
                            cands.append([*ijk, (a0 + da) % self.A])
        if not cands:
            return np.zeros(0, dtype=np.int64), p
        idx = np.array(cands, dtype=np.int64)
        keys = self.key(idx)
        okn = self.node_valid(keys)
        keys, idx = keys[okn], idx[okn]
        tgt = self.xyzw(idx)
        # the yaw of the lattice node as the nearest equivalent of the pose's yaw (|Δyaw| < π)
        tgt[:, 3] = p[3] + (tgt[:, 3] - p[3] + math.pi) % (2 * math.pi) - math.pi
        ok = self.edges_valid(np.repeat(p[None], keys.size, axis=0), tgt)
        return keys[ok], p


def grid_reachability(robot: Any, scene: Any, start: NDArray[np.float64], goal: NDArray[np.float64], *,
                      step: float = 0.1, yaw_step: float = math.pi / 4, capacity_threshold: float = 0.0,
                      edge_resolution: float = 0.01, angle_weight: float = 0.25,
                      max_nodes: int = 400_000) -> Reachability:
    """Bidirectional lattice search start ↔ goal (see the module doc). Bounded by ``max_nodes``."""
    import time
    t0 = time.perf_counter()
    L = _Lattice(robot, scene, step, yaw_step, capacity_threshold, edge_resolution, angle_weight)
    sides = {}
    for name, pose in (("start", start), ("goal", goal)):
        keys, _ = L.attach(np.asarray(pose, dtype=float))
        sides[name] = {"parent": {int(k): -1 for k in keys.tolist()}, "frontier": keys}
    def result(verdict: str, **kw) -> Reachability:
        n = len(sides["start"]["parent"]) + len(sides["goal"]["parent"])
        return Reachability(verdict, n, L.motions, time.perf_counter() - t0, **kw)

    def bbox(par: dict) -> list:
        xyz = L.xyzw(L.idx(np.fromiter(par, dtype=np.int64)))[:, :3]
        return [xyz.min(axis=0).round(3).tolist(), xyz.max(axis=0).round(3).tolist()]

    for name in ("start", "goal"):
        if sides[name]["frontier"].size == 0:
            return result("disconnected", component=0, side=name,
                          note=f"the {name} pose joins no lattice node of its cell")
    common = set(sides["start"]["parent"]) & set(sides["goal"]["parent"])
    while not common:
        if len(sides["start"]["parent"]) + len(sides["goal"]["parent"]) >= max_nodes:
            return result("undecided", note=f"node budget {max_nodes} spent")
        # grow the side with the smaller frontier (a small enclosed component finishes fast)
        name = min(("start", "goal"), key=lambda s: sides[s]["frontier"].size)
        side, other = sides[name], sides["goal" if name == "start" else "start"]
        frm, to = L.neighbours(side["frontier"])
        fresh = np.array([k not in side["parent"] for k in to.tolist()], dtype=bool)
        frm, to = frm[fresh], to[fresh]
        if to.size:
            okn = L.node_valid(to)
            frm, to = frm[okn], to[okn]
        if to.size:
            a, b = L.xyzw(L.idx(frm)), L.xyzw(L.idx(to))
            # yaw neighbours across the ±π seam: keep |Δyaw| < π
            b[:, 3] = a[:, 3] + (b[:, 3] - a[:, 3] + math.pi) % (2 * math.pi) - math.pi
            ok = L.edges_valid(a, b)
            frm, to = frm[ok], to[ok]
        new = []
        for f, t in zip(frm.tolist(), to.tolist()):
            if t not in side["parent"]:
                side["parent"][t] = f
                new.append(t)
        side["frontier"] = np.array(new, dtype=np.int64)
        if not new:
            return result("disconnected", component=len(side["parent"]), side=name, bbox=bbox(side["parent"]),
                          note=f"the {name} side's lattice component ({len(side['parent'])} nodes) is closed")
        common = set(new) & set(other["parent"])
    meet = next(iter(common))
    chain_keys = []
    for par, rev in ((sides["start"]["parent"], True), (sides["goal"]["parent"], False)):
        k, part = meet, []
        while k != -1:
            part.append(k)
            k = par[k]
        chain_keys.append(part[::-1] if rev else part[1:])
    keys = np.array(chain_keys[0] + chain_keys[1], dtype=np.int64)
    chain = np.concatenate([np.asarray(start, float)[None], _poses(L.xyzw(L.idx(keys))), np.asarray(goal, float)[None]])
    return result("reachable", chain=chain, note=f"lattice chain of {keys.size} nodes")


def segment_valid(vm: Any, a: NDArray[np.float64], b: NDArray[np.float64]) -> bool:
    """The straight motion a → b under the planner's own checks (a ``cdpr_planner.ValidityModel``):
    both ends inside the frame, the motion validator, and γC ≥ the threshold every
    ``edge_resolution`` along it (the dense check of an RRT* edge)."""
    from cdpr_planner.transition import edge_fractions, interpolate
    ends = np.stack([a, b])
    if not bool(np.all(vm.inside_frame(ends))):
        return False
    if not bool(vm.motions_valid(a[None], b[None])[0]):
        return False
    fr, _ = edge_fractions(a, b, vm.edge_resolution, vm.angle_weight)
    cap, _ = vm.margins(interpolate(a, b, fr))
    return bool(np.all(cap >= vm.capacity_threshold))
