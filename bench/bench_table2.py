"""Reproduce Table II of Mishra, Métillon, Caro (ICRA 2021) on icra2021, with peers and acceptance.

Planners, same scenario, same seeds (1..N), same time budget, first-solution mode:

* ``afg_rrt_star`` — AFG-RRT*, combined objective γ = γC + γD (the paper's planner);
* ``rrt_star_uniform`` — the same RRT* with uniform sampling (no AFG);
* ``afg_rrt_star_length`` — AFG-RRT* with the ``length`` objective;
* ``ompl_RRTstar``, ``ompl_InformedRRTstar``, ``ompl_BITstar`` — OMPL's planners (PyPI ``ompl``)
  given our validity checker, motion validator and margin cost (``bench/_planner_ompl.py``;
  one seeded trial per fresh process), skipped with a note when ``ompl`` is not importable.

Every run is end-to-end (plan + post-process + timing; the same post-processing for all). Per
planner: success rate; mean / max / std of path-mean γC, γD, γ (along the smoothed path),
iterations and time, beside the paper's values; median / p95 time; path length.

Acceptance (issue 5): the smoothed paths of ``afg_rrt_star`` for seeds 1..``--recheck-seeds``
(20) are resampled at ≤ 5 mm and re-checked independently (``tests/unit/planner/path_recheck.py``:
``Scene.state_valid``, the brute-force collision oracle, γC ≥ 0, frame); median end-to-end ≤ 1 s
and p95 ≤ 3 s are reported as pass/fail.

    python bench/bench_table2.py [--runs N] [--peer-runs M] [--quick] [--time-limit S]
                                 [--workers W] [--recheck-seeds K] [--scenario NAME]
                                 [--wrench-space full|task]
                                 [--backend local|ray] [--address auto|HOST:PORT|ray://HOST:PORT]

``--wrench-space task``: the AFG-RRT* family plans and reports γC in the task wrench space
(fx, fy, fz, mz, the paper's "4-DOF"); the OMPL peers stay in the full 6-D space (noted in the
table). Results go to table2_task.* then. ``--backend ray`` runs the sweep as Ray tasks
(bench/_sweep.py; docs/bench.md: on a cluster).

Writes bench/results/table2.json and table2.md (``--quick``: table2_quick.json / .md, so a smoke
run never overwrites the full table).
"""
from __future__ import annotations

import argparse
import functools
import importlib.util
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

PAPER = {  # Table II: mean, max, std (MATLAB, Intel i7-7500U @ 2.70 GHz, §V)
    "gamma_c": (0.5542, 0.7122, 0.1104),
    "gamma_d": (0.6934, 0.8237, 0.0978),
    "gamma": (1.0941, 1.4277, 0.1507),
    "iterations": (215, 317, 22),
    "time_s": (13.78 * 60, 15.38 * 60, 1.70 * 60),
}

VARIANTS = {
    "afg_rrt_star": {"sampler": "afg", "objective": "combined"},
    "rrt_star_uniform": {"sampler": "uniform", "objective": "combined"},
    "afg_rrt_star_length": {"sampler": "afg", "objective": "length"},
}
GOAL_MEDIAN_S, GOAL_P95_S = 1.0, 3.0

from _sweep import Sweep, add_backend_args  # noqa: E402

_STATE: dict = {}


def _load_recheck():
    """tests/unit/planner/path_recheck.py (the independent re-check shared with the tests)."""
    name = "_path_recheck"
    if name not in sys.modules:
        spec = importlib.util.spec_from_file_location(name, REPO / "tests/unit/planner/path_recheck.py")
        mod = importlib.util.module_from_spec(spec)
        sys.modules[name] = mod
        spec.loader.exec_module(mod)
    return sys.modules[name]


