"""The PNG plots of a run: scene (3-D), margins on path progress, cable lengths and tensions on
trajectory (sim) time. matplotlib is imported only when plotting."""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from .common import BagContents, pose_xyz, robot_frame, stamp_s, trajectory_arrays, trajectory_start_offset
from .series import executed_margin_series, length_series, planned_margin_series


def _box_edges(center: np.ndarray, rot: np.ndarray, size: np.ndarray) -> list[np.ndarray]:
    h = 0.5 * size
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * h
    pts = corners @ rot.T + center
    edges = []
    for i in range(8):
        for j in range(i + 1, 8):
            if np.sum(corners[i] != corners[j]) == 1:
                edges.append(pts[[i, j]])
    return edges


def _marker_rotation(q: Any) -> np.ndarray:
    """Rotation matrix of a marker's orientation (normalized; identity for a zero quaternion),
    computed by cdpr_model.rotations; identity when cdpr_model is not importable (the review
    must work with only the bag: boxes are then drawn axis-aligned)."""
    v = np.array([float(q.x), float(q.y), float(q.z), float(q.w)])
    n = float(np.linalg.norm(v))
    if not math.isfinite(n) or n < 1e-12:
        return np.eye(3)
    try:
        from cdpr_model.rotations import rotation_matrices
    except Exception:  # noqa: BLE001
        return np.eye(3)
    return rotation_matrices(v / n)[0]


