"""Collision-checking throughput in the default scene (icra2021: 8 cables, platform, 18 boxes).

Usage: python bench/bench_collision.py [--quick]
Prints a markdown table and writes bench/results/bench_collision.json. One core: BLAS threads
are pinned to 1 before numpy is imported. Poses: uniform in the frame (z 0.1..2.0 m) with
yaw in [-0.5, 0] rad ("valid-ish": the robot's own cables allow that yaw range); motions:
0.15 m long from such poses, with a yaw change in [-0.15, 0.15] rad (half of them) or none.
Single-call rows time one Python call per pose/motion (the planner's inner loop).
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


def poses(rng, n):
    return pose_from_xyz_yaw(rng.uniform([0.3, 0.3, 0.1], [3.37, 3.94, 2.0], (n, 3)), rng.uniform(-0.5, 0.0, n))


def motions(rng, n):
    a = poses(rng, n)
    d = rng.normal(size=(n, 3))
    d *= 0.15 / np.linalg.norm(d, axis=1, keepdims=True)
    p1 = np.clip(a[:, :3] + d, [0.3, 0.3, 0.1], [3.37, 3.94, 2.0])
    dyaw = np.where(rng.random(n) < 0.5, rng.uniform(-0.15, 0.15, n), 0.0)
    yaw0 = 2 * np.arctan2(a[:, 5], a[:, 6])
    return a, pose_from_xyz_yaw(p1, yaw0 + dyaw), dyaw != 0


def timed(fn, min_time):
    t0 = time.perf_counter()
    reps = 0
    while True:
        out = fn()
        reps += 1
        dt = time.perf_counter() - t0
        if dt >= min_time:
            return out, dt / reps


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    quick = args.quick
    rng = np.random.default_rng(1)
    scene = Scene.default(RobotModel.default())
    rows = []
    n_states = 2000 if quick else 20000
    P = poses(rng, n_states)
    scene.state_valid(P[:100])
    scene.fcl_calls = 0
    valid, dt = timed(lambda: scene.state_valid(P), 1.0 if quick else 3.0)
    rows.append(dict(check="state_valid (batched)", n=n_states, per_s=n_states / dt, valid_fraction=float(valid.mean()),
                     us_each=1e6 * dt / n_states))
    nsingle = 300 if quick else 2000
    _, dt = timed(lambda: [scene.state_valid(p) for p in P[:nsingle]], 0.5)
    rows.append(dict(check="state_valid (one pose per call)", n=nsingle, per_s=nsingle / dt, us_each=1e6 * dt / nsingle))
    nm = 1000 if quick else 5000
    a, b, rot = motions(rng, nm)
    ok, dt = timed(lambda: scene.motion_valid_batch(a, b), 1.0 if quick else 3.0)
    rows.append(dict(check="motion_valid_batch (0.15 m)", n=nm, per_s=nm / dt, valid_fraction=float(ok.mean()),
                     us_each=1e6 * dt / nm))
    ns = 300 if quick else 2000
    ok1, dt = timed(lambda: [scene.motion_valid(x, y) for x, y in zip(a[:ns], b[:ns])], 1.0 if quick else 3.0)
    rows.append(dict(check="motion_valid (one per call, 0.15 m)", n=ns, per_s=ns / dt, valid_fraction=float(np.mean(ok1)),
                     us_each=1e6 * dt / ns))
    for label, sel in (("translation only", ~rot), ("with yaw change", rot)):
        xa, xb = a[sel][:ns], b[sel][:ns]
        okk, dt = timed(lambda: [scene.motion_valid(x, y) for x, y in zip(xa, xb)], 1.0 if quick else 3.0)
        rows.append(dict(check=f"motion_valid (one per call, {label})", n=len(xa), per_s=len(xa) / dt,
                         valid_fraction=float(np.mean(okk)), us_each=1e6 * dt / len(xa)))
    # free-space motions: the planner's common case once a state is valid
    va = a[ok][:ns]
    vb = b[ok][:ns]
    if len(va):
        _, dt = timed(lambda: [scene.motion_valid(x, y) for x, y in zip(va, vb)], 1.0 if quick else 3.0)
        rows.append(dict(check="motion_valid (valid motions only)", n=len(va), per_s=len(va) / dt, us_each=1e6 * dt / len(va)))
    narrow = Scene.load("narrow_passage", scene.robot)
    okn, dt = timed(lambda: [narrow.motion_valid(x, y) for x, y in zip(a[:ns], b[:ns])], 1.0 if quick else 3.0)
    rows.append(dict(check="motion_valid (one per call, narrow_passage)", n=ns, per_s=ns / dt,
                     valid_fraction=float(np.mean(okn)), us_each=1e6 * dt / ns))
    nc = 200 if quick else 1000
    _, dt = timed(lambda: scene.clearances(P[:nc]), 0.5)
    rows.append(dict(check="clearances (exact, per pose)", n=nc, per_s=nc / dt, us_each=1e6 * dt / nc))
    # single calls: >= 2,000/s required, 4,000/s wanted for motions (planner inner loop)
    goals = {"state_valid (batched)": 10000, "state_valid (one pose per call)": 10000,
             "motion_valid (one per call, 0.15 m)": 2000, "motion_valid_batch (0.15 m)": 2000}
    print("| check | n | checks/s | µs each | valid fraction | goal |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        g = goals.get(r["check"])
        r["goal_per_s"] = g
        print(f"| {r['check']} | {r['n']} | {r['per_s']:,.0f} | {r['us_each']:.1f} | "
              f"{r.get('valid_fraction', float('nan')):.3f} | {'' if g is None else f'>= {g:,}'} |")
    out = ROOT / "bench" / "results" / "bench_collision.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"scene": scene.name, "obstacles": len(scene.obstacles), "quick": quick, "rows": rows},
                              indent=2))


if __name__ == "__main__":
    main()
