"""Planned vs executed cable tensions for ``cdpr-review`` (``planned_tensions.png``).

Planned: the ``effort`` of the last ``/cdpr/cable_trajectory`` (the planner's tension
distribution along its time law, issue 13). Executed: the ``effort`` of ``/cdpr/joint_states``
(the simulator's cable tensions), on the same trajectory time axis (header stamp minus the
controller's ``sim_time``, as the other review plots). Drawn with the robot's bounds t_min, t_max
and the planner's margin band [t_min + margin, t_max − margin] (``tension_margin`` scaled to t_max, of
``config/planner.yaml``). ``review.plots.write_plots`` draws it only for a trajectory with efforts.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .common import stamp_s, trajectory_start_offset


@dataclass
class TensionComparison:
    names: list[str]
    planned_t: np.ndarray          # (T,) [s] trajectory time
    planned: np.ndarray            # (T, m) [N] or (0, m) when the trajectory has no efforts
    executed_t: np.ndarray         # (S,) [s] trajectory time
    executed: np.ndarray           # (S, m) [N], columns in ``names`` order

    def max_gap(self) -> float | None:
        """max |executed − planned| [N] while the trajectory runs (planned interpolated), or None."""
        if self.planned.size == 0 or self.executed.size == 0 or self.planned_t.size < 2:
            return None
        inside = (self.executed_t >= self.planned_t[0]) & (self.executed_t <= self.planned_t[-1])
        if not inside.any():
            return None
        at = np.column_stack([np.interp(self.executed_t[inside], self.planned_t, self.planned[:, k])
                              for k in range(self.planned.shape[1])])
        return float(np.nanmax(np.abs(self.executed[inside] - at)))


def tension_comparison(contents: Any) -> TensionComparison | None:
    """Planned and executed tensions from a loaded bag (``contents.get(topic)`` -> records with
    ``.msg``); None without a trajectory or joint states."""
    trajs = contents.get("/cdpr/cable_trajectory")
    js = contents.get("/cdpr/joint_states")
    if not trajs or not js:
        return None
    traj = trajs[-1].msg
    names = list(traj.joint_names)
    m = len(names)
    pt = np.array([float(p.time_from_start.sec) + 1e-9 * float(p.time_from_start.nanosec) for p in traj.points])
    rows = [list(p.effort) for p in traj.points]
    planned = (np.array(rows, dtype=float) if rows and all(len(r) == m for r in rows) else np.zeros((0, m)))
    t0 = trajectory_start_offset(contents.get("/cdpr/controller_status"), js)
    if t0 is None:
        return None
    et, ex = [], []
    for r in js:
        idx = {n: i for i, n in enumerate(r.msg.name)}
        if len(r.msg.effort) < len(idx) or not all(n in idx for n in names):
            continue
        et.append(stamp_s(r.msg.header) - t0)
        ex.append([r.msg.effort[idx[n]] for n in names])
    return TensionComparison(names, pt, planned if planned.shape[0] == pt.size else np.zeros((0, m)),
                             np.array(et, dtype=float), np.array(ex, dtype=float).reshape(len(et), m))


def has_planned_tensions(contents: Any) -> bool:
    """True when the last ``/cdpr/cable_trajectory`` has an effort for every joint of every point."""
    trajs = contents.get("/cdpr/cable_trajectory")
    if not trajs or not trajs[-1].msg.points:
        return False
    m = len(trajs[-1].msg.joint_names)
    return all(len(p.effort) == m for p in trajs[-1].msg.points)


def _margin(t_max: float) -> float:
    """The planner's tension margin for a robot of ``t_max`` (it scales with t_max)."""
    try:
        from types import SimpleNamespace
        from cdpr_planner.config import PlannerConfig
        return PlannerConfig.default_file().tension_margins(SimpleNamespace(t_max=t_max))[0]
    except Exception:  # noqa: BLE001 - review must work with only the bag
        return 0.5 * t_max / 86.0


def plot_planned_vs_executed(contents: Any, summary: dict[str, Any], out_dir: Path, plt: Any) -> None:
    """planned_tensions.png: per cable, planned (solid) and executed (dotted) tensions, the
    bounds and the margin band; the largest gap goes into ``summary["tensions"]``."""
    cmp_ = tension_comparison(contents)
    if cmp_ is None:
        raise ValueError("no /cdpr/cable_trajectory or /cdpr/joint_states in the bag")
    te = summary.setdefault("tensions", {})
    t_min = float(te.get("t_min_n", 1.0))
    t_max = float(te.get("t_max_n", 86.0))
    margin = _margin(t_max)
    gap = cmp_.max_gap()
    te["planned_vs_executed_max_gap_n"] = gap
    te["planning_margin_n"] = margin
    fig, ax = plt.subplots(figsize=(10, 5.5))
    if cmp_.planned_t.size >= 2:
        span = float(cmp_.planned_t[-1] - cmp_.planned_t[0])
        lo, hi = float(cmp_.planned_t[0]) - 0.05 * span, float(cmp_.planned_t[-1]) + 0.15 * span
    else:
        lo, hi = -np.inf, np.inf
    keep = (cmp_.executed_t >= lo) & (cmp_.executed_t <= hi)
    for k, name in enumerate(cmp_.names):
        if cmp_.planned.size:
            ax.plot(cmp_.planned_t, cmp_.planned[:, k], "-", lw=1.4, color=f"C{k % 10}", label=name)
        ax.plot(cmp_.executed_t[keep], cmp_.executed[keep, k], ":", lw=1.6, color=f"C{k % 10}",
                label=None if cmp_.planned.size else name)
    ax.axhline(t_min, color="k", ls="--", lw=1, label=f"t_min = {t_min:g} N")
    ax.axhline(t_max, color="k", ls="-.", lw=1, label=f"t_max = {t_max:g} N")
    ax.axhspan(t_min, t_min + margin, color="0.6", alpha=0.35, lw=0, label=f"planning margin {margin:g} N")
    ax.axhspan(t_max - margin, t_max, color="0.6", alpha=0.35, lw=0)
    top = max(float(np.nanmax(cmp_.planned)) if cmp_.planned.size else 0.0,
              float(np.nanmax(cmp_.executed[keep])) if keep.any() else 0.0)
    ax.set_ylim(0.0, min(t_max * 1.05, max(2.0 * t_min + 1.0, 1.15 * top)))   # the low band stays readable
    if cmp_.planned_t.size >= 2:
        for x in (cmp_.planned_t[0], cmp_.planned_t[-1]):
            ax.axvline(float(x), color="0.5", lw=0.8, ls="--")
        ax.set_xlim(lo, hi)
    text = ("planned (solid, /cdpr/cable_trajectory effort) vs executed (dotted, /cdpr/joint_states effort)"
            if cmp_.planned.size else "executed tensions (the trajectory carries no planned efforts)")
    if gap is not None:
        text += f"\nlargest gap during the trajectory {gap:.3g} N ({100 * gap / t_max:.2g} % of t_max)"
    ax.set_title(text, fontsize=9)
    ax.set_xlabel("trajectory time (sim time since execution started) [s]")
    ax.set_ylabel("tension [N]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, ncol=3, loc="upper right")
    fig.tight_layout()
    fig.savefig(out_dir / "planned_tensions.png", dpi=110)
    plt.close(fig)
