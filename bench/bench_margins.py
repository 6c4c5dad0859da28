"""Throughput of the margins γC (HSM) + γD on the default 8-cable robot, single core.

    python bench/bench_margins.py [--quick] [--compare-old DIR]

Prints a markdown table and writes bench/results/bench_margins.json. ``--compare-old DIR``: DIR
is another checkout (e.g. an older commit); its ``src/cdpr_model/cdpr_model`` is copied to a
temporary package and timed in the same run, interleaved with this tree (CPU time per call, so
that other load on the machine weighs less), for single pose, 16 poses and batched. Goals (issue 3):
≥ 100,000 poses/s batched, ≤ 50 µs per single pose; for the planner's small batches
(γC + γD of N poses in one ``margins`` call): ≤ 150 µs for N = 16 and ≤ 300 µs for N = 40.
The Qhull oracle (convex hull of the 2^m zonotope vertices) is timed for comparison.
"""
from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "BLIS_NUM_THREADS",
             "VECLIB_MAXIMUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ[_var] = "1"          # one core, set before numpy loads its BLAS

import argparse  # noqa: E402
import importlib  # noqa: E402
import itertools  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import shutil  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src" / "cdpr_model"))

from cdpr_model import RobotModel  # noqa: E402
from cdpr_model import margins as mg  # noqa: E402
from cdpr_model.poses import pose_from_xyz_yaw  # noqa: E402


#: Small-batch sizes timed per call (the planner evaluates 10–40 poses at a time) and goals [µs].
SMALL_SIZES = (1, 4, 16, 40, 100)
SMALL_GOALS = {16: 150, 40: 300}


def workspace_poses(robot: RobotModel, n: int, seed: int = 0) -> np.ndarray:
    """Pick-and-place poses (yaw only, |β| ≤ π/4) uniformly in the frame, the platform inside it."""
    rng = np.random.default_rng(seed)
    half = robot.platform_size / 2
    xyz = rng.uniform(robot.frame_min + half, robot.frame_max - half - [0, 0, 0.2], (n, 3))
    return pose_from_xyz_yaw(xyz, rng.uniform(-np.pi / 4, np.pi / 4, n))


