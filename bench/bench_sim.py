#!/usr/bin/env python3
"""Simulation speed of the virtual prototype + cable-length PID (cdpr_controller_sim), issue 24.

Every closed-loop case runs with both step backends in the same process, the numpy loop (the
oracle, "before") and the compiled step of ``stepjit.py`` ("after"), and reports the real-time
factor per CPU second of this process (``time.process_time``: what the code costs, less
sensitive to the other processes on this shared machine) and per wall second, the CPU µs per
1 ms step, and what the 50 Hz collision monitor costs (checks, CPU share). Cases: the RK4
physics step alone (numpy), the closed loop (PID + fault monitor + logging) without and with
the collision check of the icra2021 scene, and the planned default scenario (AFG-RRT*, seeds
1–3) executed with that check, with the paper's §V-B comparison for seed 1. The load average
is printed before and after. Goal (issue 24): >= 100x real time per CPU second with the
collision monitor on.

    python bench/bench_sim.py [--quick] [--seeds 1 2 3]
"""
from __future__ import annotations

import argparse
import json
import os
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
                                 run_trajectory, stepjit)

REPEATS = 3   # the box is shared: each case is run a few times, the median CPU factor is reported
BACKENDS = ("numpy", "numba")


def _row(label: str, backend: str, results: list) -> dict:
    """The row of a case: the median run by CPU real-time factor (and the best)."""
    rtf = [r.real_time_factor_cpu for r in results]
    r = results[int(np.argsort(rtf)[len(rtf) // 2])]
    return {"case": label, "backend": r.step_backend, "requested": backend, "sim_s": r.sim_time,
            "cpu_s": r.cpu_time, "wall_s": r.wall_time, "rtf_cpu": r.real_time_factor_cpu,
            "rtf_cpu_best": max(rtf), "rtf_wall": r.real_time_factor, "us_cpu_per_step": r.cpu_time / max(r.steps, 1) * 1e6,
            "collision_checks": r.collision_checks, "collision_cpu_s": r.collision_cpu_time,
            "collision_share": r.collision_cpu_time / r.cpu_time if r.cpu_time > 0 else 0.0,
            "state": r.state_name, "faults": [f.label for f in r.faults], "tracking_rms_mm": r.tracking_error_rms * 1e3,
            "tracking_max_mm": r.tracking_error_max * 1e3, "length_error_rms_mm": r.length_error_rms * 1e3,
            "length_error_max_mm": r.length_error_max * 1e3, "min_tension": r.min_tension,
            "max_tension": r.max_tension, "repeats": len(results), "_result": r}


def bench_physics(robot: RobotModel, seconds: float, repeats: int) -> dict:
    proto = VirtualPrototype(robot)
    pose = pose_from_xyz_yaw(np.array([1.8, 2.1, 1.0]))
    proto.reset(pose, feasible_tensions(robot, pose).tensions[0])
    tau = proto.motor_torque.copy()
    n = int(round(seconds / proto.params.dt))
    cpu = []
    wall = []
    for _ in range(repeats):
        c0, t0 = time.process_time(), time.perf_counter()
        for _ in range(n):
            proto.step(tau)
        cpu.append(time.process_time() - c0)
        wall.append(time.perf_counter() - t0)
    c, w = float(np.median(cpu)), float(np.median(wall))
    return {"case": "RK4 physics step only (VirtualPrototype.step)", "backend": "numpy", "sim_s": seconds,
            "cpu_s": c, "wall_s": w, "rtf_cpu": seconds / c, "rtf_cpu_best": seconds / min(cpu), "rtf_wall": seconds / w,
            "us_cpu_per_step": c / n * 1e6, "collision_checks": 0, "collision_share": 0.0, "state": "–", "faults": []}


def bench_case(robot: RobotModel, scene, trajectory, label: str, repeats: int, compare: bool = False) -> list[dict]:
    cfg = ControllerConfig.default()
    rows = []
    for backend in BACKENDS:
        if backend == "numba" and not stepjit.AVAILABLE:
            continue
        rows.append(_row(label, backend, [run_trajectory(robot, scene, trajectory, cfg, compare=compare,
                                                         step_backend=backend) for _ in range(repeats)]))
    if len(rows) == 2:
        a, b = rows[0]["_result"], rows[1]["_result"]
        rows[1]["max_pose_difference_vs_numpy"] = float(np.max(np.abs(a.log_poses - b.log_poses), initial=0.0)) \
            if a.log_poses.shape == b.log_poses.shape else float("nan")
        rows[1]["same_faults_as_numpy"] = [f.label for f in a.faults] == [f.label for f in b.faults]
        rows[1]["cpu_speedup_vs_numpy"] = rows[1]["rtf_cpu"] / rows[0]["rtf_cpu"]
    return rows


def _traj(robot: RobotModel, waypoints, seconds: float):
    half = max(seconds / 2 - 0.25, 4.5)      # within the cable speed limit (the controller refuses faster)
    return pose_trajectory(robot, waypoints, [half, half], rate=100.0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true", help="short runs, one repeat, seed 1 only")
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3], help="planner seeds of the planned cases")
    args = ap.parse_args()
    seconds = 2.0 if args.quick else 10.0
    repeats = 1 if args.quick else REPEATS
    seeds = args.seeds[:1] if args.quick else args.seeds
    load_before = os.getloadavg()
    robot = RobotModel.default()
    warm = stepjit.warm_up()
    free = pose_from_xyz_yaw(np.array([[1.8, 0.4, 0.1], [1.8, 0.8, 0.7], [1.4, 1.8, 1.1]]), np.array([0.0, 0.05, 0.2]))
    rows = [bench_physics(robot, seconds, repeats)]
    rows += bench_case(robot, None, _traj(robot, free, seconds), "closed loop, no collision check", repeats)
    from cdpr_model import Scene
    scene = Scene.default(robot)
    # Mid-air, yawed (at zero yaw the crossed cable pairs of this layout touch, which the scene
    # reports as a collision); only the speed matters here.
    wps = pose_from_xyz_yaw(np.array([[1.8, 1.2, 1.4], [1.6, 1.6, 1.6], [1.4, 2.2, 1.5]]), np.array([0.15, 0.2, 0.25]))
    rows += bench_case(robot, scene, _traj(robot, wps, seconds), "closed loop + 50 Hz collision check", repeats)
    comparison: dict = {}
    from cdpr_planner import AfgRrtStar, PlannerConfig
    for seed in seeds:
        plan = AfgRrtStar(robot, scene, PlannerConfig()).plan(scene.start, scene.goal, seed=seed)
        label = f"planned icra2021 seed {seed} + 50 Hz collision check"
        if not plan.success:
            rows.append({"case": label, "skipped": f"planning failed: {plan.message}"})
            continue
        case = bench_case(robot, scene, plan.trajectory, label, repeats, compare=seed == seeds[0])
        rows += case
        res = case[-1]["_result"]
        if seed == seeds[0] and res.comparison is not None:
            comparison = res.comparison.as_dict()
    load_after = os.getloadavg()
    print(f"load average (1, 5, 15 min): before {load_before[0]:.2f} {load_before[1]:.2f} {load_before[2]:.2f}, "
          f"after {load_after[0]:.2f} {load_after[1]:.2f} {load_after[2]:.2f}; compiled step warm-up {warm:.2f} s")
    print()
    print(f"| case | step | sim [s] | CPU [s] | ×real time per CPU s (median of {repeats}) | per wall s "
          "| CPU µs / 1 ms step | collision checks | their CPU share | end state |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        if "skipped" in r:
            print(f"| {r['case']} | – | – | – | skipped ({r['skipped']}) | – | – | – | – | – |")
            continue
        end = r.get("state", "–") + (" " + ", ".join(r["faults"][:2]) if r.get("faults") else "")
        print(f"| {r['case']} | {r['backend']} | {r['sim_s']:.2f} | {r['cpu_s']:.3f} | {r['rtf_cpu']:.1f}× "
              f"| {r['rtf_wall']:.1f}× | {r['us_cpu_per_step']:.2f} | {r['collision_checks']} "
              f"| {100 * r['collision_share']:.0f} % | {end} |")
    print()
    for r in rows:
        if "cpu_speedup_vs_numpy" in r:
            print(f"{r['case']}: compiled / numpy CPU real-time factor {r['cpu_speedup_vs_numpy']:.1f}; max |pose "
                  f"difference| {r['max_pose_difference_vs_numpy']:.1e}; same faults: {r['same_faults_as_numpy']}")
    planned = next((r for r in rows if r["case"].startswith("planned") and r.get("backend") == "numba"), None)
    if planned is not None:
        print()
        print(f"Planned trajectory ({planned['case']}): tracking error (encoder) RMS {planned['tracking_rms_mm']:.4f} mm, "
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
    for r in rows:
        r.pop("_result", None)
    out = {"bench": "bench_sim", "quick": args.quick, "control_rate_hz": 1000.0, "num_cables": robot.num_cables,
           "goal_rtf_cpu": 100.0, "python": sys.version.split()[0], "numpy": np.__version__,
           "machine": platform.machine(), "load_before": load_before, "load_after": load_after,
           "warm_up_s": warm, "rows": rows, "planned_comparison": comparison}
    dest = ROOT / "bench" / "results"
    dest.mkdir(parents=True, exist_ok=True)
    (dest / "bench_sim.json").write_text(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
