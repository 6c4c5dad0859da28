"""Workspaces of a CDPR in 3-D: wrench-feasible, collision-free and orientation workspaces,
with a volume, its error estimate, a watertight boundary mesh, a PNG view and a JSON summary.

Definitions (positions p of the platform's reference point P over a box, by default the
robot's frame box; γC the capacity margin, raw [N], of :mod:`cdpr_model.margins`):

* **wrench-feasible workspace** at the orientation R: ``{p : γC(p, R) ≥ threshold}`` for the
  task wrench set (:class:`TaskWrenches`: the platform's weight, an extra load mass at P, and
  an external wrench box, all as vertices of a polytope; γC is the worst vertex) in the
  wrench space ``full`` (6-D) or ``task`` (fx, fy, fz, mz); threshold 0: the task wrenches can
  be balanced with tensions in [t_min, t_max]; threshold > 0: with that margin [N] to spare.
* **∩ a scenario** (``scene``): also collision-free (:meth:`cdpr_model.Scene.state_valid`:
  cables, platform, obstacles, floor and frame at that pose).
* **total orientation workspace** of a set of orientations (:class:`Orientations`): the
  positions where *every* orientation of the set is feasible, ``min_R γC(p, R) ≥ threshold``;
  **inclusion orientation workspace**: where *at least one* is, ``max_R γC ≥ threshold``. The
  set is sampled (yaw values over a range, times tilts of a given angle about evenly spread
  horizontal axes, and no tilt); the result is that of the samples (between two sampled
  orientations the total workspace may be slightly smaller).

Computation (:func:`compute_workspace`): γC − threshold on a grid of cell-centred nodes,
sampled coarse to fine (:mod:`cdpr_model.workspace_grid`: an octree that evaluates only the
cells where the boundary may pass; the batched margins kernel, one call per batch of nodes),
the crossings of the boundary on the fine grid edges refined by regula falsi, the mesh by
marching cubes moved onto the refined crossings, the volume with its error estimate from the
refinement (:mod:`cdpr_model.workspace_mesh`), and, from a Lipschitz bound on γC over a cell
(proved in :mod:`cdpr_model.workspace_grid`), the cells certified fully inside or outside:
their volumes bound the true volume from both sides (rigorously, for the sampled orientations).
"""
from __future__ import annotations

import itertools
import json
import math
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import margins as _margins
from .errors import CdprError, SingularPoseError
from .margins import task_rows
from .robot import RobotModel
from .rotations import quaternion_multiply, rotation_matrices, yaw_quaternion
from .workspace_grid import Grid, Sampled, plain_field, sample_field
from .workspace_mesh import Boundary, Mesh, boundary, export_mesh, is_watertight
from .wrench_model import MIN_CABLE_LENGTH, WrenchModel

Array = NDArray[np.float64]
IntArray = NDArray[np.intp]
BoolArray = NDArray[np.bool_]

#: Orientation modes: one orientation, every one of a set, at least one of a set.
MODES = ("fixed", "total", "inclusion")
#: Default limit on the fine grid's node count (memory: ~30 bytes a node).
MAX_NODES = 40_000_000


class WorkspaceError(CdprError):
    """A workspace request that cannot be computed (bad argument, grid too fine, planar robot)."""

    code = "BAD_WORKSPACE"


