"""Scene change during execution -> stop -> replan -> new trajectory executing, over real DDS.

Usage: scripts/in_env.sh python bench/bench_scene_replan.py [--quick] [--legs N]
Prints a markdown table and writes bench/results/bench_scene_replan{,_quick}.json.

model_node, planner_node and controller_node (``real_time_factor`` 1: the platform moves in real
time, as on the machine) on a private ROS domain. Each leg goes start -> goal or goal -> start of
icra2021 (alternately, planner seed = leg number) through cdpr-go's session (ComputePath +
FollowCableTrajectory). When the execution feedback passes 40 %, a 0.2 m box is ADDed through
/cdpr/apply_scene on the remaining planned path (the demo's candidates: 70 %, 75 %, ... of the arc
length, the first the scene owner accepts); the controller stops with SCENE_CHANGED; the leg plans
again from the measured pose to the same goal in the new scene and executes (cdpr-go --replan's
loop); then the box is REMOVEd. Measured per leg (wall clock, ``time.monotonic`` in this process
unless said):

* ``decision_ms``: the controller's own time from receiving the new /cdpr/planning_scene to the
  decision (parse + adopt + ``remaining_valid`` on the remaining trajectory; from its log line);
* ``stop_begun_ms``: the same to the stop begun (+ the stop choice and the simulator's stop
  reference: ``ControllerSimulation.stop``, the same computation as for a cancel);
* ``apply_to_status_ms``: ApplyScene request sent -> a ControllerStatus with the SCENE_CHANGED stop
  received here (model_node's apply and publication, DDS, the decision, the status publication);
* ``stop_s``: the decelerating stop's duration (FollowCableTrajectory result ``stop_duration``);
* ``result_to_executing_s``: SCENE_CHANGED result received -> the new trajectory's first feedback
  (measure the pose, plan, dispatch: the replan latency);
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


def leg(session: Any, intrusion_cls: Any, statuses: list, goal: list[float], seed: int, say: Any) -> dict[str, Any]:
    """One leg with an intrusion at 40 % (see the module doc)."""
    session.args.seed = seed
    here = session.measured_pose()
    plan = session.plan(here, goal)
    if not plan.ok:
        return {"error": f"first plan failed: {plan.code} {plan.message}"}
    intr = intrusion_cls(session, plan.path or [], say)
    ex = session.execute(plan.trajectory, on_progress=intr.on_progress)
    intr.settle(session)
    t_result = time.monotonic()
    out: dict[str, Any] = {"first_code": ex.code, "stop_s": ex.stop_duration, "scene_version": intr.version,
                           "box": None if intr.applied is None else intr.applied["position"]}
    if intr.applied is None or ex.code != -11:
        out["error"] = f"no SCENE_CHANGED stop (code {ex.code}: {ex.text}; refusals {intr.refusals})"
        return out
    seen = [t for t, m in statuses if m.last_scene_stop and f"scene v{intr.version}:" in m.last_scene_stop]
    out["apply_to_status_ms"] = 1e3 * (seen[0] - intr.sent_at) if seen else None
    start = session.measured_pose()
    plan2 = session.plan(start, goal)
    if not plan2.ok:
        out["error"] = f"replan failed: {plan2.code} {plan2.message}"
        return out
    first: list[float] = []

    def on_progress(_f: float) -> None:
        if not first:
            first.append(time.monotonic())

    ex2 = session.execute(plan2.trajectory, on_progress=on_progress)
    out.update(replan_code=ex2.code, replan_scene_version=plan2.scene_version, replan_plan_s=None)
    if first:
        out["result_to_executing_s"] = first[0] - t_result
        out["apply_to_executing_s"] = first[0] - intr.sent_at
    if ex2.code != 0:
        out["error"] = f"replanned execution failed: {ex2.code} {ex2.text}"
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="2 legs")
    ap.add_argument("--legs", type=int, default=6)
    args = ap.parse_args()
    legs = 2 if args.quick else args.legs
    import rclpy

    from cdpr_interfaces.msg import ControllerStatus, Obstacle, SceneOperation
    from cdpr_interfaces.srv import ApplyScene
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    from cdpr_bringup.demo import Intrusion
    from cdpr_bringup.go import Session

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
        for k in range(legs):
            goal = GOAL if k % 2 == 0 else START
            row = leg(session, Intrusion, statuses, goal, seed=k + 1, say=lambda s: None)
            # the controller's own decision time, from its log ("decided in X ms")
            text = (log_dir / "controller.log").read_text(errors="replace")
            found = re.findall(r"scene v(\d+) adopted .*decided in ([0-9.]+) ms.*stop begun ([0-9.]+) ms", text)
            got = next(((float(d), float(b)) for v, d, b in found if int(v) == row.get("scene_version")), None)
            row["decision_ms"], row["stop_begun_ms"] = got if got else (None, None)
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

    def med(key: str) -> float | None:
        vals = [r[key] for r in rows if isinstance(r.get(key), (int, float)) and math.isfinite(r[key])]
        return statistics.median(vals) if vals else None

    def mx(key: str) -> float | None:
        vals = [r[key] for r in rows if isinstance(r.get(key), (int, float)) and math.isfinite(r[key])]
        return max(vals) if vals else None

    ok = sum(1 for r in rows if "error" not in r)
    summary = {"legs": legs, "legs_ok": ok, "load_start": load0, "load_end": load1,
               **{f"median_{k}": med(k) for k in ("decision_ms", "stop_begun_ms", "apply_to_status_ms", "stop_s",
                                                  "result_to_executing_s", "apply_to_executing_s")},
               **{f"max_{k}": mx(k) for k in ("decision_ms", "stop_begun_ms", "apply_to_status_ms")}, "rows": rows,
               "logs": str(log_dir)}
    out = ROOT / "bench" / "results" / f"bench_scene_replan{'_quick' if args.quick else ''}.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(summary, indent=2))

    def f(x: float | None, scale: float = 1.0, d: int = 1) -> str:
        return "n/a" if x is None else f"{x * scale:.{d}f}"

    print(f"\nScene change during execution ({ok}/{legs} legs stopped, replanned and reached the goal; "
          f"load {load0[0]:.1f} -> {load1[0]:.1f})\n")
    print("| measure | median | max | target |")
    print("|---|---|---|---|")
    print(f"| controller: scene received -> stop decided | {f(med('decision_ms'))} ms | {f(mx('decision_ms'))} ms | "
          "≤ 50 ms |")
    print(f"| controller: scene received -> stop begun (incl. the stop reference) | {f(med('stop_begun_ms'))} ms | "
          f"{f(mx('stop_begun_ms'))} ms | |")
    print(f"| ApplyScene sent -> SCENE_CHANGED status received | {f(med('apply_to_status_ms'))} ms | "
          f"{f(mx('apply_to_status_ms'))} ms | |")
    print(f"| decelerating stop (platform to rest) | {f(med('stop_s'), 1, 3)} s | | |")
    print(f"| SCENE_CHANGED result -> new trajectory executing (measure, plan, dispatch) | "
          f"{f(med('result_to_executing_s'), 1, 3)} s | | |")
    print(f"| ApplyScene sent -> new trajectory executing (incl. the stop) | {f(med('apply_to_executing_s'), 1, 3)} s | "
          "| ≤ 0.5 s |")
    print(f"\nwritten: {out}")
    return 0 if ok == legs else 1


if __name__ == "__main__":
    sys.exit(main())
