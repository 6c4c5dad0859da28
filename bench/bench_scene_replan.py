"""Scene change during execution -> stop -> replan -> new trajectory executing, over real DDS.

Usage: scripts/in_env.sh python bench/bench_scene_replan.py [--quick] [--legs N] [--profile fast|same]
Prints a markdown table and writes bench/results/bench_scene_replan{,_quick}.json.

model_node, planner_node and controller_node (``real_time_factor`` 1: the platform moves in real
time, as on the machine) on a private ROS domain. Each leg goes start -> goal or goal -> start of
icra2021 (alternately, planner seed = leg number) through cdpr-go's session (ComputePath +
FollowCableTrajectory). When the execution feedback passes 40 %, a 0.2 m box is ADDed through
/cdpr/apply_scene on the remaining planned path (the demo's candidates: 70 %, 75 %, ... of the arc
length, the first the scene owner accepts); the controller stops with SCENE_CHANGED and announces
the stop's rest pose in its feedback; the leg sends ComputePath from that pose to the same goal at
once, while the stop runs (cdpr-go --replan's session code, ``--profile``: its --replan-profile,
default fast), checks the measured rest pose against it on the result (else plans again from the
measured pose) and executes; then the box is REMOVEd. Measured per leg (wall clock,
``time.monotonic`` in this process unless said):

* ``decision_ms``: the controller's own time from its /cdpr/planning_scene callback's start to the
  decision (parse + adopt + ``remaining_valid`` on the remaining trajectory; from its log line);
* ``decision_cpu_ms``: the callback thread's CPU time for the same (``time.thread_time``);
* ``published_to_decision_ms``: from model_node's publication (the DDS source timestamp) to the
  decision: + DDS delivery, deserialization and the executor's scheduling of the callback;
* ``stop_begun_ms``: callback start to the stop begun (+ the stop choice and the simulator's stop
  reference: ``ControllerSimulation.stop``, the same computation as for a cancel);
* ``apply_to_status_ms``: ApplyScene request sent -> a ControllerStatus with the SCENE_CHANGED stop
  received here (model_node's apply and publication, DDS, the decision, the status publication);
* ``apply_to_stop_feedback_ms``: ApplyScene sent -> the feedback announcing the stop received here;
* ``stop_s`` / ``stop_wall_s``: the stop's duration (result ``stop_duration``, sim time) / from its
  announcement to the result here (wall);
* ``replan_plan_s``: ComputePath sent (during the stop) -> answered; ``plan_after_rest_s``: its
  answer relative to the SCENE_CHANGED result (< 0: ready before the platform was at rest);
  ``replan_during_stop``: the plan sent during the stop was the one executed;
* ``result_to_executing_s``: SCENE_CHANGED result received -> the new trajectory's first feedback
  (rest check, waiting for the plan if it is not in yet, dispatch);
* ``apply_to_executing_s``: ApplyScene request sent -> the new trajectory's first feedback (the
  issue's "scene change -> new trajectory executing"; includes the physical stop, ``stop_s``).

The machine is shared (2 cores, ~6 sessions): the load average at start and end is recorded.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import re
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "integration"))

from conftest import DomainLease, node_cmd, terminate_group, workspace_env  # noqa: E402

from bench_viz import start  # noqa: E402  (start a node, wait for its ready line)

START, GOAL = [1.8, 0.4, 0.1, 0.0, 0.0, 0.0, 1.0], [1.8, 3.6, 0.1, 0.0, 0.0, 0.0, 1.0]


def leg(session: Any, intrusion_cls: Any, statuses: list, goal: list[float], seed: int, say: Any,
        profile: dict[str, Any], overlap: bool = True) -> dict[str, Any]:
    """One leg with an intrusion at 40 % (see the module doc): cdpr-go --replan's session code;
    ``overlap`` False: the flow before it (wait for the result, measure the pose, then plan)."""
    session.args.seed = seed
    here = session.measured_pose()
    plan = session.plan(here, goal)
    if not plan.ok:
        return {"error": f"first plan failed: {plan.code} {plan.message}"}
    intr = intrusion_cls(session, plan.path or [], say)
    ex = session.execute(plan.trajectory, on_progress=intr.on_progress, replan=overlap, replan_goal=goal,
                         profile=profile)
    intr.settle(session)
    out: dict[str, Any] = {"mode": "overlap" if overlap else "sequential", "seed": seed, "first_code": ex.code,
                           "stop_s": ex.stop_duration, "scene_version": intr.version,
                           "box": None if intr.applied is None else intr.applied["position"]}
    if intr.applied is None or ex.code != -11:
        out["error"] = f"no SCENE_CHANGED stop (code {ex.code}: {ex.text}; refusals {intr.refusals})"
        if ex.early_plan is not None:
            session.cancel_plan(ex.early_plan)
        return out
    seen = [t for t, m in statuses if m.last_scene_stop and f"scene v{intr.version}:" in m.last_scene_stop]
    out["apply_to_status_ms"] = 1e3 * (seen[0] - intr.sent_at) if seen else None
    out["apply_to_stop_feedback_ms"] = 1e3 * (ex.stop_seen_at - intr.sent_at) if math.isfinite(ex.stop_seen_at) \
        else None
    out["stop_wall_s"] = ex.result_at - ex.stop_seen_at if math.isfinite(ex.stop_seen_at) else None
    if overlap:
        plan2 = session.replan_after_stop(ex, goal, profile=profile)
    else:
        plan2 = session.plan(session.measured_pose(), goal, profile=profile)
    out.update(replan_during_stop=plan2.during_stop, replan_scene_version=plan2.scene_version)
    if math.isfinite(plan2.answered_at) and math.isfinite(plan2.sent_at):
        out["replan_plan_s"] = plan2.answered_at - plan2.sent_at
        # > 0: the plan was answered after the platform came to rest (the wait it caused)
        out["plan_after_rest_s"] = plan2.answered_at - ex.result_at
    if not plan2.ok:
        out["error"] = f"replan failed: {plan2.code} {plan2.message}"
        return out
    ex2 = session.execute(plan2.trajectory)
    out["replan_code"] = ex2.code
    if math.isfinite(ex2.first_feedback_at):
        out["result_to_executing_s"] = ex2.first_feedback_at - ex.result_at
        out["apply_to_executing_s"] = ex2.first_feedback_at - intr.sent_at
    if ex2.code != 0:
        out["error"] = f"replanned execution failed: {ex2.code} {ex2.text}"
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="2 legs")
    ap.add_argument("--legs", type=int, default=6)
    ap.add_argument("--profile", default="fast", help="cdpr-go's --replan-profile (fast | same)")
    ap.add_argument("--compare", action="store_true",
                    help="each leg twice, same seed and direction: planning during the stop, then the sequential "
                         "flow (plan after the result), interleaved")
    args = ap.parse_args()
    legs = 2 if args.quick else args.legs
    import rclpy

    from cdpr_interfaces.msg import ControllerStatus, Obstacle, SceneOperation
    from cdpr_interfaces.srv import ApplyScene
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    from cdpr_bringup.demo import Intrusion
    from cdpr_bringup.go import REPLAN_PROFILES, Session
    profile = REPLAN_PROFILES[args.profile]

    lease = DomainLease()
    env = workspace_env()
    env.update(ROS_DOMAIN_ID=str(lease.domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1")
    os.environ.update(ROS_DOMAIN_ID=str(lease.domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    log_dir = Path(tempfile.mkdtemp(prefix="bench_scene_replan_"))
    load0 = os.getloadavg()
    procs = []
    rows: list[dict[str, Any]] = []
    rclpy.init()
    try:
        procs.append(start(node_cmd("cdpr_model", "model_node"), "model", env, log_dir, "model_node ready")[0])
        procs.append(start(node_cmd("cdpr_planner", "planner_node"), "planner", env, log_dir, "planner_node ready",
                           timeout=180)[0])
        procs.append(start(node_cmd("cdpr_controller_sim", "controller_node")
                           + ["--ros-args", "-p", "real_time_factor:=1.0"], "controller", env, log_dir,
                           "controller_node ready")[0])
        ns = argparse.Namespace(scenario="", seed=1, time_limit=0.0, objective="", anytime=False, plan_only=False,
                                quiet=True, server_timeout=30.0, timeout=600.0)

        class _Never:
            set = False

        session = Session(ns, _Never(), open(os.devnull, "w"))
        statuses: list = []
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL, history=HistoryPolicy.KEEP_LAST)
        session.node.create_subscription(ControllerStatus, "/cdpr/controller_status",
                                         lambda m: statuses.append((time.monotonic(), m)), latched)
        apply_cli = session.node.create_client(ApplyScene, "/cdpr/apply_scene")
        if session.wait_for_servers():
            raise SystemExit("servers not up")
        # --compare: per seed both flows, in alternating order, so that each flow runs as many legs
        # start -> goal as goal -> start (the direction alternates leg by leg)
        plan_legs = [(k, mode) for k in range(legs)
                     for mode in (((True, False) if k % 2 == 0 else (False, True)) if args.compare else (True,))]
        for n, (k, overlap) in enumerate(plan_legs):
            goal = GOAL if n % 2 == 0 else START
            row = leg(session, Intrusion, statuses, goal, seed=k + 1, say=lambda s: None, profile=profile,
                      overlap=overlap)
            # the controller's own decision time, from its log ("decided in X ms")
            text = (log_dir / "controller.log").read_text(errors="replace")
            found = re.findall(r"scene v(\d+) adopted .*decided in ([0-9.]+) ms.*stop begun ([0-9.]+) ms", text)
            got = next(((float(d), float(b)) for v, d, b in found if int(v) == row.get("scene_version")), None)
            row["decision_ms"], row["stop_begun_ms"] = got if got else (None, None)
            pub = re.findall(r"scene v(\d+) adopted .*decided in ([0-9.]+) ms.*published ([0-9.]+) ms before", text)
            late = next((float(d) + float(b) for v, d, b in pub if int(v) == row.get("scene_version")), None)
            row["published_to_decision_ms"] = late
            cpu = re.findall(r"scene v(\d+) adopted .*decided in .*CPU ([0-9.]+) ms", text)
            row["decision_cpu_ms"] = next((float(c) for v, c in cpu if int(v) == row.get("scene_version")), None)
            rows.append(row)
            print(json.dumps(row), flush=True)
            ob = Obstacle()
            ob.id = "intruder"
            fut = apply_cli.call_async(ApplyScene.Request(operations=[SceneOperation(operation=SceneOperation.REMOVE,
                                                                                     obstacle=ob)]))
            session.spin_until(fut.done, 30.0, interruptible=False)
            if "error" in row and "replanned" not in row["error"] and row.get("first_code") != -11:
                # the leg ended elsewhere: go on from wherever the platform is
                pass
        session.close()
    finally:
        for p in procs:
            terminate_group(p)
        rclpy.try_shutdown()
        lease.close()
    load1 = os.getloadavg()

    def vals(key: str, mode: str) -> list[float]:
        return [r[key] for r in rows if r.get("mode", "overlap") == mode and isinstance(r.get(key), (int, float))
                and math.isfinite(r[key])]

    def med(key: str, mode: str = "overlap") -> float | None:
        v = vals(key, mode)
        return statistics.median(v) if v else None

    def mx(key: str, mode: str = "overlap") -> float | None:
        v = vals(key, mode)
        return max(v) if v else None

    legs = len(rows)
    ok = sum(1 for r in rows if "error" not in r)
    keys = ("decision_ms", "decision_cpu_ms", "published_to_decision_ms", "stop_begun_ms", "apply_to_status_ms",
            "apply_to_stop_feedback_ms", "stop_s", "stop_wall_s", "replan_plan_s", "plan_after_rest_s",
            "result_to_executing_s", "apply_to_executing_s")
    during = [r for r in rows if r.get("replan_during_stop")]
    before = sum(1 for r in during if isinstance(r.get("plan_after_rest_s"), float) and r["plan_after_rest_s"] <= 0)
    summary = {"legs": legs, "legs_ok": ok, "load_start": load0, "load_end": load1, "profile": args.profile,
               "replans_during_stop": len(during), "plans_answered_before_rest": before,
               **{f"median_{k}": med(k) for k in keys},
               **{f"max_{k}": mx(k) for k in keys},
               **({f"sequential_median_{k}": med(k, "sequential") for k in keys} if args.compare else {}),
               "rows": rows, "logs": str(log_dir)}
    out = ROOT / "bench" / "results" / f"bench_scene_replan{'_quick' if args.quick else ''}.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(summary, indent=2))

    def f(x: float | None, scale: float = 1.0, d: int = 1) -> str:
        return "n/a" if x is None else f"{x * scale:.{d}f}"

    print(f"\nScene change during execution ({ok}/{legs} legs stopped, replanned and reached the goal; "
          f"load {load0[0]:.1f} -> {load1[0]:.1f}; replan profile {args.profile}; {len(during)} replans sent during "
          f"the stop, {before} answered before the platform was at rest)\n")
    print("| measure | median | max | target |")
    print("|---|---|---|---|")
    print(f"| controller: scene received -> stop decided | {f(med('decision_ms'))} ms | {f(mx('decision_ms'))} ms | "
          "≤ 50 ms |")
    print(f"| controller: the same, CPU time of the callback's thread | {f(med('decision_cpu_ms'))} ms | "
          f"{f(mx('decision_cpu_ms'))} ms | |")
    print(f"| controller: scene published (model_node) -> stop decided | {f(med('published_to_decision_ms'))} ms | "
          f"{f(mx('published_to_decision_ms'))} ms | |")
    print(f"| controller: scene received -> stop begun (incl. the stop reference) | {f(med('stop_begun_ms'))} ms | "
          f"{f(mx('stop_begun_ms'))} ms | |")
    print(f"| ApplyScene sent -> stop announced (feedback with the rest pose) | {f(med('apply_to_stop_feedback_ms'))} ms "
          f"| {f(mx('apply_to_stop_feedback_ms'))} ms | |")
    print(f"| ApplyScene sent -> SCENE_CHANGED status received | {f(med('apply_to_status_ms'))} ms | "
          f"{f(mx('apply_to_status_ms'))} ms | |")
    print(f"| decelerating stop (platform to rest), sim time / wall (announced -> result) | {f(med('stop_s'), 1, 3)} s / "
          f"{f(med('stop_wall_s'), 1, 3)} s | | |")
    print(f"| replan (ComputePath sent -> answered) | {f(med('replan_plan_s'), 1, 3)} s | {f(mx('replan_plan_s'), 1, 3)} s | |")
    print(f"| replan answered after the rest (< 0: before) | {f(med('plan_after_rest_s'), 1, 3)} s | "
          f"{f(mx('plan_after_rest_s'), 1, 3)} s | |")
    print(f"| SCENE_CHANGED result -> new trajectory executing (rest check, plan wait, dispatch) | "
          f"{f(med('result_to_executing_s'), 1, 3)} s | | |")
    print(f"| ApplyScene sent -> new trajectory executing (incl. the stop) | {f(med('apply_to_executing_s'), 1, 3)} s | "
          "| ≤ 0.5 s |")
    if args.compare:
        print("\nSame run, same legs: planning during the stop (overlap) vs planning after the result (sequential)\n")
        print("| measure (median) | overlap | sequential | overlap / sequential |")
        print("|---|---|---|---|")
        for key, label in (("stop_wall_s", "stop, wall (announced or decided -> result)"),
                           ("replan_plan_s", "replan (ComputePath sent -> answered)"),
                           ("result_to_executing_s", "SCENE_CHANGED result -> new trajectory executing"),
                           ("apply_to_executing_s", "ApplyScene sent -> new trajectory executing")):
            a, b = med(key), med(key, "sequential")
            ratio = f"{a / b:.2f}" if a is not None and b else "n/a"
            print(f"| {label} | {f(a, 1, 3)} s | {f(b, 1, 3)} s | {ratio} |")
    print(f"\nwritten: {out}")
    return 0 if ok == legs else 1


if __name__ == "__main__":
    sys.exit(main())