@dataclass(frozen=True)
class Orientations:
    """The platform orientations of a workspace: ``quaternions (K, 4)`` (x, y, z, w) and how
    they combine (``mode``: fixed = one orientation, total = all, inclusion = at least one),
    with the parameters they were built from (for the summary)."""

    mode: str
    quaternions: Array
    description: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        q = np.asarray(self.quaternions, dtype=np.float64).reshape(-1, 4)
        if self.mode not in MODES:
            raise WorkspaceError(f"orientation mode must be one of {', '.join(MODES)}, got {self.mode!r}")
        if q.shape[0] < 1 or not np.all(np.isfinite(q)):
            raise WorkspaceError("orientations: need at least one finite quaternion")
        norms = np.linalg.norm(q, axis=1)
        if np.any(np.abs(norms - 1.0) > 1e-6):
            raise WorkspaceError(f"orientations: quaternions must be unit (x, y, z, w), got norms {norms.tolist()}")
        if self.mode == "fixed" and q.shape[0] != 1:
            raise WorkspaceError("orientations: mode 'fixed' takes exactly one orientation")
        q = q / norms[:, None]
        q.flags.writeable = False
        object.__setattr__(self, "quaternions", q)

    @classmethod
    def fixed(cls, quaternion: ArrayLike = (0.0, 0.0, 0.0, 1.0)) -> "Orientations":
        q = np.asarray(quaternion, dtype=np.float64).reshape(4)
        return cls("fixed", q[None], {"quaternion": q.tolist()})

    @classmethod
    def yaw(cls, yaw: float) -> "Orientations":
        if not math.isfinite(yaw):
            raise WorkspaceError(f"yaw must be finite, got {yaw}")
        return cls("fixed", yaw_quaternion(np.array([yaw])), {"yaw_rad": float(yaw)})

    @classmethod
    def yaw_tilt(cls, mode: str, yaw_range: tuple[float, float] = (0.0, 0.0), yaw_samples: int = 5,
                 tilt: float = 0.0, tilt_directions: int = 4) -> "Orientations":
        """Yaw ψ at ``yaw_samples`` even values of ``yaw_range`` [rad] (one if the range is a
        point), each untilted and tilted by ``tilt`` [rad] about ``tilt_directions`` horizontal
        axes at even angles: R = Rz(ψ) · Rot(axis, tilt)."""
        lo, hi = (float(v) for v in yaw_range)
        if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
            raise WorkspaceError(f"yaw range must be finite with lo <= hi, got {yaw_range}")
        if not (math.isfinite(tilt) and 0.0 <= tilt < 0.5 * math.pi):
            raise WorkspaceError(f"tilt must be in [0, pi/2) rad, got {tilt}")
        if int(yaw_samples) < 1 or int(tilt_directions) < 1:
            raise WorkspaceError("yaw_samples and tilt_directions must be >= 1")
        yaws = np.array([lo]) if hi == lo else np.linspace(lo, hi, max(int(yaw_samples), 2))
        tilts = [np.array([0.0, 0.0, 0.0, 1.0])]
        if tilt > 0.0:
            for k in range(int(tilt_directions)):
                phi = 2.0 * math.pi * k / int(tilt_directions)
                axis = np.array([math.cos(phi), math.sin(phi), 0.0])
                tilts.append(np.concatenate([axis * math.sin(0.5 * tilt), [math.cos(0.5 * tilt)]]))
        qs = [quaternion_multiply(yaw_quaternion(np.array([y]))[0], t) for y in yaws for t in tilts]
        desc = {"yaw_range_rad": [lo, hi], "yaw_samples": int(yaws.size), "tilt_rad": float(tilt),
                "tilt_directions": int(tilt_directions) if tilt > 0 else 0}
        if mode == "fixed" and len(qs) != 1:
            raise WorkspaceError("a fixed orientation takes one yaw and no tilt; use mode total or inclusion")
        return cls(mode, np.array(qs), desc)


