"""Convergence (anytime mode): best solution cost vs wall time, AFG-RRT* against its peers.

Planners, same scenes, same seeds, same checks, same objective (``combined``: ∫(γ_max − γ) ds + η L):

* ``afg_rrt_star`` — AfgRrtStar, ``sampler: afg`` (Table I values: the paper's algorithm);
* ``rrt_star_uniform`` — the same RRT* with ``sampler: uniform``;
* ``ompl_RRTstar``, ``ompl_InformedRRTstar``, ``ompl_BITstar`` — OMPL's planners given our state
  validity, motion validator and edge cost (``bench/_planner_ompl.py``), one seeded trial per
  fresh process, goal = the exact goal state (our planner's costs are those of paths ending at
  the exact goal too).

Each run searches for ``--time-limit`` seconds of the process's CPU time (``--clock cpu``, the
default: the machine is shared, and a planner's CPU time does not depend on the others' load;
``--clock wall`` for wall time) in anytime mode (no early stop) and records every
improvement of the best cost (AfgRrtStar: the goal node's cost-to-come, read from the tree after
each change; OMPL: ``bestCost()`` polled by the termination condition). Scenes: ``icra2021``,
``narrow_passage``, ``shelf`` (goal on a tray 1.85 m up) and the ``clutter`` family (12 boxes,
scene seed = run seed, ``cdpr_model.scene_generators.random_clutter``).

Per scene × planner: success rate at the limit, time to first solution (median, IQR; over the
successful runs), cost at ¼, ½ and the full limit (median [IQR], over runs solved by then), and
the ratio of medians against ``rrt_star_uniform``. Curves (OMPL Planner Arena style): median
best cost vs time with the interquartile band, and the fraction of runs solved vs time.

    python bench/bench_convergence.py [--runs N] [--time-limit S] [--scenes a,b,...] [--quick]
                                      [--planners ...] [--backend local|ray] [--address A] [--workers W]

Writes bench/results/convergence{,_quick}.json / .md / .png.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
for sub in ("src/cdpr_model", "src/cdpr_planner", "bench"):
    if str(REPO / sub) not in sys.path:
        sys.path.insert(0, str(REPO / sub))

from _sweep import Sweep, add_backend_args  # noqa: E402

OURS = {"afg_rrt_star": "afg", "rrt_star_uniform": "uniform"}
PEERS = ("RRTstar", "InformedRRTstar", "BITstar")
SCENES = ("icra2021", "narrow_passage", "shelf", "clutter")
_STATE: dict = {}


# ------------------------------------------------------------------ AfgRrtStar with a cost recorder
class _Recorder:
    """Watches the search tree's goal node: (t, cost) each time the best cost changes."""

    def __init__(self) -> None:
        self.goal: np.ndarray | None = None
        self.reset(None)

    clock = staticmethod(time.process_time)

    def reset(self, tree) -> None:
        self.tree = tree
        self.t0 = self.clock()
        self.goal_idx = -1
        self.history: list[tuple[float, float]] = []

    def note(self) -> None:
        t = self.tree
        if t is None or self.goal_idx < 0:
            return
        c = float(t.cost[self.goal_idx]) if t.alive[self.goal_idx] else math.inf
        if not self.history or c != self.history[-1][1]:
            self.history.append((self.clock() - self.t0, c))


REC = _Recorder()


def _install_recorder() -> None:
    """Subclass the planner's tree so every add/reparent/prune reports the goal's cost.

    Works with the tree class of ``cdpr_planner.rrt_star`` (``_Tree``) or, after the planner's
    restructuring, ``cdpr_planner.search`` (``Tree``): the same add / reparent / prune methods.
    """
    try:
        import cdpr_planner.search as mod
        name = "Tree"
    except ImportError:
        import cdpr_planner.rrt_star as mod
        name = "_Tree"
    base = getattr(mod, name)
    if getattr(base, "_recording", False):
        return

    class RecordingTree(base):
        _recording = True

        def __init__(self, *a, **k):
            super().__init__(*a, **k)
            REC.reset(self)

        def add(self, pose, parent, cost, *a, **k):
            i = super().add(pose, parent, cost, *a, **k)
            if parent >= 0 and REC.goal_idx < 0 and REC.goal is not None and np.allclose(pose, REC.goal, atol=1e-12):
                REC.goal_idx = i
                REC.note()
            return i

        def reparent(self, *a, **k):
            super().reparent(*a, **k)
            REC.note()

        def prune(self, *a, **k):
            super().prune(*a, **k)
            if REC.goal_idx >= 0 and not self.alive[REC.goal_idx]:
                REC.note()
                REC.goal_idx = -1        # the planner looks for a new goal node

    setattr(mod, name, RecordingTree)


