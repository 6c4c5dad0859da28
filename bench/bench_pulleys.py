#!/usr/bin/env python3
"""The paper's §V-B gap, reproduced: plan without pulleys, execute on a plant with pulleys.

The paper's experiment (§V-B) reports mean γC, γD and the closest cable/obstacle and
platform/obstacle distances of the executed path beside the simulated (planned) ones, and
attributes the differences to the pulleys its model leaves out. Here the default robot
(icra2021_8cable) plans on the default scenario (AfgRrtStar, point exits, as the paper), and
the trajectory is executed by the cable-length PID on a virtual prototype whose exit points are
swivelling pulleys of radius ρ (``run_trajectory(..., plant=robot.with_pulleys(...))``; the
encoders are homed against the planner's model at the start pose, the reference lengths come
from the planner's model, as on the real robot). The paper publishes no pulley radius: ρ is
swept (1, 2, 4 cm), swivel axis vertical (cable entering upward, as CAROCA's CASPR set).

Executed metrics: margins of the executed poses on the pulley model (what the plant has) and on
the planner's model; clearances with the cable spans starting at the pulleys' leaving points.
Runs with the default fault limits first; when a cable goes slack there (the unmodelled wrap
changes the lengths by ~ρ along the path, the redundant robot's internal tension absorbs it),
the run is repeated with the slack monitor off ("executed anyway", slack cables simulated) so
the whole path is compared. A control row plans on the pulley model too (ρ = 2 cm) and executes
on that plant: the gap closes. Also the prototype's step cost with and without pulleys (same run).

    python bench/bench_pulleys.py [--quick]

Prints markdown tables; writes bench/results/bench_pulleys.json.
"""
from __future__ import annotations

import argparse
import json
import math
import platform
import sys
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
for pkg in ("cdpr_model", "cdpr_planner", "cdpr_controller_sim"):
    sys.path.insert(0, str(ROOT / "src" / pkg))

import numpy as np  # noqa: E402

from cdpr_model import RobotModel, Scene, pose_from_xyz_yaw  # noqa: E402
from cdpr_model.pulleys import Pulleys  # noqa: E402
from cdpr_controller_sim import ControllerConfig, VirtualPrototype, feasible_tensions, run_trajectory  # noqa: E402
from cdpr_controller_sim.results import compare_paths  # noqa: E402

RADII = (0.01, 0.02, 0.04)          # [m] assumption: the paper gives none
AXIS = (0.0, 0.0, 1.0)
CONTROL_RADIUS = 0.02               # the control row: planned on the pulley model, executed on it
#: The paper's §V-B, quoted: experiment (simulation).
PAPER = {"mean γC": "0.5396 (0.5232)", "mean γD": "0.6355 (0.6345)",
         "closest cable/obstacle [cm]": "0.8 (1.2) and 5.7 (8) at two instants",
         "closest platform/obstacle [cm]": "≈ 8 (10)"}


def step_cost(robot: RobotModel, plant: RobotModel, steps: int) -> dict:
    """µs per RK4 step, point exits vs pulleys (+ homed encoders), interleaved, best of 5."""
    pose = pose_from_xyz_yaw(np.array([1.8, 2.1, 1.0]))
    protos = {"point": VirtualPrototype(robot), "pulleys": VirtualPrototype(plant, encoder_model=robot)}
    for p in protos.values():
        p.reset(pose, feasible_tensions(p.robot, pose).tensions[0])
    best = dict.fromkeys(protos, math.inf)
    for _ in range(5):
        for name, p in protos.items():
            tau = p.motor_torque.copy()
            t0 = time.perf_counter()
            for _ in range(steps):
                p.step(tau)
            best[name] = min(best[name], (time.perf_counter() - t0) / steps * 1e6)
    return {"point_us": best["point"], "pulleys_us": best["pulleys"], "ratio": best["pulleys"] / best["point"]}


