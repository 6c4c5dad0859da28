"""cdpr-go: move the platform to a goal — plan through ``/cdpr/compute_path``, execute through
``/cdpr/follow_cable_trajectory`` — with a progress bar for each; Ctrl-C cancels.

Usage::

    cdpr-go X Y Z [YAW]       goal of the platform centre in cdpr_base [m], yaw about z [rad] (default 0)
    cdpr-go --goal NAME       a named goal of the scenario: 'goal' or 'start' (of --scenario)

Options: ``--scenario NAME`` (planning scene; default: the planner's, icra2021 for named goals),
``--seed N``, ``--time-limit S``, ``--anytime``, ``--objective NAME``, ``--plan-only``,
``--server-timeout S`` (wait for the servers and the platform pose, default 15 s), ``--timeout S``
(planning + execution budget, default 900 s), ``--quiet`` (no progress bars), ``--replan``
(after a SCENE_CHANGED stop, plan again to the same goal in the new scene and execute that, at
most ``--max-replans N`` times, default :data:`DEFAULT_MAX_REPLANS`; the plan is sent *during* the
stop, from the rest pose the controller announces in its feedback, and executed on the result when
the measured rest pose is within :data:`REST_POSITION_TOLERANCE` / :data:`REST_YAW_TOLERANCE` of
it, else cdpr-go plans again from the measured pose), ``--replan-profile fast|same`` (the replans'
planner settings, :data:`REPLAN_PROFILES`; default :data:`DEFAULT_REPLAN_PROFILE`).

The plan starts at the platform's measured pose (``/cdpr/platform_pose``, projected to x, y, z,
yaw): the trajectory then starts where the controller holds the platform.

Ctrl-C while planning cancels the planning goal; while executing it cancels the execution goal,
and the controller brings the platform to rest (a decelerating stop, docs/controller.md) before
cdpr-go exits; during a scene-change stop with a plan in flight it cancels both. A second Ctrl-C
exits at once.

Exit codes (:data:`EXIT_CODES`): 0 the platform reached the goal; 1 planning failed (the
planner's code and message are printed); 2 bad arguments; 3 execution failed (the controller's
result code and error string); 4 no server (``/cdpr/compute_path``, ``/cdpr/follow_cable_trajectory``
or the platform pose) within ``--server-timeout``, or no answer within ``--timeout``; 130
interrupted by Ctrl-C (planning canceled, or the platform brought to rest); with ``--replan``:
5 no path in the changed scene (the planner's code is printed; the platform is at rest where the
scene-change stop left it), 6 still SCENE_CHANGED after ``--max-replans`` replans.

Structure: :func:`go` runs *measure → plan → execute*; an outcome that asks for a new plan
(SCENE_CHANGED) loops to *execute* again with ``--replan`` (at most ``max_replans`` times) with
the plan of :meth:`Session.replan_after_stop`; goals in flight are :class:`PendingGoal` objects advanced
by one spinning loop (:meth:`Session.spin_until`), so the execution and the plan sent during its
stop progress together. Each new plan is published on ``/cdpr/planned_path`` by the planner, as
every ComputePath plan.
"""
from __future__ import annotations

import argparse
import math
import os
import signal
import sys
import time
from dataclasses import dataclass
from typing import Any, Callable, Protocol, TextIO

EXIT_OK = 0
EXIT_PLAN_FAILED = 1
EXIT_BAD_ARGUMENTS = 2
EXIT_EXECUTION_FAILED = 3
EXIT_NO_SERVER = 4
EXIT_REPLAN_NO_PATH = 5
EXIT_REPLANS_EXHAUSTED = 6
EXIT_INTERRUPTED = 130
EXIT_CODES = {EXIT_OK: "the platform reached the goal", EXIT_PLAN_FAILED: "planning failed",
              EXIT_BAD_ARGUMENTS: "bad arguments", EXIT_EXECUTION_FAILED: "execution failed",
              EXIT_NO_SERVER: "no server (or no answer in time)",
              EXIT_REPLAN_NO_PATH: "--replan: no path in the changed scene",
              EXIT_REPLANS_EXHAUSTED: "--replan: still SCENE_CHANGED after --max-replans replans",
              EXIT_INTERRUPTED: "interrupted (Ctrl-C)"}
