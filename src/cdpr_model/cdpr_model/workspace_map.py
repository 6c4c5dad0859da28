"""Workspace maps of the margins on a plane (paper Fig. 6 and Fig. 7), and workspaces in 3-D.

    workspace_map [--plane xz|yz|xy] [--offset M] [--resolution M] [--yaw RAD]
                  [--robot NAME|FILE|caspr:BODIES] [--caspr BODIES CABLES] [--out DIR]
    workspace_map --3d [--robot ...] [--resolution M] [--out DIR] [--yaw RAD | --quaternion QX QY QZ QW]
                  [--orientation-workspace total|inclusion --yaw-range LO HI --yaw-samples N
                   --tilt RAD --tilt-directions N] [--threshold N | --threshold-normalized X]
                  [--wrench-space full|task] [--load-mass KG] [--wrench-min 6 x V --wrench-max 6 x V]
                  [--scenario NAME|FILE] [--box XMIN YMIN ZMIN XMAX YMAX ZMAX] [--ply] [--no-png]

2-D: writes ``capacity_<plane>.png`` (iso-contours of the normalized γC, Fig. 6a),
``dexterity_<plane>.png`` (γD, Fig. 6b), ``feasible_<plane>.png`` (the wrench-feasible region
and its boundary γC = 0, Fig. 7) and ``map_<plane>.json`` (grid, ranges, feasible share and
area). Default: the x–z plane through the frame's centre in y, platform orientation β = 0; a
planar robot: its own plane, ``--yaw`` the rotation about the plane's normal. The grid covers
the positions where the platform box fits inside the frame.

3-D (``--3d``, :mod:`cdpr_model.workspace`): writes ``workspace.json`` (``volume_m3``,
``volume_error_m3``, ``resolution_m``, the orientation, threshold, wrench space, task wrenches
and scenario used, evaluation counts, certified bounds, mesh facts, timings), a watertight
``workspace.stl`` (``--ply``: also ``workspace.ply``) and ``workspace.png``. Defaults: identity
orientation, γC ≥ 0, full wrench space, positions of P over the frame box, no obstacles, 2 cm.
Exit status 0, or 2 with ``workspace_map: error [CODE]: message``.
"""
from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .errors import CdprError, ConfigError
from .margins import MarginSet
from .poses import pose_from_xyz_yaw
from .robot import RobotModel

_AXES = {"xy": (0, 1, 2), "xz": (0, 2, 1), "yz": (1, 2, 0)}   # (horizontal, vertical, normal) axes
_NAMES = "xyz"


@dataclass(frozen=True)
class WorkspaceMap:
    """Margins on a regular grid of a plane: ``u (nu,)`` and ``v (nv,)`` axis coordinates [m],
    margins as ``(nv, nu)`` arrays (row = v), the plane, its offset [m] and the yaw [rad]."""

    plane: str
    offset: float
    yaw: float
    u: NDArray[np.float64]
    v: NDArray[np.float64]
    capacity: NDArray[np.float64]
    dexterity: NDArray[np.float64]
    feasible: NDArray[np.bool_]

    @property
    def axis_names(self) -> tuple[str, str]:
        iu, iv, _ = _AXES[self.plane]
        return _NAMES[iu], _NAMES[iv]