def _executed_at(res, times: np.ndarray) -> np.ndarray:
    """Executed poses at the planned instants (linear in the 100 Hz log, normalized quaternion)."""
    lt, lp = res.log_times, res.log_poses
    i = np.clip(np.searchsorted(lt, times, side="right") - 1, 0, lt.size - 2)
    s = np.clip((times - lt[i]) / (lt[i + 1] - lt[i]), 0.0, 1.0)[:, None]
    a, b = lp[i], lp[i + 1].copy()
    b[:, 3:] *= np.where(np.sum(a[:, 3:] * b[:, 3:], axis=1, keepdims=True) < 0, -1.0, 1.0)
    out = a + s * (b - a)
    out[:, 3:] /= np.linalg.norm(out[:, 3:], axis=1, keepdims=True)
    return out


def execute(robot, scene, plant, plant_scene, traj, cfg, samples: int) -> dict:
    res = run_trajectory(robot, plant_scene if plant is not None else scene, traj, cfg, compare=False, plant=plant)
    tr_t, tr_p = np.asarray(traj.times), np.asarray(traj.poses)
    sel = tr_t <= res.log_times[-1] + 1e-9
    planned, executed = tr_p[sel], _executed_at(res, tr_t[sel])
    model = compare_paths(robot, scene, planned, executed, max_samples=samples)
    phys = model if plant is None else compare_paths(plant, plant_scene, planned, executed, max_samples=samples)
    below = np.any(res.log_tensions < robot.t_min, axis=1)
    return {
        "state": res.state_name, "faults": [f.label for f in res.faults][:4],
        "first_fault_s": (min(f.time for f in res.faults) if res.faults else None),
        "fraction_executed": float(tr_t[sel][-1] / tr_t[-1]),
        "planned_gc": model.planned_mean_capacity, "planned_gd": model.planned_mean_dexterity,
        "planned_cable_cm": 100 * model.planned_min_cable_obstacle_clearance,
        "planned_platform_cm": 100 * model.planned_min_platform_obstacle_clearance,
        "exec_gc_plant": phys.executed_mean_capacity, "exec_gd_plant": phys.executed_mean_dexterity,
        "exec_gc_model": model.executed_mean_capacity, "exec_gd_model": model.executed_mean_dexterity,
        "exec_cable_cm": 100 * phys.executed_min_cable_obstacle_clearance,
        "exec_platform_cm": 100 * phys.executed_min_platform_obstacle_clearance,
        "exec_cable_cm_from_D": 100 * model.executed_min_cable_obstacle_clearance,
        "max_deviation_cm": 100 * model.max_position_deviation,
        "tracking_rms_mm": 1e3 * res.tracking_error_rms, "tracking_max_mm": 1e3 * res.tracking_error_max,
        "length_error_rms_mm": 1e3 * res.length_error_rms, "length_error_max_mm": 1e3 * res.length_error_max,
        "min_tension": res.min_tension, "max_tension": res.max_tension,
        "slack_fraction": float(np.mean(below)) if below.size else 0.0, "samples": model.num_samples,
        "wall_s": res.wall_time,
    }


