#!/usr/bin/env python3
"""Simulation speed of the virtual prototype + cable-length PID (cdpr_controller_sim).

Reports the real-time factor (simulated s per wall s) of: the RK4 physics step alone, the
closed loop (PID + fault monitor + logging) without collision checks, the closed loop with
the 50 Hz collision check of the default scene, and the default scenario's planned
trajectory (AFG-RRT*, seed 1) executed with that check, with the paper's §V-B comparison
(planned vs executed mean γC, γD and minimum clearances).
Goal: >= 20x real time for the 8-cable robot at 1 kHz (closed loop).

    python bench/bench_sim.py [--quick]
"""
from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
for pkg in ("cdpr_model", "cdpr_planner", "cdpr_controller_sim"):
    sys.path.insert(0, str(ROOT / "src" / pkg))

import numpy as np  # noqa: E402

from cdpr_model import RobotModel, pose_from_xyz_yaw  # noqa: E402
from cdpr_controller_sim import (ControllerConfig, VirtualPrototype, feasible_tensions, pose_trajectory,  # noqa: E402
                                 run_trajectory)


REPEATS = 3   # the box is shared: report the best of a few runs (and keep the median)


def _best_of(run, repeats: int) -> dict:
    """Run ``run()`` ``repeats`` times; the row of the fastest run, plus the median factor."""
    rows = [run() for _ in range(repeats)]
    best = max(rows, key=lambda r: r["rtf"])
    return best | {"rtf_median": float(np.median([r["rtf"] for r in rows])), "repeats": repeats}


def bench_physics(robot: RobotModel, seconds: float) -> dict:
    proto = VirtualPrototype(robot)
    pose = pose_from_xyz_yaw(np.array([1.8, 2.1, 1.0]))
    proto.reset(pose, feasible_tensions(robot, pose).tensions[0])
    tau = proto.motor_torque.copy()
    n = int(round(seconds / proto.params.dt))

    def run() -> dict:
        t0 = time.perf_counter()
        for _ in range(n):
            proto.step(tau)
        wall = time.perf_counter() - t0
        return {"case": "RK4 physics step only", "sim_s": seconds, "wall_s": wall, "rtf": seconds / wall,
                "us_per_step": wall / n * 1e6}
    return _best_of(run, REPEATS)


def bench_closed_loop(robot: RobotModel, scene, seconds: float, label: str, waypoints=None) -> dict:
    if waypoints is None:
        waypoints = pose_from_xyz_yaw(np.array([[1.8, 0.4, 0.1], [1.8, 0.8, 0.7], [1.4, 1.8, 1.1]]),
                                      np.array([0.0, 0.05, 0.2]))
    half = max(seconds / 2 - 0.25, 4.5)      # within the cable speed limit (the controller refuses faster)
    tr = pose_trajectory(robot, waypoints, [half, half], rate=100.0)
    cfg = ControllerConfig.default()

    def run() -> dict:
        res = run_trajectory(robot, scene, tr, cfg, compare=False)
        return {"case": label, "sim_s": res.sim_time, "wall_s": res.wall_time, "rtf": res.real_time_factor,
                "us_per_step": res.wall_time / max(res.steps, 1) * 1e6, "state": res.state_name,
                "faults": [f.label for f in res.faults], "tracking_rms_mm": res.tracking_error_rms * 1e3}
    return _best_of(run, REPEATS)