@dataclass(frozen=True)
class TaskWrenches:
    """The task wrench set: the platform's weight (at each orientation: its moment turns with a
    centre of mass off P) and ``load_mass`` [kg] at P, plus an external wrench box
    ``[wrench_min, wrench_max]`` (6 values each: fx fy fz [N], mx my mz [N m], F_b, about P). Its
    vertices: weight + every corner of the box (up to 64)."""

    load_mass: float = 0.0
    wrench_min: tuple[float, ...] = (0.0,) * 6
    wrench_max: tuple[float, ...] = (0.0,) * 6

    def __post_init__(self) -> None:
        lo = np.asarray(self.wrench_min, dtype=np.float64)
        hi = np.asarray(self.wrench_max, dtype=np.float64)
        if not (math.isfinite(self.load_mass) and self.load_mass >= 0.0):
            raise WorkspaceError(f"load_mass must be finite and >= 0 kg, got {self.load_mass}")
        if lo.shape != (6,) or hi.shape != (6,) or not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))) \
                or np.any(lo > hi):
            raise WorkspaceError(f"the wrench box needs 6 finite values each with min <= max, got {self.wrench_min}, "
                                 f"{self.wrench_max}")
        object.__setattr__(self, "wrench_min", tuple(float(v) for v in lo))
        object.__setattr__(self, "wrench_max", tuple(float(v) for v in hi))

    def vertices(self, robot: RobotModel, quaternion: Array) -> Array:
        """Raw task wrench vertices ``(k, 6)`` [N, N m] at one orientation."""
        if robot.pose_dependent_task:
            rot = rotation_matrices(quaternion[None])[0]
            f = np.array([0.0, 0.0, -robot.mass * robot.gravity])
            base = np.concatenate([f, np.cross(rot @ robot.center_of_mass, f)])[None]
        else:
            base = np.array(robot.task_wrench_vertices, dtype=np.float64)
        base = base + np.array([0.0, 0.0, -self.load_mass * robot.gravity, 0.0, 0.0, 0.0])
        lo, hi = np.array(self.wrench_min), np.array(self.wrench_max)
        free = [i for i in range(6) if hi[i] > lo[i]]
        corners = [lo.copy()]
        if free:
            corners = []
            for pick in itertools.product((0, 1), repeat=len(free)):
                c = lo.copy()
                for i, b in zip(free, pick):
                    c[i] = hi[i] if b else lo[i]
                corners.append(c)
        box = np.array(corners)
        out: Array = (base[:, None, :] + box[None, :, :]).reshape(-1, 6)
        return out

    def summary(self) -> dict[str, Any]:
        return {"load_mass_kg": self.load_mass, "wrench_min": list(self.wrench_min),
                "wrench_max": list(self.wrench_max)}


@dataclass(frozen=True)
class WorkspaceSpec:
    """What to compute (defaults: the contract of ``workspace_map --3d``): identity orientation,
    γC ≥ 0 [N], full wrench space, the robot's weight, positions over the frame box (``box``
    None), 2 cm cells, ``coarse_levels`` octree levels above the fine grid (coarsest cell
    2^levels cells), ``edge_steps`` regula falsi steps per crossing, ``near`` (the subdivision
    test of :func:`cdpr_model.workspace_grid.sample_field`), ``certify`` (the Lipschitz bound)."""

    orientations: Orientations = field(default_factory=Orientations.fixed)
    threshold: float = 0.0
    wrench_space: str = "full"
    task: TaskWrenches = field(default_factory=TaskWrenches)
    box: tuple[tuple[float, float, float], tuple[float, float, float]] | None = None
    resolution: float = 0.02
    coarse_levels: int = 3
    edge_steps: int = 1
    near: float = 0.25
    certify: bool = True
    max_nodes: int = MAX_NODES
    #: threads evaluating the margins (the compiled kernel releases the GIL)
    threads: int = 2

    def __post_init__(self) -> None:
        if not math.isfinite(self.threshold):
            raise WorkspaceError(f"threshold must be finite [N], got {self.threshold}")
        try:
            task_rows(self.wrench_space)
        except CdprError as exc:
            raise WorkspaceError(str(exc), code="BAD_WRENCH_SPACE") from None
        if not (math.isfinite(self.resolution) and self.resolution > 0.0):
            raise WorkspaceError(f"resolution must be a positive length [m], got {self.resolution}")
        if not (0 <= int(self.coarse_levels) <= 6):
            raise WorkspaceError(f"coarse_levels must be in 0..6, got {self.coarse_levels}")
        if not (0 <= int(self.edge_steps) <= 8):
            raise WorkspaceError(f"edge_steps must be in 0..8, got {self.edge_steps}")
        if not (math.isfinite(self.near) and self.near >= 0.0):
            raise WorkspaceError(f"near must be finite and >= 0, got {self.near}")
        if not (1 <= int(self.threads) <= 64):
            raise WorkspaceError(f"threads must be in 1..64, got {self.threads}")