def render(rows: list[dict], cost: dict) -> None:
    """The markdown tables of a run (also from a saved JSON: ``render(doc["rows"], doc["step_cost"])``)."""
    ok = [r for r in rows if "skipped" not in r]
    print()
    print("| seed | ρ [cm] | default limits | compared run | mean γC planned → executed (plant; planner's model) "
          "| mean γD planned → executed (plant; planner's model) | min cable/obstacle [cm] planned → executed "
          "| min platform/obstacle [cm] planned → executed | max pose deviation [cm] | length error RMS / max [mm] "
          "| encoder tracking RMS [mm] | tensions [N] (time below t_min) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in ok:
        d = r["default_limits"]
        dl = d["state"] if not d["faults"] else f"{d['faults'][0]} at {d['first_fault_s']:.2f} s"
        run = r["run"] if r["state"] == "SUCCEEDED" else \
            f"{r['run']}: {r['faults'][0]} at {r['first_fault_s']:.2f} s, {100 * r['fraction_executed']:.0f} % compared"
        print(f"| {r['seed']} | {r['radius_cm']:.0f} | {dl} | {run} "
              f"| {r['planned_gc']:.4f} → {r['exec_gc_plant']:.4f}; {r['exec_gc_model']:.4f} "
              f"| {r['planned_gd']:.4f} → {r['exec_gd_plant']:.4f}; {r['exec_gd_model']:.4f} "
              f"| {r['planned_cable_cm']:.2f} → {r['exec_cable_cm']:.2f} "
              f"| {r['planned_platform_cm']:.2f} → {r['exec_platform_cm']:.2f} | {r['max_deviation_cm']:.2f} "
              f"| {r['length_error_rms_mm']:.1f} / {r['length_error_max_mm']:.1f} | {r['tracking_rms_mm']:.3f} "
              f"| {r['min_tension']:.2f}..{r['max_tension']:.2f} ({100 * r['slack_fraction']:.0f} %) |")
    print()
    print("| §V-B | paper: experiment (simulation) |")
    print("|---|---|")
    for k, v in PAPER.items():
        print(f"| {k} | {v} |")
    print()
    print(f"Prototype RK4 step, same run: point exits {cost['point_us']:.1f} µs, pulleys + homed encoders "
          f"{cost['pulleys_us']:.1f} µs (x{cost['ratio']:.2f})")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true", help="seed 1 only, fewer comparison samples")
    args = ap.parse_args()
    seeds = [1] if args.quick else [1, 2, 3]
    samples = 300 if args.quick else 1000
    robot = RobotModel.default()
    scene = Scene.default(robot)
    from cdpr_planner import AfgRrtStar, PlannerConfig
    cfg = ControllerConfig.default()
    anyway = replace(cfg, faults=replace(cfg.faults, slack_debounce=1e9))
    plants = {0.0: (None, scene)}
    for rho in RADII:
        plant = robot.with_pulleys(Pulleys.build(robot.exit_points, AXIS, rho))
        plants[rho] = (plant, Scene.default(plant))
    cost = step_cost(robot, plants[RADII[1]][0], 500 if args.quick else 2000)
    rows = []
    for seed in seeds:
        plan = AfgRrtStar(robot, scene, PlannerConfig()).plan(scene.start, scene.goal, seed=seed)
        if not plan.success:
            rows.append({"seed": seed, "skipped": plan.message})
            continue
        for rho, (plant, pscene) in plants.items():
            row = {"seed": seed, "radius_cm": 100 * rho, "duration_s": float(plan.trajectory.duration)}
            first = execute(robot, scene, plant, pscene, plan.trajectory, cfg, samples)
            row["default_limits"] = {k: first[k] for k in ("state", "faults", "first_fault_s", "fraction_executed")}
            row["run"] = "default limits"
            if first["state"] != "SUCCEEDED" and any(f.startswith("SLACK_CABLE") for f in first["faults"]):
                first = execute(robot, scene, plant, pscene, plan.trajectory, anyway, samples)
                row["run"] = "slack monitor off"
            row |= first
            rows.append(row)
            print(f"seed {seed} ρ = {100 * rho:.0f} cm: {row['default_limits']['state']} "
                  f"{row['default_limits']['faults'][:2]} -> {row['run']}: {row['state']}", flush=True)
        # Control: plan on the pulley model too (ρ = CONTROL_RADIUS) and execute on that plant.
        plant, pscene = plants[CONTROL_RADIUS]
        pplan = AfgRrtStar(plant, pscene, PlannerConfig()).plan(pscene.start, pscene.goal, seed=seed)
        if pplan.success:
            row = {"seed": seed, "radius_cm": 100 * CONTROL_RADIUS, "duration_s": float(pplan.trajectory.duration),
                   "control": True}
            first = execute(plant, pscene, None, pscene, pplan.trajectory, cfg, samples)
            row["default_limits"] = {k: first[k] for k in ("state", "faults", "first_fault_s", "fraction_executed")}
            row["run"] = "planned with pulleys too"
            rows.append(row | first)
    render(rows, cost)
    out = {"bench": "bench_pulleys", "quick": args.quick, "radii_m": RADII, "axis": AXIS, "seeds": seeds,
           "comparison_samples": samples, "paper": PAPER, "step_cost": cost, "rows": rows,
           "python": sys.version.split()[0], "numpy": np.__version__, "machine": platform.machine(),
           "loadavg": Path("/proc/loadavg").read_text().split()[:3] if Path("/proc/loadavg").exists() else None}
    dest = ROOT / "bench" / "results"
    dest.mkdir(parents=True, exist_ok=True)
    (dest / "bench_pulleys.json").write_text(json.dumps(out, indent=2, default=float))


if __name__ == "__main__":
    main()
