"""demo: the ``make demo`` flow — bring up, plan over DDS, execute, record, stop, review.

1. starts recorder, model, planner and controller (``bringup``) recording to
   ``runs/demo_<timestamp>/``, on a private ``ROS_DOMAIN_ID`` unless one other than 0 is set
   (or ``--domain-id`` is given) and with discovery limited to this host;
   and waits until the recorder reports every topic of the suite subscribed (matched publishers);
2. plans through the ``/cdpr/compute_path`` action for the default scenario, from the measured
   platform pose to the paper's goal (progress bar from the feedback);
3. executes the result through the ``/cdpr/follow_cable_trajectory`` action (the controller runs
   as fast as possible, ``real_time_factor:=0``) and waits for its result (cdpr-go's
   :class:`~cdpr_bringup.go.Session`, the same flow as ``cdpr-go``);
4. stops every node (recorder last), reviews the bag (``summary.json`` + plots) and prints the
   summary and the bag path.

Exit code 0 only if planning and execution succeeded. Progress lines are printed throughout.

``--intrusion`` (docs/demo.md#intrusion): the controller runs at ``real_time_factor`` 1; when the
execution feedback passes :data:`INTRUSION_AT` of the run, a box (:data:`INTRUSION_SIZE`) is added
through ``/cdpr/apply_scene`` centred on the remaining planned path (the first of
:func:`intrusion_candidates` the scene owner accepts: one that overlaps the platform or a cable
now is refused); the controller stops with SCENE_CHANGED, the demo plans again in the new scene
(cdpr-go's ``--replan`` session code, at most :data:`INTRUSION_REPLANS` times: the plan is sent
during the stop from the controller's predicted rest pose with the ``fast`` replan profile, and
executed on the stop's result when the measured rest pose matches) and executes, and the review
reports the scene versions, the stop and the replans.

``demo [--runs-dir DIR] [--name NAME] [--seed N] [--time-limit S] [--timeout S] [--verbose] [--intrusion]``
"""
from __future__ import annotations

import argparse
import math
import os
import signal
import sys
import threading
import time
from datetime import datetime
from pathlib import Path
from typing import Any

from .bringup import BringupError, Suite, default_runs_dir, repair_if_killed, suite_specs
from .go import DEFAULT_REPLAN_PROFILE, EXEC_CODES, REPLAN_PROFILES, SCENE_CHANGED, Session

DEFAULT_GOAL = (1.8, 3.6, 0.1)  # the paper's goal of the default scenario (platform centre) [m]
#: --intrusion: fraction of the run at which the box is added, its edge [m], the replans allowed
INTRUSION_AT = 0.4
INTRUSION_SIZE = 0.2
INTRUSION_REPLANS = 3
#: --intrusion: arc-length fractions of the planned path tried for the box centre, in order
INTRUSION_FRACTIONS = (0.7, 0.75, 0.65, 0.8, 0.6, 0.85)


def intrusion_candidates(path_xyz: Any, fractions: tuple[float, ...] = INTRUSION_FRACTIONS,
                         size: float = INTRUSION_SIZE) -> list[dict[str, Any]]:
    """Box obstacles (scenario-file entries, id ``intruder``) centred on the path ``(N, 3)`` at
    the given fractions of its arc length (no duplicates)."""
    import numpy as np
    xyz = np.asarray(path_xyz, dtype=float).reshape(-1, 3)
    if len(xyz) < 2:
        return []
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(xyz, axis=0), axis=1))])
    out: list[dict[str, Any]] = []
    for f in fractions:
        c = [float(np.interp(f * arc[-1], arc, xyz[:, i])) for i in range(3)]
        if any(np.allclose(c, o["position"]) for o in out):
            continue
        out.append({"id": "intruder", "shape": "box", "dimensions": [size] * 3, "position": c,
                    "orientation": [0.0, 0.0, 0.0, 1.0]})
    return out