def write_plots(contents: BagContents, summary: dict[str, Any], out_dir: Path) -> list[str]:
    """Write the PNG plots into ``out_dir``; returns the file names written. A plot that fails
    is skipped with a note in ``summary["notes"]``: the others are still written."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written: list[str] = []
    for name, fn in (("scene_3d.png", _plot_scene), ("margins.png", _plot_margins),
                     ("cable_lengths.png", _plot_cable_lengths), ("tensions.png", _plot_tensions),
                     *_planned_tensions_plot(contents)):
        try:
            fn(contents, summary, out_dir, plt)
        except Exception as exc:  # noqa: BLE001 - the summary and the other plots matter more
            plt.close("all")
            summary.setdefault("notes", []).append(f"plot {name} failed: {type(exc).__name__}: {exc}")
            continue
        written.append(name)
    return written


def _planned_tensions_plot(contents: Any) -> tuple:
    """planned_tensions.png (issue 13) when the trajectory carries planned tensions, else nothing."""
    from .tension_plot import has_planned_tensions, plot_planned_vs_executed
    return (("planned_tensions.png", plot_planned_vs_executed),) if has_planned_tensions(contents) else ()


def _plot_scene(contents: BagContents, summary: dict[str, Any], out_dir: Path, plt: Any) -> None:
    """scene_3d.png: obstacles, planned and executed paths."""
    fig = plt.figure(figsize=(8, 7))
    ax = fig.add_subplot(111, projection="3d")
    scenes = contents.get("/cdpr/scene")
    if scenes:
        for mk in scenes[-1].msg.markers:
            if int(mk.action) != 0:
                continue
            c = np.array([mk.pose.position.x, mk.pose.position.y, mk.pose.position.z])
            rot = _marker_rotation(mk.pose.orientation)
            size = np.array([mk.scale.x, mk.scale.y, mk.scale.z])
            color = (mk.color.r, mk.color.g, mk.color.b) if (mk.color.r + mk.color.g + mk.color.b) > 0 else "gray"
            if int(mk.type) in (1, 2, 3):  # CUBE, SPHERE, CYLINDER: the bounding box is enough to see them
                for e in _box_edges(c, rot, size):
                    ax.plot(e[:, 0], e[:, 1], e[:, 2], color=color, lw=0.8)
            elif int(mk.type) in (4, 5):  # LINE_STRIP / LINE_LIST (frame, cables)
                pts = np.array([[p.x, p.y, p.z] for p in mk.points]) @ rot.T + c if len(mk.points) else None
                if pts is not None:
                    if int(mk.type) == 4:
                        ax.plot(pts[:, 0], pts[:, 1], pts[:, 2], color=color, lw=0.5)
                    else:
                        for k in range(0, len(pts) - 1, 2):
                            ax.plot(pts[k:k + 2, 0], pts[k:k + 2, 1], pts[k:k + 2, 2], color=color, lw=0.5)
    paths = contents.get("/cdpr/planned_path")
    if paths:
        xyz = np.array([pose_xyz(p.pose) for p in paths[-1].msg.poses])
        if len(xyz):
            ax.plot(xyz[:, 0], xyz[:, 1], xyz[:, 2], "b-", lw=2, label="planned")
    poses = contents.get("/cdpr/platform_pose")
    if poses:
        xyz = np.array([pose_xyz(r.msg.pose) for r in poses])
        ax.plot(xyz[:, 0], xyz[:, 1], xyz[:, 2], "r--", lw=1.5, label="executed")
    frame = robot_frame()
    if frame is not None:
        lo, hi = frame
        for e in _box_edges((lo + hi) / 2, np.eye(3), hi - lo):
            ax.plot(e[:, 0], e[:, 1], e[:, 2], color="k", lw=0.4, alpha=0.5)
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_zlim(lo[2], hi[2])
        ax.set_box_aspect(tuple(hi - lo))
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_title("Scene, planned and executed paths" + ("" if scenes else " (no /cdpr/scene)"))
    if paths or poses:
        ax.legend()
    fig.savefig(out_dir / "scene_3d.png", dpi=110)
    plt.close(fig)


def _plot_margins(contents: BagContents, summary: dict[str, Any], out_dir: Path, plt: Any) -> None:
    """margins.png: γC and γD against path progress (arc length), so planned and executed line
    up at any real-time factor."""
    statuses = contents.get("/cdpr/controller_status")
    planned, why_planned = planned_margin_series(contents)
    executed, why_exec = executed_margin_series(contents, statuses)
    fig, axes = plt.subplots(2, 1, figsize=(10, 7.5), sharex=True)
    pl = summary["margins"]["planned"]
    panels = ((axes[0], "capacity", "mean_capacity", r"$\gamma_C$", r"capacity margin $\gamma_C$ (normalized)"),
              (axes[1], "dexterity", "mean_dexterity", r"$\gamma_D$", r"dexterity margin $\gamma_D$"))
    for a, attr, key, sym, ylabel in panels:
        if planned is not None:
            a.plot(planned.s, getattr(planned, attr), "b-", lw=2.0, label=f"planned {sym} (/cdpr/planned_path)")
        if executed is not None and np.isfinite(executed.s).any():
            a.plot(executed.s, getattr(executed, attr), "r--", lw=1.3, label=f"executed {sym} ({executed.source})")
        if pl.get(key) is not None:
            a.axhline(pl[key], color="b", ls=":", lw=1.0, label=f"planner mean {sym} = {pl[key]:.3f}")
        a.set_ylabel(ylabel)
        a.grid(True, alpha=0.3)
    axes[0].axhline(0.0, color="k", lw=1.2, label=r"wrench-feasibility limit $\gamma_C = 0$")
    lo = min(axes[0].get_ylim()[0], -0.05)
    axes[0].axhspan(lo, 0.0, color="r", alpha=0.08, lw=0)
    axes[0].set_ylim(bottom=lo)
    axes[0].text(0.01, 0.5 * lo, "not wrench-feasible", transform=axes[0].get_yaxis_transform(),
                 va="center", fontsize=8, color="r")
    for a in axes:
        if a.get_legend_handles_labels()[0]:
            a.legend(loc="best", fontsize=8)
    axes[1].set_xlabel("path progress: arc length of the platform centre from the start [m]")
    missing = [w for w in (why_planned if planned is None else "",
                           why_exec if executed is None else "") if w]
    if executed is None and not why_exec:
        missing.append("no executed margins in the bag")
    if planned is None and not why_planned:
        missing.append("no /cdpr/planned_path")
    title = "Kinematic-stability margins along the path"
    if executed is not None and executed.source == "/cdpr/margins":
        title += "\n(executed: samples inside the trajectory's sim-time span, placed by header stamp)"
    fig.suptitle(title, fontsize=11)
    if missing:
        fig.text(0.5, 0.005, "; ".join(missing), ha="center", va="bottom", fontsize=7, color="0.35", wrap=True)
    fig.tight_layout(rect=(0, 0.03 if missing else 0, 1, 1))
    fig.savefig(out_dir / "margins.png", dpi=110)
    plt.close(fig)


def _plot_cable_lengths(contents: BagContents, summary: dict[str, Any], out_dir: Path, plt: Any) -> None:
    """cable_lengths.png: desired vs measured lengths and the tracking error [mm] on trajectory
    (sim) time."""
    statuses = contents.get("/cdpr/controller_status")
    js = contents.get("/cdpr/joint_states")
    trajs = contents.get("/cdpr/cable_trajectory")
    t0 = trajectory_start_offset(statuses, js)
    enc = length_series(contents, "/cdpr/joint_states", statuses)
    geo = length_series(contents, "/cdpr/cable_lengths", statuses)
    times, pos, names = trajectory_arrays(trajs[-1].msg) if trajs else (np.zeros(0), np.zeros((0, 0)), [])
    x_lo, x_hi = _time_window(times)
    err_panels = [(sr, lab) for sr, lab in (
        (geo, "geometric length of the executed pose\n(/cdpr/cable_lengths) - desired [mm]"),
        (enc, "encoder length (/cdpr/joint_states,\nincl. elastic stretch) - desired [mm]")) if sr is not None]
    fig, axes = plt.subplots(1 + len(err_panels), 1, figsize=(10, 5 + 2.4 * len(err_panels)), sharex=True,
                             gridspec_kw={"height_ratios": [2.2] + [1.0] * len(err_panels)}, squeeze=False)
    axes = axes[:, 0]
    for k in range(pos.shape[1] if trajs else 0):
        axes[0].plot(times, pos[:, k], "-", lw=1.6, color=f"C{k % 10}", label=names[k])
    meas = enc if enc is not None else geo
    if meas is not None:
        keep = (meas.t >= x_lo) & (meas.t <= x_hi)
        for k in range(meas.measured.shape[1]):
            axes[0].plot(meas.t[keep], meas.measured[keep, k], ":", lw=1.8, color=f"C{k % 10}")
    elif js and t0 is not None:
        tj = np.array([stamp_s(r.msg.header) - t0 for r in js])
        width = max(len(r.msg.position) for r in js)
        raw = np.array([list(r.msg.position) + [np.nan] * (width - len(r.msg.position)) for r in js])
        keep = (tj >= x_lo) & (tj <= x_hi)
        for k in range(raw.shape[1]):
            axes[0].plot(tj[keep], raw[keep, k], ":", lw=1.8, color=f"C{k % 10}")
    axes[0].set_ylabel("cable length [m]")
    axes[0].set_title("Cable lengths: desired (solid, /cdpr/cable_trajectory) vs measured (dotted, "
                      f"{meas.topic if meas is not None else '/cdpr/joint_states'})", fontsize=10)
    if trajs:
        axes[0].legend(fontsize=7, ncol=4, loc="best")
    for a, (sr, lab) in zip(axes[1:], err_panels):
        keep = (sr.t >= x_lo) & (sr.t <= x_hi)
        for k in range(sr.error.shape[1]):
            a.plot(sr.t[keep], 1e3 * sr.error[keep, k], "-", lw=1.0, color=f"C{k % 10}")
        e = sr.error[sr.inside]
        if e.size:
            a.text(0.01, 0.95, f"during the trajectory: rms {1e3 * np.sqrt(np.mean(e ** 2)):.3g} mm, "
                   f"max |e| {1e3 * np.abs(e).max():.3g} mm", transform=a.transAxes, va="top", fontsize=8,
                   bbox={"facecolor": "white", "alpha": 0.8, "lw": 0})
        a.axhline(0.0, color="k", lw=0.6)
        a.set_ylabel(lab, fontsize=8)
    for a in axes:
        a.grid(True, alpha=0.3)
        _mark_trajectory(a, times)
    if len(times) >= 2:
        axes[-1].set_xlim(x_lo, x_hi)
    axes[-1].set_xlabel("trajectory time (sim time since execution started) [s]" if trajs else
                        "sim time since the first joint state [s] (no /cdpr/cable_trajectory in the bag)")
    fig.tight_layout()
    fig.savefig(out_dir / "cable_lengths.png", dpi=110)
    plt.close(fig)


def _plot_tensions(contents: BagContents, summary: dict[str, Any], out_dir: Path, plt: Any) -> None:
    """tensions.png: cable tensions with t_min and t_max on trajectory (sim) time."""
    statuses = contents.get("/cdpr/controller_status")
    js = contents.get("/cdpr/joint_states")
    trajs = contents.get("/cdpr/cable_trajectory")
    t0 = trajectory_start_offset(statuses, js)
    times = trajectory_arrays(trajs[-1].msg)[0] if trajs else np.zeros(0)
    x_lo, x_hi = _time_window(times)
    fig, ax = plt.subplots(figsize=(10, 5))
    te = summary["tensions"]
    if js and any(len(r.msg.effort) for r in js):
        tj = np.array([stamp_s(r.msg.header) - (t0 or 0.0) for r in js])
        width = max(len(r.msg.effort) for r in js)
        eff = np.array([list(r.msg.effort) + [np.nan] * (width - len(r.msg.effort)) for r in js])
        keep = (tj >= x_lo) & (tj <= x_hi) if len(times) else np.ones(len(tj), bool)
        names = list(js[-1].msg.name)
        for k in range(eff.shape[1]):
            ax.plot(tj[keep], eff[keep, k], lw=1.0, label=names[k] if k < len(names) else f"cable_{k + 1}")
    ax.axhline(te["t_min_n"], color="k", ls="--", lw=1, label=f"t_min = {te['t_min_n']:g} N")
    ax.axhline(te["t_max_n"], color="k", ls="-.", lw=1, label=f"t_max = {te['t_max_n']:g} N")
    _mark_trajectory(ax, times)
    if len(times) >= 2:
        ax.set_xlim(x_lo, x_hi)
    ax.set_xlabel("trajectory time (sim time since execution started) [s]")
    ax.set_ylabel("tension [N]")
    ax.set_title("Cable tensions (/cdpr/joint_states effort) and their bounds")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(out_dir / "tensions.png", dpi=110)
    plt.close(fig)


def _time_window(times: np.ndarray) -> tuple[float, float]:
    """Trajectory-time axis range [s]: the trajectory plus a margin to see the start and settling."""
    if len(times) < 2:
        return -math.inf, math.inf
    span = float(times[-1] - times[0])
    return float(times[0]) - 0.05 * span, float(times[-1]) + 0.15 * span


def _mark_trajectory(ax: Any, times: np.ndarray) -> None:
    if len(times) >= 2:
        for x in (times[0], times[-1]):
            ax.axvline(float(x), color="0.5", lw=0.8, ls="--")

