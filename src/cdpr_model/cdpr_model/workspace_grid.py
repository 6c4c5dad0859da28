"""Adaptive sampling of a workspace field on a regular grid (an octree over the grid's nodes).

The field is ``f(p) = γC(p) − threshold`` (combined over an orientation set; see
:mod:`cdpr_model.workspace`): the workspace is ``{p : f(p) ≥ 0}``. The grid has nodes at the
centres of cells of size ``h`` tiling a box (node i of axis a at ``lo_a + (i + ½) h_a``), so
node values stand for their voxel and the box faces lie half a cell beyond the outer nodes.

Sampling, coarse to fine (:func:`sample_field`):

1. every node of the coarsest level (spacing ``2^L`` cells) is evaluated;
2. a cell of level l (its 8 corners known) is subdivided — the 19 new nodes of its 8 children
   evaluated — when it is *uncertain*: its corners differ in sign, or its smallest |f| is
   within ``near`` times the spread of its corner values (the boundary may pass between the
   corners), unless the Lipschitz bound certifies it (below); other cells are *final* and their
   interior filled by trilinear interpolation of the corners (same sign: no boundary there);
3. a consistency pass: wherever the filled fine field changes sign across a grid edge with an
   interpolated end, the final cell holding that end is evaluated at every node; repeated
   until every sign change of the fine field lies between two evaluated nodes.

What this can miss: a component of the workspace (or of its complement) that lies wholly
inside a final coarse cell and touches none of the evaluated nodes — features thinner than
the coarsest cell that the ``near`` test does not flag. ``coarse_levels`` bounds the cell size.

Certified cells (:class:`LipschitzBound`). For a fixed orientation R, the task wrench is fixed
and Z(p) = {W(p) t : t ∈ [t_min, t_max]^m} moves with p. Let g(p) = min over unit n of
``h_Z(p)(n) − n·w_e`` (h_Z the support function): g is the signed distance of w_e to ∂Z when w_e
is inside (equal to HSM's γC there) and −dist(w_e, Z) outside, where HSM's γC = −(largest facet
violation) ≥ g. g is 1-Lipschitz in the Hausdorff distance of Z, and
``|h_Z(p)(n) − h_Z(q)(n)| ≤ Σ_i t_max ‖w_i(p) − w_i(q)‖`` (t_min ≥ 0), with
``‖w_i(p) − w_i(q)‖ ≤ ‖u_i(p) − u_i(q)‖ √(1 + ‖b_i‖²/r²)`` (the moment row is (R b_i) × u_i / r)
and ``‖u_i(p) − u_i(q)‖ ≤ ‖p − q‖ / min l_i`` on the segment (the unit vector of v has
derivative norm ≤ 1/‖v‖). So over a cell of half-diagonal ρ whose centre c has cable lengths
l_i(c) > ρ, g is L-Lipschitz with ``L = t_max Σ_i √(1 + ‖b_i‖²/r²) / (l_i(c) − ρ)``, and every
point of the cell is within ρ of a corner. Hence: min over corners of γC − thr ≥ max(Lρ, −thr)
proves γC ≥ thr on the whole cell (at the corners γC ≥ 0, so γC = g there, and γC ≥ g
everywhere); for thr ≥ 0, max over corners of γC − thr + Lρ < 0 proves γC < thr on the whole
cell (γC ≥ 0 ⇒ γC = g < thr). A subset of rows (task or planar wrench space) only shrinks
‖Δw_i‖. For an orientation set the bound is taken per orientation (total: the min of the fields,
inclusion: the max; the same two inequalities hold with the largest L). Not valid with exit
pulleys (the leaving point moves) and, for "inside", with obstacles (the collision-free set is
not bounded this way): then no cell is certified (inside), or only outside.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]
IntArray = NDArray[np.intp]
BoolArray = NDArray[np.bool_]

#: Evaluates the field at fine node indices ``(k, 3)``: values ``(k,)`` and whether each value
#: is the continuous wrench field (False: a collision or a singular pose set it).
Evaluator = Callable[[IntArray], tuple[Array, BoolArray]]
#: Lipschitz constants ``(k,)`` of cells of half-diagonal ``rho`` centred at positions ``(k, 3)``.
LipschitzFn = Callable[[Array, float], Array]

_CORNERS = [(a, b, c) for a in (0, 1) for b in (0, 1) for c in (0, 1)]


@dataclass(frozen=True)
class Grid:
    """Cell-centred nodes over the box [lo, hi]: ``shape`` real nodes per axis, cell ``step``
    per axis (≤ the requested resolution: the box is tiled exactly), and the node array
    extended (``ext_shape``) to a multiple of 2^levels plus one beyond the box, for the octree."""

    lo: Array
    hi: Array
    step: Array
    shape: tuple[int, int, int]
    levels: int
    ext_shape: tuple[int, int, int]

    @classmethod
    def over(cls, lo: Array, hi: Array, resolution: float, levels: int) -> "Grid":
        lo = np.asarray(lo, dtype=np.float64)
        hi = np.asarray(hi, dtype=np.float64)
        n = np.maximum(np.ceil((hi - lo) / resolution - 1e-9).astype(int), 1)
        s = 2 ** levels
        ext = s * np.ceil(np.maximum(n - 1, 1) / s).astype(int) + 1
        return cls(lo, hi, (hi - lo) / n, (int(n[0]), int(n[1]), int(n[2])), int(levels),
                   (int(ext[0]), int(ext[1]), int(ext[2])))

    @property
    def nodes(self) -> int:
        return int(np.prod(self.shape))

    @property
    def cell_volume(self) -> float:
        return float(np.prod(self.step))

    def positions(self, idx: IntArray) -> Array:
        """World positions of node indices ``(k, 3)`` (any index, also beyond the box)."""
        pos: Array = self.lo + (np.asarray(idx, dtype=np.float64) + 0.5) * self.step
        return pos


@dataclass
class Sampled:
    """The sampled field: fine node values (``values``, over ``grid.ext_shape``; interpolated
    where not ``known``), which values are continuous, the final cells of each level
    (``final[l]``, l ≥ 1: cells of 2^l fine cells kept whole), the certified cells and counts."""

    grid: Grid
    values: Array
    known: BoolArray
    continuous: BoolArray
    final: dict[int, BoolArray]
    evaluations: int = 0
    consistency_passes: int = 0
    certified_inside: float = 0.0          # m³ (clipped to the box)
    certified_outside: float = 0.0
    certified_cells: dict[str, int] = field(default_factory=dict)
    #: the certified cells as boxes: lower and upper corners ``(k, 3)`` [m] (between the cells'
    #: corner nodes) and whether each is inside (True) or outside
    certified_boxes: tuple[Array, Array, BoolArray] = field(
        default_factory=lambda: (np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0, dtype=bool)))

    def crop(self) -> tuple[Array, BoolArray, BoolArray]:
        """Field, known and continuous flags on the real nodes (the box)."""
        n0, n1, n2 = self.grid.shape
        return (self.values[:n0, :n1, :n2], self.known[:n0, :n1, :n2], self.continuous[:n0, :n1, :n2])


def _unique_nodes(nodes: IntArray, shape: tuple[int, int, int]) -> IntArray:
    """Unique rows of node indices ``(k, 3)`` (by linear index: far cheaper than unique rows)."""
    lin = np.unique(np.ravel_multi_index((nodes[:, 0], nodes[:, 1], nodes[:, 2]), shape))
    return np.stack(np.unravel_index(lin, shape), axis=1).astype(np.intp)


def _level_nodes(grid: Grid, level: int) -> IntArray:
    s = 2 ** level
    axes = [np.arange(0, e, s) for e in grid.ext_shape]
    mesh = np.meshgrid(*axes, indexing="ij")
    return np.stack([m.ravel() for m in mesh], axis=1).astype(np.intp)


def _cells_shape(grid: Grid, level: int) -> tuple[int, int, int]:
    s = 2 ** level
    e = grid.ext_shape
    return ((e[0] - 1) // s, (e[1] - 1) // s, (e[2] - 1) // s)


def _corner_views(values: Array) -> list[Array]:
    """The 8 corner arrays (cells shape) of a level's node array."""
    c0, c1, c2 = (d - 1 for d in values.shape)
    return [values[a:a + c0, b:b + c1, c:c + c2] for a, b, c in _CORNERS]