class Intrusion:
    """The --intrusion event: at ``at`` of the run, ADD the first accepted candidate box through
    ``/cdpr/apply_scene`` (asynchronously: the session keeps spinning)."""

    def __init__(self, session: Any, path_xyz: Any, say: Any, at: float = INTRUSION_AT) -> None:
        from cdpr_interfaces.srv import ApplyScene
        self.ApplyScene = ApplyScene
        self.client = session.node.create_client(ApplyScene, "/cdpr/apply_scene")
        self.candidates = intrusion_candidates(path_xyz)
        self.say, self.at = say, at
        self.pending: Any = None
        self.applied: dict[str, Any] | None = None
        self.version = 0
        self.refusals: list[str] = []
        self.sent_at: float | None = None

    def _collect(self, fraction: float) -> bool:
        """Take the answer of the request in flight; True while it is still in flight."""
        if self.pending is None:
            return False
        if not self.pending.done():
            return True
        res = self.pending.result()
        self.pending = None
        if res is not None and list(res.codes) == [0]:
            self.applied, self.version = self.candidates[0], int(res.version)
            self.say(f"intrusion: box 'intruder' added at {[round(v, 3) for v in self.applied['position']]} "
                     f"at {fraction:.0%} of the run (scene v{self.version})")
        else:
            self.refusals.append(" ".join(res.messages) if res is not None else "no answer")
            self.candidates.pop(0)
        return False

    def settle(self, session: Any) -> None:
        """After the run: wait for (and take) the answer still in flight."""
        if self.pending is not None:
            session.spin_until(self.pending.done, 10.0, interruptible=False)
            self._collect(math.nan)

    def on_progress(self, fraction: float) -> None:
        if self.applied is not None or fraction < self.at:
            return
        if self._collect(fraction) or self.applied is not None or not self.candidates:
            return
        from cdpr_model.scene_msgs import set_pose
        from cdpr_interfaces.msg import Obstacle, SceneOperation
        box = self.candidates[0]
        ob = Obstacle()
        ob.id = box["id"]
        ob.shape.type = ob.shape.BOX
        ob.shape.dimensions = [float(v) for v in box["dimensions"]]
        set_pose(ob.pose, [*box["position"], 0.0, 0.0, 0.0, 1.0])
        req = self.ApplyScene.Request(operations=[SceneOperation(operation=SceneOperation.ADD, obstacle=ob)])
        self.sent_at = time.monotonic()
        self.pending = self.client.call_async(req)


class _StopFlag:
    """The demo's stop event seen as cdpr-go's interrupt flag (Session polls ``.set``)."""

    def __init__(self, event: threading.Event) -> None:
        self.event = event

    @property
    def set(self) -> bool:
        return self.event.is_set()


class Progress:
    """Timestamped progress lines ``[demo  12.3 s] ...``."""

    def __init__(self) -> None:
        self.t0 = time.monotonic()

    def __call__(self, text: str) -> None:
        print(f"[demo {time.monotonic() - self.t0:6.1f} s] {text}", flush=True)


def isolated_domain_id() -> str:
    """A domain id for this run (keeps the demo off other ROS graphs on the machine)."""
    return str(20 + os.getpid() % 80)


