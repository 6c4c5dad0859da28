#!/usr/bin/env python3
"""Timing bench (issue 13): TOPP-RA under tension bounds vs the kinematic-only timing.

For the default robot and the fast-winch robot (config/robot/icra2021_8cable_fast.yaml), seeds
1..N of the default scenario: plan once (PlannerConfig(), first solution), then time the same
smoothed path with both methods (interleaved, best of ``--repeats``), execute both in the
simulator (cdpr_controller_sim.run_trajectory) and report durations, timing cost against the
plan time, and executed vs planned tensions. Writes bench/results/timing.{json,md}.

    python bench/bench_timing.py [--seeds 3] [--repeats 3] [--no-execute]
"""
from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np

from cdpr_model import RobotModel, Scene
from cdpr_model.paths import config_path
from cdpr_planner import AfgRrtStar, PlannerConfig
from cdpr_planner.timing import time_parameterize

OUT = Path(__file__).resolve().parent / "results"


def _best(fn, repeats):
    best, out = float("inf"), None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--no-execute", action="store_true")
    args = ap.parse_args()
    cfg = PlannerConfig()
    rows = []
    for robot in (RobotModel.default(), RobotModel.from_yaml(config_path("robot", "icra2021_8cable_fast.yaml"))):
        scene = Scene.default(robot)
        for seed in range(1, args.seeds + 1):
            res = AfgRrtStar(robot, scene, cfg).plan(scene.start, scene.goal, seed=seed)
            if not res.success:
                rows.append({"robot": robot.name, "seed": seed, "error": res.message})
                continue
            row = {"robot": robot.name, "seed": seed, "plan_total_s": res.stats.total_time,
                   "plan_timing_s": res.stats.timing_time}
            for method in ("kinematic", "toppra"):
                dt, tr = _best(lambda: time_parameterize(
                    robot, res.smoothed_path, rate=cfg.trajectory_rate, speed_scale=cfg.speed_scale,
                    acceleration_scale=cfg.acceleration_scale, angle_weight=cfg.angle_weight, method=method,
                    tension_margin=cfg.tension_margin, speed_margin=cfg.tension_speed_margin,
                    smoothing_time=cfg.timing_smoothing, grid_step=cfg.timing_grid_step), args.repeats)
                row[f"{method}_time_s"] = dt
                row[f"{method}_duration_s"] = tr.duration
                row[f"{method}_planned_min_n"] = float(tr.efforts.min())
                if not args.no_execute:
                    from cdpr_controller_sim import ControllerConfig, run_trajectory
                    ex = run_trajectory(robot, scene, tr, ControllerConfig.default())
                    inside = ex.log_times <= tr.duration
                    at = np.column_stack([np.interp(ex.log_times[inside], tr.times, tr.efforts[:, i])
                                          for i in range(robot.num_cables)])
                    row[f"{method}_executed_min_n"] = ex.min_tension
                    row[f"{method}_executed_max_n"] = ex.max_tension
                    row[f"{method}_faults"] = sorted(set(ex.fault_codes))
                    row[f"{method}_max_gap_n"] = float(np.abs(ex.log_tensions[inside] - at).max())
            rows.append(row)
            print(json.dumps(row), flush=True)
    OUT.mkdir(exist_ok=True)
    meta = {"date": time.strftime("%Y-%m-%d %H:%M"), "load_average": os.getloadavg()[0], "rows": rows}
    (OUT / "timing.json").write_text(json.dumps(meta, indent=1))
    head = ("| robot | seed | plan total [s] | timing toppra / kinematic [ms] | duration toppra / kinematic [s] "
            "| executed min tension toppra / kinematic [N] | max planned-executed gap toppra [N] | kinematic faults |")
    lines = [f"Measured {meta['date']}, load average {meta['load_average']:.1f} (2 cores, shared).", "", head,
             "|" + "---|" * 8]
    for r in rows:
        if "error" in r:
            lines.append(f"| {r['robot']} | {r['seed']} | failed: {r['error']} |")
            continue
        ex = ("{:.2f} / {:.2f}".format(r.get("toppra_executed_min_n", float("nan")),
                                       r.get("kinematic_executed_min_n", float("nan"))))
        lines.append(f"| {r['robot']} | {r['seed']} | {r['plan_total_s']:.2f} | {1e3 * r['toppra_time_s']:.0f} / "
                     f"{1e3 * r['kinematic_time_s']:.0f} | {r['toppra_duration_s']:.2f} / {r['kinematic_duration_s']:.2f} "
                     f"| {ex} | {r.get('toppra_max_gap_n', float('nan')):.2f} | "
                     f"{', '.join(r.get('kinematic_faults', [])) or '-'} |")
    (OUT / "timing.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