def _upsample(a: Array) -> Array:
    """Linear upsampling by 2 on every axis: (n0, n1, n2) → (2n0 − 1, 2n1 − 1, 2n2 − 1)."""
    for ax in range(3):
        n = a.shape[ax]
        shape = list(a.shape)
        shape[ax] = 2 * n - 1
        out = np.empty(shape)
        even = [slice(None)] * 3
        odd = [slice(None)] * 3
        even[ax] = slice(0, None, 2)
        odd[ax] = slice(1, None, 2)
        out[tuple(even)] = a
        lo = [slice(None)] * 3
        hi = [slice(None)] * 3
        lo[ax] = slice(0, n - 1)
        hi[ax] = slice(1, n)
        out[tuple(odd)] = 0.5 * (a[tuple(lo)] + a[tuple(hi)])
        a = out
    return a


def _fill(s: Sampled) -> None:
    """Fill the unknown fine nodes by the level-to-level linear upsampling (trilinear inside
    each final cell), keeping every evaluated value."""
    grid = s.grid
    L = grid.levels
    st = 2 ** L
    cur = s.values[::st, ::st, ::st].copy()
    for level in range(L, 0, -1):
        step = 2 ** (level - 1)
        up = _upsample(cur)
        sub = (slice(None, None, step),) * 3
        known = s.known[sub]
        cur = np.where(known, s.values[sub], up)
    s.values[...] = np.where(s.known, s.values, cur)


