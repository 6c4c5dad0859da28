"""Speed (issue 12 part 3): AfgRrtStar's search to a first solution vs OMPL's RRT*, and end to end.

One run, seeds 1..N (default 20; the acceptance figure is the median of seeds 1–5, the median
over all N is the stabler one), default scene ``icra2021``, first-solution mode. Per seed, one
after the other on one core (never two timed runs at once), interleaved so the machine's load
hits both planners alike:

* ``ompl_RRTstar``: OMPL's RRT* with our state validity, motion validator and margin cost
  (``bench/_planner_ompl.py``, the peer of bench_table2; one seeded trial in a fresh process,
  the model warmed before the timed ``solve``): search to its first solution, CPU and wall;
* ``afg`` search: :class:`cdpr_planner.AfgRrtStar` with the default config (``sampler: afg``,
  Table I, objective ``combined``), the time of :meth:`RrtStarSearch.run` (CPU and wall) inside
  a whole plan;
* end to end, **paper pipeline** (``optimize: false``: search + shortcut + spline + dense
  re-check + margins + TOPP-RA timing + clearance statistics: the stages bench_table2 times,
  with the default config — bench_table2 pins ``min_step`` 0.02, the default is 0.04 since
  issue 24): issue 12's acceptance target (≤ 0.2 s median);
* end to end, **default request** (the same with the SLSQP path optimizer, ``optimize: true``,
  what a PlanPath request without overrides costs): median and p95 (issue 24: ≤ 0.2 / 0.3 s),
  and the optimizer's effect: mean γC by arc length over the smoothed paths, default / the
  ``length`` objective's (paper pipeline) on the same seeds (issue 24: ≥ 1.2);
* the **first request to a fresh planner_node** over DDS (``install/``, a leased domain id):
  from its "planner_node ready" line to the answer, then the same request again (the pair shows
  what the first paid extra; ``--no-node`` skips it). The client (its context, node and
  PlanPath client) exists before the planner starts, as a running system's client does, and
  looks for the service every 5 ms (rclpy's ``wait_for_service`` sleeps 0.25 s between looks):
  the figure is the planner's, not the client's own start-up (``discovery_s``: ready line →
  service seen, ≈ 0 when the node is really ready).

Both AfgRrtStar runs happen in this process after a warm-up plan (imports such as TOPP-RA's and
first-call caches are paid once, as in a running planner node). CPU = ``time.process_time``
of the process (what the run costs without waiting for a core), wall = ``time.perf_counter``.

    python bench/bench_speed.py [--seeds N] [--quick] [--scenario NAME] [--no-peers]

Writes bench/results/speed.json and speed.md (``--quick``: 5 seeds, speed_quick.*).
"""
from __future__ import annotations

import argparse
import json
import math
import multiprocessing as mp
import os
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
for sub in ("src/cdpr_model", "src/cdpr_planner", "bench"):
    if str(REPO / sub) not in sys.path:
        sys.path.insert(0, str(REPO / sub))

GOAL_E2E_S, MOONSHOT_E2E_S = 0.2, 0.1
ACCEPT_SEEDS = 5


def _peer(job: tuple[int, float, str]) -> dict:
    import _planner_ompl as po
    seed, limit, scenario = job
    row = po.run_peer("RRTstar", seed, limit, scenario, postprocess=False)
    return {k: row[k] for k in ("seed", "success", "planning_time", "planning_cpu_s", "iterations",
                                "state_checks", "motion_checks", "margin_evaluations") if k in row}


class _Timed:
    """Wraps ``RrtStarSearch.run`` to record its CPU and wall time (the search alone)."""

    def __init__(self) -> None:
        import cdpr_planner.stages.search as rs   # the search stage builds its RrtStarSearch there
        self.last: tuple[float, float] = (math.nan, math.nan)
        base = rs.RrtStarSearch
        timed = self

        class TimedSearch(base):   # type: ignore[misc, valid-type]
            def run(self, *a, **k):
                c, t = time.process_time(), time.perf_counter()
                out = super().run(*a, **k)
                timed.last = (time.process_time() - c, time.perf_counter() - t)
                return out

        rs.RrtStarSearch = TimedSearch