def best_of(fn, repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def qhull_capacity(W: np.ndarray, tasks: np.ndarray, t_min: float, t_max: float) -> float:
    from scipy.spatial import ConvexHull
    corners = np.array(list(itertools.product((t_min, t_max), repeat=W.shape[1])))
    eq = ConvexHull(corners @ W.T).equations
    return float((-(tasks @ eq[:, :6].T + eq[:, 6])).min())


def _cpu_per_call(fn, calls: list, repeat: int) -> float:
    """Best-of-``repeat`` CPU time [µs] per call of ``fn`` over ``calls``."""
    best = float("inf")
    for _ in range(repeat):
        t0 = time.process_time()
        for c in calls:
            fn(c)
        best = min(best, time.process_time() - t0)
    return best / len(calls) * 1e6


def compare_old(old_dir: Path, poses: np.ndarray, quick: bool) -> dict:
    """Old vs this tree, the same poses, interleaved rounds: per-call CPU µs and batched poses/s."""
    src = old_dir / "src" / "cdpr_model" / "cdpr_model"
    tmp = Path(tempfile.mkdtemp(prefix="bench_margins_old_"))
    shutil.copytree(src, tmp / "cdpr_model_old")
    os.environ.setdefault("CDPR_CONFIG_DIR", str(ROOT / "config"))
    sys.path.insert(0, str(tmp))
    try:
        old = importlib.import_module("cdpr_model_old")
        robots = {"old": old.RobotModel.default(), "new": RobotModel.default()}
        n_batch = 20_000 if quick else 100_000
        calls = 300 if quick else 2000
        singles = list(poses[:calls])
        sixteen = [poses[i * 16:(i + 1) * 16] for i in range(calls // 2)]
        big = poses[:n_batch]
        out: dict = {k: {"single_us": [], "16_us": [], "batched_poses_per_s": []} for k in robots}
        for _ in range(2 if quick else 3):                           # interleaved rounds
            for name, rb in robots.items():
                rb.margins(big[:2000])
                out[name]["single_us"].append(_cpu_per_call(rb.margins, singles, 2))
                out[name]["16_us"].append(_cpu_per_call(rb.margins, sixteen, 2))
                out[name]["batched_poses_per_s"].append(n_batch / (_cpu_per_call(rb.margins, [big], 1) * 1e-6))
        diff = np.abs(robots["old"].margins(big[:5000]).capacity_raw - robots["new"].margins(big[:5000]).capacity_raw)
        res = {name: {"single_us": min(v["single_us"]), "16_us": min(v["16_us"]),
                      "batched_poses_per_s": max(v["batched_poses_per_s"])} for name, v in out.items()}
        res["max_abs_capacity_raw_difference"] = float(diff.max())
        res["old_dir"] = str(old_dir)
        return res
    finally:
        sys.path.remove(str(tmp))
        shutil.rmtree(tmp, ignore_errors=True)


def cable_count_robots() -> dict[int, RobotModel]:
    """The default robot with m = 7 (cable 8 removed), 8, 9 and 12 cables (extra ones from the
    middles of the top edges to the middles of the platform's top sides)."""
    base = RobotModel.default()
    lo, hi = base.frame_min, base.frame_max
    c = 0.5 * (lo + hi)
    half = 0.5 * base.platform_size
    more_exits = np.array([[c[0], lo[1], hi[2]], [hi[0], c[1], hi[2]], [c[0], hi[1], hi[2]], [lo[0], c[1], hi[2]]])
    more_anchors = np.array([[0, -half[1], half[2]], [half[0], 0, half[2]], [0, half[1], half[2]],
                             [-half[0], 0, half[2]]])
    out = {}
    for m in (7, 8, 9, 12):
        k = min(m, 8)
        exits = np.vstack([base.exit_points[:k], more_exits[:max(0, m - 8)]])
        anchors = np.vstack([base.anchor_points[:k], more_anchors[:max(0, m - 8)]])
        out[m] = RobotModel.from_dict({
            "name": f"default_{m}", "frame": {"min": lo.tolist(), "max": hi.tolist()},
            "exit_points": exits.tolist(), "anchor_points": anchors.tolist(),
            "platform": {"size": base.platform_size.tolist(), "mass": base.mass},
            "tension": {"min": base.t_min, "max": base.t_max}})
    return out


def cable_counts(poses: np.ndarray, quick: bool) -> dict:
    """CPU µs per pose of ``margins`` (2,000-pose calls and 16-pose calls) for m = 7, 8, 9, 12:
    the compiled kernel against the numpy path the same call takes without it (m = 8: the
    numpy fast kernel; other m: the general batched kernel), interleaved in the same run."""
    n = 500 if quick else 2000
    big, small = poses[:n], [poses[i * 16:(i + 1) * 16] for i in range(50 if quick else 200)]
    res: dict = {}
    for m, rb in cable_count_robots().items():
        row: dict = {"compiled_batch": [], "numpy_batch": [], "compiled_16": [], "numpy_16": []}
        for _ in range(2 if quick else 3):
            for flag, name in ((True, "compiled"), (False, "numpy")):
                mg.use_jit = flag
                rb.margins(big[:50])
                row[name + "_batch"].append(_cpu_per_call(rb.margins, [big], 2) / n)
                row[name + "_16"].append(_cpu_per_call(rb.margins, small, 2) / 16)
        mg.use_jit = True
        res[str(m)] = {k: min(v) for k, v in row.items()}
        res[str(m)]["facet_pairs"] = mg.facet_count(m)
    return res


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small sizes (< 30 s)")
    ap.add_argument("--compare-old", type=Path, default=None, metavar="DIR",
                    help="another checkout to time against this tree in the same run")
    args = ap.parse_args(argv)
    robot = RobotModel.default()
    n_batch = 20_000 if args.quick else 200_000
    n_single = 300 if args.quick else 3000
    n_qhull = 5 if args.quick else 30
    repeat = 2 if args.quick else 3

    poses = workspace_poses(robot, n_batch)
    robot.margins(poses[:5000])                                   # warm caches and imports
    t_batch = best_of(lambda: robot.margins(poses), repeat)
    ms = robot.margins(poses)
    t_cap = best_of(lambda: robot.capacity_margin(poses), 1)
    t_task = best_of(lambda: robot.margins(poses, wrench_space="task"), 1)
    t_dex = best_of(lambda: robot.dexterity_margin(poses), 1)
    t_kin = best_of(lambda: robot.cable_lengths(poses), repeat)

    # Which share of the batch needs the SVD path (γD < FAST_PATH_MIN_DEXTERITY)?
    slow_share = float(np.mean(ms.dexterity < mg.FAST_PATH_MIN_DEXTERITY))

    single = poses[:n_single]
    for p in single[:50]:
        robot.margins(p)
    lat = []
    for p in single:
        t0 = time.perf_counter()
        robot.margins(p)
        lat.append(time.perf_counter() - t0)
    lat = np.array(lat) * 1e6

    # Small batches: latency of one margins() call on N poses (N = 1 as a (1, 7) batch).
    small = {}
    calls = 400 if args.quick else 2000
    for size in SMALL_SIZES:
        batches = [poses[i * size:(i + 1) * size] for i in range(calls)] if size * calls <= n_batch else \
            [poses[(i * size) % (n_batch - size):][:size] for i in range(calls)]
        for b in batches[:20]:
            robot.margins(b)
        per_call = []
        for _ in range(repeat + 2):
            t0 = time.perf_counter()
            for b in batches:
                robot.margins(b)
            per_call.append((time.perf_counter() - t0) / len(batches))
        small[size] = min(per_call) * 1e6

    W = robot.wrench_matrix(poses[:n_qhull])
    tasks = robot.homogenized_task_wrenches()
    t0 = time.perf_counter()
    oracle = np.array([qhull_capacity(w, tasks, robot.t_min, robot.t_max) for w in W])
    t_qhull = (time.perf_counter() - t0) / n_qhull
    err = float(np.max(np.abs(oracle - ms.capacity_raw[:n_qhull]) / np.maximum(np.abs(oracle), 1.0)))

    res = {
        "robot": robot.name, "cables": robot.num_cables, "facet_pairs": mg.facet_count(robot.num_cables),
        "batch_poses": n_batch,
        "batch_margins_poses_per_s": n_batch / t_batch,
        "batch_capacity_only_poses_per_s": n_batch / t_cap,
        "batch_margins_task_space_poses_per_s": n_batch / t_task,
        "batch_dexterity_only_poses_per_s": n_batch / t_dex,
        "batch_cable_lengths_poses_per_s": n_batch / t_kin,
        "svd_path_share": slow_share,
        "single_pose_median_us": float(np.median(lat)),
        "single_pose_p90_us": float(np.percentile(lat, 90)),
        "qhull_oracle_ms_per_pose": t_qhull * 1e3,
        "qhull_max_rel_error": err,
        "small_batch_us_per_call": {str(k): v for k, v in small.items()},
        "goal_batch_poses_per_s": 100_000, "goal_single_pose_us": 50,
        "goal_small_batch_us_per_call": {str(k): v for k, v in SMALL_GOALS.items()},
        "feasible_share": float(ms.wrench_feasible.mean()),
        "python": platform.python_version(), "numpy": np.__version__, "quick": args.quick,
        "load_average": os.getloadavg()[0] if hasattr(os, "getloadavg") else None,
    }
    res["cable_counts_cpu_us_per_pose"] = cable_counts(poses, args.quick)
    if args.compare_old is not None:
        res["compare_old"] = compare_old(args.compare_old.resolve(), poses, args.quick)
    print("| measure | value | goal |")
    print("|---|---|---|")
    print(f"| γC+γD batched (`margins`, N={n_batch}) | {res['batch_margins_poses_per_s']:,.0f} poses/s | ≥ 100,000 |")
    print(f"| γC only batched | {res['batch_capacity_only_poses_per_s']:,.0f} poses/s | |")
    print(f"| γC (task space) + γD batched | {res['batch_margins_task_space_poses_per_s']:,.0f} poses/s | |")
    print(f"| γD only batched (SVD) | {res['batch_dexterity_only_poses_per_s']:,.0f} poses/s | |")
    print(f"| cable lengths batched | {res['batch_cable_lengths_poses_per_s']:,.0f} poses/s | |")
    print(f"| share of poses on the SVD path | {slow_share:.2%} | |")
    print(f"| single pose `margins` (median / p90) | {res['single_pose_median_us']:.1f} / "
          f"{res['single_pose_p90_us']:.1f} µs | ≤ 50 µs |")
    for size, us in small.items():
        goal = f"≤ {SMALL_GOALS[size]} µs" if size in SMALL_GOALS else ""
        print(f"| `margins` of {size} poses, one call | {us:.1f} µs ({us / size:.1f} µs/pose) | {goal} |")
    print(f"| Qhull oracle (2^{robot.num_cables} vertices) | {res['qhull_oracle_ms_per_pose']:.1f} ms/pose | |")
    print(f"| max rel. error vs Qhull ({n_qhull} poses) | {err:.1e} | ≤ 1e-9 |")
    print("\nPer pose by cable count (CPU µs, same run; numpy = the path without numba: the fast kernel "
          "for m = 8, the general batched kernel otherwise):\n")
    print("| m | facet pairs | compiled, 2000-pose calls | numpy | compiled, 16-pose calls | numpy |")
    print("|---|---|---|---|---|---|")
    for m, r in res["cable_counts_cpu_us_per_pose"].items():
        print(f"| {m} | {r['facet_pairs']} | {r['compiled_batch']:.1f} | {r['numpy_batch']:.1f} | "
              f"{r['compiled_16']:.1f} | {r['numpy_16']:.1f} |")
    print(f"\nLoad average at the end: {res['load_average']}.")
    if "compare_old" in res:
        c = res["compare_old"]
        print(f"\nSame run, CPU time, interleaved rounds, old = {c['old_dir']}:\n")
        print("| measure | old | new | new / old |")
        print("|---|---|---|---|")
        for key, label in (("single_us", "single pose [µs/call]"), ("16_us", "16 poses [µs/call]"),
                           ("batched_poses_per_s", "batched [poses/s]")):
            o, nw = c["old"][key], c["new"][key]
            print(f"| {label} | {o:,.1f} | {nw:,.1f} | {nw / o:.2f} |")
        print(f"\nLargest |Δ capacity_raw| old vs new on 5,000 poses: {c['max_abs_capacity_raw_difference']:.1e} N.")
    out = ROOT / "bench" / "results" / "bench_margins.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(res, indent=2) + "\n")
    return res


if __name__ == "__main__":
    main()