def run_demo(args: argparse.Namespace, say: Progress) -> int:
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    from .review import format_summary, review

    name = args.name or datetime.now().strftime("demo_%Y%m%d_%H%M%S")
    runs_dir = (args.runs_dir or default_runs_dir()).resolve()
    bag = runs_dir / name
    # --intrusion: in real time, so the box comes while the platform is on its way
    params = {"controller_node": {"real_time_factor": "1.0" if args.intrusion else "0.0"}}
    specs = suite_specs(record=name, runs_dir=runs_dir, params=params, ready_timeout=args.ready_timeout)
    suite = Suite(specs, echo=print if args.verbose else None, log_dir=runs_dir / f"{name}_logs", progress=say)
    stop = threading.Event()

    def on_signal(signum: int, _frame: Any) -> None:
        stop.set()

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    plan_ok = exec_ok = False
    session: Session | None = None
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    try:
        say(f"ROS_DOMAIN_ID={os.environ.get('ROS_DOMAIN_ID')}, recording to {bag}")
        suite.start()
        suite.wait_recorder_subscribed()     # planning starts only once the bag will hold all of it
        say("suite ready")
        session = Session(argparse.Namespace(scenario="", seed=int(args.seed), time_limit=float(args.time_limit),
                                             objective="", anytime=False, plan_only=False, quiet=False,
                                             server_timeout=30.0, timeout=float(args.timeout)),
                          _StopFlag(stop), sys.stdout)
        missing = session.wait_for_servers()
        if stop.is_set():
            raise KeyboardInterrupt
        if missing:
            raise BringupError(f"no {missing} within 30 s")
        start = session.measured_pose()
        if start is None:
            raise BringupError("no /cdpr/platform_pose from controller_node")
        goal = [*DEFAULT_GOAL, 0.0, 0.0, 0.0, 1.0]
        say(f"planning through /cdpr/compute_path: default scenario, from {[round(v, 3) for v in start[:3]]} "
            f"to {list(DEFAULT_GOAL)}, seed {args.seed}")
        plan = session.plan(start, goal)
        if plan.interrupted:
            raise KeyboardInterrupt
        if plan.timed_out:
            raise BringupError(f"no plan within {args.timeout:.0f} s")
        plan_ok = plan.ok
        say(f"plan: error_code {plan.code} ({plan.message})")
        intrusion = Intrusion(session, plan.path or [], say) if (args.intrusion and plan_ok) else None
        profile = REPLAN_PROFILES[DEFAULT_REPLAN_PROFILE]
        replans = 0
        while plan_ok:
            say("executing through /cdpr/follow_cable_trajectory ("
                + ("real time" if args.intrusion else "the controller runs as fast as possible") + ")")
            ex = session.execute(plan.trajectory, on_progress=None if intrusion is None else intrusion.on_progress,
                                 replan=intrusion is not None and replans < INTRUSION_REPLANS, replan_goal=goal,
                                 profile=profile)
            if ex.interrupted:
                raise KeyboardInterrupt
            if ex.timed_out:
                raise BringupError(f"controller did not finish within {args.timeout:.0f} s")
            exec_ok = ex.code == 0
            say(f"execution {'SUCCEEDED' if exec_ok else 'FAILED ' + EXEC_CODES.get(ex.code, str(ex.code))}: "
                f"{ex.text}")
            if intrusion is not None:
                intrusion.settle(session)
            if ex.early_plan is not None and ex.code != SCENE_CHANGED:
                session.cancel_plan(ex.early_plan)
            if intrusion is None or ex.code != SCENE_CHANGED or replans >= INTRUSION_REPLANS:
                break
            replans += 1
            plan = session.replan_after_stop(ex, goal, profile=profile)
            if plan.interrupted:
                raise KeyboardInterrupt
            plan_ok = plan.ok
            s0 = plan.start or [math.nan] * 3
            when = (f"sent during the stop, answered {plan.answered_at - ex.result_at:+.2f} s from the rest"
                    if plan.during_stop else "from the measured pose")
            say(f"replan {replans}: from {[round(v, 3) for v in s0[:3]]} to {list(DEFAULT_GOAL)} in the new scene "
                f"({when}): error_code {plan.code} ({plan.message})")
        if intrusion is not None and intrusion.applied is None:
            say("intrusion: no box was added (" + ("; ".join(intrusion.refusals) or "the run ended first") + ")")
            exec_ok = False
        # let the last messages reach the recorder before it is stopped
        end = time.monotonic() + 1.0
        while time.monotonic() < end:
            rclpy.spin_once(session.node, timeout_sec=0.05)
    except KeyboardInterrupt:
        say("interrupted")
    except BringupError as exc:
        say(f"ERROR: {exc}")
    finally:
        if session is not None:
            session.close()
        if rclpy.ok():
            rclpy.shutdown()
        say("stopping the suite")
        suite.stop()
        repair_if_killed(suite, bag, progress=say)
    if not bag.is_dir():
        say("no bag was written")
        return 1
    say("reviewing the recording")
    summary = review(bag)
    print(format_summary(summary), flush=True)
    print(f"bag: {bag}", flush=True)
    ok = plan_ok and exec_ok and bool(summary["success"])
    say("demo " + ("succeeded" if ok else "FAILED"))
    return 0 if ok else 1


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="demo", description="Plan, execute, record and review one run.")
    ap.add_argument("--runs-dir", type=Path, default=None, help="parent of the bag (default ./runs)")
    ap.add_argument("--name", default=None, help="bag name (default demo_<timestamp>)")
    ap.add_argument("--seed", type=int, default=1, help="planner seed (0 = random)")
    ap.add_argument("--time-limit", type=float, default=0.0, help="planning time limit [s] (0 = node default)")
    ap.add_argument("--timeout", type=float, default=150.0, help="whole plan + execution budget [s]")
    ap.add_argument("--ready-timeout", type=float, default=60.0, help="per node start-up budget [s]")
    ap.add_argument("--verbose", action="store_true", help="echo every node's output")
    ap.add_argument("--intrusion", action="store_true",
                    help=f"add a box on the remaining path at {INTRUSION_AT:.0%} of the run: stop, replan, reach the goal")
    ap.add_argument("--domain-id", type=int, default=None,
                    help="ROS_DOMAIN_ID to use (default: $ROS_DOMAIN_ID unless unset or 0, else a private one)")
    args = ap.parse_args(argv)
    if args.domain_id is not None:
        os.environ["ROS_DOMAIN_ID"] = str(args.domain_id)
    elif os.environ.get("ROS_DOMAIN_ID", "0") in ("", "0"):
        # env.sh sets 0 (the ROS default) when the user set nothing: treat 0 as "not chosen" so
        # the demo does not join (or disturb) whatever else runs on domain 0.
        os.environ["ROS_DOMAIN_ID"] = isolated_domain_id()
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    say = Progress()
    return run_demo(args, say)


if __name__ == "__main__":
    sys.exit(main())
