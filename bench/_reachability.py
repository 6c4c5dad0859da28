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

* :func:`build_lattice` / :func:`classify` — the same lattice built once for the whole frame
  (every node and every edge checked in vectorized batches), its connected components labelled
  by scipy and cached on disk; then each goal is classified by the component of the lattice
  nodes it joins (what ``bench_completeness`` uses: one build instead of one search per goal).
* :func:`yaw_scan` / :func:`yaw_cut` / :func:`yaw_separated` — yaws at which no position of a
  grid over the frame is a valid state; a turn that must cross one cannot be made with
  roll = pitch = 0 (evidence of disconnection independent of the lattice's position step).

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
                         capacity_threshold: float = 0.0, batch: int = 256,
                         yaw_max: float = math.pi, tension_margin: float | None = None) -> NDArray[np.float64]:
    """``(n, 7)`` goal poses: uniform position in the frame box and yaw in [−yaw_max, yaw_max)
    (default [−π, π)), kept when collision-free and wrench feasible — γC ≥ ``capacity_threshold``
    and, as the planner requires of an end point, held at rest by tensions in the timing's band
    [t_min + m, t_max − m] (``tension_margin`` m; None = the default planner's,
    ``PlannerConfig().tension_margins(robot)``; the planner refuses other goals up front with
    GOAL_NOT_WRENCH_FEASIBLE). Deterministic per ``seed`` (one batch drawn at a time)."""
    if tension_margin is None:
        from cdpr_planner import PlannerConfig
        tension_margin = PlannerConfig().tension_margins(robot)[0]
    rng = np.random.default_rng(seed)
    lo, hi = np.asarray(robot.frame_min, dtype=float), np.asarray(robot.frame_max, dtype=float)
    out: list[NDArray[np.float64]] = []
    count = 0
    for _ in range(10_000):
        if count >= n:
            break
        xyzw = np.column_stack([lo + rng.random((batch, 3)) * (hi - lo), rng.uniform(-yaw_max, yaw_max, batch)])
        poses = _poses(xyzw)
        ok = np.asarray(scene.state_valid(poses), dtype=bool)
        if ok.any():
            cap = np.asarray(robot.capacity_margin(poses[ok]), dtype=float)
            keep = poses[ok][cap >= capacity_threshold]
            keep = keep[rest_excess(robot, keep, tension_margin) <= 0] if keep.shape[0] else keep
            out.append(keep)
            count += keep.shape[0]
    if count < n:
        raise RuntimeError(f"only {count} valid goal poses found")
    return np.concatenate(out)[:n]


def _expand(L: Any, frontier: Any, parent: dict) -> tuple[Any, Any]:
    """The frontier's lattice edges to unvisited valid nodes whose motion is valid: ``(frm, to)``."""
    frm, to = L.neighbours(frontier)
    fresh = np.array([k not in parent for k in to.tolist()], dtype=bool)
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
    return frm, to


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

    def attach(self, pose: NDArray[np.float64], split: bool = False) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
        """Lattice nodes of the cell around ``pose`` (2×2×2 corners × the 2 nearest yaws) joined
        to it by a valid motion: their keys and the pose as an (x y z yaw) row. ``split``: a
        rejected motion is re-checked in pieces of at most ``res`` (see below)."""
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
        a = np.repeat(p[None], keys.size, axis=0)
        ok = self.edges_valid(a, tgt)
        if split and not ok.all():
            # the motion validator is conservative by a margin that grows with the motion's length:
            # at a contact (clearance of a fraction of a mm) the same motion is re-checked in pieces
            # of at most ``res`` (each piece: γC along it and the motion validator)
            for k in np.flatnonzero(~ok):
                n = int(max(1, math.ceil(float(np.linalg.norm(tgt[k, :3] - p[:3]) + self.w * abs(tgt[k, 3] - p[3]))
                                         / self.res - 1e-12)))
                pts = tgt[k][None] + np.linspace(0.0, 1.0, n + 1)[:, None] * (p - tgt[k])[None]   # node -> pose
                ok[k] = bool(np.all(self.edges_valid(pts[:-1], pts[1:])))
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
        frm, to = _expand(L, side["frontier"], side["parent"])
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