def compute_map(robot: RobotModel, plane: str = "xz", offset: float | None = None,
                resolution: float = 0.05, yaw: float = 0.0) -> WorkspaceMap:
    """Evaluate γC (normalized) and γD on a grid of ``plane`` at ``offset`` [m] along its normal.

    ``offset`` None = the frame's centre along the normal axis. Positions are those where the
    platform box (at yaw 0) stays inside the frame, the top of the grid one platform height
    under the exit points' plane so that no anchor reaches its exit point.
    """
    if plane not in _AXES:
        raise CdprError(f"plane must be one of {sorted(_AXES)}, got {plane!r}", code="BAD_ARGUMENT")
    if not (np.isfinite(resolution) and resolution > 0):
        raise CdprError(f"resolution must be a positive length [m], got {resolution}", code="BAD_ARGUMENT")
    if not np.isfinite(yaw):
        raise CdprError(f"yaw must be finite, got {yaw}", code="BAD_ARGUMENT")
    motion = robot.wrench_model.motion_info
    if robot.planar:                       # its own plane; "yaw" turns about the plane's normal
        assert motion.normal is not None
        plane = {0: "yz", 1: "xz", 2: "xy"}[motion.normal]
        offset = robot.plane_offset
        if not motion.rotates and yaw != 0.0:
            raise CdprError(f"robot {robot.name!r} ({robot.motion}) does not turn: yaw must be 0", code="BAD_ARGUMENT")
    iu, iv, iw = _AXES[plane]
    half = robot.platform_size / 2
    lo = robot.frame_min + half
    hi = robot.frame_max - half
    # under the lowest *upper* exit point (fully constrained robots also have exits near the floor)
    z = robot.exit_points[:, 2]
    upper = z[z > 0.5 * (robot.frame_min[2] + robot.frame_max[2])]
    if upper.size and not robot.planar:
        hi[2] = min(hi[2], float(upper.min()) - robot.platform_size[2])
    if offset is None:
        offset = float(0.5 * (robot.frame_min[iw] + robot.frame_max[iw]))
    if not np.isfinite(offset):
        raise CdprError(f"offset must be finite, got {offset}", code="BAD_ARGUMENT")
    u = _axis(lo[iu], hi[iu], resolution)
    v = _axis(lo[iv], hi[iv], resolution)
    if u.size < 2 or v.size < 2:
        raise CdprError(f"resolution {resolution} m too coarse for the frame", code="BAD_ARGUMENT")
    uu, vv = np.meshgrid(u, v)
    xyz = np.empty(uu.shape + (3,))
    xyz[..., iu], xyz[..., iv], xyz[..., iw] = uu, vv, offset
    if robot.planar:                       # the rotation about the plane's normal
        q = np.zeros(4)
        q[iw], q[3] = np.sin(0.5 * yaw), np.cos(0.5 * yaw)
        flat = xyz.reshape(-1, 3)
        poses = np.concatenate([flat, np.broadcast_to(q, (flat.shape[0], 4))], axis=1)
    else:
        poses = pose_from_xyz_yaw(xyz.reshape(-1, 3), yaw)
    ms: MarginSet = robot.margins(poses)
    shape = uu.shape
    return WorkspaceMap(plane, float(offset), float(yaw), u, v, ms.capacity.reshape(shape),
                        ms.dexterity.reshape(shape), ms.wrench_feasible.reshape(shape))


def _axis(lo: float, hi: float, step: float) -> NDArray[np.float64]:
    n = int(np.floor((hi - lo) / step + 1e-9)) + 1
    return lo + step * np.arange(max(n, 0))