def _afg(robot, scene, seed: int, optimize: bool, timed: _Timed, limit: float, objective: str = "combined") -> dict:
    from cdpr_model.path_means import path_means
    from cdpr_planner import AfgRrtStar, PlannerConfig
    cfg = PlannerConfig(optimize=optimize, time_limit=limit)
    c, t = time.process_time(), time.perf_counter()
    res = AfgRrtStar(robot, scene, cfg).plan(scene.start, scene.goal, seed=seed, objective=objective)
    cpu, wall = time.process_time() - c, time.perf_counter() - t
    st = res.stats
    return {"seed": seed, "success": bool(res.success), "message": res.message[:120],
            "search_cpu_s": timed.last[0], "search_wall_s": timed.last[1], "e2e_cpu_s": cpu, "e2e_wall_s": wall,
            "postprocess_time": st.postprocess_time, "timing_time": st.timing_time, "iterations": st.iterations,
            "tree_size": st.tree_size, "state_checks": st.state_checks, "motion_checks": st.motion_checks,
            "margin_evaluations": st.margin_evaluations, "min_capacity": st.min_capacity,
            "mean_capacity": st.mean_capacity, "optimized": bool(st.optimized),
            "optimizer_stopped_by": st.optimizer_stopped_by,
            # γC's arc-length mean over the smoothed path (platform centre's path)
            "capacity_by_length": (float(path_means(res.smoothed_path, robot.margins(res.smoothed_path).capacity,
                                                    angle_weight=0.0).by_length) if res.success else math.nan)}


def _lease_domain():
    """An exclusive ROS domain id of the shared pool (the integration tests' lock files): (id, fd)."""
    import fcntl
    lock_dir = Path("/tmp/cdpr-ros-test-domains")
    lock_dir.mkdir(parents=True, exist_ok=True)
    for domain in range(60, 102):
        fd = os.open(lock_dir / f"{domain}.lock", os.O_RDWR | os.O_CREAT, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            return domain, fd
        except OSError:
            os.close(fd)
    raise RuntimeError("no free ROS domain id in 60..101")


def _first_request(timeout: float = 180.0) -> dict:
    """A fresh planner_node (``install/``): the time from its "planner_node ready" line to the
    answer of a default PlanPath request (goal = the scenario's, seed 1), over DDS on a leased
    domain; the node is stopped (SIGINT, then SIGKILL of its own process group) afterwards."""
    import selectors
    import signal
    import subprocess
    exe = REPO / "install" / "cdpr_planner" / "lib" / "cdpr_planner" / "planner_node"
    if not exe.is_file():
        return {"skipped": f"{exe} missing (make setup)"}
    try:
        import rclpy
        from cdpr_interfaces.srv import PlanPath
    except ImportError as exc:
        return {"skipped": f"rclpy/cdpr_interfaces not importable ({exc}); run with the workspace sourced"}
    domain, fd = _lease_domain()
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    os.environ["ROS_DOMAIN_ID"] = str(domain)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    # the client first (a running system's client is up before the planner answers its first
    # request): its own start-up is not the planner's
    rclpy.init()
    node = rclpy.create_node("bench_speed_first_request")
    client = node.create_client(PlanPath, "/cdpr/plan_path")
    t_start = time.perf_counter()
    proc = subprocess.Popen([str(exe)], env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True)
    out: dict = {"domain": domain}
    try:
        sel = selectors.DefaultSelector()
        sel.register(proc.stdout, selectors.EVENT_READ)
        ready = None
        while ready is None and time.perf_counter() - t_start < timeout:
            if sel.select(timeout=1.0):
                line = proc.stdout.readline()
                if not line and proc.poll() is not None:
                    return {"error": f"planner_node exited with {proc.returncode} before ready"}
                if "planner_node ready" in line:
                    ready = time.perf_counter()
        if ready is None:
            return {"error": "no ready line"}
        out["start_to_ready_s"] = ready - t_start
        try:
            while not client.service_is_ready():      # wait_for_service sleeps 0.25 s between looks
                if time.perf_counter() - ready > 60.0:
                    return {"error": "no /cdpr/plan_path service"}
                time.sleep(0.005)
            t_ready_service = time.perf_counter()
            req = PlanPath.Request()
            req.goal.position.x, req.goal.position.y, req.goal.position.z = 1.8, 3.6, 0.1
            req.goal.orientation.w = 1.0
            req.seed = 1
            t_call = time.perf_counter()
            fut = client.call_async(req)
            rclpy.spin_until_future_complete(node, fut, timeout_sec=120.0)
            done = time.perf_counter()
            res = fut.result()
            out.update({"discovery_s": t_ready_service - ready, "ready_to_answer_s": done - ready,
                        "call_to_answer_s": done - t_call,
                        "error_code": None if res is None else int(res.error_code),
                        "planning_time": None if res is None else float(res.stats.planning_time),
                        "postprocess_time": None if res is None else float(res.stats.postprocess_time),
                        "total_time": None if res is None else float(res.stats.total_time)})
            # the same request again on the now warm node: the pair says what the first one paid extra
            t_call = time.perf_counter()
            fut = client.call_async(req)
            rclpy.spin_until_future_complete(node, fut, timeout_sec=120.0)
            res = fut.result()
            out.update({"second_call_to_answer_s": time.perf_counter() - t_call,
                        "second_postprocess_time": None if res is None else float(res.stats.postprocess_time),
                        "second_total_time": None if res is None else float(res.stats.total_time)})
        except Exception as exc:  # noqa: BLE001 - a broken node is a figure of its own, not a crash of the bench
            out["error"] = f"{type(exc).__name__}: {exc}"
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGINT)
            try:
                proc.wait(timeout=15)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
        node.destroy_node()
        rclpy.shutdown()
        os.close(fd)
    return out


