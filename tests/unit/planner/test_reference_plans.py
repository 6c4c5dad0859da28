"""Seeded plans against values RECORDED FROM THE PLANNER BEFORE ITS STAGES REFACTOR (issue 21).

``data/reference_plans.npz`` was written by ``python tests/unit/planner/test_reference_plans.py``
on main @ 1639f50 (the monolithic ``AfgRrtStar._plan``), before the planner became a pipeline
of stages, the objectives got poses, the backend switch and the motion model were unified. A
restructuring must not change what is computed: the trees (parents, rewires and goal exactly;
poses and costs), the raw, knot and smoothed paths, the margins along the smoothed path, the
trajectory's duration and the work counters must be the recorded ones, to 1e-12.

Re-recorded on branch ``pspeed`` (issue 24) for the four cases with the path optimizer on: its
constraints are now grouped for SLSQP, its backtracking steps evaluated lazily and its clearance
proxy compiled, which changes the optimized plans (the search, the trees and the two
``optimize: false`` cases are unchanged and still the 1639f50 values). The base of that branch
(int2 @ cb4cc72) already differed from the 1639f50 recording in those four cases (γC by ≤ 2.5e-12
along the smoothed path, the ``margin_evaluations`` and ``motion_checks`` counters).

The cases cover every stage: the fake sphere world (eager and lazy motion checks, the
bidirectional search), the real model on ``icra2021`` with the path optimizer (the default
configuration) and Table II's pipeline (``optimize: false``) for the ``length`` objective.
The full Table II sweep (seeds 1..100 of its three planners and three more variants) is
``bench/plan_snapshot.py`` (docs/results.md quotes its last comparison).

Re-recorded on branch ``band`` (issue 22, search validity at the timing's band), deliberately:
on int2 @ cb4cc72 the file was already behind the code (the optimizer's dense gain check of
issue 22 added ~2250 margin evaluations to the cases with the optimizer, and the timing's
durations moved by < 1e-9 s). The band changes the two ``icra2021`` cases with the TOPP-RA
timing: ``icra2021_default_s1`` grows another tree from node 12 (178 nodes, was 187), cost
6.636 (was 6.677), a 9.69 s trajectory (was 9.53 s); ``icra2021_length_s2`` another tree from
node 5 (232 nodes, was 233) but the same smoothed path and trajectory. The sphere cases (a
margin function of the caller's: no band) and the new ``icra2021_kinematic_s1`` (the paper's
pipeline, ``timing_method: kinematic``: no band) are bit-identical to a recording made on
int2 @ cb4cc72 with this file's CASES: the paper's pipeline grows the same tree as before.

Re-recorded on the integration of ``band`` and ``pspeed`` (both re-recorded on their own
branches, each without the other's change): every tree, raw path and the ``optimize: false``
case are the ``band`` recording's exactly; the five cases with the path optimizer on differ as
pspeed's change makes them (counters: the optimizer's margin evaluations; icra2021_default_s1
and icra2021_kinematic_s1: optimized knots by ≤ 7.8 mm, γC along the path by ≤ 1e-3; the sphere
cases by ≤ 1.3e-11).

Re-recorded on the integration of ``search`` and ``e2e`` (issue 24; each re-recorded on its own
branch without the other's change), deliberately. Against ``search``'s recording (``min_step``
0.04 by default, edge-cost screening): every tree, raw path and best cost identical; what changes
is e2e's: the optimized knots (chain-rule gradients) by ≤ 20 mm, the durations (TOPP-RA grid 2 cm)
by ≤ 21 ms, the counters (fewer margin evaluations), and the smoothed paths' sample counts of the
two lazy sphere cases. Against ``e2e``'s recording, every tree differs as ``min_step`` 0.04 makes
it (``icra2021_kinematic_s1`` too: it runs the default ``min_step``; Table II's pipeline pins 0.02
in bench_table2 / plan_snapshot, whose comparison with the base is in docs/results.md).
"""
from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

HERE = Path(__file__).resolve().parent
DATA = HERE / "data" / "reference_plans.npz"

S = np.array([1.8, 0.4, 0.1, 0.0, 0.0, 0.0, 1.0])
G = np.array([1.8, 3.6, 0.1, 0.0, 0.0, 0.0, 1.0])