def segment_valid(vm: Any, a: NDArray[np.float64], b: NDArray[np.float64], split: bool = False) -> bool:
    """The straight motion a → b under the planner's own checks (a ``cdpr_planner.ValidityModel``):
    both ends inside the frame, the motion validator, and γC ≥ the threshold every
    ``edge_resolution`` along it (the dense check of an RRT* edge). ``split``: the motion
    validator checks the same motion in pieces of at most ``edge_resolution`` (what the planner's
    ``goal_tree`` mode does for a motion out of an end point at a contact,
    ``cdpr_planner.bidirectional.EndpointSplitValidity``)."""
    from cdpr_planner.transition import edge_fractions, interpolate
    ends = np.stack([a, b])
    if not bool(np.all(vm.inside_frame(ends))):
        return False
    fr, _ = edge_fractions(a, b, vm.edge_resolution, vm.angle_weight)
    pts = interpolate(a, b, fr)
    if split:
        if not bool(np.all(vm.motions_valid(pts[:-1], pts[1:]))):
            return False
    elif not bool(vm.motions_valid(a[None], b[None])[0]):
        return False
    cap, _ = vm.margins(pts)
    return bool(np.all(cap >= vm.capacity_threshold))


# ---------------------------------------------------------------------------------------------
# The whole lattice, labelled once: connected components of every valid lattice pose, cached.
# ---------------------------------------------------------------------------------------------

#: bump when the lattice construction changes (it is part of the cache key)
ORACLE_VERSION = 2


@dataclass
class LatticeGraph:
    """Every valid lattice pose of a scene and its connected components (one build, cached).

    ``valid``/``labels`` are indexed by the lattice key (x, y, z, yaw index in C order);
    ``labels[k]`` is the component of node ``k`` (−1 where invalid); ``edges (E, 2)`` are the
    valid lattice motions (each checked like a planner edge). ``meta`` holds the parameters,
    the work done and the cache key.
    """

    step: float
    yaw_step: float
    origin: NDArray[np.float64]
    shape: tuple[int, int, int, int]
    valid: NDArray[np.bool_]
    labels: NDArray[np.int32]
    edges: NDArray[np.int32]
    meta: dict

    @property
    def strides(self) -> NDArray[np.int64]:
        nx, ny, nz, a = self.shape
        return np.array([ny * nz * a, nz * a, a, 1], dtype=np.int64)

    def xyzw(self, keys: NDArray[np.int64]) -> NDArray[np.float64]:
        idx = np.empty((keys.size, 4), dtype=np.int64)
        r = np.asarray(keys, dtype=np.int64).copy()
        for c, s in enumerate(self.strides):
            idx[:, c], r = np.divmod(r, s)
        return np.column_stack([self.origin + idx[:, :3] * self.step, idx[:, 3] * self.yaw_step])

    def component_sizes(self) -> NDArray[np.int64]:
        return np.bincount(self.labels[self.labels >= 0])

    def describe(self, label: int) -> dict:
        """Size, position bounding box and yaw values of one component (the evidence)."""
        keys = np.flatnonzero(self.labels == label)
        p = self.xyzw(keys)
        yaws = np.unique(np.round(np.degrees(p[:, 3]))).astype(int)
        return {"label": int(label), "nodes": int(keys.size),
                "bbox": [p[:, :3].min(axis=0).round(2).tolist(), p[:, :3].max(axis=0).round(2).tolist()],
                "yaws_deg": [int(((y + 180) % 360) - 180) for y in yaws]}

    def graph(self):
        from scipy.sparse import coo_matrix
        n = self.valid.size
        e = self.edges
        return coo_matrix((np.ones(e.shape[0], dtype=np.int8), (e[:, 0], e[:, 1])), shape=(n, n)).tocsr()

    def chain(self, a: int, b: int) -> NDArray[np.int64]:
        """Lattice keys of a shortest (in edges) chain a -> b in one component."""
        from scipy.sparse.csgraph import breadth_first_order
        _, pred = breadth_first_order(self.graph(), a, directed=False, return_predecessors=True)
        out = [b]
        while out[-1] != a:
            p = int(pred[out[-1]])
            if p < 0:
                raise ValueError("the two nodes are not connected")
            out.append(p)
        return np.array(out[::-1], dtype=np.int64)