def _init() -> None:
    from cdpr_model import RobotModel
    _STATE["robot"] = RobotModel.default()
    _install_recorder()


def _scene(spec: str):
    from _scenes import load_scene
    cache = _STATE.setdefault("scenes", {})
    if spec not in cache:
        cache.clear()
        cache[spec] = load_scene(spec, _STATE["robot"])
    return cache[spec]


def _scene_spec(family: str, seed: int) -> str:
    return f"clutter:{seed}" if family == "clutter" else family


def run_ours(job: tuple) -> dict:
    from cdpr_planner import AfgRrtStar, PlannerConfig
    variant, family, seed, limit, clock = job
    robot = _STATE["robot"]
    scene = _scene(_scene_spec(family, seed))
    REC.clock = staticmethod(time.process_time if clock == "cpu" else time.perf_counter)
    tick = REC.clock
    # cpu clock: the search stops at `limit` s of this process's CPU time (should_stop, polled every
    # iteration); the wall limit is only a backstop
    cfg = PlannerConfig(sampler=OURS[variant], time_limit=limit if clock == "wall" else 100 * limit + 120,
                        max_iterations=10 ** 7, shortcut=False, spline=False)   # the curve is the search's
    REC.goal = scene.goal.copy()
    box: dict = {}

    def should_stop() -> bool:
        if "k0" not in box:
            box["k0"] = tick()
        return tick() - box["k0"] >= limit

    res = AfgRrtStar(robot, scene, cfg).plan(scene.start, scene.goal, seed=seed, anytime=True,
                                             should_stop=should_stop if clock == "cpu" else None)
    hist = [(t, c) for t, c in REC.history if t <= limit + 0.05]
    row = {"planner": variant, "scene": family, "seed": seed, "success": bool(res.success),
           "message": res.message[:120], "iterations": int(res.stats.iterations),
           "tree_size": int(res.stats.tree_size), "planning_time": float(res.stats.planning_time),
           "cost_history": hist}
    if res.success:
        row["best_cost"] = float(res.stats.best_cost)
        # the recorder must agree with the planner's own final cost
        row["recorder_ok"] = bool(hist) and abs(hist[-1][1] - row["best_cost"]) <= 1e-9 * max(1.0, row["best_cost"])
    return row


def run_peer(job: tuple) -> dict:
    import _planner_ompl as po
    name, family, seed, limit, clock = job
    row = po.run_peer(name, seed, limit, _scene_spec(family, seed), anytime=True, goal_threshold=1e-9,
                      postprocess=False, clock=clock)
    out = {"planner": f"ompl_{name}", "scene": family, "seed": seed, "success": bool(row["success"]),
           "message": row.get("message", "")[:120], "iterations": int(row.get("iterations", -1)),
           "planning_time": float(row["planning_time"]), "cost_history": row["cost_history"]}
    if row["success"]:
        out["best_cost"] = float(row["best_cost"])
        out["goal_gap"] = float(row.get("goal_gap", 0.0))
    return out


# ------------------------------------------------------------------ statistics
def _curve(rows: list[dict], grid: np.ndarray) -> np.ndarray:
    """(runs, len(grid)) best cost at each time (inf before the first solution)."""
    out = np.full((len(rows), grid.size), math.inf)
    for i, r in enumerate(rows):
        for t, c in r["cost_history"]:
            out[i, grid >= t] = np.minimum(out[i, grid >= t], c)
    return out


def _q(vals: np.ndarray, q: float) -> float:
    """Quantile over all runs (inf = not solved yet); an actual sample, inf if it is unsolved."""
    if vals.size == 0:
        return math.nan
    return float(np.quantile(vals, q, method="inverted_cdf"))