def _box_overlap(grid: Grid, level: int, cells: IntArray) -> Array:
    """Volume [m³] of cells ``(k, 3)`` of a level (between their corner nodes) inside the box."""
    s = 2 ** level
    lo = grid.lo + (cells * s + 0.5) * grid.step
    hi = lo + s * grid.step
    ext = np.clip(np.minimum(hi, grid.hi) - np.maximum(lo, grid.lo), 0.0, None)
    vol: Array = np.prod(ext, axis=1)
    return vol


def _certify(grid: Grid, level: int, cmin: Array, cmax: Array, cells: IntArray, lipschitz: LipschitzFn | None,
             threshold: float, inside_ok: bool) -> tuple[BoolArray, BoolArray]:
    """Which of the given cells of a level are certified inside / outside (see the module doc)."""
    k = cells.shape[0]
    none = np.zeros(k, dtype=bool)
    if lipschitz is None or k == 0:
        return none, none.copy()
    s = 2 ** level
    rho = 0.5 * float(np.linalg.norm(s * grid.step))
    centre = grid.lo + (cells * s + 0.5 + 0.5 * s) * grid.step
    lip = lipschitz(centre, rho)
    bound = lip * rho
    inside = (cmin >= np.maximum(bound, -threshold)) & np.isfinite(bound) if inside_ok else none
    outside = (cmax + bound < 0.0) & np.isfinite(bound) if threshold >= 0.0 else none.copy()
    return inside, outside