def _lattice_key(robot: Any, scene: Any, params: dict) -> str:
    import hashlib
    import json
    h = hashlib.sha256()
    for src in (getattr(robot, "source", ""), getattr(scene, "source", "")):
        try:
            h.update(open(src, "rb").read())
        except (OSError, TypeError):
            h.update(repr(src).encode())
    h.update(repr(scene.obstacles).encode())
    h.update(json.dumps(params, sort_keys=True).encode())
    h.update(str(ORACLE_VERSION).encode())
    return h.hexdigest()[:16]


def build_lattice(robot: Any, scene: Any, *, step: float = 0.1, yaw_step: float = math.pi / 4,
                  capacity_threshold: float = 0.0, edge_resolution: float = 0.01, angle_weight: float = 0.25,
                  batch: int = 4096, cache_dir: Any = None, log: Any = None) -> LatticeGraph:
    """All valid lattice poses, all valid lattice motions (6 axis + 2 yaw neighbours, checked in
    vectorized batches exactly like :func:`grid_reachability`'s) and their connected components
    (``scipy.sparse.csgraph``). With ``cache_dir``: loaded from / saved to
    ``cache_dir/lattice_<key>.npz``, the key hashing the robot and scene files, the parameters
    and :data:`ORACLE_VERSION`."""
    import time
    from pathlib import Path
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    params = dict(step=step, yaw_step=yaw_step, thr=capacity_threshold, res=edge_resolution, w=angle_weight)
    key = _lattice_key(robot, scene, params)
    path = Path(cache_dir) / f"lattice_{key}.npz" if cache_dir is not None else None
    if path is not None and path.exists():
        z = np.load(path, allow_pickle=False)
        import json
        meta = json.loads(str(z["meta"]))
        meta["cached"] = str(path)
        return LatticeGraph(step, float(z["yaw_step"]), z["origin"], tuple(int(v) for v in z["shape"]),
                            z["valid"], z["labels"], z["edges"], meta)
    t0, c0 = time.perf_counter(), time.process_time()
    L = _Lattice(robot, scene, step, yaw_step, capacity_threshold, edge_resolution, angle_weight)
    shape = (*(int(v) for v in L.shape), L.A)
    n = int(np.prod(shape))
    keys = np.arange(n, dtype=np.int64)
    idx = L.idx(keys)
    valid = np.zeros(n, dtype=bool)
    for s in range(0, n, 20_000):          # node validity: frame, collisions, γC
        sl = slice(s, min(n, s + 20_000))
        poses = _poses(L.xyzw(idx[sl]))
        ok = np.all((poses[:, :3] >= L.lo) & (poses[:, :3] <= L.hi), axis=1)
        if ok.any():
            ok[ok] = np.asarray(scene.state_valid(poses[ok]), dtype=bool)
        if ok.any():
            ok[ok] = np.asarray(robot.capacity_margin(poses[ok]), dtype=float) >= capacity_threshold
        valid[sl] = ok
    if log:
        log(f"lattice {shape}: {int(valid.sum())} valid nodes of {n} ({time.perf_counter() - t0:.0f} s)")
    found = []
    for c in range(4):                     # the + neighbour along each axis (yaw wraps around)
        j = idx.copy()
        if c < 3:
            j[:, c] += 1
            inside = j[:, c] < shape[c]
        else:
            j[:, 3] = (j[:, 3] + 1) % shape[3]
            inside = np.ones(n, dtype=bool)
        frm = keys[inside & valid]
        to = L.key(j[inside & valid])
        keep = valid[to]
        frm, to = frm[keep], to[keep]
        for s in range(0, frm.size, batch):
            f, t = frm[s:s + batch], to[s:s + batch]
            a, b = L.xyzw(L.idx(f)), L.xyzw(L.idx(t))
            b[:, 3] = a[:, 3] + (b[:, 3] - a[:, 3] + math.pi) % (2 * math.pi) - math.pi
            ok = L.edges_valid(a, b)
            found.append(np.column_stack([f[ok], t[ok]]).astype(np.int32))
        if log:
            log(f"  axis {c}: {frm.size} candidate motions, total checked {L.motions} "
                f"({time.perf_counter() - t0:.0f} s)")
    edges = np.concatenate(found) if found else np.zeros((0, 2), dtype=np.int32)
    g = coo_matrix((np.ones(edges.shape[0], dtype=np.int8), (edges[:, 0], edges[:, 1])), shape=(n, n))
    _, lab = connected_components(g, directed=False)
    labels = np.where(valid, lab, -1).astype(np.int32)
    # renumber valid components 0..K-1 by decreasing size
    u, inv, cnt = np.unique(labels[valid], return_inverse=True, return_counts=True)
    order = np.argsort(-cnt, kind="stable")
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)
    labels[valid] = rank[inv].astype(np.int32)
    meta = dict(params=params, key=key, nodes=n, valid_nodes=int(valid.sum()), motions=int(L.motions),
                valid_motions=int(edges.shape[0]), components=int(order.size),
                seconds=time.perf_counter() - t0, cpu_seconds=time.process_time() - c0, version=ORACLE_VERSION)
    out = LatticeGraph(step, L.yaw_step, L.origin, shape, valid, labels, edges, meta)
    if path is not None:
        import json
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".tmp.npz")
        np.savez_compressed(tmp, yaw_step=L.yaw_step, origin=L.origin, shape=np.array(shape), valid=valid,
                            labels=labels, edges=edges, meta=json.dumps(meta))
        tmp.replace(path)
    return out


