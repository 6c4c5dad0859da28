"""Every robot of the library: margin throughput and a plan on its empty scenario, one core.

    python bench/bench_robots.py [--quick]

For each robot of ``config/robot/`` (issue 15: ≥ 50,000 poses/s of γC + γD batched for
each): batched margins on 20,000 (quick: 5,000) workspace poses, best of 5 interleaved rounds
(every robot timed in each round), the default robot the reference; then first-solution plans on the robot's
``<name>_empty`` scenario (seeds 1–3, quick: 1) with end-to-end time, length and mean margins,
each plan executed on the virtual prototype (cdpr_controller_sim.run_trajectory, the controller
scaled to the robot, 50 Hz collision monitor): tracking error, tensions, executed min γC and
clearance. Prints markdown tables and writes bench/results/bench_robots.json.
"""
from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "BLIS_NUM_THREADS",
             "VECLIB_MAXIMUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ[_var] = "1"          # one core, set before numpy loads its BLAS

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
for _pkg in ("cdpr_model", "cdpr_planner", "cdpr_controller_sim"):
    sys.path.insert(0, str(ROOT / "src" / _pkg))

from cdpr_model import Scene  # noqa: E402
from cdpr_model.poses import pose_from_xyz_yaw  # noqa: E402
from cdpr_model.robot_files import available_robots, load_robot  # noqa: E402

SCENARIO = {"icra2021_8cable": "empty", "icra2021_8cable_fast": "empty"}   # the others: <name>_empty


def workspace_poses(robot, n: int, seed: int = 0) -> np.ndarray:
    """Yaw-only poses (|β| ≤ π/4) in the lower two thirds of the frame, the platform inside it."""
    rng = np.random.default_rng(seed)
    half = robot.platform_size / 2
    lo, hi = robot.frame_min + half, robot.frame_max - half
    hi = hi.copy()
    hi[2] = lo[2] + 2.0 / 3.0 * (hi[2] - lo[2])
    return pose_from_xyz_yaw(rng.uniform(lo, hi, (n, 3)), rng.uniform(-np.pi / 4, np.pi / 4, n))


def margin_rate(robot, n: int) -> tuple[float, float]:
    """(poses/s wall-clock, feasible share) of one robot, best of 3 (the bench uses margin_rates)."""
    wall, _, share = margin_rates({"r": robot}, n, rounds=3)["r"]
    return wall, share


def margin_rates(robots: dict, n: int, rounds: int = 5) -> dict[str, tuple[float, float, float]]:
    """(poses per wall second, poses per CPU second, feasible share) per robot, the best of
    ``rounds`` rounds that time every robot in turn (interleaved, so a burst of load from other
    processes hits all robots alike). On a loaded machine the wall-clock rate is the CPU rate
    times the share of a core this process gets; on an idle one they agree."""
    poses = {name: workspace_poses(robot, n) for name, robot in robots.items()}
    wall = {name: float("inf") for name in robots}
    cpu = dict(wall)
    share = {}
    for name, robot in robots.items():
        robot.margins(poses[name][:100])                         # warm caches
    for _ in range(rounds):
        for name, robot in robots.items():
            t0, c0 = time.perf_counter(), time.process_time()
            ms = robot.margins(poses[name])
            wall[name] = min(wall[name], time.perf_counter() - t0)
            cpu[name] = min(cpu[name], time.process_time() - c0)
            share[name] = float(np.mean(ms.capacity >= 0))
    return {name: (n / wall[name], n / cpu[name], share[name]) for name in robots}