class _Field:
    """γC − threshold at positions, combined over the orientations, with collisions and
    singular poses set to a negative constant (``continuous`` False there)."""

    def __init__(self, robot: RobotModel, spec: WorkspaceSpec, scene: Any | None) -> None:
        self.robot = robot
        self.spec = spec
        self.scene = scene
        base = robot.wrench_model
        r = base.characteristic_length
        self.models: list[WrenchModel] = []
        self.tasks: list[Array] = []
        for q in spec.orientations.quaternions:
            raw = spec.task.vertices(robot, q)
            hom = raw.copy()
            hom[:, 3:] /= r
            self.tasks.append(raw)
            self.models.append(replace(base, task_wrenches=hom, pose_dependent_task=False))
        self.neg = -float(robot.t_max * max(robot.num_cables, 1))
        self.evaluations = 0
        self.seconds = 0.0
        self._rb = [rotation_matrices(q[None])[0] @ robot.anchor_points.T for q in spec.orientations.quaternions]

    def __call__(self, pos: Array) -> tuple[Array, BoolArray]:
        t0 = time.perf_counter()
        n = pos.shape[0]
        total = self.spec.orientations.mode != "inclusion"
        out = np.full(n, np.inf if total else -np.inf)
        cont = np.ones(n, dtype=bool)
        for q, wm, rb in zip(self.spec.orientations.quaternions, self.models, self._rb):
            f, c = self._one(pos, q, wm, rb)
            out = np.minimum(out, f) if total else np.maximum(out, f)
            cont &= c
        self.evaluations += n * len(self.models)
        self.seconds += time.perf_counter() - t0
        return out, cont

    def _one(self, pos: Array, q: Array, wm: WrenchModel, rb: Array) -> tuple[Array, BoolArray]:
        n = pos.shape[0]
        poses = np.empty((n, 7))
        poses[:, :3] = pos
        poses[:, 3:] = q
        f = np.full(n, self.neg)
        cont = np.ones(n, dtype=bool)
        ok = np.ones(n, dtype=bool)
        if wm.pulleys is None:                 # singular: an anchor on its exit point (p = a_i − R b_i)
            eps2 = (10.0 * MIN_CABLE_LENGTH) ** 2
            for s_i in (self.robot.exit_points.T - rb).T:
                d = pos - s_i
                ok &= np.einsum("ij,ij->i", d, d) > eps2
            cont &= ok
        idx = np.flatnonzero(ok)
        raw, feas = self._margins(wm, poses[idx])
        val = raw - self.spec.threshold
        flat = ~feas & (raw >= 0.0)             # rank-deficient W: never inside
        val[flat] = -1e-9 * self.robot.t_max
        f[idx] = val
        cont[idx[~np.isfinite(raw)]] = False
        f[~np.isfinite(f)] = self.neg
        if self.scene is not None:
            check = np.flatnonzero(f >= 0.0)
            if check.size:
                valid = np.asarray(self.scene.state_valid(poses[check]), dtype=bool)
                f[check[~valid]] = self.neg
                cont[check[~valid]] = False
        return f, cont

    def _margins(self, wm: WrenchModel, poses: Array) -> tuple[Array, BoolArray]:
        """γC_raw and wrench feasibility, on ``threads`` threads for large batches."""
        n = poses.shape[0]
        k = int(self.spec.threads)
        if k < 2 or n < 8192:
            return self._margins_one(wm, poses)
        from concurrent.futures import ThreadPoolExecutor
        cuts = np.linspace(0, n, k + 1).astype(int)
        with ThreadPoolExecutor(max_workers=k) as pool:
            parts = list(pool.map(lambda i: self._margins_one(wm, poses[cuts[i]:cuts[i + 1]]), range(k)))
        return np.concatenate([a for a, _ in parts]), np.concatenate([b for _, b in parts])

    def _margins_one(self, wm: WrenchModel, poses: Array) -> tuple[Array, BoolArray]:
        """γC_raw and wrench feasibility; a singular pose (pulleys) is −inf, found by halving."""
        if poses.shape[0] == 0:
            return np.zeros(0), np.zeros(0, dtype=bool)
        try:
            ms = _margins.margins(wm, poses, self.spec.wrench_space)
            return np.asarray(ms.capacity_raw, dtype=np.float64), np.asarray(ms.wrench_feasible, dtype=bool)
        except SingularPoseError:
            if poses.shape[0] == 1:
                return np.array([-np.inf]), np.array([False])
            k = poses.shape[0] // 2
            a, fa = self._margins_one(wm, poses[:k])
            b, fb = self._margins_one(wm, poses[k:])
            return np.concatenate([a, b]), np.concatenate([fa, fb])

    def lipschitz(self, centres: Array, rho: float) -> Array:
        """The bound L [N/m] of :mod:`cdpr_model.workspace_grid` for cells at ``centres``, the
        largest over the orientations (inf where a cable may reach zero length)."""
        robot = self.robot
        r = robot.characteristic_length
        weight = robot.t_max * np.sqrt(1.0 + np.sum(robot.anchor_points ** 2, axis=1) / (r * r))   # (m,)
        out = np.zeros(centres.shape[0])
        for rb in self._rb:
            vec = centres[:, :, None] + (rb - robot.exit_points.T)[None]
            gap = np.sqrt(np.einsum("nim,nim->nm", vec, vec)) - rho
            with np.errstate(divide="ignore"):
                lip = np.where(gap > 0.0, weight[None, :] / np.where(gap > 0.0, gap, 1.0), np.inf).sum(axis=1)
            out = np.maximum(out, lip)
        return out


