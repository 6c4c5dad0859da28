"""The live planning scene: mesh obstacles, scene changes and "is the rest of the trajectory still valid".

Usage: python bench/bench_scene.py [--quick]
Prints markdown tables and writes bench/results/bench_scene{,_quick}.json. One core (BLAS pinned
to 1 thread); the load average at start and end is recorded (this machine is shared).

1. Convex parts (cdpr_model.meshes.convex_parts): time, parts, worst concavity, for the shipped
   machine part (84 triangles), a 10,000-triangle torus and the machine part subdivided to
   >= 10,000 triangles.
2. State checks against a 10,000-triangle mesh (issue 23: >= 5,000 poses/s): the empty frame plus
   the mesh in the middle; poses uniform in the frame (yaw in [-0.5, 0]) and poses within 0.5 m of
   the mesh; batched and one pose per call; motions (0.15 m) batched.
3. Scene changes (VersionedScene.apply): MOVE of one box in icra2021 against building the same
   scene from new obstacle objects (same run, pairs), ADD of a new mesh (its decomposition), MOVE
   of that mesh (its parts cached).
4. Scene change -> "is the remaining trajectory still valid" (issue 23: <= 50 ms): a planned, timed
   icra2021 trajectory (seed 1), the platform at 30 %; a box is added on the remaining path at 40 %
   and the rest is checked against the changed obstacle
   (path_validity.remaining_valid) — apply + check, median over repetitions; also a change that
   leaves the trajectory valid (every remaining pose and motion checked) and the full-scene check.
"""
from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src" / "cdpr_model"))
sys.path.insert(0, str(ROOT / "src" / "cdpr_planner"))

import trimesh  # noqa: E402

from cdpr_model import Obstacle, RobotModel, Scene, pose_from_xyz_yaw  # noqa: E402
from cdpr_model.meshes import TriangleMesh, convex_parts  # noqa: E402
from cdpr_model.path_validity import check_path, remaining_valid  # noqa: E402
from cdpr_model.scene_ops import SceneOperation as Op, VersionedScene  # noqa: E402

from bench_collision import timed  # noqa: E402  (the same timing loop)

STL = ROOT / "config" / "scenarios" / "meshes" / "machine_part.stl"


def median_ms(fn, reps):
    ts = []
    out = None
    for _ in range(reps):
        t0 = time.perf_counter()
        out = fn()
        ts.append(1e3 * (time.perf_counter() - t0))
    return out, statistics.median(ts), max(ts)


def meshes():
    part = TriangleMesh.load(STL)
    t = trimesh.creation.torus(0.5, 0.15, major_sections=100, minor_sections=50)
    torus = TriangleMesh.from_arrays(t.vertices, t.faces)
    v, f = part.vertices, part.triangles
    while len(f) < 10_000:
        v, f = trimesh.remesh.subdivide(v, f)
    fine = TriangleMesh.from_arrays(v, f)
    return {"machine part (84)": part, "torus (10,000)": torus, f"machine part subdivided ({len(f):,})": fine}


def poses_uniform(rng, n):
    return pose_from_xyz_yaw(rng.uniform([0.3, 0.3, 0.1], [3.37, 3.94, 2.0], (n, 3)), rng.uniform(-0.5, 0.0, n))