def bench_planned(robot: RobotModel, scene, seed: int = 1) -> tuple[dict, dict]:
    from cdpr_planner import AfgRrtStar, PlannerConfig
    t0 = time.perf_counter()
    plan = AfgRrtStar(robot, scene, PlannerConfig()).plan(scene.start, scene.goal, seed=seed)
    plan_s = time.perf_counter() - t0
    label = f"planned default scenario (seed {seed}) + 50 Hz collision check"
    if not plan.success:
        return {"case": label, "skipped": f"planning failed: {plan.message}"}, {}
    res = run_trajectory(robot, scene, plan.trajectory, ControllerConfig.default())
    row = {"case": label, "sim_s": res.sim_time, "wall_s": res.wall_time, "rtf": res.real_time_factor,
           "us_per_step": res.wall_time / max(res.steps, 1) * 1e6, "state": res.state_name,
           "faults": [f.label for f in res.faults], "tracking_rms_mm": res.tracking_error_rms * 1e3,
           "tracking_max_mm": res.tracking_error_max * 1e3, "length_error_rms_mm": res.length_error_rms * 1e3,
           "length_error_max_mm": res.length_error_max * 1e3, "min_tension": res.min_tension,
           "max_tension": res.max_tension, "plan_s": plan_s}
    return row, (res.comparison.as_dict() if res.comparison is not None else {})


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true", help="short runs (< 30 s total)")
    args = ap.parse_args()
    seconds = 2.0 if args.quick else 10.0
    robot = RobotModel.default()
    rows = [bench_physics(robot, seconds), bench_closed_loop(robot, None, seconds, "closed loop, no collision check")]
    scene = None
    try:
        from cdpr_model import Scene  # type: ignore[attr-defined]
        scene = Scene.default(robot)
    except Exception as exc:  # the collision library may not be there yet
        rows.append({"case": "closed loop + 50 Hz collision check", "skipped": f"{type(exc).__name__}: {exc}"})
    if scene is not None:
        # Mid-air, yawed (at zero yaw the crossed cable pairs of this layout touch, which the
        # scene reports as a collision); only the speed matters here.
        wps = pose_from_xyz_yaw(np.array([[1.8, 1.2, 1.4], [1.6, 1.6, 1.6], [1.4, 2.2, 1.5]]),
                                np.array([0.15, 0.2, 0.25]))
        rows.append(bench_closed_loop(robot, scene, seconds, "closed loop + 50 Hz collision check (icra2021 scene)",
                                      wps))
    comparison: dict = {}
    if scene is not None:
        try:
            row, comparison = bench_planned(robot, scene)
        except ImportError as exc:  # the planner may not be importable
            row = {"case": "planned default scenario", "skipped": f"{type(exc).__name__}: {exc}"}
        rows.append(row)
    print(f"| case | sim time [s] | wall [s] | real-time factor (best of {REPEATS}) | median | µs / 1 ms step "
          "| end state |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        if "skipped" in r:
            print(f"| {r['case']} | – | – | skipped ({r['skipped']}) | – | – | – |")
        else:
            end = r.get("state", "–") + (" " + ", ".join(r["faults"][:2]) if r.get("faults") else "")
            med = f"{r['rtf_median']:.1f}x" if "rtf_median" in r else "–"
            print(f"| {r['case']} | {r['sim_s']:.2f} | {r['wall_s']:.3f} | {r['rtf']:.1f}x | {med} "
                  f"| {r['us_per_step']:.1f} | {end} |")
    planned = next((r for r in rows if r["case"].startswith("planned") and "skipped" not in r), None)
    if planned is not None:
        print()
        print(f"Planned trajectory: tracking error (encoder) RMS {planned['tracking_rms_mm']:.4f} mm, "
              f"max {planned['tracking_max_mm']:.4f} mm; geometric RMS {planned['length_error_rms_mm']:.3f} mm, "
              f"max {planned['length_error_max_mm']:.3f} mm; tensions {planned['min_tension']:.2f}.."
              f"{planned['max_tension']:.2f} N")
    if comparison:
        print()
        print("| paper §V-B comparison | planned | executed |")
        print("|---|---|---|")
        c = comparison
        print(f"| mean γC | {c['planned_mean_capacity']:.4f} | {c['executed_mean_capacity']:.4f} |")
        print(f"| mean γD | {c['planned_mean_dexterity']:.4f} | {c['executed_mean_dexterity']:.4f} |")
        print(f"| min cable/obstacle clearance [cm] | {100 * c['planned_min_cable_obstacle_clearance']:.2f} | "
              f"{100 * c['executed_min_cable_obstacle_clearance']:.2f} |")
        print(f"| min platform/obstacle clearance [cm] | {100 * c['planned_min_platform_obstacle_clearance']:.2f} | "
              f"{100 * c['executed_min_platform_obstacle_clearance']:.2f} |")
        print(f"| max position deviation [mm] | – | {1000 * c['max_position_deviation']:.3f} |")
    out = {"bench": "bench_sim", "quick": args.quick, "control_rate_hz": 1000.0, "num_cables": robot.num_cables,
           "goal_rtf": 20.0, "python": sys.version.split()[0], "numpy": np.__version__,
           "machine": platform.machine(), "rows": rows, "planned_comparison": comparison}
    dest = ROOT / "bench" / "results"
    dest.mkdir(parents=True, exist_ok=True)
    (dest / "bench_sim.json").write_text(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