def draw_maps(wmap: WorkspaceMap, robot: RobotModel, out_dir: Path,
              start_goal: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None) -> list[Path]:
    """Write the three PNGs of ``wmap`` into ``out_dir``; returns their paths."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir.mkdir(parents=True, exist_ok=True)
    an, bn = wmap.axis_names
    iu, iv, iw = _AXES[wmap.plane]
    where = f"{_NAMES[iw]} = {wmap.offset:.3g} m, β = {wmap.yaw:.3g} rad"
    paths = []
    extent = (wmap.u[0], wmap.u[-1], wmap.v[0], wmap.v[-1])

    def finish(fig: Any, ax: Any, title: str, name: str) -> None:
        ax.set_xlabel(f"{an} [m]")
        ax.set_ylabel(f"{bn} [m]")
        ax.set_aspect("equal")
        ax.set_xlim(robot.frame_min[iu], robot.frame_max[iu])
        ax.set_ylim(robot.frame_min[iv], robot.frame_max[iv])
        ax.set_title(f"{title}\n{robot.name}, {where}", fontsize=9)
        if start_goal is not None:
            for p, label in zip(start_goal, ("start", "goal")):
                if abs(p[iw] - wmap.offset) < 1e-6 or wmap.plane == "xy":
                    ax.plot(p[iu], p[iv], "k^" if label == "start" else "k*", ms=8)
                    ax.annotate(label, (p[iu], p[iv]), textcoords="offset points", xytext=(5, 5), fontsize=8)
        path = out_dir / f"{name}_{wmap.plane}.png"
        fig.tight_layout()
        fig.savefig(path, dpi=120)
        plt.close(fig)
        paths.append(path)

    for field, title, name in ((wmap.capacity, "capacity margin γC / (2 r t_max)", "capacity"),
                               (wmap.dexterity, "dexterity margin γD = 1/κ(J)", "dexterity")):
        fig, ax = plt.subplots(figsize=(6, 5))
        data = np.where(np.isfinite(field), field, np.nan)
        lo, hi = np.nanmin(data), np.nanmax(data)
        levels = np.linspace(lo, hi, 12) if hi > lo else np.array([lo - 1e-9, lo + 1e-9])
        filled = ax.contourf(wmap.u, wmap.v, data, levels=levels, cmap="viridis")
        lines = ax.contour(wmap.u, wmap.v, data, levels=levels[1:-1:2], colors="k", linewidths=0.5)
        ax.clabel(lines, fmt="%.2f", fontsize=7)
        if name == "capacity" and lo < 0 < hi:
            ax.contour(wmap.u, wmap.v, data, levels=[0.0], colors="r", linewidths=1.5)
        fig.colorbar(filled, ax=ax)
        finish(fig, ax, title, name)

    fig, ax = plt.subplots(figsize=(6, 5))
    ax.imshow(wmap.feasible.astype(float), origin="lower", extent=extent, cmap="Greens", vmin=0, vmax=1.6,
              aspect="equal", interpolation="nearest")
    cap = wmap.capacity
    if np.nanmin(cap) < 0 < np.nanmax(cap):
        ax.contour(wmap.u, wmap.v, cap, levels=[0.0], colors="r", linewidths=1.5)
    share = float(wmap.feasible.mean())
    finish(fig, ax, f"wrench-feasible workspace (green), boundary γC = 0 (red); {share:.0%} feasible", "feasible")
    return paths


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="workspace_map", description=__doc__.splitlines()[0])
    ap.add_argument("--3d", dest="three_d", action="store_true",
                    help="the workspace in 3-D: volume, error, watertight mesh (workspace.json/.stl/.png)")
    ap.add_argument("--plane", choices=sorted(_AXES), default="xz", help="2-D: plane of the map (default xz)")
    ap.add_argument("--offset", type=float, default=None,
                    help="2-D: position of the plane along its normal axis [m] (default: frame centre)")
    ap.add_argument("--resolution", type=float, default=None,
                    help="grid step [m] (default 0.05; --3d: 0.02)")
    ap.add_argument("--yaw", type=float, default=0.0, help="platform yaw β [rad] (default 0)")
    ap.add_argument("--robot", default=None,
                    help="robot: a name of config/robot/ (e.g. cogiro), a YAML file or caspr:<bodies.xml> "
                         "(default: the paper's robot)")
    ap.add_argument("--caspr", nargs=2, metavar=("BODIES", "CABLES"), default=None,
                    help="a CASPR SCDM model: <robot>_bodies.xml <robot>_cables.xml")
    ap.add_argument("--out", type=Path, default=None, help="output directory (default workspace_maps)")
    g = ap.add_argument_group("3-D workspace (--3d)")
    g.add_argument("--quaternion", type=float, nargs=4, metavar=("QX", "QY", "QZ", "QW"), default=None,
                   help="the fixed orientation (default identity; or --yaw)")
    g.add_argument("--orientation-workspace", choices=("total", "inclusion"), default=None,
                   help="every orientation of the set feasible (total) or at least one (inclusion)")
    g.add_argument("--yaw-range", type=float, nargs=2, metavar=("LO", "HI"), default=None,
                   help="yaw range of the orientation set [rad] (default: --yaw only)")
    g.add_argument("--yaw-samples", type=int, default=5, help="yaw values over the range (default 5)")
    g.add_argument("--tilt", type=float, default=0.0, help="tilt of the orientation set [rad] (default 0)")
    g.add_argument("--tilt-directions", type=int, default=4, help="horizontal tilt axes (default 4)")
    th = g.add_mutually_exclusive_group()
    th.add_argument("--threshold", type=float, default=None, help="γC threshold [N] (default 0)")
    th.add_argument("--threshold-normalized", type=float, default=None,
                    help="γC threshold as γC / (2 r t_max), the paper's normalization")
    g.add_argument("--wrench-space", choices=("full", "task"), default="full", help="(default full)")
    g.add_argument("--load-mass", type=float, default=0.0, help="extra load at P [kg] (default 0)")
    g.add_argument("--wrench-min", type=float, nargs=6, default=None, metavar="W",
                   help="external wrench box, lower corner: fx fy fz [N] mx my mz [N m] (F_b, about P)")
    g.add_argument("--wrench-max", type=float, nargs=6, default=None, metavar="W", help="... upper corner")
    g.add_argument("--scenario", default=None, help="intersect with the collision-free set of a scenario "
                                                     "(a name of config/scenarios/ or a YAML file)")
    g.add_argument("--box", type=float, nargs=6, default=None, metavar="V",
                   help="positions of P: xmin ymin zmin xmax ymax zmax [m] (default: the frame box)")
    g.add_argument("--coarse-levels", type=int, default=3, help="octree levels above the grid (default 3)")
    g.add_argument("--edge-steps", type=int, default=1, help="regula falsi steps per crossing (default 1)")
    g.add_argument("--max-nodes", type=int, default=None, help="largest grid [nodes] (default 40,000,000)")
    g.add_argument("--ply", action="store_true", help="also write workspace.ply")
    g.add_argument("--no-png", action="store_true", help="skip workspace.png")
    args = ap.parse_args(argv)
    out = args.out or Path("workspace_maps")
    try:
        if out.exists() and not out.is_dir():
            raise CdprError(f"--out {out}: exists and is not a directory", code="BAD_OUTPUT")
        if args.caspr and args.robot:
            raise ConfigError("give either --robot or --caspr, not both")
        from .robot_files import load_robot
        robot = load_robot(f"caspr:{args.caspr[0]},{args.caspr[1]}" if args.caspr else (args.robot or ""))
        if args.three_d:
            return _main_3d(args, robot, out)
        resolution = 0.05 if args.resolution is None else args.resolution
        wmap = compute_map(robot, args.plane, args.offset, resolution, args.yaw)
        start_goal = (np.array([1.8, 0.4, 0.1]), np.array([1.8, 3.6, 0.1])) \
            if robot.name == RobotModel.default().name else None
        paths = draw_maps(wmap, robot, out, start_goal)
    except (ConfigError, CdprError) as exc:
        print(f"workspace_map: error [{exc.code}]: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:                     # the output directory cannot be written
        print(f"workspace_map: error [BAD_OUTPUT]: cannot write into {out}: {exc}", file=sys.stderr)
        return 2
    du = float(wmap.u[1] - wmap.u[0]) if wmap.u.size > 1 else 0.0
    dv = float(wmap.v[1] - wmap.v[0]) if wmap.v.size > 1 else 0.0
    summary = {
        "robot": robot.name, "motion": robot.motion, "plane": wmap.plane, "offset": wmap.offset, "yaw": wmap.yaw,
        "resolution": resolution, "grid": [int(wmap.v.size), int(wmap.u.size)],
        "axes": list(wmap.axis_names),
        "capacity_range": [float(np.min(wmap.capacity)), float(np.max(wmap.capacity))],
        "dexterity_range": [float(np.min(wmap.dexterity)), float(np.max(wmap.dexterity))],
        "feasible_share": float(wmap.feasible.mean()),
        "feasible_area_m2": float(wmap.feasible.sum()) * du * dv,
        "files": [p.name for p in paths],
    }
    (out / f"map_{wmap.plane}.json").write_text(json.dumps(summary, indent=2) + "\n")
    for p in paths:
        print(p)
    return 0


def _main_3d(args: argparse.Namespace, robot: RobotModel, out: Path) -> int:
    """``workspace_map --3d``: compute, write, print one line (errors go up to :func:`main`)."""
    from .workspace import (MAX_NODES, Orientations, TaskWrenches, WorkspaceError, WorkspaceSpec,
                            compute_workspace, parse_box)
    if args.orientation_workspace is None:
        if args.yaw_range is not None or args.tilt:
            raise WorkspaceError("--yaw-range and --tilt need --orientation-workspace total|inclusion")
        orient = Orientations.fixed(args.quaternion) if args.quaternion is not None else Orientations.yaw(args.yaw)
    else:
        if args.quaternion is not None:
            raise WorkspaceError("--quaternion is a fixed orientation; an orientation workspace takes --yaw-range/--tilt")
        yr = tuple(args.yaw_range) if args.yaw_range is not None else (args.yaw, args.yaw)
        orient = Orientations.yaw_tilt(args.orientation_workspace, yr, args.yaw_samples, args.tilt, args.tilt_directions)
    threshold = 0.0
    if args.threshold is not None:
        threshold = args.threshold
    elif args.threshold_normalized is not None:
        threshold = args.threshold_normalized * robot.capacity_normalization
    zero = (0.0,) * 6
    task = TaskWrenches(args.load_mass, tuple(args.wrench_min) if args.wrench_min else zero,
                        tuple(args.wrench_max) if args.wrench_max else zero)
    spec = WorkspaceSpec(orientations=orient, threshold=threshold, wrench_space=args.wrench_space, task=task,
                         box=parse_box(args.box), resolution=0.02 if args.resolution is None else args.resolution,
                         coarse_levels=args.coarse_levels, edge_steps=args.edge_steps,
                         max_nodes=MAX_NODES if args.max_nodes is None else args.max_nodes)
    scene = None
    if args.scenario:
        from .scenario import scenario_file
        from .scene import Scene
        path = Path(args.scenario)
        if not (path.suffix in (".yaml", ".yml") or path.exists()):
            path = scenario_file(args.scenario)
        scene = Scene.from_yaml(path, robot, validate=False)
    ws = compute_workspace(robot, spec, scene)
    paths = ws.write(out, png=not args.no_png, ply=args.ply)
    lo, hi = ws.certified_bounds
    print(f"workspace_map: {robot.name} {spec.orientations.mode} workspace, γC >= {threshold:g} N "
          f"({spec.wrench_space}): V = {ws.volume:.6g} ± {ws.volume_error:.3g} m³ (certified {lo:.4g} .. {hi:.4g}), "
          f"{ws.evaluations:,} poses ({ws.evaluations / max(1, ws.grid.nodes * orient.quaternions.shape[0]):.1%} "
          f"of the plain grid), {ws.timings['total']:.1f} s, mesh {'watertight' if ws.watertight else 'NOT watertight'}")
    for p in paths:
        print(p)
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