#: ``--max-replans`` default: replans after SCENE_CHANGED stops before cdpr-go gives up.
DEFAULT_MAX_REPLANS = 5
#: ``--replan``: the plan sent during the stop starts at the controller's predicted rest pose; it is
#: executed when the measured rest pose is within these of it (platform centre [m], yaw [rad]),
#: else cdpr-go plans again from the measured pose. 2 mm + 5 mrad move no cable of a platform with
#: anchors within 0.5 m of its centre by more than 4.5 mm: inside the controller's 5 mm
#: ``trajectory_start_tolerance`` (the new trajectory's first point vs the current lengths).
REST_POSITION_TOLERANCE = 0.002
REST_YAW_TOLERANCE = 0.005
#: ``--replan-profile``: the ComputePath settings of a replan (docs/interfaces.md "cdpr-go").
#: ``fast`` (default): the shortest-path objective, whose post-processing skips the path optimizer
#: (SLSQP, a third of a default plan's time) and the margin objectives' cost evaluations;
#: ``same``: the first plan's settings (--objective, --time-limit, --anytime).
REPLAN_PROFILES = {"fast": {"objective": "length", "anytime": False}, "same": {}}
DEFAULT_REPLAN_PROFILE = "fast"

#: Named goals (``--goal NAME``): the scenario file's poses.
NAMED_GOALS = ("goal", "start")
#: How long a canceled goal may take to answer (the stop is at most stop_time; 10 s spare) [s].
CANCEL_WAIT = 15.0

PLAN_CODES = {0: "SUCCESS", 1: "MALFORMED_REQUEST", 2: "UNKNOWN_SCENARIO", 3: "UNKNOWN_OBJECTIVE",
              4: "START_OUTSIDE_FRAME", 5: "GOAL_OUTSIDE_FRAME", 6: "START_IN_COLLISION", 7: "GOAL_IN_COLLISION",
              8: "START_NOT_WRENCH_FEASIBLE", 9: "GOAL_NOT_WRENCH_FEASIBLE", 10: "NO_PATH_FOUND",
              11: "POSTPROCESS_FAILED", 12: "INTERNAL_ERROR", 13: "TIMING_INFEASIBLE", 14: "CANCELED"}
EXEC_CODES = {0: "SUCCESSFUL", -1: "INVALID_GOAL", -2: "INVALID_JOINTS", -3: "OLD_HEADER_TIMESTAMP",
              -4: "PATH_TOLERANCE_VIOLATED", -5: "GOAL_TOLERANCE_VIOLATED", -10: "CONTROLLER_FAULT",
              -11: "SCENE_CHANGED", -12: "CANCELED"}
SCENE_CHANGED = -11
#: action_msgs/GoalStatus STATUS_CANCELED
STATUS_CANCELED = 5


# ---------------------------------------------------------------------------------- progress
class ProgressBar:
    """One line per task: redrawn in place on a terminal, else printed every 10 % / 2 s."""

    def __init__(self, label: str, stream: TextIO, *, enabled: bool = True, width: int = 30) -> None:
        self.label, self.stream, self.enabled, self.width = label, stream, enabled, width
        self.tty = bool(getattr(stream, "isatty", lambda: False)())
        self._last_step = -1
        self._last_time = -math.inf
        self._drawn = False

    def update(self, fraction: float, text: str) -> None:
        if not self.enabled:
            return
        f = min(max(fraction if math.isfinite(fraction) else 0.0, 0.0), 1.0)
        n = int(round(f * self.width))
        line = f"{self.label:<9} [{'#' * n}{'.' * (self.width - n)}] {100 * f:3.0f} %  {text}"
        now = time.monotonic()
        step = int(f * 10)
        if self.tty:
            self.stream.write("\r" + line[:160].ljust(100))
            self._drawn = True
        elif step != self._last_step or now - self._last_time >= 2.0:
            self.stream.write(line + "\n")
        else:
            return
        self._last_step, self._last_time = step, now
        self.stream.flush()

    def done(self, text: str) -> None:
        if self._drawn:
            self.stream.write("\n")
            self._drawn = False
        self.stream.write(f"{self.label}: {text}\n")
        self.stream.flush()


# ---------------------------------------------------------------------------------- outcomes
@dataclass
class PlanOutcome:
    code: int
    message: str
    trajectory: Any = None
    duration: float = 0.0
    interrupted: bool = False
    timed_out: bool = False
    path: list[list[float]] | None = None       # the smoothed path's platform centres [m]
    scene_version: int = 0                      # the planning scene version the plan used
    start: list[float] | None = None            # the pose it was planned from
    sent_at: float = math.nan                   # time.monotonic() of the request, of its answer
    answered_at: float = math.nan
    during_stop: bool = False                   # sent during a stop, from the predicted rest pose

    @property
    def ok(self) -> bool:
        return self.code == 0 and not self.interrupted


@dataclass
class ExecOutcome:
    code: int
    text: str
    final_pose: list[float] | None = None
    stop_duration: float = 0.0
    progress: float = 0.0
    interrupted: bool = False
    timed_out: bool = False
    stop_seen_at: float = math.nan              # time.monotonic(): the first feedback of a SCENE_CHANGED stop
    result_at: float = math.nan                 # the result received (the platform at rest)
    first_feedback_at: float = math.nan         # the first feedback (the trajectory executing)
    early_plan: "PendingPlan | None" = None     # --replan: the plan sent during the stop


