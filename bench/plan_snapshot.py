"""Record seeded plans, or compare them with a recording: the guard of a planner refactor.

A seeded plan is bit-for-bit reproducible, so a change that must not change what the planner
computes (a restructuring, a new backend switch) is checked by recording the plans before it
and comparing after it: the trees (parents exactly; poses and costs), the raw, knot and
smoothed paths, the margins along the smoothed path, the trajectory and the work counters.

Variants: Table II's three (``bench/bench_table2.py``: the paper's pipeline, ``optimize: false``)
on ``icra2021`` with seeds 1..N, plus the default configuration (path optimizer on) and the
bidirectional search (``goal_tree``) on a few seeds::

    python bench/plan_snapshot.py record /tmp/before.npz [--seeds 20] [--extra-seeds 3]
    python bench/plan_snapshot.py compare /tmp/before.npz [--atol 1e-12]

``compare`` exits 1 and lists every difference beyond ``--atol`` (counters and parents: exact).
"""
from __future__ import annotations

import argparse
import functools
import sys
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
for sub in ("src/cdpr_model", "src/cdpr_planner"):
    if str(REPO / sub) not in sys.path:
        sys.path.insert(0, str(REPO / sub))

#: Table II's variants (bench_table2.VARIANTS) and two that exercise the other stages
TABLE2 = {   # min_step: Table II's (bench_table2; the default is 0.04 since issue 24)
    "afg_rrt_star": {"sampler": "afg", "objective": "combined", "optimize": False, "min_step": 0.02},
    "rrt_star_uniform": {"sampler": "uniform", "objective": "combined", "optimize": False, "min_step": 0.02},
    "afg_rrt_star_length": {"sampler": "afg", "objective": "length", "optimize": False, "min_step": 0.02},
}
EXTRA = {
    "default_optimized": {"sampler": "afg", "objective": "combined", "optimize": True},
    "goal_tree": {"sampler": "afg", "objective": "combined", "optimize": False, "goal_tree": True},
    "eager_capacity": {"sampler": "afg", "objective": "capacity", "optimize": True, "lazy_motion_checks": False},
}
COUNTERS = ("iterations", "tree_size", "state_checks", "motion_checks", "margin_evaluations",
            "raw_path_nodes", "smoothed_path_nodes", "optimizer_iterations", "optimized")
VALUES = ("best_cost", "raw_path_length", "path_length", "trajectory_duration", "mean_capacity",
          "min_capacity", "mean_dexterity", "min_dexterity")


def plan_arrays(robot: Any, scene: Any, opts: dict[str, Any], seed: int) -> dict[str, np.ndarray]:
    """Everything a seeded plan computed, as named arrays."""
    from cdpr_planner import AfgRrtStar, PlannerConfig
    opts = dict(opts)
    objective = opts.pop("objective")
    cfg = PlannerConfig(time_limit=60.0, **opts)
    margin_fn = functools.partial(robot.margins, wrench_space=cfg.wrench_space)
    res = AfgRrtStar(robot, scene, cfg, margin_function=margin_fn).plan(scene.start, scene.goal, seed=seed,
                                                                       objective=objective)
    out: dict[str, np.ndarray] = {"error_code": np.array(res.error_code)}
    st = res.stats
    out["counters"] = np.array([int(getattr(st, k)) for k in COUNTERS], dtype=np.int64)
    out["values"] = np.array([float(getattr(st, k)) for k in VALUES])
    if res.tree is not None:
        out.update(tree_poses=res.tree.poses, tree_parents=res.tree.parents, tree_costs=res.tree.costs,
                   tree_goal=np.array([res.tree.goal_index, res.tree.rewires]))
    out.update(raw_path=res.raw_path, knots=res.knots, smoothed_path=res.smoothed_path)
    if res.margins is not None:
        out.update(capacity=np.asarray(res.margins.capacity, dtype=np.float64),
                   dexterity=np.asarray(res.margins.dexterity, dtype=np.float64))
    if res.trajectory is not None:
        out.update(traj_times=np.asarray(res.trajectory.times), traj_positions=np.asarray(res.trajectory.positions))
    return out


def jobs(seeds: int, extra_seeds: int) -> list[tuple[str, dict[str, Any], int]]:
    out = [(name, opts, s) for name, opts in TABLE2.items() for s in range(1, seeds + 1)]
    out += [(name, opts, s) for name, opts in EXTRA.items() for s in range(1, extra_seeds + 1)]
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("mode", choices=("record", "compare"))
    ap.add_argument("file", type=Path)
    ap.add_argument("--seeds", type=int, default=20, help="Table II seeds 1..N per variant")
    ap.add_argument("--extra-seeds", type=int, default=3, help="seeds of the extra variants")
    ap.add_argument("--atol", type=float, default=1e-12)
    args = ap.parse_args()
    from cdpr_model import RobotModel
    from cdpr_model.scene import Scene
    robot = RobotModel.default()
    scene = Scene.load("icra2021", robot)
    if args.mode == "record":
        data: dict[str, np.ndarray] = {}
        for name, opts, seed in jobs(args.seeds, args.extra_seeds):
            for k, v in plan_arrays(robot, scene, opts, seed).items():
                data[f"{name}/{seed}/{k}"] = v
            print(f"recorded {name} seed {seed}", flush=True)
        np.savez_compressed(args.file, **data)
        return 0
    ref = np.load(args.file)
    groups = sorted({tuple(k.split("/")[:2]) for k in ref.files}, key=lambda g: (g[0], int(g[1])))
    bad = 0
    for name, seed in groups:
        opts = {**TABLE2, **EXTRA}[name]
        got = plan_arrays(robot, scene, opts, int(seed))
        keys = {k.split("/")[2] for k in ref.files if k.startswith(f"{name}/{seed}/")}
        diffs = []
        if keys != set(got):
            diffs.append(f"fields {sorted(keys ^ set(got))}")
        for k in sorted(keys & set(got)):
            a, b = ref[f"{name}/{seed}/{k}"], got[k]
            if a.shape != b.shape:
                diffs.append(f"{k}: shape {a.shape} != {b.shape}")
            elif a.dtype.kind in "iub" or k in ("counters", "tree_parents", "error_code"):
                if not np.array_equal(a, b):
                    diffs.append(f"{k}: {a.tolist() if a.size < 20 else '…'} != {b.tolist() if b.size < 20 else '…'}")
            elif a.size and not np.allclose(a, b, rtol=0, atol=args.atol, equal_nan=True):
                diffs.append(f"{k}: max |Δ| {float(np.nanmax(np.abs(a - b))):.3g}")
        bad += bool(diffs)
        print(f"{name} seed {seed}: {'identical' if not diffs else '; '.join(diffs)}", flush=True)
    print(f"{len(groups) - bad}/{len(groups)} plans identical (atol {args.atol:g})")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