@dataclass
class Workspace:
    """A computed workspace: the spec, the grid and sampled field, the refined boundary, the
    volume [m³] and its error estimate, the certified bounds, counts and timings."""

    robot: RobotModel
    spec: WorkspaceSpec
    grid: Grid
    sampled: Sampled
    boundary: Boundary
    scene_name: str | None
    timings: dict[str, float]
    evaluations: int
    crossing_evaluations: int
    watertight: bool

    @property
    def volume(self) -> float:
        return self.boundary.volume

    @property
    def volume_error(self) -> float:
        return self.boundary.error

    @property
    def mesh(self) -> Mesh:
        return self.boundary.mesh

    @property
    def box_volume(self) -> float:
        return float(np.prod(self.grid.hi - self.grid.lo))

    @property
    def certified_bounds(self) -> tuple[float, float]:
        """Rigorous bounds [m³] on the volume from the certified cells (see the module doc)."""
        return self.sampled.certified_inside, self.box_volume - self.sampled.certified_outside

    def summary(self) -> dict[str, Any]:
        """The JSON summary (``workspace.json``)."""
        spec, robot = self.spec, self.robot
        lo_b, hi_b = self.certified_bounds
        certify_note = ("Lipschitz bound on γC over each cell (docs/robot_model.md 'Workspaces')"
                        if spec.certify and robot.pulleys is None else "not certified (pulleys or certify off)")
        if self.scene_name is not None and spec.certify and robot.pulleys is None:
            certify_note += "; with obstacles only cells outside are certified"
        return {
            "robot": robot.name,
            "volume_m3": self.volume,
            "volume_error_m3": self.volume_error,
            "volume_error_parts_m3": {"chord": self.boundary.chord_error, "crossings": self.boundary.crossing_error},
            "coarser_volume_m3": self.boundary.coarse_volume,
            "resolution_m": spec.resolution,
            "cell_size_m": self.grid.step.tolist(),
            "grid": list(self.grid.shape),
            "box_min": self.grid.lo.tolist(), "box_max": self.grid.hi.tolist(), "box_volume_m3": self.box_volume,
            "orientation": {"mode": spec.orientations.mode, "count": int(spec.orientations.quaternions.shape[0]),
                            **spec.orientations.description,
                            "quaternions": spec.orientations.quaternions.tolist()},
            "threshold": {"raw_N": spec.threshold,
                          "normalized": spec.threshold / robot.capacity_normalization},
            "wrench_space": spec.wrench_space,
            "task": spec.task.summary(),
            "scenario": self.scene_name,
            "evaluations": {"poses": self.evaluations, "crossing_poses": self.crossing_evaluations,
                            "plain_grid_poses": self.grid.nodes * int(spec.orientations.quaternions.shape[0]),
                            "share_of_plain_grid": self.evaluations / max(
                                1, self.grid.nodes * int(spec.orientations.quaternions.shape[0])),
                            "consistency_passes": self.sampled.consistency_passes},
            "certified": {"inside_m3": lo_b, "outside_m3": self.sampled.certified_outside,
                          "volume_bounds_m3": [lo_b, hi_b], "cells": self.sampled.certified_cells,
                          "method": certify_note},
            "mesh": {"vertices": int(self.mesh.vertices.shape[0]), "faces": int(self.mesh.faces.shape[0]),
                     "area_m2": self.mesh.area, "watertight": self.watertight},
            "timings_s": self.timings,
        }

    def write(self, out_dir: str | Path, *, png: bool = True, ply: bool = False) -> list[Path]:
        """Write ``workspace.json``, ``workspace.stl`` (and ``.ply``, ``.png``) into ``out_dir``."""
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        paths = []
        stl = out / "workspace.stl"
        export_mesh(self.mesh, str(stl))
        paths.append(stl)
        if ply:
            export_mesh(self.mesh, str(out / "workspace.ply"))
            paths.append(out / "workspace.ply")
        if png:
            paths.append(draw_workspace(self, out / "workspace.png"))
        doc = self.summary()
        doc["files"] = [p.name for p in paths] + ["workspace.json"]
        tmp = out / "workspace.json.tmp"
        tmp.write_text(json.dumps(doc, indent=2) + "\n")
        tmp.replace(out / "workspace.json")
        return paths + [out / "workspace.json"]


