"""Completeness: 100 seeded goal poses over the whole frame, from the default start.

The query set (``bench/_reachability.completeness_queries``, seed ``--query-seed``): positions
uniform in the frame box, yaw uniform in [−π, π), kept when collision-free and wrench feasible
(γC ≥ 0) in ``--scenario`` (default ``icra2021``), start = the scenario's start. Each query is
planned by AfgRrtStar (first-solution mode, ``--time-limit`` 10 s of the planning process's CPU
time by default — ``--clock wall`` for wall time —, seed = query number) for each
``--variants`` entry (``afg`` = the paper's algorithm with Table I values; ``uniform``;
``afg_goal`` = ``sampler: afg`` plus goal sampling, see docs/planner.md).

Every NO_PATH_FOUND gets an independent answer to "is it reachable?"
(``_reachability.grid_reachability``: a lattice of valid poses every 0.1 m × 45° of yaw, joined by
the scene's motion validator + γC ≥ 0 every 1 cm, searched from both ends): ``reachable`` (a
chain of checked motions exists — the failure is a planner defect; the chain is re-checked with
the planner's own checks, ``_reachability.segment_valid``), ``disconnected`` (the goal's or the start's
lattice component is closed — evidence of disconnection at that resolution) or ``undecided``.

    python bench/bench_completeness.py [--queries N] [--time-limit S] [--variants afg,uniform,afg_goal]
                                       [--quick] [--backend local|ray] [--address A] [--workers W]

Writes bench/results/completeness{,_quick}.json / .md.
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
for sub in ("src/cdpr_model", "src/cdpr_planner", "bench"):
    if str(REPO / sub) not in sys.path:
        sys.path.insert(0, str(REPO / sub))

from _sweep import Sweep, add_backend_args  # noqa: E402

#: variant -> PlannerConfig changes (field names that the config does not know are skipped with a note)
VARIANTS = {
    "afg": {"sampler": "afg"},
    "uniform": {"sampler": "uniform"},
    "afg_goal": {"sampler": "afg", "afg_goal_sample_bias": 0.05},
}
_STATE: dict = {}


def _init(scenario: str, n: int, query_seed: int) -> None:
    from _reachability import completeness_queries
    from cdpr_model import RobotModel
    from cdpr_model.scene import Scene
    robot = RobotModel.default()
    scene = Scene.load(scenario, robot)
    _STATE.update(robot=robot, scene=scene, queries=completeness_queries(robot, scene, n, seed=query_seed))


def _config(variant: str, limit: float):
    from dataclasses import fields
    from cdpr_planner import PlannerConfig
    known = {f.name for f in fields(PlannerConfig)}
    opts = {k: v for k, v in VARIANTS[variant].items() if k in known}
    return PlannerConfig(time_limit=limit, **opts), sorted(set(VARIANTS[variant]) - known)


def run_query(job: tuple) -> dict:
    from cdpr_planner import AfgRrtStar
    variant, q, limit, clock = job
    robot, scene, goal = _STATE["robot"], _STATE["scene"], _STATE["queries"][q]
    # cpu clock: the limit is this process's CPU time (should_stop, polled every iteration); the
    # wall limit is a backstop only
    cfg, missing = _config(variant, limit if clock == "wall" else 30 * limit + 120)
    t0, c0 = time.perf_counter(), time.process_time()
    stop = (lambda: time.process_time() - c0 >= limit) if clock == "cpu" else None
    res = AfgRrtStar(robot, scene, cfg).plan(scene.start, goal, seed=q + 1, should_stop=stop)
    return {"variant": variant, "query": q, "goal": goal.round(4).tolist(), "success": bool(res.success),
            "error_code": int(res.error_code), "message": res.message[:140],
            "iterations": int(res.stats.iterations), "planning_time": float(res.stats.planning_time),
            "time_s": time.perf_counter() - t0, "cpu_s": time.process_time() - c0,
            "unknown_options": missing}


def check_query(job: tuple[int, float, int]) -> dict:
    """The lattice answer for query ``q`` (and a re-check of its chain by the planner's checks)."""
    from _reachability import grid_reachability, segment_valid
    from cdpr_planner import ValidityModel
    q, step, max_nodes = job
    robot, scene, goal = _STATE["robot"], _STATE["scene"], _STATE["queries"][q]
    r = grid_reachability(robot, scene, scene.start, goal, step=step, max_nodes=max_nodes)
    out = {"query": q, "verdict": r.verdict, "nodes": r.nodes, "motions": r.motions, "seconds": r.seconds,
           "component": r.component, "side": r.side, "bbox": r.bbox, "note": r.note}
    if r.chain is not None:
        vm = ValidityModel.from_model(robot, scene)
        ok = [segment_valid(vm, a, b) for a, b in zip(r.chain[:-1], r.chain[1:])]
        out.update(chain_nodes=int(r.chain.shape[0]), chain_recheck=all(ok),
                   chain_length=float(np.sum(np.linalg.norm(np.diff(r.chain[:, :3], axis=0), axis=1))))
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--queries", type=int, default=100)
    ap.add_argument("--query-seed", type=int, default=12)
    ap.add_argument("--time-limit", type=float, default=10.0, help="per query [s]")
    ap.add_argument("--variants", default="afg")
    ap.add_argument("--scenario", default="icra2021")
    ap.add_argument("--clock", choices=("cpu", "wall"), default="cpu",
                    help="the per-query limit in the planning process's CPU time (default: robust to a "
                         "shared, loaded machine) or wall time")
    ap.add_argument("--grid-step", type=float, default=0.1, help="lattice spacing of the reachability check [m]")
    ap.add_argument("--max-nodes", type=int, default=400_000, help="lattice node budget per check")
    ap.add_argument("--no-check", action="store_true", help="skip the reachability checks of failures")
    ap.add_argument("--quick", action="store_true", help="10 queries, 5 s each, variant afg")
    add_backend_args(ap)
    args = ap.parse_args(argv)
    n, limit = (10, 5.0) if args.quick else (args.queries, args.time_limit)
    variants = ["afg"] if args.quick else [v for v in args.variants.split(",") if v]
    for v in variants:
        if v not in VARIANTS:
            ap.error(f"unknown variant {v!r}; expected some of {', '.join(VARIANTS)}")
    t0 = time.perf_counter()
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else math.nan
    init = (args.scenario, n, args.query_seed)
    jobs = [(v, q, limit, args.clock) for v in variants for q in range(n)]
    with Sweep.from_args(args) as sw:
        rows = sw.map(run_query, jobs, init=_init, initargs=init,
                      timeout=600 + len(jobs) * 30 * (limit + 10) / max(1, args.workers))
        failed = sorted({r["query"] for r in rows if not r["success"]})
        checks = [] if args.no_check else sw.map(check_query, [(q, args.grid_step, args.max_nodes) for q in failed],
                                                 init=_init, initargs=init, timeout=3600)
        backend = sw.describe()
    by_q = {c["query"]: c for c in checks}
    lines = [f"# Completeness — {n} goal poses over the frame, scenario `{args.scenario}`", "",
             f"Query seed {args.query_seed}, start = the scenario's start; first-solution mode, {limit:g} s of "
             f"{args.clock} time per query, "
             f"planner seed = query number; backend {backend}; load average at start {load:.1f} on "
             f"{os.cpu_count()} CPUs; bench wall time {time.perf_counter() - t0:.0f} s.", "",
             "| variant | solved | within the limit [%] | median / max planning time of solved [s] | "
             "median CPU time [s] | failures: reachable (planner defect) / disconnected / undecided |",
             "|---|---|---|---|---|---|"]
    for v in variants:
        rs = [r for r in rows if r["variant"] == v]
        ok = [r for r in rs if r["success"]]
        fails = [r for r in rs if not r["success"]]
        verdicts = [by_q.get(r["query"], {}).get("verdict", "unchecked") for r in fails]
        pt = np.array([r["planning_time"] for r in ok]) if ok else np.array([math.nan])
        note = f" (unknown options {rs[0]['unknown_options']}: ran as plain afg)" if rs and rs[0]["unknown_options"] else ""
        lines.append(f"| `{v}`{note} | {len(ok)}/{len(rs)} | {100 * len(ok) / max(1, len(rs)):.0f} | "
                     f"{np.median(pt):.3g} / {np.max(pt):.3g} | {np.median([r['cpu_s'] for r in rs]):.3g} | "
                     f"{verdicts.count('reachable')} / {verdicts.count('disconnected')} / "
                     f"{verdicts.count('undecided') + verdicts.count('unchecked')} |")
    lines += ["", "## Failures", "",
              "| query | goal x y z qz qw | failed with | lattice verdict | evidence |", "|---|---|---|---|---|"]
    for q in failed:
        c = by_q.get(q, {})
        who = ", ".join(r["variant"] for r in rows if r["query"] == q and not r["success"])
        g = next(r["goal"] for r in rows if r["query"] == q)
        if c.get("verdict") == "reachable":
            ev = (f"chain of {c['chain_nodes']} poses, {c['chain_length']:.2f} m, re-check by the planner's "
                  f"segment_valid: {'pass' if c['chain_recheck'] else 'FAIL'}; {c['nodes']} nodes, {c['seconds']:.0f} s")
        elif c.get("verdict") == "disconnected":
            ev = f"{c['side']} component closed: {c['component']} nodes, positions {c['bbox']}; {c['note']}"
        else:
            ev = c.get("note", "not checked")
        lines.append(f"| {q} | {g[0]:.2f} {g[1]:.2f} {g[2]:.2f} {g[5]:.2f} {g[6]:.2f} | {who} | "
                     f"{c.get('verdict', '–')} | {ev} |")
    md = "\n".join(lines) + "\n"
    print(md)
    out = REPO / "bench" / "results"
    out.mkdir(parents=True, exist_ok=True)
    stem = "completeness_quick" if args.quick else "completeness"
    (out / f"{stem}.json").write_text(json.dumps({"meta": {"queries": n, "time_limit": limit, "variants": variants,
                                                           "query_seed": args.query_seed, "backend": backend,
                                                           "load_average": load},
                                                  "runs": rows, "checks": checks}, indent=1, allow_nan=True))
    (out / f"{stem}.md").write_text(md)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