@dataclass(frozen=True)
class StopNotice:
    """What a STOPPING feedback says about the stop under way (FollowCableTrajectory feedback)."""

    reason: str                                  # "SCENE_CHANGED: ...", "CANCELED: ...", ...
    rest_pose: list[float]                       # predicted rest pose, projected to x, y, z, yaw
    remaining: float                             # time until rest [s, sim time]
    scene_version: int

    @property
    def scene_changed(self) -> bool:
        return self.reason.startswith("SCENE_CHANGED")


def yaw_pose(pose: Any) -> list[float]:
    """geometry_msgs/Pose -> [x, y, z, 0, 0, sin(yaw/2), cos(yaw/2)]: projected to x, y, z and yaw
    (the planner plans in yaw)."""
    q, p = pose.orientation, pose.position
    return yaw_pose_list([p.x, p.y, p.z, q.x, q.y, q.z, q.w])


def stop_notice(feedback: Any) -> StopNotice | None:
    """The stop announced by a FollowCableTrajectory feedback, or None (not stopping, or a
    controller that does not announce its stops)."""
    reason = str(getattr(feedback, "stop_reason", "") or "")
    if getattr(feedback, "state", "") != "STOPPING" or not reason:
        return None
    q = feedback.stop_pose.orientation
    if not all(math.isfinite(v) for v in (q.x, q.y, q.z, q.w)) or (q.x, q.y, q.z, q.w) == (0.0, 0.0, 0.0, 0.0):
        return None
    return StopNotice(reason, yaw_pose(feedback.stop_pose), float(feedback.stop_remaining),
                      int(feedback.stop_scene_version))


def yaw_of(pose: list[float]) -> float:
    """Yaw [rad] of a pose [x, y, z, qx, qy, qz, qw]."""
    qx, qy, qz, qw = pose[3:7]
    return math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))


def rest_mismatch(planned_start: list[float], measured: list[float], *,
                  position_tolerance: float = REST_POSITION_TOLERANCE,
                  yaw_tolerance: float = REST_YAW_TOLERANCE) -> str:
    """"" when the measured rest pose is within the tolerances of the start a plan was made
    from, else why not (platform-centre distance [m] and yaw difference [rad])."""
    d = math.dist(planned_start[:3], measured[:3])
    dyaw = abs(math.remainder(yaw_of(measured) - yaw_of(planned_start), math.tau))
    if not (math.isfinite(d) and math.isfinite(dyaw)):
        return "the rest pose is not finite"
    if d > position_tolerance or dyaw > yaw_tolerance:
        return (f"the platform came to rest {d * 1e3:.1f} mm / {dyaw * 1e3:.1f} mrad from the predicted pose "
                f"(tolerance {position_tolerance * 1e3:.1f} mm / {yaw_tolerance * 1e3:.1f} mrad)")
    return ""


class PendingGoal:
    """An action goal in flight (sent → accepted → result), advanced by the session's spinning:
    several can be in flight at once (the execution and the plan sent during its stop)."""

    def __init__(self, client: Any, goal: Any, on_feedback: Callable[[Any], None] | None) -> None:
        self.sent = client.send_goal_async(goal, feedback_callback=on_feedback)
        self.sent_at = time.monotonic()
        self.handle: Any = None
        self.result_future: Any = None
        self.cancel_requested = False
        self.answered_at = math.nan                   # time.monotonic() when the answer was first seen

    @property
    def accepted(self) -> bool:
        return self.handle is not None and bool(self.handle.accepted)

    @property
    def sent_done(self) -> bool:
        if self.handle is None and self.sent.done():
            self.handle = self.sent.result()
            if self.handle is not None and self.handle.accepted:
                self.result_future = self.handle.get_result_async()
                if self.cancel_requested:
                    self.handle.cancel_goal_async()
        return self.handle is not None or self.sent.done()

    @property
    def done(self) -> bool:
        """Answered: refused, or its result is in."""
        if not self.sent_done:
            return False
        done = not self.accepted or bool(self.result_future.done())
        if done and not math.isfinite(self.answered_at):
            self.answered_at = time.monotonic()
        return done

    def cancel(self) -> None:
        """Ask the server to cancel (now, or as soon as the goal is accepted)."""
        if self.cancel_requested:
            return
        self.cancel_requested = True
        if self.accepted and not self.result_future.done():
            self.handle.cancel_goal_async()

    def result(self) -> Any:
        """The result response (``.status``, ``.result``), or None (refused or not answered)."""
        if not self.done or not self.accepted:
            return None
        return self.result_future.result()


