"""Does the objective matter? AFG-RRT* in anytime mode under each objective, same seeds.

In the paper's first-solution mode the AFG tree is nearly a chain, so `combined` and `length`
give the same path (bench_table2). An objective can act only through choose-parent and rewiring,
which is what anytime mode keeps doing until its time limit. This bench runs seeds 1..N for each
objective (`combined`, `capacity`, `dexterity`, `length`) in anytime mode with the same time
limit and reports, per objective, the path means of γC, γD, γ along the smoothed path, the path
length, the iterations and the success rate.

    python bench/bench_objectives.py [--runs N] [--time-limit S] [--workers W] [--quick]
                                     [--backend local|ray] [--address A]

Writes bench/results/objectives.json and objectives.md (``--quick``: objectives_quick.*).
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
for sub in ("src/cdpr_model", "src/cdpr_planner", "bench"):
    if str(REPO / sub) not in sys.path:
        sys.path.insert(0, str(REPO / sub))

from _sweep import Sweep, add_backend_args  # noqa: E402

OBJECTIVES = ("combined", "capacity", "dexterity", "length")
_STATE: dict = {}


def _init(scenario: str) -> None:
    from cdpr_model import RobotModel, Scene
    robot = RobotModel.default()
    _STATE["robot"], _STATE["scene"] = robot, Scene.load(scenario, robot)


def _run(job: tuple[str, int, float]) -> dict:
    from cdpr_planner import AfgRrtStar, PlannerConfig
    objective, seed, limit = job
    robot, scene = _STATE["robot"], _STATE["scene"]
    res = AfgRrtStar(robot, scene, PlannerConfig(time_limit=limit)).plan(
        scene.start, scene.goal, seed=seed, objective=objective, anytime=True)
    out = {"objective": objective, "seed": seed, "success": bool(res.success), "message": res.message,
           "iterations": int(res.stats.iterations), "tree_size": int(res.stats.tree_size)}
    if res.success:
        cap = np.asarray(res.margins.capacity, dtype=float)
        dex = np.asarray(res.margins.dexterity, dtype=float)
        # arc-length means (the planner's statistics, issue 22)
        out.update(gamma_c=float(res.stats.mean_capacity), gamma_d=float(res.stats.mean_dexterity),
                   gamma=float(res.stats.mean_global_index),
                   min_capacity=float(cap.min()), path_length=float(res.stats.path_length))
    return out


def _mean_std(rows: list[dict], key: str) -> str:
    vals = np.array([r[key] for r in rows if r["success"]], dtype=float)
    return f"{vals.mean():.4g} ± {vals.std():.2g}" if vals.size else "–"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=20, help="seeds 1..N per objective")
    ap.add_argument("--time-limit", type=float, default=3.0, help="anytime budget per run [s]")
    add_backend_args(ap)
    ap.add_argument("--scenario", default="icra2021")
    ap.add_argument("--quick", action="store_true", help="2 seeds, 1 s each")
    args = ap.parse_args(argv)
    runs, limit = (2, 1.0) if args.quick else (args.runs, args.time_limit)
    t0 = time.perf_counter()
    jobs = [(o, seed, limit) for o in OBJECTIVES for seed in range(1, runs + 1)]
    with Sweep.from_args(args) as sw:
        rows = sw.map(_run, jobs, init=_init, initargs=(args.scenario,))
    lines = [f"# Objectives in anytime mode — scenario `{args.scenario}`", "",
             f"{runs} seeds per objective, anytime time limit {limit:g} s, {args.workers} processes; "
             f"bench wall time {time.perf_counter() - t0:.0f} s. Path means along the smoothed path "
             "(mean ± std over seeds).", "",
             "| objective | success | γC | γD | γ | min γC | path length [m] | iterations |",
             "|---|---|---|---|---|---|---|---|"]
    for o in OBJECTIVES:
        rs = [r for r in rows if r["objective"] == o]
        ok = sum(r["success"] for r in rs)
        lines.append(f"| `{o}` | {ok}/{len(rs)} | " + " | ".join(
            _mean_std(rs, k) for k in ("gamma_c", "gamma_d", "gamma", "min_capacity", "path_length", "iterations"))
            + " |")
    md = "\n".join(lines) + "\n"
    print(md)
    out = REPO / "bench" / "results"
    out.mkdir(parents=True, exist_ok=True)
    stem = "objectives_quick" if args.quick else "objectives"
    (out / f"{stem}.json").write_text(json.dumps({"runs": rows, "time_limit": limit}, indent=1, allow_nan=True))
    (out / f"{stem}.md").write_text(md)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