def plans(robot, scenario: str, seeds: list[int]) -> list[dict]:
    from cdpr_planner import AfgRrtStar, PlannerConfig
    scene = Scene.load(scenario, robot)
    rows = []
    for seed in seeds:
        t0 = time.perf_counter()
        res = AfgRrtStar(robot, scene, PlannerConfig()).plan(scene.start, scene.goal, seed=seed, time_limit=60.0)
        wall = time.perf_counter() - t0
        row = {"seed": seed, "success": bool(res.success), "wall_s": wall, "message": res.message}
        if res.success:
            p = res.smoothed_path
            ms = robot.margins(p)
            from cdpr_model.path_means import path_means   # arc-length means (issue 22)
            mc, mr, md = path_means(p, np.column_stack([ms.capacity, ms.capacity_raw, ms.dexterity])).by_length
            row.update(length_m=float(np.sum(np.linalg.norm(np.diff(p[:, :3], axis=0), axis=1))),
                       mean_capacity=float(mc), mean_capacity_raw=float(mr),
                       mean_dexterity=float(md), duration_s=float(res.trajectory.times[-1]))
            row["execution"] = execute(robot, scene, res.trajectory)
        rows.append(row)
    return rows


def execute(robot, scene, trajectory) -> dict:
    """Run the planned trajectory on the virtual prototype; what the paper's §V-B reports."""
    from cdpr_controller_sim import ControllerConfig, run_trajectory
    from cdpr_controller_sim.results import clearance_metric
    t0 = time.perf_counter()
    out = run_trajectory(robot, scene, trajectory, ControllerConfig.default())
    wall = time.perf_counter() - t0
    ex = {"success": bool(out.success), "faults": [f.label for f in out.faults], "wall_s": wall,
          "real_time_factor": out.sim_time / wall if wall > 0 else float("inf"),
          "tracking_rms_mm": out.tracking_error_rms * 1e3, "tracking_max_mm": out.tracking_error_max * 1e3,
          "length_error_max_mm": out.length_error_max * 1e3,
          "min_tension": out.min_tension, "max_tension": out.max_tension,
          "planned_min_tension": float(trajectory.efforts.min()), "planned_max_tension": float(trajectory.efforts.max())}
    if out.log_poses.shape[0]:
        ex.update(planned_min_capacity=float(robot.margins(trajectory.poses).capacity.min()),
                  executed_min_capacity=float(robot.margins(out.log_poses).capacity.min()),
                  planned_min_clearance_mm=float(clearance_metric(scene, trajectory.poses).min()) * 1e3,
                  executed_min_clearance_mm=float(clearance_metric(scene, out.log_poses).min()) * 1e3,
                  max_deviation_mm=(out.comparison.max_position_deviation * 1e3 if out.comparison else float("nan")))
    return ex


