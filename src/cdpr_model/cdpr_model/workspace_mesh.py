"""The boundary of a sampled workspace: refined crossings, a watertight mesh, its volume and error.

* :func:`refine_crossings` — every fine grid edge across which the field changes sign gets
  its crossing located by ``steps`` steps of regula falsi on the field along the edge (each
  step one evaluation at the linear-interpolation point, safeguarded to [5 %, 95 %] of the
  bracket; then the root of the final bracket's chord); edges with a collision or singular
  end (the field is an indicator there) are bisected instead (midpoint of the final bracket).
  Each crossing keeps ``delta``, how far the last step moved it (bisection: half the final
  bracket) — the refinement's own estimate of the crossing's remaining error, an
  over-estimate for a smooth field (the error after a step is second order in the previous).
* :func:`mesh_of` — marching cubes (scikit-image) on the ±1 sign field padded by one layer of
  "outside" gives the topology (one vertex per sign-changing edge, closed by the padding);
  each vertex is then moved onto its edge's refined crossing, and the vertices on edges to
  the padding onto the box faces (the grid nodes are cell centres: the box faces lie half a
  cell beyond them), so the surface is the refined boundary truncated by the box. Moving
  vertices along their own edges keeps the mesh watertight (every edge shared by two faces).
* :func:`volume_of` — the enclosed volume (divergence theorem: Σ v0·(v1 × v2)/6).
* The error estimate of :func:`boundary` — ``|V_h − V_2h| / 3`` (the same construction on every
  other node, with the same refined crossings: the difference is the piecewise-planar error,
  second order in the cell size, so V_h's part of it is a third of the difference) plus
  ``Σ_v A_v δ_v`` (each vertex's last refinement move times a third of its faces' area).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

import numpy as np
from numpy.typing import NDArray

from .workspace_grid import Grid

Array = NDArray[np.float64]
IntArray = NDArray[np.intp]
BoolArray = NDArray[np.bool_]
PositionEvaluator = Callable[[Array], tuple[Array, BoolArray]]

#: A refined crossing stays this fraction of its edge away from the edge's nodes (distinct vertices).
_END_GAP = 1e-4
#: Regula falsi points stay within this fraction of the bracket's ends (no one-sided stagnation).
_SAFE = 0.05


@dataclass(frozen=True)
class Crossings:
    """Per axis: the sign-changing edges' lower nodes (linear indices into the real grid,
    sorted), the refined crossing's world coordinate along the axis, and its ``delta`` [m]."""

    lin: tuple[IntArray, IntArray, IntArray]
    coord: tuple[Array, Array, Array]
    delta: tuple[Array, Array, Array]
    evaluations: int

    @property
    def count(self) -> int:
        return int(sum(a.size for a in self.lin))


@dataclass(frozen=True)
class Mesh:
    """A triangle mesh in the base frame: ``vertices (V, 3)`` [m], ``faces (F, 3)`` (outward
    winding) and ``delta (V,)``, the refinement move of each vertex [m] (0 on the box faces)."""

    vertices: Array
    faces: IntArray
    delta: Array

    def face_areas(self) -> Array:
        v = self.vertices[self.faces]
        areas: Array = 0.5 * np.linalg.norm(np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]), axis=1)
        return areas

    @property
    def area(self) -> float:
        return float(self.face_areas().sum())


