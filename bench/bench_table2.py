"""Reproduce Table II of Mishra, Métillon, Caro (ICRA 2021): N seeded AFG-RRT* runs on icra2021.

For each variant (AFG-RRT* combined = the paper; RRT* with uniform sampling; AFG-RRT* with the
`length` objective) and the same seeds and time budget: mean / max / std of the path-mean γC,
γD, γ (along the smoothed path), iterations and end-to-end time (plan + post-process + timing),
plus median / p95 time and the success rate, beside the paper's values. Runs are spread over
2 processes. OMPL peers (RRTstar, InformedRRTstar, BITstar) are listed as skipped when the
`ompl` package is not importable (adapters not written yet, see docs/planner.md).

    python bench/bench_table2.py [--runs N] [--quick] [--time-limit S] [--scenario NAME]

Writes bench/results/table2.json and bench/results/table2.md.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
for sub in ("src/cdpr_model", "src/cdpr_planner"):
    if str(REPO / sub) not in sys.path:
        sys.path.insert(0, str(REPO / sub))

PAPER = {  # Table II: mean, max, std
    "gamma_c": (0.5542, 0.7122, 0.1104),
    "gamma_d": (0.6934, 0.8237, 0.0978),
    "gamma": (1.0941, 1.4277, 0.1507),
    "iterations": (215, 317, 22),
    "time_s": (13.78 * 60, 15.38 * 60, 1.70 * 60),
}

VARIANTS = {
    "afg_rrt_star": {"sampler": "afg", "objective": "combined"},
    "rrt_star_uniform": {"sampler": "uniform", "objective": "combined"},
    "afg_rrt_star_length": {"sampler": "afg", "objective": "length"},
}

_STATE: dict = {}


def _init(scenario: str) -> None:
    from cdpr_model import RobotModel
    from cdpr_model.scene import Scene
    robot = RobotModel.default()
    _STATE["robot"] = robot
    _STATE["scene"] = Scene.load(scenario, robot)


def _run(job: tuple[str, int, float]) -> dict:
    from cdpr_planner import AfgRrtStar, PlannerConfig
    variant, seed, time_limit = job
    opts = VARIANTS[variant]
    robot, scene = _STATE["robot"], _STATE["scene"]
    cfg = PlannerConfig(sampler=opts["sampler"], time_limit=time_limit)
    t0 = time.perf_counter()
    res = AfgRrtStar(robot, scene, cfg).plan(scene.start, scene.goal, seed=seed, objective=opts["objective"])
    wall = time.perf_counter() - t0
    out = {"variant": variant, "seed": seed, "success": bool(res.success), "error_code": int(res.error_code),
           "message": res.message, "time_s": wall, "iterations": int(res.stats.iterations)}
    if res.success:
        m = res.margins
        out.update(gamma_c=float(np.mean(m.capacity)), gamma_d=float(np.mean(m.dexterity)),
                   gamma=float(np.mean(np.asarray(m.capacity) + np.asarray(m.dexterity))),
                   path_length=float(res.stats.path_length), duration=float(res.stats.trajectory_duration),
                   planning_time=res.stats.planning_time, postprocess_time=res.stats.postprocess_time,
                   timing_time=res.stats.timing_time)
    return out


def _summary(rows: list[dict]) -> dict:
    ok = [r for r in rows if r["success"]]
    s: dict = {"runs": len(rows), "success_rate": len(ok) / max(1, len(rows))}
    for key in ("gamma_c", "gamma_d", "gamma", "iterations", "time_s"):
        vals = np.array([r[key] for r in ok], dtype=float)
        s[key] = ({"mean": float(vals.mean()), "max": float(vals.max()), "std": float(vals.std(ddof=1)) if vals.size > 1 else 0.0}
                  if vals.size else {"mean": math.nan, "max": math.nan, "std": math.nan})
    times = np.array([r["time_s"] for r in rows], dtype=float)
    s["median_time_s"] = float(np.median(times)) if times.size else math.nan
    s["p95_time_s"] = float(np.percentile(times, 95)) if times.size else math.nan
    errors: dict[str, int] = {}
    for r in rows:
        if not r["success"]:
            errors[r["message"][:120]] = errors.get(r["message"][:120], 0) + 1
    s["failures"] = errors
    return s


def _markdown(summary: dict, meta: dict) -> str:
    lines = [f"# Table II reproduction — scenario `{meta['scenario']}`, {meta['runs']} runs, "
             f"time limit {meta['time_limit']} s, {meta['workers']} processes", ""]
    names = {"gamma_c": "γC", "gamma_d": "γD", "gamma": "γ", "iterations": "iterations", "time_s": "time [s]"}
    head = "| metric | paper mean / max / std |" + "".join(f" {v} mean / max / std |" for v in summary) + ""
    lines += [head, "|---|---|" + "---|" * len(summary)]
    for key, label in names.items():
        p = PAPER[key]
        row = f"| {label} | {p[0]:.4g} / {p[1]:.4g} / {p[2]:.4g} |"
        for v in summary.values():
            x = v[key]
            row += f" {x['mean']:.4g} / {x['max']:.4g} / {x['std']:.4g} |"
        lines.append(row)
    lines.append("| success rate | 100 % |" + "".join(f" {v['success_rate'] * 100:.0f} % |" for v in summary.values()))
    lines.append("| median / p95 end-to-end time [s] | 826.8 / – |"
                 + "".join(f" {v['median_time_s']:.3g} / {v['p95_time_s']:.3g} |" for v in summary.values()))
    lines.append("")
    for name, v in summary.items():
        for msg, n in v["failures"].items():
            lines.append(f"- {name}: {n} × {msg}")
    lines.append(f"- OMPL peers: {meta['ompl']}")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=100)
    ap.add_argument("--quick", action="store_true", help="5 runs per variant, 10 s limit (< 30 s)")
    ap.add_argument("--time-limit", type=float, default=30.0)
    ap.add_argument("--scenario", default="icra2021")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args(argv)
    runs, limit = (5, min(args.time_limit, 3.0)) if args.quick else (args.runs, args.time_limit)
    try:
        import ompl  # noqa: F401
        ompl_note = "ompl importable, but the RRTstar/InformedRRTstar/BITstar adapters are not implemented yet: skipped"
    except ImportError:
        ompl_note = "skipped (the `ompl` package is not importable)"
    jobs = [(v, seed, limit) for v in VARIANTS for seed in range(1, runs + 1)]
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=args.workers, initializer=_init, initargs=(args.scenario,)) as ex:
        rows = list(ex.map(_run, jobs, chunksize=1))
    summary = {v: _summary([r for r in rows if r["variant"] == v]) for v in VARIANTS}
    meta = {"scenario": args.scenario, "runs": runs, "time_limit": limit, "workers": args.workers,
            "wall_s": time.perf_counter() - t0, "ompl": ompl_note, "paper": PAPER}
    md = _markdown(summary, meta)
    print(md)
    out = REPO / "bench" / "results"
    out.mkdir(parents=True, exist_ok=True)
    (out / "table2.json").write_text(json.dumps({"meta": meta, "summary": summary, "runs": rows}, indent=1,
                                                allow_nan=True))
    (out / "table2.md").write_text(md)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
