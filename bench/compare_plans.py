"""Seeded plans of this tree against another checkout: identical, or where they differ.

    python bench/compare_plans.py --old DIR [--seeds 1-5] [--scenario icra2021]

DIR is another checkout (e.g. ``git worktree add /tmp/main main`` or ``git archive <commit> |
tar -x -C DIR``). Each tree plans AFG-RRT* on the scenario (Table II's by default) for every
seed, in both wrench spaces, with the path optimizer on for even seeds, in a fresh process of
its own (its own ``src/cdpr_model`` and ``src/cdpr_planner`` first on ``sys.path``), with a
generous time budget so that no run is cut by the clock. Compared exactly: raw and smoothed
paths, the margins along the smoothed path, iterations, tree size, state/motion checks,
margin evaluations, best cost, path length and duration. Exit status 1 when anything differs.
For refactors that must not change results (issue #21: "seeded plans identical before and after").
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

_CHILD = r'''
import sys
import numpy as np
root, out, scenario, seeds = sys.argv[1], sys.argv[2], sys.argv[3], [int(s) for s in sys.argv[4].split(",")]
for sub in ("src/cdpr_model", "src/cdpr_planner"):
    sys.path.insert(0, f"{root}/{sub}")
import cdpr_model, cdpr_planner
from cdpr_model import RobotModel
from cdpr_model.scene import Scene
from cdpr_planner import AfgRrtStar, PlannerConfig
for mod in (cdpr_model, cdpr_planner):
    assert mod.__file__.startswith(root), (mod.__file__, root)
robot = RobotModel.default()
scene = Scene.load(scenario, robot)
got = {}
for ws in ("full", "task"):
    for seed in seeds:
        cfg = PlannerConfig(time_limit=600.0, wrench_space=ws, optimize=(seed % 2 == 0))
        res = AfgRrtStar(robot, scene, cfg).plan(scene.start, scene.goal, seed=seed)
        st, key = res.stats, f"{ws}_seed{seed}"
        got[key + "_counts"] = np.array([res.success, int(res.error_code), st.iterations, st.tree_size,
                                         st.state_checks, st.motion_checks, st.margin_evaluations], dtype=float)
        if res.success:
            got[key + "_raw_path"] = np.asarray(res.raw_path)
            got[key + "_smoothed_path"] = np.asarray(res.smoothed_path)
            got[key + "_capacity"] = np.asarray(res.margins.capacity)
            got[key + "_dexterity"] = np.asarray(res.margins.dexterity)
            got[key + "_cost_length_duration"] = np.array([st.best_cost, st.path_length, st.trajectory_duration])
np.savez(out, **got)
'''


def _seeds(text: str) -> list[int]:
    if "-" in text:
        lo, hi = text.split("-")
        return list(range(int(lo), int(hi) + 1))
    return [int(s) for s in text.split(",")]


def run_tree(root: Path, out: Path, scenario: str, seeds: list[int]) -> None:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    subprocess.run([sys.executable, "-c", _CHILD, str(root), str(out), scenario, ",".join(map(str, seeds))],
                   check=True, env=env, cwd=str(root))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--old", type=Path, required=True, help="the other checkout")
    ap.add_argument("--seeds", default="1-5")
    ap.add_argument("--scenario", default="icra2021")
    args = ap.parse_args(argv)
    seeds = _seeds(args.seeds)
    with tempfile.TemporaryDirectory(prefix="compare_plans_") as tmp:
        files = {}
        for name, root in (("old", args.old.resolve()), ("new", ROOT)):
            files[name] = Path(tmp) / f"{name}.npz"
            run_tree(root, files[name], args.scenario, seeds)
        old, new = np.load(files["old"]), np.load(files["new"])
        keys = sorted(set(old.files) | set(new.files))
        differ = [k for k in keys if k not in old.files or k not in new.files or not np.array_equal(old[k], new[k])]
        runs = len([k for k in keys if k.endswith("_counts")])
        print(f"{runs} seeded plans ({args.scenario}, seeds {seeds}, full and task wrench space), {len(keys)} arrays "
              f"compared: {'identical' if not differ else str(len(differ)) + ' differ'}")
        for k in differ:
            if k in old.files and k in new.files and old[k].shape == new[k].shape:
                print(f"  {k}: max |Δ| = {np.max(np.abs(old[k] - new[k])):.3g}")
            else:
                print(f"  {k}: present or shaped differently")
        return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main())
