"""Completeness: 100 seeded goal poses over the whole frame, from the default start.

The query set (``bench/_reachability.completeness_queries``, seed ``--query-seed``): positions
uniform in the frame box, yaw uniform in [−π, π), kept when collision-free and wrench feasible
(γC ≥ 0) in ``--scenario`` (default ``icra2021``), start = the scenario's start. Each query is
planned by AfgRrtStar (first-solution mode, ``--time-limit`` 10 s of the planning process's CPU
time by default — ``--clock wall`` for wall time —, seed = query number) for each
``--variants`` entry (``afg`` = the paper's algorithm with Table I values; ``uniform``;
``bidir`` = ``sampler: afg`` plus ``goal_tree: true``, bidirectional growth, see docs/planner.md).

Every NO_PATH_FOUND gets an independent answer to "is it reachable?", from the whole lattice
labelled once (``_reachability.build_lattice``: valid poses every ``--grid-step`` m ×
``--yaw-step`` deg of yaw, joined by the scene's motion validator + γC ≥ 0 every 1 cm; its
connected components by scipy; cached in bench/results/lattice/, keyed by a hash of the robot
and scene files and the parameters) and ``_reachability.classify``: ``reachable`` (the goal
joins the start's component: a chain of checked motions exists — the failure is a planner
defect; the chain is re-checked with the planner's own checks, ``_reachability.segment_valid``),
``disconnected`` (the goal joins only other, closed components — evidence of disconnection at
that resolution) or ``undecided``. A goal that joins no lattice node of its cell (a goal a few mm
from a contact, or far from the lattice's yaws) is decided on finer local lattices around it
(``_reachability.refine_goal``: 0.05 m × 22.5°, 0.05 m × 5.6°, 0.025 m × 5.6°, breadth-first from
the goal until it meets a lattice node of the start's component — reachable — or its fine component
closes — disconnected, a pocket; the goal's own link is motion-checked in 1 cm pieces, like the
planner's ``EndpointSplitValidity``). Every failure is also checked against the timing's rest
band (``_reachability.rest_excess``): a goal that no tension distribution in
[t_min + tension_margin, t_max − tension_margin] holds at rest has no plan at all (the timing
refuses it after the search) — reported as "goal outside the timing's tension band"
(``rest-band``), whatever the lattice says. A disconnected
verdict is backed by *yaw cuts* when they apply (``_reachability.yaw_cut``: a yaw at which no
position of a ``--cut-step`` grid over the frame is a valid state; when every turn from the
start's yaw to the goal's crosses a cut, no path with roll = pitch = 0 joins them, whatever the
lattice resolution).

    python bench/bench_completeness.py [--queries N] [--time-limit S] [--variants afg,bidir,uniform] [--yaw-max DEG]
                                       [--quick] [--backend local|ray] [--address A] [--workers W]

``--yaw-max 90`` draws a second set (same rules, goal yaw in [−90°, 90°)): the start's side of
the yaw cuts that ``icra2021`` has at ±91.5° — goals a turn of the platform can reach at all.

Writes bench/results/completeness{,_quick}{,_yawN}.json / .md.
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
    "bidir": {"sampler": "afg", "goal_tree": True},
}
_STATE: dict = {}


def _init(scenario: str, n: int, query_seed: int, yaw_max_deg: float = 180.0) -> None:
    from _reachability import completeness_queries
    from cdpr_model import RobotModel
    from cdpr_model.scene import Scene
    robot = RobotModel.default()
    scene = Scene.load(scenario, robot)
    _STATE.update(robot=robot, scene=scene, queries=completeness_queries(robot, scene, n, seed=query_seed,
                                                                   yaw_max=math.radians(yaw_max_deg)))


def _config(variant: str, limit: float):
    from cdpr_planner import PlannerConfig
    known = set(PlannerConfig.flat_names())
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


def _lattice_and_cuts(scenario: str, step: float, yaw_step_deg: float, cut_step: float) -> tuple:
    """The labelled lattice and the yaw cuts (both cached under bench/results/lattice/)."""
    import hashlib
    from _reachability import build_lattice, yaw_cut, yaw_scan
    robot, scene = _STATE["robot"], _STATE["scene"]
    cache = REPO / "bench" / "results" / "lattice"
    lat = build_lattice(robot, scene, step=step, yaw_step=math.radians(yaw_step_deg), cache_dir=cache,
                        log=lambda m: print(m, file=sys.stderr, flush=True))
    key = hashlib.sha256(f"{lat.meta['key']} {cut_step} v1".encode()).hexdigest()[:16]
    path = cache / f"yawcuts_{key}.json"
    if path.exists():
        cuts = json.loads(path.read_text())
    else:
        t0 = time.perf_counter()
        degs = np.arange(-180.0, 180.0, 1.0)
        counts = yaw_scan(robot, scene, degs)
        empty = counts == 0
        runs, k = [], 0
        while k < degs.size:          # runs of empty slices (the circle's seam is joined below)
            if empty[k]:
                j = k
                while j + 1 < degs.size and empty[j + 1]:
                    j += 1
                runs.append([float(degs[k]), float(degs[j])])
                k = j + 1
            else:
                k += 1
        if len(runs) > 1 and empty[0] and empty[-1]:
            first = runs.pop(0)
            runs[-1][1] = first[1] + 360.0
        cuts = []
        for a, b in runs:
            mid = 0.5 * (a + b)
            c = yaw_cut(robot, scene, math.radians(((mid + 180.0) % 360.0) - 180.0), grid_step=cut_step)
            cuts.append({"band_deg": [a, b], "yaw_deg": round(math.degrees(c.yaw), 2), "positions": c.positions,
                         "valid": c.valid, "pairs": c.pairs, "grid_step": c.grid_step})
        cuts = {"cuts": cuts, "scan_samples": 4000, "seconds": time.perf_counter() - t0}
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(cuts, indent=1))
    return lat, cuts


def check_query(job: tuple) -> dict:
    """The lattice answer for query ``q`` (and a re-check of its chain by the planner's checks)."""
    from _reachability import _yaw_of, classify, rest_excess, segment_valid, yaw_separated
    from cdpr_planner import ValidityModel
    q, step, yaw_step_deg, cut_step, scenario = job
    robot, scene, goal = _STATE["robot"], _STATE["scene"], _STATE["queries"][q]
    lat, cuts = _lattice_and_cuts(scenario, step, yaw_step_deg, cut_step)
    r = classify(robot, scene, lat, scene.start, goal)
    out = {"query": q, "verdict": r.verdict, "nodes": r.nodes, "motions": r.motions, "seconds": r.seconds,
           "component": r.component, "side": r.side, "bbox": r.bbox, "note": r.note,
           "lattice": {k: lat.meta[k] for k in ("key", "valid_nodes", "valid_motions", "components", "seconds")}}
    empty = [c for c in cuts["cuts"] if c["valid"] == 0]
    ys, yg = _yaw_of(scene.start), _yaw_of(goal)
    if empty and yaw_separated(ys, yg, [math.radians(c["yaw_deg"]) for c in empty]):
        out["yaw_cut"] = {"start_yaw_deg": round(math.degrees(ys), 1), "goal_yaw_deg": round(math.degrees(yg), 1),
                          "cuts": [{k: c[k] for k in ("yaw_deg", "positions", "grid_step", "pairs")} for c in empty]}
    if r.chain is not None:
        vm = ValidityModel.from_model(robot, scene)
        links = list(zip(r.chain[:-1], r.chain[1:]))
        ok = [segment_valid(vm, a, b) for a, b in links]
        # a link out of an end point at a contact: the same motion, its motion check in 1 cm pieces
        split = [i for i in (0, len(links) - 1) if not ok[i] and segment_valid(vm, *links[i], split=True)]
        for i in split:
            ok[i] = True
        out.update(chain_nodes=int(r.chain.shape[0]), chain_recheck=all(ok), chain_split_links=len(split),
                   chain_length=float(np.sum(np.linalg.norm(np.diff(r.chain[:, :3], axis=0), axis=1))))
    # the planner's plans are timed with tensions in [t_min + m, t_max - m]: a goal that no tension
    # distribution in that band holds at rest has no plan at all (the timing's rest check fails)
    from cdpr_planner import PlannerConfig
    margin, _ = PlannerConfig().tension_margins(robot)
    excess = float(rest_excess(robot, goal, margin)[0])
    out["rest_band"] = {"margin_N": margin, "t_lo": float(robot.t_min) + margin, "t_hi": float(robot.t_max) - margin,
                        "excess": excess, "holdable": excess <= 0.0}
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--queries", type=int, default=100)
    ap.add_argument("--query-seed", type=int, default=12)
    ap.add_argument("--time-limit", type=float, default=10.0, help="per query [s]")
    ap.add_argument("--variants", default="afg,bidir")
    ap.add_argument("--scenario", default="icra2021")
    ap.add_argument("--yaw-max", type=float, default=180.0,
                    help="goal yaw uniform in [-YAW_MAX, YAW_MAX) deg (default 180: the whole circle; 90: the "
                         "start's side of icra2021's yaw cuts at +-91.5 deg, docs/results.md)")
    ap.add_argument("--clock", choices=("cpu", "wall"), default="cpu",
                    help="the per-query limit in the planning process's CPU time (default: robust to a "
                         "shared, loaded machine) or wall time")
    ap.add_argument("--grid-step", type=float, default=0.1, help="lattice spacing of the reachability check [m]")
    ap.add_argument("--yaw-step", type=float, default=45.0, help="lattice yaw spacing [deg]")
    ap.add_argument("--cut-step", type=float, default=0.05, help="position grid of the yaw-cut checks [m]")
    ap.add_argument("--no-check", action="store_true", help="skip the reachability checks of failures")
    ap.add_argument("--quick", action="store_true", help="10 queries, 5 s each, variants afg and bidir")
    add_backend_args(ap)
    args = ap.parse_args(argv)
    n, limit = (10, 5.0) if args.quick else (args.queries, args.time_limit)
    variants = ["afg", "bidir"] if args.quick else [v for v in args.variants.split(",") if v]
    for v in variants:
        if v not in VARIANTS:
            ap.error(f"unknown variant {v!r}; expected some of {', '.join(VARIANTS)}")
    t0 = time.perf_counter()
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else math.nan
    init = (args.scenario, n, args.query_seed, args.yaw_max)
    jobs = [(v, q, limit, args.clock) for v in variants for q in range(n)]
    with Sweep.from_args(args) as sw:
        rows = sw.map(run_query, jobs, init=_init, initargs=init,
                      timeout=600 + len(jobs) * 30 * (limit + 10) / max(1, args.workers))
        failed = sorted({r["query"] for r in rows if not r["success"]})
        if failed and not args.no_check:
            _init(*init)                   # the lattice and the cuts once, here (cached), then the checks
            _lattice_and_cuts(args.scenario, args.grid_step, args.yaw_step, args.cut_step)
        checks = [] if args.no_check else sw.map(
            check_query, [(q, args.grid_step, args.yaw_step, args.cut_step, args.scenario) for q in failed],
            init=_init, initargs=init, timeout=3600)
        backend = sw.describe()
    by_q = {c["query"]: c for c in checks}

    def category(c: dict) -> str:
        """disconnected > rest-band (the goal has no plan: the timing cannot hold it at rest) > the
        lattice verdict (reachable = a planner defect, undecided); unchecked without a check."""
        if not c:
            return "unchecked"
        if c["verdict"] != "disconnected" and not c.get("rest_band", {}).get("holdable", True):
            return "rest-band"
        return c["verdict"]
    lines = [f"# Completeness — {n} goal poses over the frame, scenario `{args.scenario}`", "",
             f"Goal yaw uniform in [−{args.yaw_max:g}, {args.yaw_max:g}) deg. "
             f"Query seed {args.query_seed}, start = the scenario's start; first-solution mode, {limit:g} s of "
             f"{args.clock} time per query, "
             f"planner seed = query number; backend {backend}; load average at start {load:.1f} on "
             f"{os.cpu_count()} CPUs; bench wall time {time.perf_counter() - t0:.0f} s.", "",
             "| variant | solved | within the limit [%] | solved of the not-disconnected | "
             "median / max planning time of solved [s] | "
             "median CPU time [s] | failures: reachable (planner defect) / goal outside the timing's tension band / "
             "disconnected / undecided |",
             "|---|---|---|---|---|---|---|"]
    for v in variants:
        rs = [r for r in rows if r["variant"] == v]
        ok = [r for r in rs if r["success"]]
        fails = [r for r in rs if not r["success"]]
        verdicts = [category(by_q.get(r["query"], {})) for r in fails]
        pt = np.array([r["planning_time"] for r in ok]) if ok else np.array([math.nan])
        note = f" (unknown options {rs[0]['unknown_options']}: ran as plain afg)" if rs and rs[0]["unknown_options"] else ""
        lines.append(f"| `{v}`{note} | {len(ok)}/{len(rs)} | {100 * len(ok) / max(1, len(rs)):.0f} | "
                     f"{len(ok)}/{len(rs) - verdicts.count('disconnected') - verdicts.count('rest-band')} | "
                     f"{np.median(pt):.3g} / {np.max(pt):.3g} | {np.median([r['cpu_s'] for r in rs]):.3g} | "
                     f"{verdicts.count('reachable')} / {verdicts.count('rest-band')} / {verdicts.count('disconnected')} / "
                     f"{verdicts.count('undecided') + verdicts.count('unchecked')} |")
    if checks:
        lm = checks[0]["lattice"]
        lines += ["", f"Lattice: {args.grid_step:g} m x {args.yaw_step:g} deg, {lm['valid_nodes']} valid poses, "
                  f"{lm['valid_motions']} valid motions, {lm['components']} components (built in {lm['seconds']:.0f} s, "
                  f"cache key {lm['key']})."]
        cut = next((c["yaw_cut"] for c in checks if "yaw_cut" in c), None)
        if cut:
            lines += ["", "Yaw cuts (no valid state at any position of the grid at that yaw): " + "; ".join(
                f"{c['yaw_deg']:g} deg ({c['positions']} positions, {c['grid_step']:g} m grid; collisions sampled: "
                + ", ".join(f"{k} {v}" for k, v in list(c["pairs"].items())[:3]) + ")" for c in cut["cuts"])]
    lines += ["", "## Failures", "",
              "| query | goal x y z qz qw | failed with | lattice verdict | evidence |", "|---|---|---|---|---|"]
    for q in failed:
        c = by_q.get(q, {})
        why = {10: "search", 13: "timing"}
        who = ", ".join(f"{r['variant']} ({why.get(r['error_code'], r['error_code'])})"
                        for r in rows if r["query"] == q and not r["success"])
        g = next(r["goal"] for r in rows if r["query"] == q)
        if c.get("verdict") == "reachable":
            ev = (f"chain of {c['chain_nodes']} poses, {c['chain_length']:.2f} m, re-check by the planner's "
                  f"segment_valid: {'pass' if c['chain_recheck'] else 'FAIL'}"
                  + (f" (end link in 1 cm pieces)" if c.get("chain_split_links") else "")
                  + f"; {c['note']}; {c['seconds']:.0f} s")
        elif c.get("verdict") == "disconnected":
            ev = f"{c['note']}"
            if "yaw_cut" in c:
                yc = c["yaw_cut"]
                ev += (f"; yaw cut: every turn from {yc['start_yaw_deg']:g} to {yc['goal_yaw_deg']:g} deg crosses "
                       + " or ".join(f"{x['yaw_deg']:g}" for x in yc["cuts"]) + " deg")
        else:
            ev = c.get("note", "not checked")
        rb = c.get("rest_band")
        if rb and not rb["holdable"]:
            ev = (f"**the goal itself is not held at rest by any tension distribution in the timing's band "
                  f"[{rb['t_lo']:g}, {rb['t_hi']:g}] N** (rest check excess {rb['excess']:.3g} > 0; tension_margin "
                  f"{rb['margin_N']:g} N): no plan ends there; " + ev)
        lines.append(f"| {q} | {g[0]:.2f} {g[1]:.2f} {g[2]:.2f} {g[5]:.2f} {g[6]:.2f} | {who} | "
                     f"{category(c) if c else '–'} | {ev} |")
    md = "\n".join(lines) + "\n"
    print(md)
    out = REPO / "bench" / "results"
    out.mkdir(parents=True, exist_ok=True)
    stem = ("completeness_quick" if args.quick else "completeness") + (
        "" if args.yaw_max == 180.0 else f"_yaw{args.yaw_max:g}")
    (out / f"{stem}.json").write_text(json.dumps({"meta": {"queries": n, "time_limit": limit, "variants": variants,
                                                           "query_seed": args.query_seed, "yaw_max_deg": args.yaw_max,
                                                           "backend": backend,
                                                           "load_average": load},
                                                  "runs": rows, "checks": checks}, indent=1, allow_nan=True))
    (out / f"{stem}.md").write_text(md)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