def classify(robot: Any, scene: Any, lattice: LatticeGraph, start: NDArray[np.float64],
             goal: NDArray[np.float64], refine_nodes: int = 40_000) -> Reachability:
    """Is ``goal`` reachable from ``start``, by the labelled lattice? Both poses are joined to the
    valid lattice nodes of their cell by checked motions (``_Lattice.attach``);

    * ``reachable``: a goal node lies in a start node's component — the chain start → lattice
      chain → goal is returned (every link a checked motion): the failure is a planner defect;
    * ``disconnected``: the goal joins nodes of other components only — those components are
      closed (enumerated completely) without the start: evidence of disconnection at the
      lattice resolution (``component`` = their total size, ``bbox`` and yaws in ``note``);
    * a goal that joins no lattice node of its cell (too fine a feature for this lattice) is
      decided on finer local lattices around it (:func:`refine_goal`): ``reachable`` when a fine
      chain reaches a lattice node of the start's component, ``disconnected`` when the goal's
      fine local component closes first (a pocket);
    * ``undecided``: the start joins no lattice node, or the fine searches spent their budgets.
    """
    import time
    t0 = time.perf_counter()
    p = lattice.meta["params"]
    L = _Lattice(robot, scene, lattice.step, p["yaw_step"], p["thr"], p["res"], p["w"])
    L.valid.update(zip(np.flatnonzero(lattice.valid).tolist(), [True] * int(lattice.valid.sum())))
    ks, _ = L.attach(np.asarray(start, float))
    kg, _ = L.attach(np.asarray(goal, float))

    def res(verdict: str, **kw) -> Reachability:
        return Reachability(verdict, int(ks.size + kg.size), L.motions, time.perf_counter() - t0, **kw)

    if ks.size == 0:
        return res("undecided", side="start", note="the start pose joins no lattice node of its cell")
    ls = set(lattice.labels[ks].tolist())
    if kg.size == 0:
        # the goal is too close to a feature for this lattice: a finer local lattice around it
        r = refine_goal(robot, scene, lattice, ls, np.asarray(goal, float), max_nodes=refine_nodes)
        if r.verdict == "reachable":
            lab = int(lattice.labels[int(r.component)])
            a = int(ks[lattice.labels[ks] == lab][0])
            keys = lattice.chain(a, int(r.component))
            chain = np.concatenate([np.asarray(start, float)[None], _poses(lattice.xyzw(keys)), r.chain[::-1][1:]])
            return res("reachable", chain=chain, component=int(np.sum(lattice.labels == lab)),
                       note=f"{r.note}; then a lattice chain of {keys.size} nodes to the start")
        return res(r.verdict, component=r.component, side="goal", bbox=r.bbox, note=r.note)
    lg = set(lattice.labels[kg].tolist())
    common = ls & lg
    if common:
        lab = min(common)
        a = int(ks[lattice.labels[ks] == lab][0])
        b = int(kg[lattice.labels[kg] == lab][0])
        keys = lattice.chain(a, b)
        chain = np.concatenate([np.asarray(start, float)[None], _poses(lattice.xyzw(keys)),
                                np.asarray(goal, float)[None]])
        return res("reachable", chain=chain, component=int(np.sum(lattice.labels == lab)),
                   note=f"lattice chain of {keys.size} nodes in the start's component")
    desc = [lattice.describe(lab) for lab in sorted(lg)]
    start_desc = [lattice.describe(lab) for lab in sorted(ls)]
    lo = np.min([d["bbox"][0] for d in desc], axis=0).round(2).tolist()
    hi = np.max([d["bbox"][1] for d in desc], axis=0).round(2).tolist()
    yaws = sorted({y for d in desc for y in d["yaws_deg"]})
    return res("disconnected", component=int(sum(d["nodes"] for d in desc)), side="goal", bbox=[lo, hi],
               note=(f"goal joins {len(desc)} closed component(s) of {sum(d['nodes'] for d in desc)} nodes, "
                     f"yaws {yaws} deg; the start's component has {sum(d['nodes'] for d in start_desc)} nodes"))