def _init(scenario: str, wrench_space: str = "full") -> None:
    from cdpr_model import RobotModel
    from cdpr_model.scene import Scene
    from cdpr_planner import AfgRrtStar, PlannerConfig
    robot = RobotModel.default()
    scene = Scene.load(scenario, robot)
    _STATE["robot"], _STATE["scene"], _STATE["wrench_space"] = robot, scene, wrench_space
    # warm-up (lazy imports, first-call caches) so that seed 1 is timed like the others
    AfgRrtStar(robot, scene, PlannerConfig(max_iterations=30)).plan(scene.start, scene.goal, seed=10 ** 6)


def _run(job: tuple[str, int, float, bool]) -> dict:
    """One AFG-RRT*-family run; keeps the smoothed path when ``keep_path`` (for the re-check)."""
    from cdpr_planner import AfgRrtStar, PlannerConfig
    variant, seed, time_limit, keep_path = job
    opts = VARIANTS[variant]
    robot, scene = _STATE["robot"], _STATE["scene"]
    ws = _STATE.get("wrench_space", "full")
    # the paper's pipeline: shortcut + spline, no path optimizer (that one is measured by bench_pareto)
    cfg = PlannerConfig(sampler=opts["sampler"], time_limit=time_limit, wrench_space=ws, optimize=False,
                        min_step=0.02)       # Table II as recorded (the default is 0.04 since issue 24)
    margin_fn = functools.partial(robot.margins, wrench_space=ws)
    t0, c0 = time.perf_counter(), time.process_time()
    res = AfgRrtStar(robot, scene, cfg, margin_function=margin_fn).plan(scene.start, scene.goal, seed=seed, objective=opts["objective"])
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    st = res.stats
    out = {"variant": variant, "seed": seed, "success": bool(res.success), "error_code": int(res.error_code),
           "message": res.message, "time_s": wall, "cpu_s": cpu, "iterations": int(st.iterations),
           "planning_time": st.planning_time, "postprocess_time": st.postprocess_time,
           "timing_time": st.timing_time, "tree_size": int(st.tree_size), "motion_checks": int(st.motion_checks),
           "state_checks": int(st.state_checks), "margin_evaluations": int(st.margin_evaluations)}
    if res.success:
        from cdpr_model.path_means import path_means
        m = res.margins
        cap, dex = np.asarray(m.capacity, dtype=float), np.asarray(m.dexterity, dtype=float)
        # path means = arc-length means along the smoothed path (issue 22: not sample means)
        gc, gd, gg = path_means(res.smoothed_path, np.column_stack([cap, dex, cap + dex])).by_length
        out.update(gamma_c=float(gc), gamma_d=float(gd), gamma=float(gg),
                   min_capacity=float(cap.min()), path_length=float(st.path_length),
                   raw_path_length=float(st.raw_path_length), raw_path_nodes=int(st.raw_path_nodes),
                   duration=float(st.trajectory_duration), best_cost=float(st.best_cost))
        if keep_path:
            out["smoothed_path"] = res.smoothed_path
    return out


def _recheck(job: tuple[np.ndarray, int]) -> dict:
    path, oracle_stride = job
    rc = _load_recheck()
    robot, scene = _STATE["robot"], _STATE["scene"]
    t0 = time.perf_counter()
    dense = rc.dense_samples(path, 0.005)
    full = rc.recheck_path(robot, scene, dense, step=1.0, use_oracle=False)
    orc = rc.recheck_path(robot, scene, dense[::oracle_stride], step=1.0, use_oracle=True)
    return {"samples": full.samples, "oracle_samples": orc.samples, "state_invalid": full.state_invalid,
            "capacity_negative": full.capacity_negative, "outside_frame": full.outside_frame,
            "oracle_invalid": orc.oracle_invalid, "oracle_undecided": orc.oracle_undecided,
            "min_capacity": full.min_capacity, "min_oracle_margin": orc.min_oracle_margin,
            "passed": bool(full.passed and orc.oracle_invalid == 0), "seconds": time.perf_counter() - t0}