#: case name -> (world, seed, objective, flat config fields)
CASES: dict[str, tuple[str, int, str, dict[str, Any]]] = {
    "sphere_lazy_s1": ("sphere", 1, "combined", {}),
    "sphere_lazy_s5": ("sphere", 5, "capacity", {}),
    "sphere_eager_s2": ("sphere", 2, "dexterity", {"lazy_motion_checks": False}),
    "sphere_goal_tree_s3": ("sphere", 3, "combined", {"goal_tree": True, "optimize": False}),
    "icra2021_default_s1": ("icra2021", 1, "combined", {}),
    "icra2021_length_s2": ("icra2021", 2, "length", {"optimize": False}),
    "icra2021_kinematic_s1": ("icra2021", 1, "combined", {"timing_method": "kinematic"}),
}
COUNTERS = ("iterations", "tree_size", "state_checks", "motion_checks", "margin_evaluations",
            "raw_path_nodes", "smoothed_path_nodes", "optimizer_iterations", "optimized")
EXACT = ("error_code", "counters", "tree_parents", "tree_goal")


def _plan(case: str, robot: Any) -> dict[str, np.ndarray]:
    from cdpr_planner import AfgRrtStar, PlannerConfig
    world, seed, objective, fields = CASES[case]
    cfg = PlannerConfig(time_limit=60.0, **fields)
    if world == "sphere":
        sys.path.insert(0, str(HERE))
        from conftest import SphereWorld
        w = SphereWorld()
        planner = AfgRrtStar(robot, None, cfg, state_validity=w.state_valid, motion_validity=w.motion_valid,
                             margin_function=w.margins)
        start, goal = S, G
    else:
        from cdpr_model.scene import Scene
        scene = Scene.load(world, robot)
        planner = AfgRrtStar(robot, scene, cfg)
        start, goal = scene.start, scene.goal
    res = planner.plan(start, goal, seed=seed, objective=objective)
    out = {"error_code": np.array(res.error_code),
           "counters": np.array([int(getattr(res.stats, k)) for k in COUNTERS], dtype=np.int64),
           "best_cost": np.array(res.stats.best_cost),
           "raw_path": res.raw_path, "knots": res.knots, "smoothed_path": res.smoothed_path}
    assert res.tree is not None
    out.update(tree_poses=res.tree.poses, tree_parents=res.tree.parents, tree_costs=res.tree.costs,
               tree_goal=np.array([res.tree.goal_index, res.tree.rewires]))
    if res.margins is not None:
        out.update(capacity=np.asarray(res.margins.capacity, dtype=np.float64),
                   dexterity=np.asarray(res.margins.dexterity, dtype=np.float64))
    if res.trajectory is not None:      # timing.py belongs to the dynamics work: its duration only
        out["duration"] = np.array(res.trajectory.duration)
    return out


@pytest.fixture(scope="module")
def reference() -> Any:
    return np.load(DATA)


@pytest.mark.parametrize("case", list(CASES))
def test_seeded_plan_equals_the_recording(case, robot, reference):
    got = _plan(case, robot)
    keys = {k.split("/", 1)[1] for k in reference.files if k.startswith(case + "/")}
    assert keys == set(got), sorted(keys ^ set(got))
    assert int(got["error_code"]) == 0
    for k in sorted(keys):
        ref = reference[f"{case}/{k}"]
        assert got[k].shape == ref.shape, k
        if k in EXACT:
            assert np.array_equal(got[k], ref), (k, got[k], ref)
        else:
            np.testing.assert_allclose(got[k], ref, rtol=0, atol=1e-12, err_msg=k)


def record() -> None:
    """Write data/reference_plans.npz from the code checked out now (see the module doc)."""
    from cdpr_model import RobotModel
    robot = RobotModel.default()
    data = {f"{case}/{k}": v for case in CASES for k, v in _plan(case, robot).items()}
    DATA.parent.mkdir(exist_ok=True)
    np.savez_compressed(DATA, **data)
    print(f"wrote {DATA} ({DATA.stat().st_size / 1e3:.0f} kB, {len(CASES)} plans)")


if __name__ == "__main__":
    record()