def _summary(rows: list[dict], limit: float) -> dict:
    grid = np.array([limit / 4, limit / 2, limit])
    cur = _curve(rows, grid)
    first = np.array([r["cost_history"][0][0] for r in rows if r["cost_history"]], dtype=float)
    s = {"runs": len(rows), "solved": int(np.isfinite(cur[:, -1]).sum()),
         "first_time": [_q(first, 0.25), _q(first, 0.5), _q(first, 0.75)] if first.size else [math.nan] * 3,
         "first_cost_median": _q(np.array([r["cost_history"][0][1] for r in rows if r["cost_history"]]), 0.5)
         if first.size else math.nan}
    for k, name in enumerate(("quarter", "half", "full")):
        col = cur[:, k]
        s[f"cost_{name}"] = [_q(col, 0.25), _q(col, 0.5), _q(col, 0.75)]
        s[f"solved_{name}"] = int(np.isfinite(col).sum())
    s["iterations_median"] = float(np.median([r["iterations"] for r in rows])) if rows else math.nan
    return s


def _fmt3(v: list[float], digits: int = 3) -> str:
    def f(x: float) -> str:
        return "–" if not math.isfinite(x) else f"{x:.{digits}g}"
    return f"{f(v[1])} [{f(v[0])}, {f(v[2])}]"


def _markdown(summary: dict, meta: dict) -> str:
    lim = meta["time_limit"]
    lines = [f"# Convergence in anytime mode ({'quick' if meta['quick'] else 'full'} run)", "",
             f"{meta['runs']} seeds per planner and scene, {lim:g} s of {meta['clock']} time per run (anytime; "
             f"{'CPU time = the planning process own, so the figures do not depend on the machine load' if meta['clock'] == 'cpu' else 'wall clock'}), "
             "objective `combined`; "
             f"backend {meta['backend']}; load average at start {meta['load_average']} on {meta['cpu_count']} CPUs "
             f"{'(other jobs running)' if float(meta['load_average']) > 1.0 else '(idle)'}; bench wall time {meta['wall_s']:.0f} s. Cost = the best solution's cost "
             "(raw path, before post-processing) — median [interquartile range] over all runs, an unsolved run "
             "counting as +inf (– = more than that quantile unsolved). First-solution time over the runs that "
             "found one.", ""]
    for scene, per in summary.items():
        lines += [f"## `{scene}`", "",
                  f"| planner | solved at {lim:g} s | first solution [s] | first cost | cost at {lim / 4:g} s | "
                  f"cost at {lim / 2:g} s | cost at {lim:g} s | final cost / uniform RRT* | iterations |",
                  "|---|---|---|---|---|---|---|---|---|"]
        ref = per.get("rrt_star_uniform", {}).get("cost_full", [math.nan] * 3)[1]
        for name, s in per.items():
            c = s["cost_full"][1]
            ratio = c / ref if math.isfinite(c) and math.isfinite(ref) and ref > 0 else math.nan
            lines.append(f"| `{name}` | {s['solved']}/{s['runs']} | {_fmt3(s['first_time'])} | "
                         f"{s['first_cost_median']:.3g} | {_fmt3(s['cost_quarter'])} | {_fmt3(s['cost_half'])} | "
                         f"{_fmt3(s['cost_full'])} | {'–' if not math.isfinite(ratio) else f'{ratio:.3f}'} | "
                         f"{s['iterations_median']:.0f} |")
        lines.append("")
    lines.append(f"Curves: `bench/results/{meta['stem']}.png`. OMPL: {meta['ompl']}.")
    bad = meta.get("recorder_mismatch", 0)
    lines.append(f"Recorder check (AfgRrtStar's recorded final cost = its reported best cost): "
                 f"{'all agree' if not bad else f'{bad} runs disagree'}.")
    return "\n".join(lines) + "\n"