def refine_crossings(grid: Grid, field: Array, continuous: BoolArray, evaluate: PositionEvaluator,
                     steps: int = 1) -> Crossings:
    """Locate the crossing on every sign-changing edge of the real grid (module doc)."""
    inside = field >= 0.0
    lins: list[IntArray] = []
    los: list[IntArray] = []
    axes: list[IntArray] = []
    for ax in range(3):
        a = [slice(None)] * 3
        b = [slice(None)] * 3
        a[ax] = slice(0, -1)
        b[ax] = slice(1, None)
        idx = np.argwhere(inside[tuple(a)] != inside[tuple(b)]).astype(np.intp)
        los.append(idx)
        axes.append(np.full(idx.shape[0], ax, dtype=np.intp))
        lins.append(np.ravel_multi_index((idx[:, 0], idx[:, 1], idx[:, 2]), grid.shape).astype(np.intp))
    lo = np.concatenate(los) if los else np.zeros((0, 3), dtype=np.intp)
    ax_all = np.concatenate(axes)
    n = lo.shape[0]
    hi = lo.copy()
    hi[np.arange(n), ax_all] += 1
    t_lo, t_hi = tuple(lo.T), tuple(hi.T)
    fa, fb = field[t_lo].copy(), field[t_hi].copy()
    cont = continuous[t_lo] & continuous[t_hi]
    a_in = inside[t_lo]
    base = grid.positions(lo)
    h = grid.step[ax_all]
    ta, tb = np.zeros(n), np.ones(n)                       # bracket in edge fractions
    evals = 0

    def chord() -> Array:
        with np.errstate(divide="ignore", invalid="ignore"):
            t = ta + (tb - ta) * fa / (fa - fb)
        t = np.where(cont & np.isfinite(t), t, 0.5 * (ta + tb))
        out: Array = np.clip(t, ta, tb)
        return out

    prev = chord()
    delta: Array = 0.5 * h                                  # no refinement: half an edge
    for _ in range(max(int(steps), 0)):
        w = tb - ta
        x = np.where(cont, np.clip(prev, ta + _SAFE * w, tb - _SAFE * w), 0.5 * (ta + tb))
        pos = base.copy()
        pos[np.arange(n), ax_all] += x * h
        fx, cx = evaluate(pos) if n else (np.zeros(0), np.zeros(0, dtype=bool))
        evals += n
        same = (fx >= 0.0) == a_in
        ta, fa = np.where(same, x, ta), np.where(same, fx, fa)
        tb, fb = np.where(same, tb, x), np.where(same, fb, fx)
        cont = cont & cx
        cur = chord()
        delta = np.where(cont, np.abs(cur - prev), 0.5 * (tb - ta)) * h
        prev = cur
    t = np.clip(prev, _END_GAP, 1.0 - _END_GAP)
    coord = base[np.arange(n), ax_all] + t * h
    out_lin: list[IntArray] = []
    out_coord: list[Array] = []
    out_delta: list[Array] = []
    lin_all = np.concatenate(lins)
    for ax in range(3):
        sel = ax_all == ax
        order = np.argsort(lin_all[sel], kind="stable")
        out_lin.append(lin_all[sel][order])
        out_coord.append(coord[sel][order])
        out_delta.append(delta[sel][order])
    return Crossings((out_lin[0], out_lin[1], out_lin[2]), (out_coord[0], out_coord[1], out_coord[2]),
                     (out_delta[0], out_delta[1], out_delta[2]), evals)