def _med(rows: list[dict], key: str) -> float:
    v = [r[key] for r in rows if key in r and r[key] is not None and math.isfinite(r[key])]
    return float(np.median(v)) if v else math.nan


def _p95(rows: list[dict], key: str) -> float:
    v = [r[key] for r in rows if key in r and math.isfinite(r[key])]
    return float(np.percentile(v, 95)) if v else math.nan


def _summary(rows: dict[str, list[dict]], n: int) -> dict:
    """Medians over seeds 1..n."""
    sel = {k: [r for r in v if r["seed"] <= n] for k, v in rows.items()}
    afg, paper, full, peer = sel["paper"], sel["paper"], sel["default"], sel["ompl"]
    s = {"seeds": n,
         "afg_search_cpu_s": _med(afg, "search_cpu_s"), "afg_search_wall_s": _med(afg, "search_wall_s"),
         "ompl_search_cpu_s": _med(peer, "planning_cpu_s"), "ompl_search_wall_s": _med(peer, "planning_time"),
         "paper_e2e_wall_s": _med(paper, "e2e_wall_s"), "paper_e2e_cpu_s": _med(paper, "e2e_cpu_s"),
         "paper_e2e_p95_wall_s": _p95(paper, "e2e_wall_s"),
         "default_e2e_wall_s": _med(full, "e2e_wall_s"), "default_e2e_cpu_s": _med(full, "e2e_cpu_s"),
         "default_e2e_p95_wall_s": _p95(full, "e2e_wall_s"), "default_e2e_p95_cpu_s": _p95(full, "e2e_cpu_s"),
         "default_over_length_capacity": (float(np.mean([r["capacity_by_length"] for r in full]))
                                          / float(np.mean([r["capacity_by_length"] for r in sel["length"]]))
                                          if full and sel.get("length") else math.nan),
         "paper_post_s": _med(paper, "postprocess_time"), "paper_timing_s": _med(paper, "timing_time"),
         "afg_iterations": _med(afg, "iterations"), "ompl_iterations": _med(peer, "iterations"),
         "afg_margin_evaluations": _med(afg, "margin_evaluations"),
         "ompl_margin_evaluations": _med(peer, "margin_evaluations"),
         "successes": {k: f"{sum(r['success'] for r in v)}/{len(v)}" for k, v in sel.items()}}
    s["search_cpu_ratio"] = s["afg_search_cpu_s"] / s["ompl_search_cpu_s"] if peer else math.nan
    s["search_wall_ratio"] = s["afg_search_wall_s"] / s["ompl_search_wall_s"] if peer else math.nan
    # the ratio per seed, then its median (the pairs share the seed's moment of the load)
    per = [a["search_cpu_s"] / p["planning_cpu_s"] for a, p in zip(afg, peer) if p.get("planning_cpu_s")]
    s["median_pair_cpu_ratio"] = float(np.median(per)) if per else math.nan
    return s