def _plot(rows: list[dict], scenes: list[str], planners: list[str], limit: float, path: Path, clock: str) -> str:
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as exc:
        return f"no plot ({exc})"
    grid = np.linspace(0.0, limit, 201)[1:]
    fig, axes = plt.subplots(2, len(scenes), figsize=(4.2 * len(scenes), 6.5), squeeze=False,
                             gridspec_kw={"height_ratios": [3, 1.3]}, sharex=True)
    colors = dict(zip(planners, plt.rcParams["axes.prop_cycle"].by_key()["color"]))
    for j, scene in enumerate(scenes):
        ax, ax2 = axes[0, j], axes[1, j]
        for p in planners:
            rs = [r for r in rows if r["scene"] == scene and r["planner"] == p]
            if not rs:
                continue
            cur = _curve(rs, grid)
            med = np.quantile(cur, 0.5, axis=0, method="inverted_cdf")
            lo = np.quantile(cur, 0.25, axis=0, method="inverted_cdf")
            hi = np.quantile(cur, 0.75, axis=0, method="inverted_cdf")
            m = np.isfinite(med)
            ax.plot(grid[m], med[m], color=colors[p], label=p, lw=1.6)
            band = np.isfinite(lo) & np.isfinite(hi)
            hi_b = np.where(np.isfinite(hi), hi, np.nan)
            ax.fill_between(grid, np.where(np.isfinite(lo), lo, np.nan), hi_b, where=band | np.isfinite(lo),
                            color=colors[p], alpha=0.15, lw=0)
            ax2.plot(grid, np.isfinite(cur).mean(axis=0) * 100, color=colors[p], lw=1.4)
        ax.set_title(scene)
        ax.set_ylabel("best cost (median, IQR)")
        ax.grid(alpha=0.3)
        ax2.set_ylabel("solved [%]")
        ax2.set_xlabel(f"{clock} time [s]")
        ax2.set_ylim(-3, 103)
        ax2.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return str(path.relative_to(REPO))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=30, help="seeds 1..N per planner and scene")
    ap.add_argument("--time-limit", type=float, default=5.0, help="anytime budget per run [s]")
    ap.add_argument("--scenes", default=",".join(SCENES), help=f"comma-separated, from {SCENES} or any scenario")
    ap.add_argument("--planners", default=",".join(list(OURS) + [f"ompl_{p}" for p in PEERS]))
    ap.add_argument("--quick", action="store_true", help="2 seeds, 2 s per run")
    ap.add_argument("--clock", choices=("cpu", "wall"), default="cpu",
                    help="budget and curves in the process's CPU time (default: robust to a shared, loaded "
                         "machine) or in wall time")
    ap.add_argument("--timeout", type=float, default=None, help="bound on the whole sweep [s] (default: generous)")
    add_backend_args(ap)
    args = ap.parse_args(argv)
    runs, limit = (2, 2.0) if args.quick else (args.runs, args.time_limit)
    scenes = [s for s in args.scenes.split(",") if s]
    planners = [p for p in args.planners.split(",") if p]
    import _planner_ompl as po
    why = po.ompl_available()
    if why:
        planners = [p for p in planners if not p.startswith("ompl_")]
    ours = [(p, sc, seed, limit, args.clock) for p in planners if p in OURS for sc in scenes for seed in range(1, runs + 1)]
    peers = [(p[5:], sc, seed, limit, args.clock) for p in planners if p.startswith("ompl_")
             for sc in scenes for seed in range(1, runs + 1)]
    t0 = time.perf_counter()
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else math.nan
    # a generous bound: every run's budget plus set-up and post-processing, at the worker count
    bound = args.timeout or (600.0 + (len(ours) + len(peers)) * 40 * (limit + 8.0) / max(1, args.workers))
    with Sweep.from_args(args) as sw:
        # jobs sorted by scene so a worker's scene cache hits
        rows = sw.map(run_ours, sorted(ours, key=lambda j: (j[1], j[2], j[0])), init=_init, timeout=bound)
        rows += sw.map(run_peer, peers, fresh_process=True, timeout=bound)
        backend = sw.describe()
    summary = {sc: {p: _summary([r for r in rows if r["scene"] == sc and r["planner"] == p], limit)
                    for p in planners} for sc in scenes}
    stem = "convergence_quick" if args.quick else "convergence"
    out = REPO / "bench" / "results"
    out.mkdir(parents=True, exist_ok=True)
    meta = {"runs": runs, "time_limit": limit, "scenes": scenes, "planners": planners, "backend": backend,
            "load_average": round(load, 2), "cpu_count": os.cpu_count(), "wall_s": time.perf_counter() - t0,
            "quick": bool(args.quick), "stem": stem, "clock": args.clock,
            "ompl": f"skipped ({why})" if why else f"ompl {po.ompl_version()}, default planner settings",
            "recorder_mismatch": sum(1 for r in rows if r.get("recorder_ok") is False)}
    meta["plot"] = _plot(rows, scenes, planners, limit, out / f"{stem}.png", args.clock)
    md = _markdown(summary, meta)
    print(md)
    (out / f"{stem}.json").write_text(json.dumps({"meta": meta, "summary": summary, "runs": rows}, indent=1,
                                                 allow_nan=True))
    (out / f"{stem}.md").write_text(md)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