def mesh_of(grid: Grid, inside: BoolArray, crossings: Crossings, stride: int = 1) -> Mesh:
    """The watertight boundary mesh of ``inside`` (real grid shape) on every ``stride``-th node
    (1: the fine grid; 2: the grid of twice the cell size, with the same crossings)."""
    from skimage.measure import marching_cubes as _mc
    marching_cubes: Any = _mc                              # (scikit-image is untyped)

    sub = inside[::stride, ::stride, ::stride]
    sign = np.pad(np.where(sub, 1.0, -1.0), 1, mode="constant", constant_values=-1.0)
    if not sub.any():
        return Mesh(np.zeros((0, 3)), np.zeros((0, 3), dtype=np.intp), np.zeros(0))
    verts, faces, _, _ = marching_cubes(sign, 0.0)
    v = verts.astype(np.float64)
    frac = v - np.floor(v)
    moving = np.abs(frac - 0.5) < 0.25                     # the vertex's edge axis: exactly one
    axis = np.argmax(moving, axis=1)
    rows = np.arange(v.shape[0])
    node = np.rint(v).astype(np.intp) - 1                  # real sub-grid indices of the other axes
    lower = np.floor(v[rows, axis]).astype(np.intp) - 1    # real sub-grid index of the lower end
    node[rows, axis] = lower
    shape_sub = np.array(sub.shape)
    pos = grid.lo + (node * stride + 0.5) * grid.step      # the other coordinates (fine node positions)
    delta = np.zeros(v.shape[0])
    at_lo = lower < 0
    at_hi = lower >= shape_sub[axis] - 1
    pos[rows[at_lo], axis[at_lo]] = grid.lo[axis[at_lo]]
    pos[rows[at_hi], axis[at_hi]] = grid.hi[axis[at_hi]]
    inner = ~(at_lo | at_hi)
    for ax in range(3):
        sel = np.flatnonzero(inner & (axis == ax))
        if sel.size == 0:
            continue
        fine = node[sel] * stride
        if stride > 1:                                     # the fine edge of the sub edge that changes sign
            nxt = fine.copy()
            nxt[:, ax] += 1
            same = inside[tuple(fine.T)] == inside[tuple(nxt.T)]
            fine[same, ax] += 1
            for _ in range(stride - 2):                    # (stride 2 needs one look; larger strides walk)
                nxt = fine.copy()
                nxt[:, ax] += 1
                same = inside[tuple(fine.T)] == inside[tuple(nxt.T)]
                fine[same, ax] += 1
        lin = np.ravel_multi_index((fine[:, 0], fine[:, 1], fine[:, 2]), grid.shape)
        k = np.searchsorted(crossings.lin[ax], lin)
        k = np.minimum(k, crossings.lin[ax].size - 1)
        ok = crossings.lin[ax][k] == lin
        if not ok.all():                                   # pragma: no cover - every change was refined
            raise RuntimeError("workspace mesh: a sign change without a refined crossing")
        pos[sel, ax] = crossings.coord[ax][k]
        delta[sel] = crossings.delta[ax][k]
    f = faces.astype(np.intp)
    mesh = Mesh(pos, f, delta)
    if volume_of(mesh) < 0.0:
        mesh = Mesh(pos, f[:, ::-1].copy(), delta)
    return mesh


def volume_of(mesh: Mesh) -> float:
    """Enclosed volume [m³] of a closed mesh (signed: positive for outward winding)."""
    if mesh.faces.shape[0] == 0:
        return 0.0
    v = mesh.vertices - mesh.vertices.mean(axis=0)        # better conditioned
    a, b, c = v[mesh.faces[:, 0]], v[mesh.faces[:, 1]], v[mesh.faces[:, 2]]
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


@dataclass(frozen=True)
class Boundary:
    """The refined boundary: the fine mesh, its volume and the error estimate's two parts."""

    mesh: Mesh
    coarse_mesh: Mesh
    volume: float
    coarse_volume: float
    chord_error: float
    crossing_error: float
    crossings: Crossings

    @property
    def error(self) -> float:
        return self.chord_error + self.crossing_error


def boundary(grid: Grid, field: Array, continuous: BoolArray, evaluate: PositionEvaluator, steps: int = 1
             ) -> Boundary:
    """Refined crossings, the fine and the twice-coarser mesh, the volume and its error (module doc)."""
    cr = refine_crossings(grid, field, continuous, evaluate, steps)
    inside = field >= 0.0
    fine = mesh_of(grid, inside, cr, 1)
    coarse = mesh_of(grid, inside, cr, 2)
    v1, v2 = volume_of(fine), volume_of(coarse)
    if fine.faces.shape[0]:
        third = np.zeros(fine.vertices.shape[0])
        np.add.at(third, fine.faces.ravel(), np.repeat(fine.face_areas() / 3.0, 3))
        crossing_err = float(third @ fine.delta)
    else:
        crossing_err = 0.0
    return Boundary(fine, coarse, v1, v2, abs(v1 - v2) / 3.0, crossing_err, cr)


def is_watertight(mesh: Mesh) -> bool:
    """Every edge shared by exactly two faces, consistently wound (trimesh's check)."""
    import trimesh
    if mesh.faces.shape[0] == 0:
        return False
    return bool(trimesh.Trimesh(mesh.vertices, mesh.faces, process=False).is_watertight)


def export_mesh(mesh: Mesh, path: str) -> None:
    """Write the mesh as STL or PLY (by the file's suffix; trimesh)."""
    import trimesh
    trimesh.Trimesh(mesh.vertices, mesh.faces, process=False).export(path)


__all__ = ["Boundary", "Crossings", "Mesh", "boundary", "export_mesh", "is_watertight", "mesh_of",
           "refine_crossings", "volume_of"]
