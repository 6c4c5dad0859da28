"""Does the Foxglove view slow the suite? Real-time factor of the controller with and without it.

Usage: scripts/in_env.sh python bench/bench_viz.py [--quick]
Prints a markdown table and writes bench/results/bench_viz.json.

For each controller ``real_time_factor`` R (4 = the default pacing, 0 = as fast as possible;
``--quick``: 4 only) the same planned trajectory (default scenario, AFG-RRT* seed 1, planned
once in this process) is executed by a fresh controller_node + model_node on a private ROS
domain: alone, and with viz_node serving a Foxglove protocol client (loopback) that subscribes
to every channel and decodes every message, with the scene capped at 60 Hz (the default) and
with one scene update per pose (``scene_rate: 0``). Measured over the RUNNING part (from
/cdpr/controller_status): the achieved real-time factor (simulated seconds per wall second),
the CPU time each node process used per simulated second (utime + stime from /proc, all
threads), and, with the view, the scene updates the client received per executed pose (poses
every 10 ms of simulated time). The machine is shared: the pairs are run alternately
(``--repeat``) and the CPU figures, unlike the real-time factor, do not depend much on the load.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import re
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "integration"))
sys.path.insert(0, str(ROOT / "tests" / "integration" / "helpers"))

from conftest import DomainLease, node_cmd, terminate_group, workspace_env  # noqa: E402
from foxglove_client import FoxgloveClient  # noqa: E402

TOPICS = ["/viz/scene", "/cdpr/margins", "/cdpr/joint_states", "/cdpr/controller_status", "/viz/tracking_error"]


def plan():
    from cdpr_model import RobotModel, Scene
    from cdpr_planner import AfgRrtStar, PlannerConfig
    robot = RobotModel.default()
    scene = Scene.default(robot)
    result = AfgRrtStar(robot, scene, PlannerConfig()).plan(scene.start, scene.goal, seed=1)
    if not result.success:
        raise SystemExit(f"planning failed: {result.message}")
    return robot, result.trajectory


def trajectory_msg(robot, tr):
    from builtin_interfaces.msg import Duration
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
    msg = JointTrajectory()
    msg.header.frame_id = "cdpr_base"
    msg.joint_names = list(robot.cable_names)
    for k, t in enumerate(tr.times):
        sec = int(math.floor(t))
        msg.points.append(JointTrajectoryPoint(
            positions=tr.positions[k].tolist(), velocities=tr.velocities[k].tolist(),
            accelerations=tr.accelerations[k].tolist(),
            time_from_start=Duration(sec=sec, nanosec=int(round((t - sec) * 1e9)) % 1_000_000_000)))
    return msg


def cpu_seconds(pid: int) -> float:
    """utime + stime of one process, all its threads [s]."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def start(argv, name, env, log_dir, ready, timeout=90.0):
    log = open(log_dir / f"{name}.log", "wb")
    proc = subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, env=env,
                            start_new_session=True)
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        text = (log_dir / f"{name}.log").read_text(errors="replace")
        if ready in text:
            return proc, text
        if proc.poll() is not None:
            break
        time.sleep(0.05)
    terminate_group(proc)
    raise SystemExit(f"{name} did not start:\n{(log_dir / f'{name}.log').read_text(errors='replace')[-2000:]}")