def sample_field(grid: Grid, evaluate: Evaluator, *, near: float = 0.25, lipschitz: LipschitzFn | None = None,
                 threshold: float = 0.0, certify_inside: bool = True, max_passes: int = 200) -> Sampled:
    """Sample ``evaluate`` adaptively on ``grid`` (module doc); the result's field is filled."""
    ext = grid.ext_shape
    s = Sampled(grid, np.zeros(ext), np.zeros(ext, dtype=bool), np.ones(ext, dtype=bool), {})

    def run(idx: IntArray) -> None:
        if idx.shape[0] == 0:
            return
        vals, cont = evaluate(idx)
        i, j, k = idx[:, 0], idx[:, 1], idx[:, 2]
        s.values[i, j, k] = vals
        s.continuous[i, j, k] = cont
        s.known[i, j, k] = True
        s.evaluations += int(idx.shape[0])

    L = grid.levels
    run(_level_nodes(grid, L))
    active = np.ones(_cells_shape(grid, L), dtype=bool)
    cert_in = 0.0
    cert_out = 0.0
    counts = {"inside": 0, "outside": 0}
    boxes: list[tuple[Array, Array, BoolArray]] = []

    def store(level: int, cells: IntArray, ins: BoolArray, outs: BoolArray) -> None:
        sel = ins | outs
        if sel.any():
            lo = grid.lo + (cells[sel] * 2 ** level + 0.5) * grid.step
            boxes.append((lo, lo + 2 ** level * grid.step, ins[sel]))
    for level in range(L, 0, -1):
        st = 2 ** level
        vals = s.values[::st, ::st, ::st]
        corners = _corner_views(vals)
        cmin = np.minimum.reduce(corners)
        cmax = np.maximum.reduce(corners)
        mixed = (cmin < 0.0) & (cmax >= 0.0)
        nearest = np.where(cmin >= 0.0, cmin, -cmax)                    # min |f| of a one-signed cell
        near_zero = nearest < near * (cmax - cmin)
        uncertain = active & (mixed | near_zero)
        idx = np.argwhere(uncertain)
        if idx.shape[0] and lipschitz is not None:
            ins, outs = _certify(grid, level, cmin[uncertain], cmax[uncertain], idx, lipschitz, threshold,
                                 certify_inside)
            keep = ~(ins | outs)
            uncertain[tuple(idx[~keep].T)] = False
        s.final[level] = active & ~uncertain
        if uncertain.any():                               # the 27 nodes of each subdivided cell
            half = st // 2
            c0, c1, c2 = uncertain.shape
            mark = np.zeros((2 * c0 + 1, 2 * c1 + 1, 2 * c2 + 1), dtype=bool)
            for a in range(3):
                for b in range(3):
                    for c in range(3):
                        mark[a:a + 2 * c0:2, b:b + 2 * c1:2, c:c + 2 * c2:2] |= uncertain
            sub_known = s.known[::half, ::half, ::half]
            fresh = np.argwhere(mark & ~sub_known).astype(np.intp) * half
            run(fresh)
        active = np.repeat(np.repeat(np.repeat(uncertain, 2, axis=0), 2, axis=1), 2, axis=2)
    _fill(s)
    # consistency: every sign change of the fine field between two evaluated nodes
    for _ in range(max_passes):
        bad = _unsupported_changes(s)
        if bad.shape[0] == 0:
            break
        s.consistency_passes += 1
        todo: list[IntArray] = []
        for level in range(1, L + 1):
            st = 2 ** level
            fin = s.final[level]
            cells = np.minimum(bad // st, np.array(fin.shape) - 1)
            hit = fin[cells[:, 0], cells[:, 1], cells[:, 2]]
            if not hit.any():
                continue
            cells = _unique_nodes(cells[hit], fin.shape)
            fin[cells[:, 0], cells[:, 1], cells[:, 2]] = False
            off = np.stack(np.meshgrid(*[np.arange(st + 1)] * 3, indexing="ij"), axis=-1).reshape(-1, 3)
            nodes = (cells[:, None, :] * st + off[None, :, :]).reshape(-1, 3)
            todo.append(nodes)
            bad = bad[~hit]
            if bad.shape[0] == 0:
                break
        if bad.shape[0]:                                   # ends not in a final cell: evaluate them
            todo.append(bad)
        nodes = _unique_nodes(np.concatenate(todo), ext)
        run(nodes[~s.known[nodes[:, 0], nodes[:, 1], nodes[:, 2]]])
        _fill(s)
    # certification of the final cells (and of the fine cells outside them)
    covered = np.zeros(_cells_shape(grid, 0), dtype=bool)
    for level in range(1, L + 1):
        st = 2 ** level
        fin = s.final[level]
        cells = np.argwhere(fin)
        if cells.shape[0] == 0:
            continue
        vals = s.values[::st, ::st, ::st]
        corners = _corner_views(vals)
        cmin = np.minimum.reduce(corners)[fin]
        cmax = np.maximum.reduce(corners)[fin]
        ins, outs = _certify(grid, level, cmin, cmax, cells, lipschitz, threshold, certify_inside)
        store(level, cells, ins, outs)
        vol = _box_overlap(grid, level, cells)
        cert_in += float(vol[ins].sum())
        cert_out += float(vol[outs].sum())
        counts["inside"] += int(ins.sum())
        counts["outside"] += int(outs.sum())
        up = np.repeat(np.repeat(np.repeat(fin, st, axis=0), st, axis=1), st, axis=2)
        covered |= up
    fine = np.argwhere(~covered) if lipschitz is not None else np.zeros((0, 3), dtype=np.intp)
    if fine.shape[0]:
        for lo in range(0, fine.shape[0], 500_000):
            cells = fine[lo:lo + 500_000]
            vals = np.stack([s.values[cells[:, 0] + a, cells[:, 1] + b, cells[:, 2] + c] for a, b, c in _CORNERS])
            ins, outs = _certify(grid, 0, vals.min(axis=0), vals.max(axis=0), cells, lipschitz, threshold,
                                 certify_inside)
            store(0, cells, ins, outs)
            vol = _box_overlap(grid, 0, cells)
            cert_in += float(vol[ins].sum())
            cert_out += float(vol[outs].sum())
            counts["inside"] += int(ins.sum())
            counts["outside"] += int(outs.sum())
    s.certified_inside, s.certified_outside, s.certified_cells = cert_in, cert_out, counts
    if boxes:
        s.certified_boxes = (np.concatenate([b[0] for b in boxes]), np.concatenate([b[1] for b in boxes]),
                             np.concatenate([b[2] for b in boxes]))
    return s


def _unsupported_changes(s: Sampled) -> IntArray:
    """Fine nodes (unique, not evaluated) at an end of a grid edge across which the filled
    field changes sign (inside: f ≥ 0)."""
    inside = s.values >= 0.0
    out: list[IntArray] = []
    for ax in range(3):
        a = [slice(None)] * 3
        b = [slice(None)] * 3
        a[ax] = slice(0, -1)
        b[ax] = slice(1, None)
        change = inside[tuple(a)] != inside[tuple(b)]
        lo_unknown = change & ~s.known[tuple(a)]
        hi_unknown = change & ~s.known[tuple(b)]
        if lo_unknown.any():
            out.append(np.argwhere(lo_unknown))
        if hi_unknown.any():
            idx = np.argwhere(hi_unknown)
            idx[:, ax] += 1
            out.append(idx)
    if not out:
        return np.zeros((0, 3), dtype=np.intp)
    shape = (int(s.values.shape[0]), int(s.values.shape[1]), int(s.values.shape[2]))
    return _unique_nodes(np.concatenate(out), shape)


def plain_field(grid: Grid, evaluate: Evaluator, chunk: int = 1_000_000) -> tuple[Array, BoolArray]:
    """Every real node of ``grid`` evaluated (the brute-force grid, no octree): field and flags."""
    n = grid.shape
    idx = np.stack(np.meshgrid(*[np.arange(k) for k in n], indexing="ij"), axis=-1).reshape(-1, 3).astype(np.intp)
    vals = np.empty(idx.shape[0])
    cont = np.empty(idx.shape[0], dtype=bool)
    for lo in range(0, idx.shape[0], chunk):
        v, c = evaluate(idx[lo:lo + chunk])
        vals[lo:lo + chunk], cont[lo:lo + chunk] = v, c
    return vals.reshape(n), cont.reshape(n)


__all__ = ["Evaluator", "Grid", "LipschitzFn", "Sampled", "plain_field", "sample_field"]
