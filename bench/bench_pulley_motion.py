"""Motion checks with exit pulleys against a dense oracle, and their cost (issue 15).

Usage: python bench/bench_pulley_motion.py [--quick]
For the default robot with ρ = 2 and 4 cm pulleys (vertical swivel axes) in the icra2021 scene,
and CAROCA with its 45 mm pulleys in its empty frame: random motions (0.15 m, half with a
yaw change, both ends valid) and, from the rejected ones, near-contact motions (bisection to
1/1024 of the fast check's decision). The oracle samples each motion at 2000 poses and checks
each with the per-pose exact check with the leaving points (``Scene.state_valid``). Reports
fast-accepted motions the oracle rejects (must be 0), motions the fast check rejects although
they are free by a margin of 2 ``motion_tolerance`` on every clearance (the cost of being
conservative), the same rate for the point-exit model on the same motions, and µs per single
call with and without pulleys (same run). Writes bench/results/bench_pulley_motion.json.
"""
from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src" / "cdpr_model"))

from cdpr_model import RobotModel, Scene, pose_from_xyz_yaw  # noqa: E402
from cdpr_model.collision.motion import motions_valid  # noqa: E402
from cdpr_model.pulleys import Pulleys  # noqa: E402
from cdpr_model.robot_files import load_robot  # noqa: E402
from cdpr_model.rotations import interpolate_poses  # noqa: E402


def motions(rng, n, lo, hi):
    a = pose_from_xyz_yaw(rng.uniform(lo, hi, (n, 3)), rng.uniform(-0.5, 0.0, n))
    d = rng.normal(size=(n, 3))
    d *= 0.15 / np.linalg.norm(d, axis=1, keepdims=True)
    dyaw = np.where(rng.random(n) < 0.5, rng.uniform(-0.15, 0.15, n), 0.0)
    return a, pose_from_xyz_yaw(np.clip(a[:, :3] + d, lo, hi), 2 * np.arctan2(a[:, 5], a[:, 6]) + dyaw)


def oracle(scene, a, b, n):
    ts = np.linspace(0.0, 1.0, n)
    return np.array([bool(scene.state_valid(interpolate_poses(x, y, ts)).all()) for x, y in zip(a, b)], dtype=bool)


def roomy(scene, d):
    return Scene(scene.robot, scene.obstacles, safety_clearance=scene.safety_clearance + d, floor_z=scene.floor_z + d,
                 contact_tolerance=scene.contact_tolerance, cable_platform_clearance=scene.cable_platform_clearance + d,
                 motion_tolerance=scene.motion_tolerance)


def near_contact(scene, a, b, ok, n_max):
    sel = np.nonzero(~ok)[0][:n_max]
    a, b = a[sel], b[sel]
    lo, hi = np.zeros(len(sel)), np.ones(len(sel))

    def end(t):
        return np.array([interpolate_poses(x, y, [s])[0] for x, y, s in zip(a, b, t)]).reshape(-1, 7)
    for _ in range(10):
        mid = 0.5 * (lo + hi)
        good = motions_valid(scene.model, a, end(mid))
        lo, hi = np.where(good, mid, lo), np.where(good, hi, mid)
    return np.concatenate([a, a]), np.concatenate([end(lo), end(hi)])


def run(label, scene, point, lo, hi, n, n_near, samples, rng):
    a, b = motions(rng, n, lo, hi)
    ok = scene.state_valid(a) & scene.state_valid(b)
    a, b = a[ok], b[ok]
    fast = motions_valid(scene.model, a, b)
    na, nb = near_contact(scene, a, b, fast, n_near)
    A, B = np.concatenate([a, na]), np.concatenate([b, nb])
    F = motions_valid(scene.model, A, B)
    orc = oracle(scene, A, B, samples)
    free = oracle(roomy(scene, 2 * scene.motion_tolerance), A[~F], B[~F], samples)
    P = motions_valid(point.model, A, B)
    free_p = oracle(roomy(point, 2 * point.motion_tolerance), A[~P], B[~P], samples)
    t0 = time.perf_counter()
    for x, y in zip(a, b):
        scene.motion_valid(x, y)
    t1 = time.perf_counter()
    for x, y in zip(a, b):
        point.motion_valid(x, y)
    t2 = time.perf_counter()
    row = dict(robot=label, motions=len(A), near_contact=len(na), oracle_samples=samples,
               fast_accepts_oracle_rejects=int(np.count_nonzero(F & ~orc)),
               oracle_rejects=int(np.count_nonzero(~orc)),
               rejected_free_by_margin=int(np.count_nonzero(free)), rejected_free_by_margin_point_exits=int(np.count_nonzero(free_p)),
               us_single_pulleys=1e6 * (t1 - t0) / len(a), us_single_point_exits=1e6 * (t2 - t1) / len(a))
    print(f"| {label} | {row['motions']} ({row['near_contact']} near contact) | {row['oracle_rejects']} | "
          f"{row['fast_accepts_oracle_rejects']} | {row['rejected_free_by_margin']} | "
          f"{row['rejected_free_by_margin_point_exits']} | {row['us_single_pulleys']:.0f} | {row['us_single_point_exits']:.0f} |",
          flush=True)
    return row


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    n, n_near, samples = (60, 10, 300) if args.quick else (200, 40, 2000)
    rng = np.random.default_rng(3)
    print("| robot | motions | oracle rejects | fast accepts, oracle rejects | rejected, free by 2 tol "
          "| same, point exits | µs/call pulleys | µs/call point exits |")
    print("|---|---|---|---|---|---|---|---|")
    rows = []
    robot = RobotModel.default()
    for rho in (0.02, 0.04):
        pr = robot.with_pulleys(Pulleys.build(robot.exit_points, [0.0, 0.0, 1.0], rho))
        rows.append(run(f"icra2021_8cable ρ={rho * 100:.0f} cm, icra2021", Scene.load("icra2021", pr),
                        Scene.load("icra2021", robot), [0.3, 0.3, 0.1], [3.37, 3.94, 2.0], n, n_near, samples, rng))
    car = load_robot("caroca")
    s0 = Scene.load("caroca_empty", car)
    pc = car.with_pulleys(Pulleys.build(car.exit_points, [0.0, 0.0, 1.0], 0.045))
    kw = dict(safety_clearance=s0.safety_clearance, floor_z=s0.floor_z, contact_tolerance=s0.contact_tolerance)
    rows.append(run("caroca ρ=4.5 cm, caroca_empty", Scene(pc, [], **kw), Scene(car, [], **kw),
                    np.asarray(car.frame_min) + [0.3, 0.3, 0.1], np.asarray(car.frame_max) - 0.3, n, n_near, samples, rng))
    out = ROOT / "bench" / "results" / "bench_pulley_motion.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"quick": args.quick, "rows": rows}, indent=2))


if __name__ == "__main__":
    main()
