#!/usr/bin/env python3
"""Short moves from floor poses, planned and executed (issue 22).

Four start poses near the floor of the icra2021 scene (the default start, the default goal and
the two floor poses of issue 22 whose plans the controller refused), six moves from each
(|Δp| = 2, 5, 8, 12, 16, 20 cm: the first three along ±x, ±y, +z, the rest in a random
direction; yaw ±10° on every second move; drawn from a fixed RNG among goals that are
collision-free, inside the frame, γC ≥ 0.02 and holdable at rest in [t_min + 1, t_max − 1] N,
so the set does not depend on the code under test), seeds 1–2, on the default robot and on
the fast one (config/robot/icra2021_8cable_fast.yaml): 48 plans per robot. Every SUCCESS is
executed in simulation (``cdpr_controller_sim.run_trajectory``, the default controller).

Per run: plan code, refusal by the controller (its own validation before motion), faults,
executed min / max tension over the whole run (every control step, the stop included) against
[t_min, t_max], planned min tension, duration, path length against the straight distance, and
an independent dense limit check of the trajectory (cable speeds and accelerations at 1 kHz
along the cubic Hermite interpolation the controller follows, against the robot's limits).

    python bench/bench_short_moves.py [--workers W] [--label NAME] [--quick]

Writes bench/results/short_moves[_NAME].{json,md}; a run without ``--label`` compares its
durations with bench/results/short_moves_baseline.json when that file exists (a run of
``--label baseline`` on the code before the change).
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
for sub in ("src/cdpr_model", "src/cdpr_planner", "src/cdpr_controller_sim", "bench"):
    if str(REPO / sub) not in sys.path:
        sys.path.insert(0, str(REPO / sub))

from _sweep import Sweep, add_backend_args  # noqa: E402

OUT = REPO / "bench" / "results"
ROBOTS = ("icra2021_8cable", "icra2021_8cable_fast")
#: (x, y, z [m], yaw [rad]) of the start poses: default start, default goal, issue 22's two
START_POSES = ((1.8, 0.4, 0.1, 0.0), (1.8, 3.6, 0.1, 0.0), (1.624, 0.506, 0.175, 0.0), (1.974, 3.435, 0.108, 0.0))
DISTANCES = (0.02, 0.05, 0.08, 0.12, 0.16, 0.20)
SEEDS = (1, 2)
_STATE: dict = {}


def _init() -> None:
    from cdpr_model import RobotModel, Scene
    from cdpr_model.paths import config_path
    for name in ROBOTS:
        robot = RobotModel.from_yaml(config_path("robot", f"{name}.yaml"))
        _STATE[name] = (robot, Scene.default(robot))


def _goal_ok(robot, scene, pose: np.ndarray) -> bool:
    """The bench's own goal filter (fixed, independent of the planner's checks)."""
    from cdpr_model.dynamics import cable_wrench_demand, wrench_feasibility
    p = pose[None]
    if not (np.all(p[0, :3] >= robot.frame_min) and np.all(p[0, :3] <= robot.frame_max)):
        return False
    if not bool(scene.state_valid(p)[0]):
        return False
    if float(np.asarray(robot.margins(p).capacity)[0]) < 0.02:
        return False
    w = robot.wrench_matrix(p, homogenized=False)
    return float(wrench_feasibility(w, cable_wrench_demand(robot, p), robot.t_min + 1.0, robot.t_max - 1.0)[0]) <= 0


def moves(robot, scene) -> list[dict]:
    """The fixed move set: 6 goals per start pose (see the module docstring)."""
    from cdpr_model import pose_from_xyz_yaw
    out = []
    for si, (x, y, z, yaw) in enumerate(START_POSES):
        rng = np.random.default_rng(2200 + si)
        start = pose_from_xyz_yaw(np.array([x, y, z]), yaw)
        for mi, dist in enumerate(DISTANCES):
            for _ in range(500):
                if mi < 3:
                    d = np.zeros(3)
                    d[mi] = dist * (rng.choice([-1.0, 1.0]) if mi < 2 else 1.0)
                else:
                    v = rng.normal(size=3)
                    v[2] = abs(v[2])
                    d = dist * v / np.linalg.norm(v)
                dyaw = float(np.radians(rng.uniform(-10.0, 10.0))) if mi % 2 else 0.0
                goal = pose_from_xyz_yaw(np.array([x, y, z]) + d, yaw + dyaw)
                if _goal_ok(robot, scene, goal):
                    break
            else:
                raise RuntimeError(f"no valid goal for start {si} move {mi}")
            out.append({"start": si, "move": mi, "start_pose": start.tolist(), "goal_pose": goal.tolist(),
                        "dp_cm": (100 * d).round(2).tolist(), "dyaw_deg": round(math.degrees(dyaw), 2)})
    return out


def dense_limit_ratio(robot, tr) -> tuple[float, float]:
    """max |l̇|/v_max and max |l̈|/a_max at the samples and along the trajectory's cubic Hermite
    interpolation at 1 kHz (what the controller follows; ``cdpr_planner.timing.limit_ratios``,
    tested against an independent 5 kHz evaluation in tests/unit/timing/test_dense_retiming.py)."""
    from cdpr_planner.timing import limit_ratios
    return limit_ratios(robot, np.asarray(tr.times, float), np.asarray(tr.positions, float),
                        np.asarray(tr.velocities, float), np.asarray(tr.accelerations, float))


def run_one(job: dict) -> dict:
    from cdpr_controller_sim import ControllerConfig, run_trajectory
    from cdpr_controller_sim.faults import TrajectoryError
    from cdpr_planner import AfgRrtStar, PlannerConfig
    robot, scene = _STATE[job["robot"]]
    row = dict(job)
    t0 = time.perf_counter()
    res = AfgRrtStar(robot, scene, PlannerConfig()).plan(np.array(job["start_pose"]), np.array(job["goal_pose"]),
                                                        seed=job["seed"])
    row.update(plan_s=time.perf_counter() - t0, code=int(res.error_code), success=bool(res.success))
    if not res.success:
        row["message"] = res.message
        return row
    tr = res.trajectory
    start, goal = np.array(job["start_pose"]), np.array(job["goal_pose"])
    row.update(duration=float(tr.duration), path_length=float(res.stats.path_length),
               straight=float(np.linalg.norm(goal[:3] - start[:3])),
               optimized=bool(res.stats.optimized),
               planned_min=float(np.min(tr.efforts)), planned_max=float(np.max(tr.efforts)))
    row["dense_speed_ratio"], row["dense_accel_ratio"] = dense_limit_ratio(robot, tr)
    try:
        ex = run_trajectory(robot, scene, tr, ControllerConfig.default())
    except TrajectoryError as exc:
        row.update(refused=True, refusal=str(exc))
        return row
    row.update(refused=False, faults=sorted({f"{f.code}:{f.subject}" for f in ex.faults}),
               executed_min=float(ex.min_tension), executed_max=float(ex.max_tension),
               logged_min=float(np.min(ex.log_tensions)) if ex.log_tensions.size else math.nan,
               inside_band=bool(ex.min_tension >= robot.t_min and ex.max_tension <= robot.t_max))
    return row


def _summary(rows: list[dict], baseline: dict | None, meta: dict) -> str:
    lines = [f"Measured {meta['date']}, load average {meta['load_average']:.1f} at start, "
             f"{meta['load_average_end']:.1f} at end (2 cores, shared); {meta['backend']}; "
             f"wall {meta['wall_s']:.0f} s.", ""]
    lines.append("| robot | plans | SUCCESS | refused | slack faults | other faults | executed outside [t_min, t_max] "
                 "| executed min [N] | planned min [N] | dense speed / accel ratio (max) | duration sum [s] "
                 "| vs baseline |")
    lines.append("|" + "---|" * 12)
    for name in ROBOTS:
        rs = [r for r in rows if r["robot"] == name]
        ok = [r for r in rs if r["success"]]
        ex = [r for r in ok if not r.get("refused")]
        slack = sum(any(f.startswith("SLACK_CABLE") for f in r["faults"]) for r in ex)
        other = sum(any(not f.startswith("SLACK_CABLE") for f in r["faults"]) for r in ex)
        outside = sum(not r["inside_band"] for r in ex)
        emin = min((r["executed_min"] for r in ex), default=math.nan)
        pmin = min((r["planned_min"] for r in ok), default=math.nan)
        vr = max((r["dense_speed_ratio"] for r in ok), default=math.nan)
        ar = max((r["dense_accel_ratio"] for r in ok), default=math.nan)
        dsum = sum(r["duration"] for r in ok)
        cmp = "–"
        if baseline:
            base = {(b["robot"], b["start"], b["move"], b["seed"]): b for b in baseline["rows"]}
            pairs = [(r["duration"], base[k]["duration"]) for r in ok
                     if (k := (r["robot"], r["start"], r["move"], r["seed"])) in base and base[k].get("success")]
            if pairs:
                ratio = np.array([a / b for a, b in pairs])
                cmp = (f"{sum(a for a, _ in pairs):.2f} / {sum(b for _, b in pairs):.2f} s; per move "
                       f"median {np.median(ratio):.3f}×, {ratio.min():.3f}–{ratio.max():.3f}×")
        lines.append(f"| {name} | {len(rs)} | {len(ok)} | {sum(bool(r.get('refused')) for r in ok)} | {slack} | {other} "
                     f"| {outside} | {emin:.3f} | {pmin:.3f} | {vr:.3f} / {ar:.3f} | {dsum:.2f} | {cmp} |")
    bad = [r for r in rows if not r["success"] or r.get("refused") or r.get("faults")]
    if bad:
        lines += ["", "Runs that did not succeed cleanly:", ""]
        for r in bad:
            what = r.get("message") or r.get("refusal") or ", ".join(r.get("faults", []))
            lines.append(f"- {r['robot']} start {r['start']} move {r['move']} {r['dp_cm']} cm "
                         f"{r['dyaw_deg']}° seed {r['seed']}: {what}")
    return "\n".join(lines) + "\n"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--label", default="", help="suffix of the result files (e.g. baseline)")
    ap.add_argument("--quick", action="store_true", help="seed 1, the first two start poses only")
    add_backend_args(ap)
    args = ap.parse_args()
    _init()
    robot, scene = _STATE[ROBOTS[0]]
    mv = moves(robot, scene)
    seeds = SEEDS[:1] if args.quick else SEEDS
    if args.quick:
        mv = [m for m in mv if m["start"] < 2]
    jobs = [dict(m, robot=name, seed=seed) for name in ROBOTS for m in mv for seed in seeds]
    meta = {"date": time.strftime("%Y-%m-%d %H:%M"), "load_average": os.getloadavg()[0]}
    t0 = time.perf_counter()
    with Sweep.from_args(args) as sw:
        meta["backend"] = sw.describe()
        rows = sw.map(run_one, jobs, init=_init)
    meta.update(wall_s=time.perf_counter() - t0, load_average_end=os.getloadavg()[0])
    stem = "short_moves" + (f"_{args.label}" if args.label else "") + ("_quick" if args.quick else "")
    baseline = None
    base_file = OUT / ("short_moves_baseline" + ("_quick" if args.quick else "") + ".json")
    if not args.label and base_file.exists():
        baseline = json.loads(base_file.read_text())
    OUT.mkdir(exist_ok=True)
    (OUT / f"{stem}.json").write_text(json.dumps(meta | {"rows": rows}, indent=1))
    text = _summary(rows, baseline, meta)
    (OUT / f"{stem}.md").write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