def _box(robot: RobotModel, spec: WorkspaceSpec) -> tuple[Array, Array]:
    if spec.box is None:
        return np.array(robot.frame_min, dtype=np.float64), np.array(robot.frame_max, dtype=np.float64)
    lo, hi = (np.asarray(v, dtype=np.float64) for v in spec.box)
    if lo.shape != (3,) or hi.shape != (3,) or not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))) \
            or np.any(hi <= lo):
        raise WorkspaceError(f"box must be two finite 3-vectors with max > min, got {spec.box}")
    return lo, hi


def workspace_grid(robot: RobotModel, spec: WorkspaceSpec) -> Grid:
    """The grid of a request, or a WorkspaceError (code ``WORKSPACE_TOO_FINE``) if its node
    count exceeds ``spec.max_nodes`` (the message gives the finest resolution that fits)."""
    lo, hi = _box(robot, spec)
    grid = Grid.over(lo, hi, spec.resolution, int(spec.coarse_levels))
    nodes = int(np.prod(grid.ext_shape))
    if nodes > spec.max_nodes:
        finest = float(np.prod(hi - lo) / spec.max_nodes) ** (1.0 / 3.0)
        raise WorkspaceError(f"a {spec.resolution:g} m grid over the {np.round(hi - lo, 3).tolist()} m box has "
                             f"{nodes:,} nodes, more than max_nodes = {spec.max_nodes:,}; use a resolution of at "
                             f"least {finest * 1.05:.3g} m (or a smaller box)", code="WORKSPACE_TOO_FINE")
    return grid


def compute_workspace(robot: RobotModel, spec: WorkspaceSpec | None = None, scene: Any | None = None) -> Workspace:
    """The workspace of ``robot`` for ``spec`` (module doc), ∩ the collision-free set of
    ``scene`` (a :class:`cdpr_model.Scene` of this robot) when given."""
    spec = spec or WorkspaceSpec()
    if robot.planar:
        raise WorkspaceError(f"robot {robot.name!r} is planar ({robot.motion}): its workspace is an area; use the "
                             f"2-D map (workspace_map without --3d)", code="PLANAR_ROBOT")
    if scene is not None and getattr(scene, "robot", robot) is not robot:
        if getattr(scene.robot, "name", None) != robot.name:
            raise WorkspaceError(f"the scene is for robot {scene.robot.name!r}, not {robot.name!r}")
    t0 = time.perf_counter()
    grid = workspace_grid(robot, spec)
    fld = _Field(robot, spec, scene)
    certify = spec.certify and robot.pulleys is None
    sampled = sample_field(grid, lambda idx: fld(grid.positions(idx)), near=spec.near,
                           lipschitz=fld.lipschitz if certify else None, threshold=spec.threshold,
                           certify_inside=scene is None)
    t1 = time.perf_counter()
    values, _, cont = sampled.crop()
    before = fld.evaluations
    bnd = boundary(grid, values, cont, fld, int(spec.edge_steps))
    t2 = time.perf_counter()
    tight = is_watertight(bnd.mesh) if bnd.mesh.faces.shape[0] else False
    t3 = time.perf_counter()
    timings = {"sampling": t1 - t0, "boundary": t2 - t1, "watertight_check": t3 - t2, "total": t3 - t0,
               "margins": fld.seconds}
    name = None if scene is None else str(getattr(scene, "name", "scene"))
    return Workspace(robot, spec, grid, sampled, bnd, name, timings, fld.evaluations,
                     fld.evaluations - before, tight)