def run(rtf: float, scene_rate: float | None, traj_msg, log_dir: Path) -> dict:
    """One execution; ``scene_rate`` None = without the view, else viz_node's scene_rate [Hz] (0 = every pose)."""
    viz = scene_rate is not None
    import rclpy
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from trajectory_msgs.msg import JointTrajectory

    from cdpr_interfaces.msg import ControllerStatus

    lease = DomainLease()
    env = workspace_env()
    env.update(ROS_DOMAIN_ID=str(lease.domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1")
    procs = []
    names = []
    client = None
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=lease.domain_id)
    node = rclpy.create_node("bench_viz", context=ctx)
    from rclpy.executors import SingleThreadedExecutor
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    try:
        tag = f"rtf{rtf:g}_{f'viz{scene_rate:g}' if viz else 'plain'}"
        procs.append(start(node_cmd("cdpr_model", "model_node"), f"model_{tag}", env, log_dir, "model_node ready")[0])
        names.append("model_node")
        if viz:
            p, text = start(node_cmd("cdpr_bringup", "viz_node")
                            + ["--ros-args", "-p", "port:=0", "-p", f"scene_rate:={float(scene_rate)}"], f"viz_{tag}",
                            env, log_dir, "viz_node ready")
            procs.append(p)
            names.append("viz_node")
            port = re.search(r"ws://127\.0\.0\.1:(\d+)", text).group(1)
            client = FoxgloveClient(f"ws://127.0.0.1:{port}", TOPICS, timeout=600, max_messages=10_000_000,
                                    keep=False).start()
            client.wait_subscribed(20)
        procs.append(start(node_cmd("cdpr_controller_sim", "controller_node")
                           + ["--ros-args", "-p", f"real_time_factor:={rtf}"], f"controller_{tag}", env, log_dir,
                           "controller_node ready")[0])
        names.append("controller_node")
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL, history=HistoryPolicy.KEEP_LAST)
        statuses = []
        cpu: dict[int, list[float]] = {}

        def on_status(m):
            statuses.append((time.monotonic(), m))
            if m.state == 1:           # RUNNING: CPU times at the first and the latest such status
                now = [cpu_seconds(p.pid) for p in procs]
                cpu.setdefault(0, now)
                cpu[1] = now
        node.create_subscription(ControllerStatus, "/cdpr/controller_status", on_status, latched)
        pub = node.create_publisher(JointTrajectory, "/cdpr/cable_trajectory", latched)
        time.sleep(1.0)
        count0 = client.count if client else 0
        scene0 = client.counts.get("/viz/scene", 0) if client else 0
        pub.publish(traj_msg)
        deadline = time.monotonic() + 300
        while time.monotonic() < deadline and not any(m.state in (2, 3) for _, m in statuses):
            ex.spin_once(timeout_sec=0.05)
        running = [(w, m) for w, m in statuses if m.state == 1]
        final = next((m for _, m in statuses if m.state in (2, 3)), None)
        if len(running) < 2 or final is None:
            raise SystemExit(f"{tag}: the run did not finish ({len(statuses)} statuses)")
        (w0, m0), (w1, m1) = running[0], running[-1]
        out = {"real_time_factor_set": rtf, "viz": viz, "scene_rate": scene_rate, "final_state": final.state_name,
               "sim_s": m1.sim_time - m0.sim_time, "wall_s": w1 - w0,
               "achieved_rtf": (m1.sim_time - m0.sim_time) / (w1 - w0),
               "cpu_s_per_sim_s": {n: (b - a) / (m1.sim_time - m0.sim_time) for n, a, b in zip(names, cpu[0], cpu[1])}}
        if client is not None:
            # stop the controller, then count what it published (a pose every 10 ms of its clock,
            # from its start; the last status is at most 0.1 s of sim time old) and what viz took
            ex.spin_once(timeout_sec=0.0)
            last = statuses[-1][1].header.stamp
            terminate_group(procs[names.index("controller_node")])
            time.sleep(0.5)
            msgs = client.count - count0
            poses = final.sim_time / 0.01
            scenes = client.counts.get("/viz/scene", 0) - scene0
            terminate_group(procs[names.index("viz_node")])
            m = re.search(r"viz_node stats: (\d+) poses in, (\d+) scene updates out",
                          (log_dir / f"viz_{tag}.log").read_text(errors="replace"))
            published = round((last.sec + 1e-9 * last.nanosec) / 0.01)
            if m:
                out.update(viz_poses_in=int(m.group(1)), viz_poses_published=published,
                           viz_poses_in_fraction=int(m.group(1)) / published)
            out.update(client_messages=msgs, client_messages_per_wall_s=msgs / (w1 - w0),
                       poses_executed=round(poses), scene_updates=scenes, scene_updates_per_pose=scenes / poses,
                       client_error=repr(client.error) if client.error else None)
        return out
    finally:
        if client is not None:
            client.stop()
        for p in reversed(procs):
            terminate_group(p)
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
        lease.close()


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--repeat", type=int, default=2, help="alternating (none, viz 60 Hz, viz every pose) rounds per rate")
    args = ap.parse_args()
    log_dir = ROOT / "bench" / "results" / "bench_viz_logs"
    log_dir.mkdir(parents=True, exist_ok=True)
    robot, tr = plan()
    import rclpy  # noqa: F401  (after planning: the message classes need the ROS environment)
    msg = trajectory_msg(robot, tr)
    rows = []
    for rtf in ([4.0] if args.quick else [4.0, 0.0]):
        for _ in range(1 if args.quick else max(1, args.repeat)):
            for scene_rate in (None, 60.0, 0.0):
                rows.append(run(rtf, scene_rate, msg, log_dir))
                print(json.dumps(rows[-1]), flush=True)
    print(f"\ntrajectory {float(tr.times[-1]):.2f} s; load: {os.getloadavg()[0]:.1f} (1-min load average, 2 cores)\n")
    print("| RTF set | view | achieved RTF | CPU s / sim s: controller | model | viz_node "
          "| poses taken by viz_node | client msgs / wall s | scene updates / pose |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        c = r["cpu_s_per_sim_s"]
        view = "none" if not r["viz"] else f"viz_node (scene {r['scene_rate']:g} Hz) + client" if r["scene_rate"] \
            else "viz_node (scene every pose) + client"
        print(f"| {r['real_time_factor_set']:g} | {view} | "
              f"{r['achieved_rtf']:.2f} | {c['controller_node']:.3f} | {c['model_node']:.3f} | "
              f"{c.get('viz_node', float('nan')):.3f} | {r.get('viz_poses_in_fraction', float('nan')):.3f} | "
              f"{r.get('client_messages_per_wall_s', float('nan')):.0f} | "
              f"{r.get('scene_updates_per_pose', float('nan')):.2f} |")
    res = ROOT / "bench" / "results"
    (res / "bench_viz.json").write_text(json.dumps({"rows": rows, "trajectory_s": float(tr.times[-1]),
                                                    "loadavg": os.getloadavg()}, indent=2))


if __name__ == "__main__":
    main()