def refine_goal(robot: Any, scene: Any, lattice: LatticeGraph, start_labels: set, goal: NDArray[np.float64], *,
                levels: tuple[tuple[int, int], ...] = ((2, 2), (2, 8), (4, 8)), max_nodes: int = 40_000) -> Reachability:
    """A goal that joins no node of ``lattice``: breadth-first search from the goal over a finer
    lattice (position step / f, yaw step / fa for (f, fa) in ``levels``, in turn; the same origin,
    so every ``lattice`` node is a fine node, and the same checks: γC every ``res``, the motion
    validator). ``reachable`` (``component`` = the ``lattice`` key met, ``chain`` = goal's fine
    chain reversed: goal first ... that node last) as soon as the search meets a valid
    ``lattice`` node labelled in ``start_labels``; ``disconnected`` when the goal's fine component
    closes without one (its size and bounding box are the evidence: a pocket at that resolution);
    ``undecided`` when every level spent ``max_nodes`` or the goal joins no fine node either."""
    import time
    t0 = time.perf_counter()
    p = lattice.meta["params"]
    notes = []
    nodes = motions = 0
    for f, fa in levels:
        L = _Lattice(robot, scene, lattice.step / f, p["yaw_step"] / fa, p["thr"], p["res"], p["w"])
        L.origin = np.asarray(lattice.origin, dtype=float).copy()
        L.shape = np.floor((L.hi - L.origin) / L.step + 1e-9).astype(int) + 1
        nx, ny, nz = (int(v) for v in L.shape)
        L.strides = np.array([ny * nz * L.A, nz * L.A, L.A, 1], dtype=np.int64)
        coarse_a = int(lattice.shape[3])
        fy = L.A // coarse_a

        def coarse_key(idx: NDArray[np.int64]) -> NDArray[np.int64]:
            """The ``lattice`` key of fine nodes (−1 where a fine node is not a lattice node)."""
            on = np.all(idx[:, :3] % f == 0, axis=1) & (idx[:, 3] % fy == 0)
            c = np.column_stack([idx[:, :3] // f, idx[:, 3] // fy])
            on &= np.all(c[:, :3] < np.asarray(lattice.shape[:3]), axis=1)
            out = np.full(idx.shape[0], -1, dtype=np.int64)
            out[on] = c[on] @ lattice.strides
            return out

        keys, gp = L.attach(goal, split=True)
        parent = {int(k): -1 for k in keys.tolist()}
        frontier = keys
        verdict = ""
        hit = -1
        while frontier.size:
            ck = coarse_key(L.idx(frontier))
            good = [(int(k), int(c)) for k, c in zip(frontier.tolist(), ck.tolist())
                    if c >= 0 and lattice.valid[c] and int(lattice.labels[c]) in start_labels]
            if good:
                hit, verdict = good[0][0], "reachable"
                break
            if len(parent) >= max_nodes:
                verdict = "budget"
                break
            frm, to = _expand(L, frontier, parent)
            new = []
            for a_, b_ in zip(frm.tolist(), to.tolist()):
                if b_ not in parent:
                    parent[b_] = a_
                    new.append(b_)
            frontier = np.array(new, dtype=np.int64)
        nodes += len(parent)
        motions += L.motions
        label = f"{L.step:g} m x {math.degrees(L.yaw_step):g} deg"
        if verdict == "reachable":
            part, k = [], hit
            while k != -1:
                part.append(k)
                k = parent[k]
            chain = np.concatenate([np.asarray(goal, float)[None], _poses(L.xyzw(L.idx(np.array(part[::-1]))))])
            ck = int(coarse_key(L.idx(np.array([hit])))[0])
            return Reachability("reachable", nodes, motions, time.perf_counter() - t0, component=ck, chain=chain,
                                note="; ".join(notes + [f"fine local lattice {label}: the goal reaches a lattice node "
                                                        f"of the start's component in {len(part)} fine nodes "
                                                        f"({len(parent)} visited)"]))
        if verdict == "budget":
            notes.append(f"fine local lattice {label}: budget of {max_nodes} nodes spent")
            continue
        if not parent:
            notes.append(f"fine local lattice {label}: the goal joins no node of its cell")
            continue
        xyz = L.xyzw(L.idx(np.fromiter(parent, dtype=np.int64)))[:, :3]
        bb = [xyz.min(axis=0).round(3).tolist(), xyz.max(axis=0).round(3).tolist()]
        return Reachability("disconnected", nodes, motions, time.perf_counter() - t0, component=len(parent),
                            side="goal", bbox=bb,
                            note="; ".join(notes + [f"fine local lattice {label}: the goal's component of "
                                                    f"{len(parent)} nodes (bbox {bb}) closes without the start's"]))
    return Reachability("undecided", nodes, motions, time.perf_counter() - t0,
                        note="the goal pose joins no lattice node of its cell; " + "; ".join(notes))


def rest_excess(robot: Any, poses: NDArray[np.float64], tension_margin: float) -> NDArray[np.float64]:
    """The timing's rest check (> 0 = not holdable in [t_min + margin, t_max − margin]): the
    planner's own, ``cdpr_planner.timing.rest_excess``."""
    from cdpr_planner.timing import rest_excess as _planner_rest_excess
    return _planner_rest_excess(robot, poses, tension_margin)


# ---------------------------------------------------------------------------------------------
# Yaw cuts: a yaw at which no position of the frame is valid separates the valid set
# ---------------------------------------------------------------------------------------------

@dataclass
class YawCut:
    """One yaw slice checked on a position grid: ``valid`` of ``positions`` grid positions are
    valid states (0 = an empty slice: no path keeps roll = pitch = 0 and crosses this yaw)."""

    yaw: float                       # [rad]
    grid_step: float                 # [m]
    positions: int
    valid: int
    pairs: dict                      # colliding pair classes at a sample of the positions
    seconds: float


def yaw_scan(robot: Any, scene: Any, yaws_deg: NDArray[np.float64], samples: int = 4000, seed: int = 0,
             capacity_threshold: float = 0.0) -> NDArray[np.int64]:
    """Valid states among ``samples`` random positions at each yaw [deg]: ``(len(yaws),)``."""
    rng = np.random.default_rng(seed)
    lo, hi = np.asarray(robot.frame_min, dtype=float), np.asarray(robot.frame_max, dtype=float)
    out = []
    for deg in np.asarray(yaws_deg, dtype=float):
        xyz = lo + rng.random((samples, 3)) * (hi - lo)
        p = _poses(np.column_stack([xyz, np.full(samples, math.radians(deg))]))
        ok = np.asarray(scene.state_valid(p), dtype=bool)
        if ok.any():
            ok[ok] = np.asarray(robot.capacity_margin(p[ok]), dtype=float) >= capacity_threshold
        out.append(int(ok.sum()))
    return np.array(out, dtype=np.int64)


def yaw_cut(robot: Any, scene: Any, yaw: float, grid_step: float = 0.03, capacity_threshold: float = 0.0,
            batch: int = 50_000, pair_samples: int = 200) -> YawCut:
    """Every position of a ``grid_step`` grid over the frame box at one ``yaw`` [rad]: how many
    are valid states (frame, collisions, γC), and which pair classes collide (on a sample)."""
    import time
    from collections import Counter
    t0 = time.perf_counter()
    lo, hi = np.asarray(robot.frame_min, dtype=float), np.asarray(robot.frame_max, dtype=float)
    axes = [np.arange(lo[c], hi[c] + 1e-9, grid_step) for c in range(3)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    valid = 0
    for s in range(0, grid.shape[0], batch):
        p = _poses(np.column_stack([grid[s:s + batch], np.full(min(batch, grid.shape[0] - s), yaw)]))
        ok = np.asarray(scene.state_valid(p), dtype=bool)
        if ok.any():
            ok[ok] = np.asarray(robot.capacity_margin(p[ok]), dtype=float) >= capacity_threshold
        valid += int(ok.sum())
    pairs: Counter = Counter()
    rng = np.random.default_rng(0)
    for i in rng.choice(grid.shape[0], size=min(pair_samples, grid.shape[0]), replace=False):
        pose = _poses(np.array([[*grid[i], yaw]]))
        hits = scene.collisions(pose)
        kinds = sorted({"/".join(sorted(("cable" if h.first.startswith("cable") else h.first.split("_")[0],
                                         "cable" if h.second.startswith("cable") else h.second.split("_")[0])))
                        for h in hits})
        pairs["+".join(kinds) if kinds else "none (γC < threshold)"] += 1
    return YawCut(float(yaw), grid_step, int(grid.shape[0]), valid, dict(pairs.most_common()), time.perf_counter() - t0)


def yaw_separated(yaw_a: float, yaw_b: float, cuts: list[float]) -> bool:
    """Whether every turn from ``yaw_a`` to ``yaw_b`` (either way round) crosses one of ``cuts``."""
    def between(a: float, b: float, c: float) -> bool:      # c on the counter-clockwise arc a -> b
        return 0.0 < (c - a) % (2 * math.pi) < (b - a) % (2 * math.pi)
    ccw = any(between(yaw_a, yaw_b, c) for c in cuts)
    cw = any(between(yaw_b, yaw_a, c) for c in cuts)
    return ccw and cw