class PendingPlan:
    """A ComputePath goal in flight (:meth:`Session.plan_async`) and the pose it plans from."""

    def __init__(self, pending: PendingGoal, start: list[float], bar: ProgressBar, *, during_stop: bool,
                 stop_scene_version: int = 0) -> None:
        self.pending, self.start, self.bar, self.during_stop = pending, start, bar, during_stop
        self.stop_scene_version = stop_scene_version    # the scene version that stopped the run (during_stop)

    @property
    def done(self) -> bool:
        return self.pending.done


class InterruptFlag(Protocol):
    """What :class:`Session` polls: ``set`` once the user asked to stop."""

    @property
    def set(self) -> bool: ...


class Interrupted:
    """SIGINT/SIGTERM counter (the first one cancels, the second exits)."""

    def __init__(self) -> None:
        self.count = 0

    def __call__(self, signum: int, _frame: Any) -> None:
        self.count += 1
        if self.count >= 2:
            os._exit(EXIT_INTERRUPTED)

    @property
    def set(self) -> bool:
        return self.count > 0


# ---------------------------------------------------------------------------------- session
class Session:
    """rclpy node, the two action clients and the platform-pose subscription."""

    def __init__(self, args: argparse.Namespace, interrupted: InterruptFlag, out: TextIO) -> None:
        import rclpy
        from rclpy.action import ActionClient
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from geometry_msgs.msg import PoseStamped

        from cdpr_interfaces.action import ComputePath, FollowCableTrajectory

        self.rclpy = rclpy
        self.args, self.interrupted, self.out = args, interrupted, out
        self.node = rclpy.create_node("cdpr_go")
        self.ComputePath, self.Follow = ComputePath, FollowCableTrajectory
        self.plan_client = ActionClient(self.node, ComputePath, "/cdpr/compute_path")
        self.exec_client = ActionClient(self.node, FollowCableTrajectory, "/cdpr/follow_cable_trajectory")
        self.pose: Any = None
        self.node.create_subscription(PoseStamped, "/cdpr/platform_pose", self._on_pose,
                                      QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE))
        self.deadline = time.monotonic() + float(args.timeout)
        # goals in flight besides the one waited for: advanced by spin_until, canceled with it on Ctrl-C
        self.side_goals: list[PendingGoal] = []

    def _on_pose(self, msg: Any) -> None:
        self.pose = msg.pose

    def spin_until(self, done: Callable[[], bool], timeout: float, *, interruptible: bool = True) -> bool:
        end = time.monotonic() + timeout
        while not done():
            if (interruptible and self.interrupted.set) or time.monotonic() > end:
                return False
            self.rclpy.spin_once(self.node, timeout_sec=0.05)
            for g in self.side_goals:
                g.done       # noqa: B018 - advances it: asks for its result once accepted, notes when it came
        return True

    def wait_for_servers(self) -> str:
        """"" when both servers and the platform pose are there, else what is missing."""
        t = float(self.args.server_timeout)
        ok = self.spin_until(lambda: self.plan_client.server_is_ready() and self.exec_client.server_is_ready()
                             and self.pose is not None, t)
        if ok:
            return ""
        missing = [name for name, there in (("/cdpr/compute_path (planner_node)", self.plan_client.server_is_ready()),
                                            ("/cdpr/follow_cable_trajectory (controller_node)",
                                             self.exec_client.server_is_ready()),
                                            ("/cdpr/platform_pose (controller_node)", self.pose is not None))
                   if not there]
        return ", ".join(missing)

    def measured_pose(self) -> list[float] | None:
        """The platform's pose now, projected to x, y, z and yaw (the planner plans in yaw);
        None when no pose comes within the server timeout."""
        self.pose = None
        if not self.spin_until(lambda: self.pose is not None, float(self.args.server_timeout)):
            return None
        return yaw_pose(self.pose)

    # ------------------------------------------------------------------ plan
    def _plan_goal(self, start: list[float], goal: list[float] | None, profile: dict[str, Any]) -> Any:
        a = self.args
        g = self.ComputePath.Goal()
        g.start.position.x, g.start.position.y, g.start.position.z = start[:3]
        g.start.orientation.x, g.start.orientation.y, g.start.orientation.z, g.start.orientation.w = start[3:]
        if goal is not None:
            g.goal.position.x, g.goal.position.y, g.goal.position.z = goal[:3]
            g.goal.orientation.x, g.goal.orientation.y, g.goal.orientation.z, g.goal.orientation.w = goal[3:]
        g.scenario = a.scenario or ""
        g.seed = int(a.seed)
        g.time_limit = float(profile.get("time_limit", a.time_limit))
        g.objective = str(profile.get("objective", a.objective or ""))
        g.anytime = bool(profile.get("anytime", a.anytime))
        return g

    def plan(self, start: list[float], goal: list[float] | None, *, profile: dict[str, Any] | None = None) -> PlanOutcome:
        """Plan from ``start`` to ``goal`` and wait for the answer (``profile``: ComputePath
        settings that replace the command line's, :data:`REPLAN_PROFILES`)."""
        return self.finish_plan(self.plan_async(start, goal, profile=profile))

    def plan_async(self, start: list[float], goal: list[float] | None, *, profile: dict[str, Any] | None = None,
                   during_stop: bool = False, stop_scene_version: int = 0) -> PendingPlan:
        """Send the ComputePath goal and return at once (the session's spinning advances it)."""
        g = self._plan_goal(start, goal, profile or {})
        bar = ProgressBar("planning", self.out, enabled=not self.args.quiet and not during_stop)
        limit = g.time_limit if g.time_limit > 0 else 30.0

        def on_feedback(msg: Any) -> None:
            f = msg.feedback
            best = f"{f.best_cost:.3g}" if math.isfinite(f.best_cost) else "-"
            searching = f.stage in ("check", "search")
            bar.update(min(f.elapsed / limit, 0.95) if searching else 0.95,
                       f"{f.elapsed:5.1f} s  {f.iterations} it  tree {f.tree_size}  solutions {f.solutions_found}  "
                       f"best {best}  ({f.stage})")

        return PendingPlan(PendingGoal(self.plan_client, g, on_feedback), list(start), bar, during_stop=during_stop,
                           stop_scene_version=stop_scene_version)

    def finish_plan(self, pending: PendingPlan) -> PlanOutcome:
        """Wait for ``pending`` (Ctrl-C cancels it) and report its answer."""
        bar = pending.bar
        label = "replanned during the stop: " if pending.during_stop else ""
        result = self._wait_goal(pending.pending)
        if result is None:
            bar.done(label + "no answer (timeout)")
            return PlanOutcome(code=-1, message="no answer from /cdpr/compute_path", timed_out=True,
                               start=pending.start, sent_at=pending.pending.sent_at, during_stop=pending.during_stop)
        status, r, interrupted = result
        outcome = PlanOutcome(code=int(r.error_code), message=str(r.message), trajectory=r.trajectory,
                              duration=float(r.stats.trajectory_duration), interrupted=interrupted,
                              path=[[p.pose.position.x, p.pose.position.y, p.pose.position.z]
                                    for p in r.smoothed_path.poses],
                              scene_version=int(getattr(r.stats, "scene_version", 0)), start=pending.start,
                              sent_at=pending.pending.sent_at, answered_at=pending.pending.answered_at,
                              during_stop=pending.during_stop)
        name = PLAN_CODES.get(outcome.code, str(outcome.code))
        if interrupted:
            bar.done(f"{label}canceled ({name}: {r.message})")
        elif outcome.ok:
            bar.done(f"{label}path of {r.stats.path_length:.2f} m, trajectory {outcome.duration:.2f} s "
                     f"({r.stats.iterations} iterations, {r.stats.total_time:.2f} s, scene v{outcome.scene_version})")
        else:
            bar.done(f"{label}FAILED {name}: {r.message}")
        return outcome

    def cancel_plan(self, pending: PendingPlan) -> None:
        """Cancel a plan no longer wanted and wait (briefly) for the planner to acknowledge it,
        so the next plan does not queue behind it."""
        pending.pending.cancel()
        self.spin_until(lambda: pending.done, CANCEL_WAIT, interruptible=False)

    # ------------------------------------------------------------------ execute
    def execute(self, trajectory: Any, on_progress: Callable[[float], None] | None = None, *,
                replan_goal: list[float] | None = None, replan: bool = False,
                profile: dict[str, Any] | None = None) -> ExecOutcome:
        """Run ``trajectory`` through the action; ``on_progress(fraction)`` at each feedback.
        With ``replan``: as soon as a feedback announces a SCENE_CHANGED stop, send ComputePath
        from the predicted rest pose to ``replan_goal`` (``profile``'s settings) while the stop
        runs: the outcome's ``early_plan`` (finish it with :meth:`replan_after_stop`)."""
        g = self.Follow.Goal(trajectory=trajectory)
        duration = 0.0
        if trajectory.points:
            t = trajectory.points[-1].time_from_start
            duration = t.sec + 1e-9 * t.nanosec
        bar = ProgressBar("executing", self.out, enabled=not self.args.quiet)
        seen: dict[str, Any] = {}

        def on_feedback(msg: Any) -> None:
            f = msg.feedback
            if "first" not in seen:
                seen["first"] = time.monotonic()
            notice = stop_notice(f) if "stop" not in seen else None
            if notice is not None and notice.scene_changed:
                seen["stop"] = time.monotonic()
                if replan and not self.interrupted.set:
                    bar.done(f"stopping ({notice.reason[:160]}); at rest in {notice.remaining:.2f} s at "
                             f"[{notice.rest_pose[0]:.3f}, {notice.rest_pose[1]:.3f}, {notice.rest_pose[2]:.3f}]: "
                             "planning from there now")
                    early = self.plan_async(notice.rest_pose, replan_goal, profile=profile, during_stop=True,
                                            stop_scene_version=notice.scene_version)
                    seen["early"] = early
                    self.side_goals.append(early.pending)
            bar.update(f.progress, f"t {f.progress * duration:5.2f} / {duration:.2f} s  tension "
                                   f"{f.min_tension:.1f}..{f.max_tension:.1f} N  {f.state}")
            if on_progress is not None:
                on_progress(float(f.progress))

        pending = PendingGoal(self.exec_client, g, on_feedback)
        result = self._wait_goal(pending)
        early_plan: PendingPlan | None = seen.get("early")
        if early_plan is not None:
            self.side_goals.remove(early_plan.pending)
        if result is None:
            bar.done("no answer (timeout)")
            if early_plan is not None:
                self.cancel_plan(early_plan)
            return ExecOutcome(code=-100, text="no answer from /cdpr/follow_cable_trajectory", timed_out=True)
        status, r, interrupted = result
        if interrupted and early_plan is not None:
            self.cancel_plan(early_plan)                # Ctrl-C: both goals canceled (already, in _wait_goal)
            r_plan = early_plan.pending.result()
            code = int(r_plan.result.error_code) if r_plan is not None else -1
            canceled = r_plan is not None and (int(r_plan.status) == STATUS_CANCELED or bool(r_plan.result.canceled))
            early_plan.bar.done("during the stop: canceled" if canceled else
                                f"during the stop: answered before the cancel ({PLAN_CODES.get(code, code)})")
            early_plan = None
        p = r.final_pose
        pose = [p.position.x, p.position.y, p.position.z, p.orientation.x, p.orientation.y, p.orientation.z,
                p.orientation.w]
        out = ExecOutcome(code=int(r.error_code), text=str(r.error_string), final_pose=pose,
                          stop_duration=float(r.stop_duration), progress=float(r.progress), interrupted=interrupted,
                          stop_seen_at=seen.get("stop", math.nan), result_at=pending.answered_at,
                          first_feedback_at=seen.get("first", math.nan), early_plan=early_plan)
        name = EXEC_CODES.get(out.code, str(out.code))
        where = f"[{pose[0]:.3f}, {pose[1]:.3f}, {pose[2]:.3f}]"
        if out.code == 0:
            bar.done(f"done, platform at {where}, tensions {r.min_tension:.1f}..{r.max_tension:.1f} N")
        elif interrupted:
            bar.done(f"canceled at {100 * out.progress:.0f} %: {name}, platform at rest at {where} after a "
                     f"{out.stop_duration:.2f} s stop")
        else:
            bar.done(f"FAILED {name}: {r.error_string} (platform at {where})")
        return out

    def _wait_goal(self, pending: PendingGoal) -> tuple[int, Any, bool] | None:
        """Follow ``pending``'s feedback until its result; on Ctrl-C cancel it and every side goal
        in flight (the plan sent during a stop); (status, result, interrupted) or None when no
        answer came within the budget."""
        if not self.spin_until(lambda: pending.sent_done, max(0.0, self.deadline - time.monotonic()),
                               interruptible=False):
            return None
        if not pending.accepted:
            return None
        self.spin_until(lambda: pending.done, max(0.0, self.deadline - time.monotonic()))
        interrupted = self.interrupted.set
        if interrupted:
            others = [g for g in self.side_goals if g is not pending]
            for g in [pending, *others]:
                if not g.done:
                    g.cancel()
            self.spin_until(lambda: all(g.done for g in [pending, *others]), CANCEL_WAIT, interruptible=False)
        out = pending.result()
        if out is None:
            return None
        return int(out.status), out.result, interrupted

    def replan_after_stop(self, ex: ExecOutcome, goal: list[float] | None, *,
                          profile: dict[str, Any] | None = None) -> PlanOutcome:
        """After a SCENE_CHANGED result: the plan sent during the stop when it started within the
        tolerances of the measured rest pose (the result's ``final_pose``) and in the scene that
        stopped the run (or a later one); else (none sent, or off) cancel it and plan again from
        the measured pose."""
        early = ex.early_plan
        measured = yaw_pose_list(ex.final_pose) if ex.final_pose is not None else None
        if measured is None:
            measured = self.measured_pose()
        if early is not None:
            why = "" if measured is None else rest_mismatch(early.start, measured)
            if not why:
                plan = self.finish_plan(early)
                stopped_by = early.stop_scene_version
                if plan.interrupted or plan.timed_out or plan.scene_version >= stopped_by:
                    return plan
                why = (f"the plan sent during the stop used scene v{plan.scene_version}, older than the "
                       f"v{stopped_by} that stopped the run")
            else:
                self.cancel_plan(early)
            print(f"cdpr-go: {why}: planning again from the measured pose", file=self.out, flush=True)
        if measured is None:
            return PlanOutcome(code=-1, message="no /cdpr/platform_pose", timed_out=True)
        return self.plan(measured, goal, profile=profile)

    def close(self) -> None:
        try:
            self.node.destroy_node()
        except Exception:  # noqa: BLE001 - exiting anyway
            pass