def _markdown(meta: dict, sums: list[dict]) -> str:
    f = lambda x: "–" if not math.isfinite(x) else f"{x:.3f}"   # noqa: E731
    lines = [f"# Speed — `{meta['scenario']}`, first solution (bench/bench_speed.py)", "",
             f"{meta['seeds']} seeds, one timed run at a time, load average {meta['load_start']} at start, "
             f"{meta['load_end']} at end ({meta['cpu_count']} cores); bench wall time {meta['wall_s']:.0f} s. "
             f"OMPL: {meta['ompl']}.", "",
             "| median over seeds | " + " | ".join(f"1–{s['seeds']}" for s in sums) + " |",
             "|---|" + "---|" * len(sums)]
    rows = [("AfgRrtStar search, CPU [s]", "afg_search_cpu_s"), ("OMPL RRT* search, CPU [s]", "ompl_search_cpu_s"),
            ("ratio of the medians AfgRrtStar / OMPL (CPU)", "search_cpu_ratio"),
            ("median of per-seed ratios (CPU)", "median_pair_cpu_ratio"),
            ("AfgRrtStar search, wall [s]", "afg_search_wall_s"), ("OMPL RRT* search, wall [s]", "ompl_search_wall_s"),
            ("ratio AfgRrtStar / OMPL (wall)", "search_wall_ratio"),
            ("end to end, paper pipeline (optimize off), wall [s]", "paper_e2e_wall_s"),
            ("  same, CPU [s]", "paper_e2e_cpu_s"), ("  same, p95 wall [s]", "paper_e2e_p95_wall_s"),
            ("  of which post-processing / timing, wall [s]", None),
            ("end to end, default request (optimize on), wall [s]", "default_e2e_wall_s"),
            ("  same, CPU [s]", "default_e2e_cpu_s"),
            ("  same, p95 wall [s]", "default_e2e_p95_wall_s"), ("  same, p95 CPU [s]", "default_e2e_p95_cpu_s"),
            ("  mean γC by arc length, default / `length` objective", "default_over_length_capacity"),
            ("iterations AfgRrtStar / OMPL", None), ("margin evaluations AfgRrtStar / OMPL", None)]
    for label, key in rows:
        if key is not None:
            lines.append(f"| {label} | " + " | ".join(f(s[key]) for s in sums) + " |")
        elif label.startswith("  of which"):
            lines.append(f"| {label} | " + " | ".join(f"{f(s['paper_post_s'])} / {f(s['paper_timing_s'])}"
                                                      for s in sums) + " |")
        elif label.startswith("iterations"):
            lines.append(f"| {label} | " + " | ".join(f"{s['afg_iterations']:.0f} / {s['ompl_iterations']:.0f}"
                                                      for s in sums) + " |")
        else:
            lines.append(f"| {label} | " + " | ".join(
                f"{s['afg_margin_evaluations']:.0f} / {s['ompl_margin_evaluations']:.0f}" for s in sums) + " |")
    a = sums[0]
    lines += ["", "## Acceptance (issue 12 part 3)", "",
              f"- {'PASS' if a['search_cpu_ratio'] <= 1.0 else 'FAIL'} — median AfgRrtStar search to a first "
              f"solution ≤ OMPL RRT*'s, seeds 1–{a['seeds']}, same run: {f(a['afg_search_cpu_s'])} vs "
              f"{f(a['ompl_search_cpu_s'])} s CPU (ratio {a['search_cpu_ratio']:.2f}; wall {f(a['afg_search_wall_s'])} "
              f"vs {f(a['ompl_search_wall_s'])} s)",
              f"- {'PASS' if a['paper_e2e_wall_s'] <= GOAL_E2E_S else 'FAIL'} — end-to-end median ≤ {GOAL_E2E_S} s "
              f"(paper pipeline, wall): {f(a['paper_e2e_wall_s'])} s (CPU {f(a['paper_e2e_cpu_s'])} s); moonshot "
              f"{MOONSHOT_E2E_S} s {'met' if a['paper_e2e_wall_s'] <= MOONSHOT_E2E_S else 'not met'}",
              f"- (reported) default request with the optimizer: {f(a['default_e2e_wall_s'])} s wall, "
              f"{f(a['default_e2e_cpu_s'])} s CPU",
              f"- successes: {a['successes']}"]
    b = sums[-1]
    fr = meta.get("first_request", {})
    lines += ["", "## Acceptance (issue 24, planner part)", "",
              f"- {'PASS' if b['default_e2e_wall_s'] <= 0.2 and b['default_e2e_p95_wall_s'] <= 0.3 else 'FAIL'} — "
              f"default request, seeds 1–{b['seeds']}: median {f(b['default_e2e_wall_s'])} s, p95 "
              f"{f(b['default_e2e_p95_wall_s'])} s wall (CPU {f(b['default_e2e_cpu_s'])} / "
              f"{f(b['default_e2e_p95_cpu_s'])} s); goal ≤ 0.2 / 0.3 s",
              f"- {'PASS' if b['default_over_length_capacity'] >= 1.2 else 'FAIL'} — mean γC by arc length, default / "
              f"`length`: {b['default_over_length_capacity']:.3f} (goal ≥ 1.2)",
              "- search ratio vs OMPL RRT* (CPU, ratio of medians): "
              + ", ".join(f"seeds 1–{s['seeds']} {s['search_cpu_ratio']:.2f}" for s in sums) + " (goal ≤ 0.8)",
              "- first request to a fresh planner_node over DDS: "
              + (f"{fr['ready_to_answer_s']:.3f} s from its ready line to the answer (call → answer "
                 f"{fr['call_to_answer_s']:.3f} s, of it the plan {fr.get('total_time', math.nan):.3f} s (post-processing "
                 f"{fr['postprocess_time']:.3f} s); service seen {fr['discovery_s']:.3f} s after ready; the same "
                 f"request again {fr['second_call_to_answer_s']:.3f} s, the plan {fr.get('second_total_time', math.nan):.3f} s; "
                 f"start → ready {fr['start_to_ready_s']:.1f} s) — goal ≤ 0.3 s"
                 if "second_call_to_answer_s" in fr else str(fr))]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20, help="seeds 1..N (acceptance: the median of 1..5)")
    ap.add_argument("--quick", action="store_true", help="5 seeds")
    ap.add_argument("--scenario", default="icra2021")
    ap.add_argument("--time-limit", type=float, default=30.0, help="search time limit per run [s]")
    ap.add_argument("--no-peers", action="store_true", help="skip OMPL's RRT*")
    ap.add_argument("--no-node", action="store_true", help="skip the first request to a fresh planner_node")
    args = ap.parse_args(argv)
    n = ACCEPT_SEEDS if args.quick else max(ACCEPT_SEEDS, args.seeds)
    import _planner_ompl as po
    why = "" if not args.no_peers else "skipped (--no-peers)"
    why = why or (f"skipped ({po.ompl_available()})" if po.ompl_available() else "")
    from cdpr_model import RobotModel
    from cdpr_model.scene import Scene
    from cdpr_planner import AfgRrtStar, PlannerConfig
    robot = RobotModel.default()
    scene = Scene.load(args.scenario, robot)
    timed = _Timed()
    # warm-up (imports of TOPP-RA and the optimizer, first-call caches): a whole plan of each kind
    for opt in (False, True):
        AfgRrtStar(robot, scene, PlannerConfig(optimize=opt)).plan(scene.start, scene.goal, seed=10 ** 6)
    t0 = time.perf_counter()
    load0 = round(os.getloadavg()[0], 2)
    rows: dict[str, list[dict]] = {"ompl": [], "paper": [], "default": [], "length": []}
    # OMPL runs in a fresh process per seed (its seed works only there), forked from a server, not
    # from this process: after a fork every page this process writes faults once (copy-on-write
    # bookkeeping), which measurably slowed the next AfgRrtStar run (~30 % on a 0.25 s plan).
    ctx = mp.get_context("forkserver")
    ctx.set_forkserver_preload(["_planner_ompl"])
    for seed in range(1, n + 1):
        if not why:
            with ctx.Pool(1, maxtasksperchild=1) as pool:    # OMPL's seed works in a fresh process only
                rows["ompl"].append(pool.apply(_peer, ((seed, args.time_limit, args.scenario),)))
        rows["paper"].append(_afg(robot, scene, seed, False, timed, args.time_limit))
        rows["default"].append(_afg(robot, scene, seed, True, timed, args.time_limit))
        rows["length"].append(_afg(robot, scene, seed, False, timed, args.time_limit, objective="length"))
        p, o = rows["paper"][-1], (rows["ompl"][-1] if rows["ompl"] else {})
        print(f"seed {seed:3d}: afg search {p['search_cpu_s']:.3f} s CPU, ompl {o.get('planning_cpu_s', math.nan):.3f}"
              f" s CPU; end to end {p['e2e_wall_s']:.3f} s (optimizer {rows['default'][-1]['e2e_wall_s']:.3f} s)",
              flush=True)
    first = {"skipped": "--no-node"} if args.no_node else _first_request()
    print("first request to a fresh planner_node:", first, flush=True)
    meta = {"scenario": args.scenario, "first_request": first, "seeds": n, "load_start": load0, "load_end": round(os.getloadavg()[0], 2),
            "cpu_count": os.cpu_count(), "wall_s": time.perf_counter() - t0,
            "ompl": why or f"ompl {po.ompl_version()} RRTstar, bench/_planner_ompl.py checks, default range",
            "time_limit": args.time_limit}
    sums = [_summary(rows, ACCEPT_SEEDS)] + ([_summary(rows, n)] if n > ACCEPT_SEEDS else [])
    md = _markdown(meta, sums)
    print(md)
    out = REPO / "bench" / "results"
    out.mkdir(parents=True, exist_ok=True)
    stem = "speed_quick" if args.quick else "speed"
    (out / f"{stem}.json").write_text(json.dumps({"meta": meta, "summary": sums, "runs": rows}, indent=1,
                                                 allow_nan=True))
    (out / f"{stem}.md").write_text(md)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