def poses_near(rng, n, centre):
    p = np.asarray(centre) + rng.normal(scale=[0.4, 0.4, 0.3], size=(n, 3))
    p = np.clip(p, [0.3, 0.3, 0.1], [3.37, 3.94, 2.0])
    return pose_from_xyz_yaw(p, rng.uniform(-0.5, 0.0, n))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    quick = args.quick
    load0 = os.getloadavg()
    rng = np.random.default_rng(1)
    robot = RobotModel.default()
    out: dict = {"quick": quick, "load_start": load0}

    # 1. convex parts -------------------------------------------------------------
    rows = []
    ms = meshes()
    for name, mesh in ms.items():
        t0 = time.perf_counter()
        parts = convex_parts(mesh)
        dt = time.perf_counter() - t0
        rows.append(dict(mesh=name, triangles=mesh.num_triangles, closed=mesh.closed, parts=len(parts),
                         max_concavity_mm=1e3 * max(p.concavity for p in parts),
                         max_hull_vertices=max(len(p.vertices) for p in parts), seconds=dt))
    out["parts"] = rows
    print("| mesh | triangles | closed | parts | worst concavity [mm] | hull vertices (max) | time [s] |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['mesh']} | {r['triangles']:,} | {r['closed']} | {r['parts']} | {r['max_concavity_mm']:.1f} | "
              f"{r['max_hull_vertices']} | {r['seconds']:.2f} |")

    # 2. state and motion checks against a 10k-triangle mesh ----------------------
    rows = []
    empty = Scene.load("empty", robot)
    n = 2000 if quick else 20000
    for name in ("torus (10,000)", [k for k in ms if "subdivided" in k][0]):
        mesh = ms[name]
        ob = Obstacle("mesh", "mesh", [], [1.8, 2.1, 0.9 if "torus" in name else 0.0, 0, 0, 0, 1], mesh)
        scene = empty.replace_obstacles([ob])
        for label, P in (("uniform", poses_uniform(rng, n)), ("within 0.5 m", poses_near(rng, n, ob.pose[:3]))):
            scene.state_valid(P[:50])
            scene.motion_valid_batch(P[:20], P[1:21])                          # compile / load the kernels first
            valid, dt = timed(lambda: scene.state_valid(P), 1.0 if quick else 3.0)
            rows.append(dict(mesh=name, bodies=scene.model.K, poses=label, check="state_valid (batched)", n=n,
                             per_s=n / dt, valid_fraction=float(valid.mean())))
            ns = 300 if quick else 2000
            _, dt = timed(lambda: [scene.state_valid(p) for p in P[:ns]], 0.5 if quick else 2.0)
            rows.append(dict(mesh=name, bodies=scene.model.K, poses=label, check="state_valid (one per call)", n=ns,
                             per_s=ns / dt))
            a = P[:ns]
            d = rng.normal(size=(ns, 3))
            d *= 0.15 / np.linalg.norm(d, axis=1, keepdims=True)
            b = a.copy()
            b[:, :3] = np.clip(a[:, :3] + d, [0.3, 0.3, 0.1], [3.37, 3.94, 2.0])
            ok, dt = timed(lambda: scene.motion_valid_batch(a, b), 0.5 if quick else 2.0)
            rows.append(dict(mesh=name, bodies=scene.model.K, poses=label, check="motion_valid_batch (0.15 m)", n=ns,
                             per_s=ns / dt, valid_fraction=float(ok.mean())))
    # same-run reference: the 18-box default scene, the same uniform poses (bench_collision's rows)
    icra_ref = Scene.load("icra2021", robot)
    P = poses_uniform(rng, n)
    icra_ref.state_valid(P[:50])
    valid, dt = timed(lambda: icra_ref.state_valid(P), 1.0 if quick else 3.0)
    rows.append(dict(mesh="(reference) icra2021, 18 boxes", bodies=18, poses="uniform", check="state_valid (batched)",
                     n=n, per_s=n / dt, valid_fraction=float(valid.mean())))
    ns = 300 if quick else 2000
    _, dt = timed(lambda: [icra_ref.state_valid(p) for p in P[:ns]], 0.5 if quick else 2.0)
    rows.append(dict(mesh="(reference) icra2021, 18 boxes", bodies=18, poses="uniform",
                     check="state_valid (one per call)", n=ns, per_s=ns / dt))
    out["checks"] = rows
    print("\n| mesh | bodies | poses | check | n | per s | valid fraction | goal |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        goal = ">= 5,000" if r["check"].startswith("state_valid") and "reference" not in r["mesh"] else ""
        print(f"| {r['mesh']} | {r['bodies']} | {r['poses']} | {r['check']} | {r['n']} | {r['per_s']:,.0f} | "
              f"{r.get('valid_fraction', float('nan')):.3f} | {goal} |")

    # 3. scene changes --------------------------------------------------------------
    icra = Scene.load("icra2021", robot)
    reps = 20 if quick else 100
    rows = []
    live = VersionedScene(icra)
    k = [0]

    def move_box():
        k[0] += 1
        return live.apply([Op.move("box_18", [3.0, 1.0 + 0.001 * (k[0] % 100), 0.2225, 0, 0, 0, 1])])

    def rebuild():
        obs = [o.with_pose(o.pose) for o in live.scene.obstacles]     # new objects: no cached bodies
        return Scene(robot, obs, name=icra.name, start=icra.start, goal=icra.goal)

    for _ in range(3):
        move_box(), rebuild()
    pairs = [(median_ms(move_box, 1)[1], median_ms(rebuild, 1)[1]) for _ in range(reps)]
    rows.append(dict(change="MOVE one box (icra2021, 18 boxes): apply", ms=statistics.median(p[0] for p in pairs)))
    rows.append(dict(change="the same scene built from scratch (new obstacle objects)",
                     ms=statistics.median(p[1] for p in pairs)))
    rows.append(dict(change="ratio apply / rebuild (same run)",
                     ms=statistics.median(p[0] / p[1] for p in pairs)))
    fresh = TriangleMesh.from_arrays(ms["torus (10,000)"].vertices * 0.8, ms["torus (10,000)"].triangles)
    doc = Obstacle("torus", "mesh", [], [1.0, 3.2, 1.6, 0, 0, 0, 1], fresh)
    _, t_add, _ = median_ms(lambda: live.apply([Op.add(doc)]), 1)
    rows.append(dict(change="ADD a new 10,000-triangle mesh (its convex parts)", ms=t_add))
    _, t_mv, _ = median_ms(lambda: live.apply([Op.move("torus", [1.0, 3.2, 1.6 + 0.001 * k[0], 0, 0, 0, 1])]), reps)
    rows.append(dict(change="MOVE that mesh (parts cached)", ms=t_mv))
    out["changes"] = rows
    print("\n| scene change | median [ms] |")
    print("|---|---|")
    for r in rows:
        print(f"| {r['change']} | {r['ms']:.3f} |")

    # 4. scene change -> is the remaining trajectory still valid? -------------------
    from cdpr_planner import AfgRrtStar, PlannerConfig
    res = AfgRrtStar(robot, icra, PlannerConfig(time_limit=30.0)).plan(icra.start, icra.goal, seed=1)
    traj = res.trajectory
    poses, times = np.asarray(traj.poses), np.asarray(traj.times)
    T = len(poses)
    i_now = int(0.3 * T)

    def ahead(pos):
        """A 0.3 m box there can be added (clear of the robot now) and the trajectory meets it later
        than 35 % (an intrusion ahead, not next to the platform)."""
        lv = VersionedScene(icra)
        probe = lv.apply([Op.add({"id": "intruder", "shape": "box", "dimensions": [0.3, 0.3, 0.3],
                                  "position": list(pos)})], platform_pose=poses[i_now])
        return probe.applied and remaining_valid(lv.scene, poses, probe.changed,
                                                 start_index=i_now).first_invalid_index > 0.35 * T
    i_box = next(i for i in range(int(0.4 * T), T, 5) if ahead(poses[i, :3]))
    rows = []
    for label, where, expect_valid in ((f"box on the remaining path ({100 * i_box / T:.0f} %)", poses[i_box, :3], False),
                                       ("box away from the path", np.array([3.45, 4.0, 0.2]), True)):
        def change_and_check():
            lv = VersionedScene(icra)
            r = lv.apply([Op.add({"id": "intruder", "shape": "box", "dimensions": [0.3, 0.3, 0.3],
                                  "position": where.tolist()})], platform_pose=poses[i_now])
            assert r.applied, r.messages
            return remaining_valid(lv.scene, poses, r.changed, start_index=i_now, times=times)
        got, med, worst = median_ms(change_and_check, reps)
        assert got.valid == expect_valid, got
        rows.append(dict(case=label, trajectory_points=T, remaining=T - i_now, valid=got.valid,
                         first_invalid_index=got.first_invalid_index, first_invalid_time=got.first_invalid_time,
                         reason=got.reason, median_ms=med, max_ms=worst,
                         poses_checked=got.poses_checked, motions_checked=got.motions_checked))
    lv = VersionedScene(icra)
    r = lv.apply([Op.add({"id": "intruder", "shape": "box", "dimensions": [0.3, 0.3, 0.3],
                          "position": poses[i_box, :3].tolist()})], platform_pose=poses[i_now])
    got, med, worst = median_ms(lambda: check_path(lv.scene, poses, capacity_threshold=None, start_index=i_now,
                                                   times=times), max(reps // 4, 5))
    rows.append(dict(case="the same, checked against the whole new scene (no delta)", trajectory_points=T,
                     remaining=T - i_now, valid=got.valid, first_invalid_index=got.first_invalid_index,
                     first_invalid_time=got.first_invalid_time, reason=got.reason, median_ms=med, max_ms=worst,
                     poses_checked=got.poses_checked, motions_checked=got.motions_checked))
    got, med, worst = median_ms(lambda: check_path(icra, poses, capacity_threshold=0.0, start_index=i_now,
                                                   times=times), max(reps // 10, 3))
    rows.append(dict(case="whole remaining trajectory, whole scene, with gammaC (all valid)", trajectory_points=T,
                     remaining=T - i_now, valid=got.valid, first_invalid_index=got.first_invalid_index,
                     first_invalid_time=got.first_invalid_time, reason=got.reason, median_ms=med, max_ms=worst,
                     poses_checked=got.poses_checked, motions_checked=got.motions_checked))
    out["remaining"] = rows
    print("\n| case | points (remaining) | valid | first invalid (index, t [s]) | median [ms] | max [ms] | goal |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        fi = "" if r["valid"] else f"{r['first_invalid_index']}, {r['first_invalid_time']:.2f}"
        goal = "<= 50 ms" if not r["case"].startswith(("the same", "whole")) else ""
        print(f"| {r['case']} | {r['trajectory_points']} ({r['remaining']}) | {r['valid']} | {fi} | "
              f"{r['median_ms']:.1f} | {r['max_ms']:.1f} | {goal} |")
    out["load_end"] = os.getloadavg()
    print(f"\nload average at start {load0[0]:.2f}, at end {out['load_end'][0]:.2f} (2 cores, shared)")
    path = ROOT / "bench" / "results" / f"bench_scene{'_quick' if quick else ''}.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(out, indent=2, default=float))


if __name__ == "__main__":
    main()