def _run_peer(job: tuple[str, int, float, str]) -> dict:
    import _planner_ompl as po
    name, seed, time_limit, scenario = job
    row = po.run_peer(name, seed, time_limit, scenario)
    row.pop("smoothed_path", None)
    return row


def _stats(vals: np.ndarray) -> dict:
    if vals.size == 0:
        return {"mean": math.nan, "max": math.nan, "std": math.nan}
    return {"mean": float(vals.mean()), "max": float(vals.max()),
            "std": float(vals.std(ddof=1)) if vals.size > 1 else 0.0}


def _summary(rows: list[dict]) -> dict:
    ok = [r for r in rows if r["success"]]
    s: dict = {"runs": len(rows), "successes": len(ok), "success_rate": len(ok) / max(1, len(rows))}
    for key in ("gamma_c", "gamma_d", "gamma", "iterations", "time_s", "path_length", "planning_time",
                "postprocess_time"):
        s[key] = _stats(np.array([r[key] for r in ok if key in r], dtype=float))
    times = np.array([r["time_s"] for r in rows], dtype=float)     # failures count with their time
    s["median_time_s"] = float(np.median(times)) if times.size else math.nan
    s["p95_time_s"] = float(np.percentile(times, 95)) if times.size else math.nan
    cpu = np.array([r["cpu_s"] for r in rows if "cpu_s" in r], dtype=float)
    s["median_cpu_s"] = float(np.median(cpu)) if cpu.size else math.nan
    s["p95_cpu_s"] = float(np.percentile(cpu, 95)) if cpu.size else math.nan
    errors: dict[str, int] = {}
    for r in rows:
        if not r["success"]:
            key = r["message"][:100]
            errors[key] = errors.get(key, 0) + 1
    s["failures"] = errors
    return s


def _fmt(x: dict, digits: int = 4) -> str:
    return " / ".join("–" if not math.isfinite(x[k]) else f"{x[k]:.{digits}g}" for k in ("mean", "max", "std"))


def _markdown(summary: dict, meta: dict, acceptance: dict) -> str:
    lines = [f"# Table II reproduction — scenario `{meta['scenario']}`",
             "",
             f"{meta['runs']} seeded runs per AFG-RRT*-family planner, {meta['peer_runs']} per OMPL peer "
             f"(seeds 1..N), time budget {meta['time_limit']:g} s, first-solution mode, {meta['workers']} "
             f"processes, load average at start {meta['load_average']}; bench wall time {meta['wall_s']:.0f} s.",
             "Times are end-to-end (plan + post-process + timing), wall clock. γ values are means by the platform centre's arc length (trapezoid) along the "
             "smoothed path (the same post-processing for every planner).",
             f"γC wrench space: `{meta.get('wrench_space', 'full')}` for the AFG-RRT* family"
             + (" (OMPL peers: full 6-D)" if meta.get("wrench_space", "full") != "full" else " (6-D, all planners)")
             + "; normalized by 2·r·t_max as in the paper.", ""]
    names = {"gamma_c": "γC", "gamma_d": "γD", "gamma": "γ = γC + γD", "iterations": "iterations",
             "time_s": "time [s]"}
    cols = list(summary)
    lines.append("| metric (mean / max / std) | paper | " + " | ".join(f"`{c}`" for c in cols) + " |")
    lines.append("|---|---|" + "---|" * len(cols))
    for key, label in names.items():
        p = PAPER[key]
        lines.append(f"| {label} | {p[0]:.4g} / {p[1]:.4g} / {p[2]:.4g} | "
                     + " | ".join(_fmt(summary[c][key]) for c in cols) + " |")
    lines.append("| path length [m] | – | " + " | ".join(_fmt(summary[c]["path_length"]) for c in cols) + " |")
    lines.append("| success rate | 100 % | " + " | ".join(
        f"{summary[c]['success_rate'] * 100:.0f} % ({summary[c]['successes']}/{summary[c]['runs']})" for c in cols) + " |")
    lines.append("| median / p95 time [s] | – (mean 826.8) | " + " | ".join(
        f"{summary[c]['median_time_s']:.3g} / {summary[c]['p95_time_s']:.3g}" for c in cols) + " |")
    lines.append("| median / p95 CPU time [s] | – | " + " | ".join(
        f"{summary[c]['median_cpu_s']:.3g} / {summary[c]['p95_cpu_s']:.3g}" for c in cols) + " |")
    lines.append("")
    lines.append("CPU time = the planning process's own CPU time (`time.process_time`), i.e. what the run costs "
                 "without waiting for a core; wall time includes contention from the other worker and any "
                 "other load on the machine.")
    lines.append("")
    lines.append("## Acceptance (issue 5)")
    lines.append("")
    for item in acceptance["items"]:
        lines.append(f"- {'PASS' if item['pass'] else 'FAIL'} — {item['what']}: {item['value']}")
    lines.append("")
    for name, v in summary.items():
        for msg, n in v["failures"].items():
            lines.append(f"- failures `{name}`: {n} × {msg}")
    lines.append(f"- OMPL peers: {meta['ompl']}")
    return "\n".join(lines) + "\n"