def print_executions(robots: dict) -> None:
    print("\n| robot | seed | plan [s] | executed | tracking RMS / max [mm] | tensions executed (planned) [N] | "
          "[t_min, t_max] | min γC planned / executed | min clearance planned / executed [mm] | max deviation [mm] |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name, info in robots.items():
        robot = load_robot(name)
        for row in info["plans"]:
            ex = row.get("execution")
            if ex is None:
                print(f"| {name} | {row['seed']} | {row['wall_s']:.2f} | no plan: {row['message']} | | | | | | |")
                continue
            state = "ok" if ex["success"] else "FAULTED " + ", ".join(ex["faults"][:3])
            print(f"| {name} | {row['seed']} | {row['wall_s']:.2f} | {state} | {ex['tracking_rms_mm']:.4f} / "
                  f"{ex['tracking_max_mm']:.4f} | {ex['min_tension']:.1f}–{ex['max_tension']:.1f} "
                  f"({ex['planned_min_tension']:.1f}–{ex['planned_max_tension']:.1f}) | [{robot.t_min:g}, {robot.t_max:g}] | "
                  f"{ex.get('planned_min_capacity', float('nan')):.4f} / {ex.get('executed_min_capacity', float('nan')):.4f} | "
                  f"{ex.get('planned_min_clearance_mm', float('nan')):.1f} / {ex.get('executed_min_clearance_mm', float('nan')):.1f} | "
                  f"{ex.get('max_deviation_mm', float('nan')):.3f} |")


def pulley_effect(seeds: list[int]) -> list[dict]:
    """CAROCA planned on point exits, evaluated on its 45 mm swivelling pulleys (CASPR's set):
    what the model the planner ignores changes along the same path (the paper's §V-B gap)."""
    from cdpr_planner import AfgRrtStar, PlannerConfig
    from cdpr_model.pulleys import Pulleys
    robot = load_robot("caroca")
    with_p = robot.with_pulleys(Pulleys.build(robot.exit_points, [0.0, 0.0, 1.0], 0.045))
    scene = Scene.load("caroca_empty", robot)
    rows = []
    print("\n| CAROCA seed | mean γC point / pulleys | min γC point / pulleys | mean γD point / pulleys | "
          "cable length difference [mm] min–max |")
    print("|---|---|---|---|---|")
    for seed in seeds:
        res = AfgRrtStar(robot, scene, PlannerConfig()).plan(scene.start, scene.goal, seed=seed, time_limit=60.0)
        if not res.success:
            continue
        p = res.smoothed_path
        a, b = robot.margins(p), with_p.margins(p)
        dl = (with_p.cable_lengths(p) - robot.cable_lengths(p)) * 1e3
        from cdpr_model.path_means import path_means   # arc-length means (issue 22)
        ma = path_means(p, np.column_stack([a.capacity, a.dexterity])).by_length
        mb = path_means(p, np.column_stack([b.capacity, b.dexterity])).by_length
        row = {"seed": seed, "mean_capacity": [float(ma[0]), float(mb[0])],
               "min_capacity": [float(a.capacity.min()), float(b.capacity.min())],
               "mean_dexterity": [float(ma[1]), float(mb[1])],
               "length_difference_mm": [float(dl.min()), float(dl.max())]}
        rows.append(row)
        print(f"| {seed} | {row['mean_capacity'][0]:.4f} / {row['mean_capacity'][1]:.4f} | "
              f"{row['min_capacity'][0]:.4f} / {row['min_capacity'][1]:.4f} | "
              f"{row['mean_dexterity'][0]:.4f} / {row['mean_dexterity'][1]:.4f} | {dl.min():.1f}–{dl.max():.1f} |")
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args(argv)
    n = 5_000 if args.quick else 20_000
    seeds = [1] if args.quick else [1, 2, 3]
    load = os.getloadavg()[0]
    out = {"python": platform.python_version(), "load_1min": load, "poses": n, "robots": {}}
    print(f"| robot | m | margins [poses/s] | margins [poses/CPU s] | vs default | feasible share | plans ok | "
          f"median plan [s] | mean length [m] | mean γC (norm.) | mean γC [N] | mean γD |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    names = [r for r in ["icra2021_8cable"] + [r for r in available_robots() if r != "icra2021_8cable"]
             if SCENARIO.get(r, f"{r}_empty") in Scene.available()]
    rates = margin_rates({name: load_robot(name) for name in names}, n)
    ref = rates["icra2021_8cable"][1]
    for name in names:
        robot = load_robot(name)
        scenario = SCENARIO.get(name, f"{name}_empty")
        rate, cpu_rate, share = rates[name]
        rows = plans(robot, scenario, seeds)
        ok = [r for r in rows if r["success"]]
        med = float(np.median([r["wall_s"] for r in rows]))
        avg = (lambda k: float(np.mean([r[k] for r in ok])) if ok else float("nan"))
        out["robots"][name] = {"cables": robot.num_cables, "margins_per_s": rate, "margins_per_cpu_s": cpu_rate,
                               "feasible_share": share,
                               "scenario": scenario, "plans": rows}
        print(f"| {name} | {robot.num_cables} | {rate:,.0f} | {cpu_rate:,.0f} | {cpu_rate / ref:.2f} | {share:.2f} | {len(ok)}/{len(rows)} | "
              f"{med:.2f} | {avg('length_m'):.2f} | {avg('mean_capacity'):.3f} | {avg('mean_capacity_raw'):.1f} | "
              f"{avg('mean_dexterity'):.3f} |")
    print_executions(out["robots"])
    out["pulleys"] = pulley_effect(seeds)
    print(f"\nload average (1 min) at start: {load:.2f}; Python {out['python']}")
    dest = ROOT / "bench" / "results"
    dest.mkdir(parents=True, exist_ok=True)
    (dest / "bench_robots.json").write_text(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
