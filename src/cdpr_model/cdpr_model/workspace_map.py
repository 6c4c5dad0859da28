"""Workspace maps of the margins on a plane (paper Fig. 6 and Fig. 7).

    workspace_map [--plane xz|yz|xy] [--offset M] [--resolution M] [--yaw RAD]
                  [--robot NAME|FILE|caspr:BODIES] [--caspr BODIES CABLES] [--out DIR]

Writes ``capacity_<plane>.png`` (iso-contours of the normalized γC, Fig. 6a),
``dexterity_<plane>.png`` (γD, Fig. 6b), ``feasible_<plane>.png`` (the wrench-feasible region
and its boundary γC = 0, Fig. 7) and ``map_<plane>.json`` (grid, ranges, feasible share).
Default: the x–z plane through the frame's centre in y, platform orientation β = 0.
The grid covers the positions where the platform box fits inside the frame.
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
    iu, iv, iw = _AXES[plane]
    half = robot.platform_size / 2
    lo = robot.frame_min + half
    hi = robot.frame_max - half
    # under the lowest *upper* exit point (fully constrained robots also have exits near the floor)
    z = robot.exit_points[:, 2]
    upper = z[z > 0.5 * (robot.frame_min[2] + robot.frame_max[2])]
    if upper.size:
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
    ap.add_argument("--plane", choices=sorted(_AXES), default="xz", help="plane of the map (default xz)")
    ap.add_argument("--offset", type=float, default=None,
                    help="position of the plane along its normal axis [m] (default: frame centre)")
    ap.add_argument("--resolution", type=float, default=0.05, help="grid step [m] (default 0.05)")
    ap.add_argument("--yaw", type=float, default=0.0, help="platform yaw β [rad] (default 0)")
    ap.add_argument("--robot", default=None,
                    help="robot: a name of config/robot/ (e.g. cogiro), a YAML file or caspr:<bodies.xml> "
                         "(default: the paper's robot)")
    ap.add_argument("--caspr", nargs=2, metavar=("BODIES", "CABLES"), default=None,
                    help="a CASPR SCDM model: <robot>_bodies.xml <robot>_cables.xml")
    ap.add_argument("--out", type=Path, default=Path("workspace_maps"), help="output directory")
    args = ap.parse_args(argv)
    try:
        if args.caspr and args.robot:
            raise ConfigError("give either --robot or --caspr, not both")
        from .robot_files import load_robot
        robot = load_robot(f"caspr:{args.caspr[0]},{args.caspr[1]}" if args.caspr else (args.robot or ""))
        wmap = compute_map(robot, args.plane, args.offset, args.resolution, args.yaw)
        start_goal = (np.array([1.8, 0.4, 0.1]), np.array([1.8, 3.6, 0.1])) \
            if robot.name == RobotModel.default().name else None
        paths = draw_maps(wmap, robot, args.out, start_goal)
    except (ConfigError, CdprError) as exc:
        print(f"workspace_map: error [{exc.code}]: {exc}", file=sys.stderr)
        return 2
    summary = {
        "robot": robot.name, "plane": wmap.plane, "offset": wmap.offset, "yaw": wmap.yaw,
        "resolution": args.resolution, "grid": [int(wmap.v.size), int(wmap.u.size)],
        "axes": list(wmap.axis_names),
        "capacity_range": [float(np.min(wmap.capacity)), float(np.max(wmap.capacity))],
        "dexterity_range": [float(np.min(wmap.dexterity)), float(np.max(wmap.dexterity))],
        "feasible_share": float(wmap.feasible.mean()),
        "files": [p.name for p in paths],
    }
    (args.out / f"map_{wmap.plane}.json").write_text(json.dumps(summary, indent=2) + "\n")
    for p in paths:
        print(p)
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