def _acceptance(rows: list[dict], summary: dict, recheck_seeds: int, oracle_stride: int) -> dict:
    afg = [r for r in rows if r["variant"] == "afg_rrt_star" and r["seed"] <= recheck_seeds]
    checked = [r for r in afg if "recheck" in r]
    failed = [r["seed"] for r in checked if not r["recheck"]["passed"]]
    undecided = sum(r["recheck"]["oracle_undecided"] for r in checked)
    ok_runs = sum(1 for r in afg if r["success"])
    s = summary["afg_rrt_star"]
    items = [
        {"what": f"seeds 1..{len(afg)} all succeed", "pass": ok_runs == len(afg) and len(afg) > 0,
         "value": f"{ok_runs}/{len(afg)}"},
        {"what": (f"dense independent re-check of those smoothed paths (≤ 5 mm: Scene.state_valid + γC ≥ 0 + frame "
                  f"on every sample; brute-force collision oracle on every {oracle_stride}. sample)"),
         "pass": len(checked) == len(afg) and not failed,
         "value": (f"{len(checked) - len(failed)}/{len(checked)} pass, "
                   f"{sum(r['recheck']['samples'] for r in checked)} samples, failures at seeds {failed}, "
                   f"{undecided} oracle-undecided samples (|margin| < 1 mm)")},
        {"what": f"median end-to-end time ≤ {GOAL_MEDIAN_S:g} s (afg_rrt_star, {s['runs']} runs)",
         "pass": s["median_time_s"] <= GOAL_MEDIAN_S, "value": f"{s['median_time_s']:.3f} s"},
        {"what": f"p95 end-to-end time ≤ {GOAL_P95_S:g} s", "pass": s["p95_time_s"] <= GOAL_P95_S,
         "value": f"{s['p95_time_s']:.3f} s"},
        {"what": "(for reference) median / p95 CPU time of the same runs", "pass":
         s["median_cpu_s"] <= GOAL_MEDIAN_S and s["p95_cpu_s"] <= GOAL_P95_S,
         "value": f"{s['median_cpu_s']:.3f} s / {s['p95_cpu_s']:.3f} s"},
    ]
    return {"items": items, "recheck_failed_seeds": failed, "oracle_undecided": undecided}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=100, help="seeded runs per AFG-RRT*-family planner")
    ap.add_argument("--peer-runs", type=int, default=None, help="seeded runs per OMPL peer (default: --runs)")
    ap.add_argument("--quick", action="store_true", help="3 runs, 2 per peer, 2 re-checked (< 30 s)")
    ap.add_argument("--time-limit", type=float, default=30.0, help="time budget per run [s] (all planners)")
    ap.add_argument("--scenario", default="icra2021")
    add_backend_args(ap)
    ap.add_argument("--recheck-seeds", type=int, default=20, help="afg_rrt_star seeds 1..K get the dense re-check")
    ap.add_argument("--oracle-stride", type=int, default=1, help="brute-force oracle on every k-th 5 mm sample")
    ap.add_argument("--no-peers", action="store_true", help="skip the OMPL peers")
    ap.add_argument("--wrench-space", choices=("full", "task"), default="full",
                    help="γC space of the AFG-RRT* family (peers: always full)")
    args = ap.parse_args(argv)
    if args.quick:
        runs, peer_runs, limit, recheck, stride = 3, 2, min(args.time_limit, 5.0), 2, max(args.oracle_stride, 8)
    else:
        runs = args.runs
        peer_runs = args.runs if args.peer_runs is None else args.peer_runs
        limit, recheck, stride = args.time_limit, min(args.recheck_seeds, args.runs), args.oracle_stride
    import _planner_ompl as po
    why = po.ompl_available()
    peers = [] if (why or args.no_peers or peer_runs <= 0) else list(po.PEERS)
    ompl_note = (f"skipped ({why})" if why else "skipped (--no-peers)" if args.no_peers else
                 f"ompl {po.ompl_version()}: "
                 "R⁴ (x, y, z, w·β) space, our state validity (frame + Scene.state_valid + γC ≥ 0), a custom "
                 "MotionValidator (Scene.motion_valid_batch + γC at 1 cm), our margin cost as an "
                 "OptimizationObjective (motionCost/stateCost/motionCostHeuristic), first solution, "
                 "default ranges, one seeded trial per process")
    t0 = time.perf_counter()
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else math.nan
    jobs = [(v, seed, limit, v == "afg_rrt_star" and seed <= recheck)
            for v in VARIANTS for seed in range(1, runs + 1)]
    with Sweep.from_args(args) as sw:
        rows = sw.map(_run, jobs, init=_init, initargs=(args.scenario, args.wrench_space))
        # the re-checks after all timed runs, so they never compete with a timed plan for a core
        todo = [r for r in rows if "smoothed_path" in r]
        checks = sw.map(_recheck, [(r.pop("smoothed_path"), stride) for r in todo], init=_init,
                        initargs=(args.scenario, args.wrench_space))
        for r, rc in zip(todo, checks):
            r["recheck"] = rc
        if peers:
            # a fresh process per trial: OMPL's RNG seed only takes effect before its first use
            pjobs = [(p, seed, limit, args.scenario) for p in peers for seed in range(1, peer_runs + 1)]
            rows += sw.map(_run_peer, pjobs, fresh_process=True)
        backend = sw.describe()
    names = list(VARIANTS) + [f"ompl_{p}" for p in peers]
    summary = {v: _summary([r for r in rows if r["variant"] == v]) for v in names}
    acceptance = _acceptance(rows, summary, recheck, stride)
    meta = {"scenario": args.scenario, "runs": runs, "peer_runs": peer_runs if peers else 0, "time_limit": limit,
            "workers": args.workers, "backend": backend, "wall_s": time.perf_counter() - t0, "ompl": ompl_note, "paper": PAPER,
            "load_average": round(load, 2), "quick": bool(args.quick), "recheck_seeds": recheck,
            "oracle_stride": stride, "cpu_count": os.cpu_count(),
            "wrench_space": args.wrench_space}
    md = _markdown(summary, meta, acceptance)
    print(md)
    out = REPO / "bench" / "results"
    out.mkdir(parents=True, exist_ok=True)
    stem = "table2_quick" if args.quick else "table2"     # a smoke run never overwrites the full table
    if args.wrench_space != "full":
        stem += "_" + args.wrench_space
    (out / f"{stem}.json").write_text(json.dumps({"meta": meta, "summary": summary, "acceptance": acceptance,
                                                 "runs": rows}, indent=1, allow_nan=True))
    (out / f"{stem}.md").write_text(md)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