# ---------------------------------------------------------------------------------- main flow
def yaw_pose_list(pose: list[float]) -> list[float]:
    """[x, y, z, qx, qy, qz, qw] projected to x, y, z and yaw."""
    yaw = yaw_of(pose)
    return [float(pose[0]), float(pose[1]), float(pose[2]), 0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)]


def resolve_goal(args: argparse.Namespace) -> tuple[list[float] | None, str]:
    """(goal pose or None = the scenario's goal, description); ValueError for a bad one."""
    if args.goal:
        if args.goal not in NAMED_GOALS:
            raise ValueError(f"unknown named goal {args.goal!r}; expected one of {', '.join(NAMED_GOALS)}")
        from cdpr_model.errors import CdprError
        from cdpr_model.scenario import parse_scenario, read_scenario, scenario_file
        name = args.scenario or "icra2021"
        try:
            path = scenario_file(name)
            pose = parse_scenario(read_scenario(path), str(path))[args.goal]
        except CdprError as exc:
            raise ValueError(str(exc)) from None
        if pose is None:
            raise ValueError(f"scenario {name!r} has no {args.goal} pose")
        return [float(v) for v in pose], f"the {args.goal} of scenario {name} {[round(float(v), 3) for v in pose[:3]]}"
    values = args.position
    if len(values) not in (3, 4):
        raise ValueError("give X Y Z [YAW] or --goal NAME")
    x, y, z = values[:3]
    yaw = values[3] if len(values) == 4 else 0.0
    if not all(math.isfinite(v) for v in values):
        raise ValueError(f"the goal must be finite numbers, got {values}")
    return [x, y, z, 0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)], f"[{x:g}, {y:g}, {z:g}] yaw {yaw:g} rad"