def brute_force_field(robot: RobotModel, spec: WorkspaceSpec, scene: Any | None = None,
                      resolution: float | None = None) -> tuple[Grid, Array]:
    """γC − threshold (combined over the orientations) at every node of the plain grid of
    ``resolution`` (default the spec's): no octree, no refinement (the tests' reference)."""
    grid = workspace_grid(robot, replace(spec, resolution=resolution or spec.resolution))
    fld = _Field(robot, spec, scene)
    values, _ = plain_field(grid, lambda idx: fld(grid.positions(idx)))
    return grid, values


def draw_workspace(ws: Workspace, path: str | Path) -> Path:
    """A PNG view of the boundary (the twice-coarser mesh if the fine one is large), the frame
    box and the exit points."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    mesh = ws.mesh if ws.mesh.faces.shape[0] <= 60_000 else ws.boundary.coarse_mesh
    robot = ws.robot
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    if mesh.faces.shape[0]:
        tri = mesh.vertices[mesh.faces]
        normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        nz = normal / np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-300)
        shade = 0.45 + 0.5 * np.clip(nz @ np.array([0.3, -0.4, 0.85]), 0.0, 1.0)
        colors = np.column_stack([0.15 * shade, 0.55 * shade, 0.3 * shade + 0.1, np.full(shade.size, 0.9)])
        ax.add_collection3d(Poly3DCollection(tri, facecolors=colors, edgecolors="none"))
    lo, hi = robot.frame_min, robot.frame_max
    for a in itertools.product(*zip(lo, hi)):
        for b in itertools.product(*zip(lo, hi)):
            if sum(x != y for x, y in zip(a, b)) == 1 and a < b:
                ax.plot(*zip(a, b), color="0.6", lw=0.7)
    ex = robot.exit_points
    ax.scatter(ex[:, 0], ex[:, 1], ex[:, 2], color="tab:blue", s=12)
    span = float(np.max(hi - lo))
    c = 0.5 * (lo + hi)
    ax.set_xlim(c[0] - span / 2, c[0] + span / 2)
    ax.set_ylim(c[1] - span / 2, c[1] + span / 2)
    ax.set_zlim(c[2] - span / 2, c[2] + span / 2)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    s = ws.spec
    ax.set_title(f"{robot.name}: {s.orientations.mode} workspace, γC ≥ {s.threshold:g} N ({s.wrench_space})\n"
                 f"V = {ws.volume:.4g} ± {ws.volume_error:.2g} m³, {s.resolution:g} m cells", fontsize=9)
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def parse_box(values: Sequence[float] | None) -> tuple[tuple[float, float, float], tuple[float, float, float]] | None:
    """``[xmin, ymin, zmin, xmax, ymax, zmax]`` → the spec's box (None stays None)."""
    if values is None:
        return None
    v = [float(x) for x in values]
    if len(v) != 6:
        raise WorkspaceError(f"box: expected 6 numbers xmin ymin zmin xmax ymax zmax, got {len(v)}")
    return (v[0], v[1], v[2]), (v[3], v[4], v[5])


__all__ = ["MAX_NODES", "MODES", "Orientations", "TaskWrenches", "Workspace", "WorkspaceError", "WorkspaceSpec",
           "brute_force_field", "compute_workspace", "draw_workspace", "parse_box", "workspace_grid"]