def go(args: argparse.Namespace, out: TextIO = sys.stdout, *, max_replans: int | None = None) -> int:
    """measure → plan → execute, again after each SCENE_CHANGED while replans are left
    (``max_replans``; None: ``args.max_replans`` with ``args.replan``, else 0)."""
    import rclpy

    if max_replans is None:
        max_replans = int(getattr(args, "max_replans", DEFAULT_MAX_REPLANS)) if getattr(args, "replan", False) else 0
    from rclpy.signals import SignalHandlerOptions

    try:
        goal, what = resolve_goal(args)
    except ValueError as exc:
        print(f"cdpr-go: error: {exc}", file=sys.stderr)
        return EXIT_BAD_ARGUMENTS
    interrupted = Interrupted()
    signal.signal(signal.SIGINT, interrupted)
    signal.signal(signal.SIGTERM, interrupted)
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    session = Session(args, interrupted, out)
    try:
        missing = session.wait_for_servers()
        if interrupted.set:
            return EXIT_INTERRUPTED
        if missing:
            print(f"cdpr-go: no answer from {missing} within {args.server_timeout:g} s: is the suite running "
                  f"(bringup) on ROS_DOMAIN_ID={os.environ.get('ROS_DOMAIN_ID', '0')}?", file=sys.stderr)
            return EXIT_NO_SERVER
        replans = 0
        profile = REPLAN_PROFILES[str(getattr(args, "replan_profile", DEFAULT_REPLAN_PROFILE))]
        start = session.measured_pose()
        if start is None:
            if interrupted.set:
                return EXIT_INTERRUPTED
            print("cdpr-go: no /cdpr/platform_pose any more: is controller_node running?", file=sys.stderr)
            return EXIT_NO_SERVER
        print(f"cdpr-go: from [{start[0]:.3f}, {start[1]:.3f}, {start[2]:.3f}] to {what}", file=out, flush=True)
        plan = session.plan(start, goal)
        while True:
            if plan.interrupted:
                return EXIT_INTERRUPTED
            if plan.timed_out:
                return EXIT_NO_SERVER
            if not plan.ok:
                if replans:
                    print(f"cdpr-go: replan {replans}: no path in the changed scene "
                          f"({PLAN_CODES.get(plan.code, plan.code)}: {plan.message})", file=sys.stderr)
                    return EXIT_REPLAN_NO_PATH
                return EXIT_PLAN_FAILED
            if args.plan_only:
                return EXIT_OK
            ex = session.execute(plan.trajectory, replan=replans < max_replans, replan_goal=goal, profile=profile)
            if ex.interrupted:
                return EXIT_INTERRUPTED
            if ex.timed_out:
                return EXIT_NO_SERVER
            if ex.early_plan is not None and ex.code != SCENE_CHANGED:
                session.cancel_plan(ex.early_plan)          # the stop ended otherwise (a fault): not wanted
            if ex.code == SCENE_CHANGED and max_replans > 0:
                if replans >= max_replans:
                    print(f"cdpr-go: SCENE_CHANGED again after {replans} replans (--max-replans {max_replans}): "
                          "giving up", file=sys.stderr)
                    return EXIT_REPLANS_EXHAUSTED
                replans += 1
                print(f"cdpr-go: replan {replans}/{max_replans} after SCENE_CHANGED: {ex.text}", file=out, flush=True)
                plan = session.replan_after_stop(ex, goal, profile=profile)
                if plan.ok and plan.start is not None:
                    s0 = plan.start
                    when = (f"sent during the stop, answered {plan.answered_at - ex.result_at:+.2f} s from the rest"
                            if plan.during_stop else "from the measured pose")
                    print(f"cdpr-go: replan {replans}: from [{s0[0]:.3f}, {s0[1]:.3f}, {s0[2]:.3f}] to {what} "
                          f"({when}, scene v{plan.scene_version})", file=out, flush=True)
                continue
            return EXIT_OK if ex.code == 0 else EXIT_EXECUTION_FAILED
    finally:
        session.close()
        rclpy.try_shutdown()


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="cdpr-go", description="Plan to a goal (/cdpr/compute_path) and execute it "
        "(/cdpr/follow_cable_trajectory). Ctrl-C cancels (the platform is brought to rest).",
        epilog="exit codes: " + "; ".join(f"{k} {v}" for k, v in EXIT_CODES.items()))
    ap.add_argument("position", nargs="*", type=float, metavar="X Y Z [YAW]",
                    help="goal of the platform centre [m] and yaw [rad]")
    ap.add_argument("--goal", default=None, metavar="NAME", help=f"a named goal of the scenario: {', '.join(NAMED_GOALS)}")
    ap.add_argument("--scenario", default="", help="planning scenario (default: the planner's; icra2021 for --goal)")
    ap.add_argument("--seed", type=int, default=0, help="planner seed (0 = random)")
    ap.add_argument("--time-limit", type=float, default=0.0, help="planning time limit [s] (0 = the planner's)")
    ap.add_argument("--anytime", action="store_true", help="keep improving the path until the time limit")
    ap.add_argument("--objective", default="", help="combined | capacity | dexterity | length")
    ap.add_argument("--plan-only", action="store_true", help="plan, print, do not execute")
    ap.add_argument("--server-timeout", type=float, default=15.0, help="wait for the servers and the pose [s]")
    ap.add_argument("--timeout", type=float, default=900.0, help="planning + execution budget [s]")
    ap.add_argument("--quiet", action="store_true", help="no progress bars")
    ap.add_argument("--replan", action="store_true",
                    help="after a SCENE_CHANGED stop, plan again from the measured pose in the new scene")
    ap.add_argument("--max-replans", type=int, default=DEFAULT_MAX_REPLANS, metavar="N",
                    help=f"with --replan: at most N replans (default {DEFAULT_MAX_REPLANS})")
    ap.add_argument("--replan-profile", choices=sorted(REPLAN_PROFILES), default=DEFAULT_REPLAN_PROFILE,
                    help="with --replan: the replans' planner settings: fast = shortest path, no path optimizer; "
                         f"same = the first plan's (default {DEFAULT_REPLAN_PROFILE})")
    return ap


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)             # bad arguments: exit 2 (argparse)
    if args.goal and args.position:
        print("cdpr-go: error: give X Y Z [YAW] or --goal NAME, not both", file=sys.stderr)
        return EXIT_BAD_ARGUMENTS
    if not args.goal and len(args.position) not in (3, 4):
        parser().print_usage(sys.stderr)
        print("cdpr-go: error: give X Y Z [YAW] or --goal NAME", file=sys.stderr)
        return EXIT_BAD_ARGUMENTS
    if args.max_replans < 0:
        print(f"cdpr-go: error: --max-replans must be >= 0, got {args.max_replans}", file=sys.stderr)
        return EXIT_BAD_ARGUMENTS
    for name in ("server_timeout", "timeout", "time_limit"):
        v = getattr(args, name)
        if not (math.isfinite(v) and v >= 0):
            print(f"cdpr-go: error: --{name.replace('_', '-')} must be >= 0, got {v}", file=sys.stderr)
            return EXIT_BAD_ARGUMENTS
    return go(args)


if __name__ == "__main__":
    sys.exit(main())
