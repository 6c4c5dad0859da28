"""controller_node: the simulated experiment as a ROS 2 node (thin adapter over
:class:`cdpr_controller_sim.ControllerSimulation`).

Inputs, both feeding ONE intake (:mod:`.intake`: a FIFO taken in order by one worker thread):

* the action ``/cdpr/follow_cable_trajectory`` (``cdpr_interfaces/action/FollowCableTrajectory``:
  control_msgs/FollowJointTrajectory's semantics — tolerances, goal_time_tolerance, feedback
  at ``feedback_rate``, result codes, cancel = a decelerating stop);
* the topic ``/cdpr/cable_trajectory`` (trajectory_msgs/JointTrajectory, reliable +
  transient-local, keep-last 32: a trajectory published before the node started is still
  received), subscribed raw so that an oversized message is refused from its header before it
  is deserialized.

Goal policy: a trajectory (from either input) taken while another one runs, or while a stop is
under way, is refused ``BUSY`` and the running one goes on; the first one of a burst runs. An
action goal refused so ends with INVALID_GOAL and the reason in ``error_string``. Every refusal
is logged and counted in ``ControllerStatus.trajectories_refused`` with the text in
``last_refusal`` (``BUSY``, ``STALE_TRAJECTORY``, ``MALFORMED_TRAJECTORY: <reason>: <detail>``).

Publishes ``/cdpr/joint_states`` (sensor_msgs/JointState: encoder cable length as position [m],
its rate as velocity [m/s], tension as effort [N]), ``/cdpr/platform_pose``
(geometry_msgs/PoseStamped, frame ``cdpr_base``), ``/cdpr/controller_status``
(cdpr_interfaces/ControllerStatus, at ``status_rate`` and once more at the end of a run with
the executed-vs-planned comparison), ``/diagnostics`` and ``/clock`` (sim time), and on
``/cdpr/cable_trajectory`` the trajectory of an action goal when it starts (so that viz, the
recorder and the review see what runs, as with the planner's service; the intake recognizes
that echo — the same message, once — and ignores it).

Scene watch (docs/controller.md#scene-watch): ``/cdpr/planning_scene`` (model_node's scene,
transient-local) replaces the collision monitor's scene (:meth:`VersionedScene.adopt`: unchanged
obstacles keep their bodies). While a trajectory runs, each change is checked against the
*remaining* planned poses (:func:`.scene_watch.check_remaining`, the compiled swept checks on the
changed obstacles only); if they are no longer valid the run stops (the decelerating stop, or the
harder one of :func:`.scene_watch.choose_stop` when contact would come first) and ends with
SCENE_CHANGED — the action's ``error_string`` and the status's ``last_scene_stop`` say which
obstacle and where. The stop is announced at once in a STOPPING feedback (``stop_pose``: where the
platform will come to rest, ``stop_remaining``, ``stop_reason``, ``stop_scene_version``; repeated
in every feedback of the stop) so a client can plan from the rest pose while the platform
decelerates (docs/interfaces.md "Planning during the stop"). The log line of each change gives
the decision's wall and CPU time and how long before the callback model_node published it (the DDS
source timestamp). A scene of another scenario or robot than the node's is ignored (logged).

The simulation runs in its own thread, paced at ``real_time_factor`` simulated seconds per
wall second (0 = as fast as possible); stamps are simulated time. While no trajectory runs
the platform holds the scenario's start pose (or where the last run came to rest). Every
parameter has a type and a range and is validated on set (:mod:`.parameters`; the read-only
ones are refused at run time). An unexpected exception in a callback or in the simulation
loop is logged and becomes an ``INTERNAL_ERROR`` fault (the platform is brought to rest); the
node keeps running. Ctrl-C / SIGTERM (also repeated, as under ``ros2 launch``) ends the
simulation thread, drains the publishers and exits with code 0
(:func:`cdpr_model.node_main.run_node`).
"""
from __future__ import annotations

import math
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import rclpy
from builtin_interfaces.msg import Duration as DurationMsg
from builtin_interfaces.msg import Time as TimeMsg
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Pose, PoseStamped
from rcl_interfaces.msg import SetParametersResult
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rclpy.task import Future
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from cdpr_interfaces.action import FollowCableTrajectory
from cdpr_interfaces.msg import ControllerStatus, PlanningScene
from cdpr_model import pose_from_xyz_yaw
from cdpr_model.errors import CdprError
from cdpr_model.node_main import run_node
from cdpr_model.node_params import descriptor
from cdpr_model.paths import config_path

from . import stepjit
from .config import ControllerConfig, parameters_from_document
from .execution import (GoalRefused, GoalTolerances, JointTolerance, ResultCode, Supervisor, Tolerances,
                        refusal_code, resolve_tolerances)
from .experiment import (STATE_FAULTED, STATE_RUNNING, STATE_STOPPED, STATE_STOPPING, STATE_SUCCEEDED,
                         ControllerSimulation, ExperimentResult, PathComparison)
from .faults import TrajectoryError
from .intake import (BUSY, INTAKE_LIMIT, STALE_TRAJECTORY, Intake, IntakeItem, build_trajectory, cdr_point_count,
                     trajectory_arrays)
from .parameters import BY_NAME, SPECS, config_problem, defaults, problem
from .scene_watch import SceneVerdict, check_remaining, choose_stop, warm_up

DEFAULT_START = (1.8, 0.4, 0.1)

__all__ = ["BUSY", "STALE_TRAJECTORY", "ControllerNode", "main"]


def _file_defaults() -> dict[str, Any]:
    import yaml
    try:
        path = config_path("controller.yaml")
        return parameters_from_document(yaml.safe_load(Path(path).read_text()), "controller_node", str(path))
    except Exception:  # noqa: BLE001 - a missing file leaves the built-in defaults
        return {}


def _stamp(t: float) -> TimeMsg:
    sec = int(math.floor(t))
    return TimeMsg(sec=sec, nanosec=min(int(round((t - sec) * 1e9)), 999_999_999))


def _seconds(d: DurationMsg) -> float:
    return float(d.sec) + 1e-9 * float(d.nanosec)


def _pose_msg(p: np.ndarray) -> Pose:
    msg = Pose()
    msg.position.x, msg.position.y, msg.position.z = (float(v) for v in p[:3])
    msg.orientation.x, msg.orientation.y, msg.orientation.z, msg.orientation.w = (float(v) for v in p[3:])
    return msg


@dataclass
class Outcome:
    """How a trajectory ended (the action's result; for the topic, what the status said)."""

    code: ResultCode
    text: str
    progress: float = 0.0
    min_tension: float = math.nan
    max_tension: float = math.nan
    stop_duration: float = 0.0
    final_pose: np.ndarray | None = None


@dataclass
class _Goal:
    """An accepted action goal: its handle and the future its execute callback awaits."""

    handle: Any
    future: Future
    cancel_requested: bool = False

    def resolve(self, outcome: Outcome) -> None:
        if not self.future.done():
            self.future.set_result(outcome)


@dataclass
class _Run:
    """The trajectory being executed (from either input) and how it is to end."""

    item: IntakeItem
    supervisor: Supervisor | None
    decided: tuple[ResultCode, str] | None = None      # the outcome, once known (delivered at rest)
    stop_request: tuple[ResultCode, str] | None = None  # a cancel or a scene change, from other threads
    chunks: int = 0
    last_rates: np.ndarray | None = None
    last_t: float = math.nan
    goal: _Goal | None = field(default=None)
    stop_scene_version: int = 0                        # the scene version of a SCENE_CHANGED stop


class ControllerNode(Node):
    def __init__(self) -> None:
        super().__init__("controller_node")
        self._start_ns = time.time_ns()       # DDS source timestamps are wall-clock ns
        self._declare_parameters(defaults(_file_defaults()))
        params = {s.name: self.get_parameter(s.name).value for s in SPECS}
        for name, value in params.items():
            why = problem(name, value)
            if why:
                raise CdprError(f"parameter {why}", code="BAD_PARAMETER")
        why = config_problem(params)
        if why:
            raise CdprError(why, code="BAD_PARAMETER")
        self.config = ControllerConfig.from_parameters(params, source="controller_node parameters")
        from cdpr_model.robot_files import load_robot, require_spatial
        self.robot = require_spatial(load_robot(str(params.get("robot_file") or "")), "controller_node")
        self.scenario_name = str(params.get("scenario") or "icra2021")
        self.scene = self._load_scene(self.scenario_name)
        start = getattr(self.scene, "start", None)
        self.start_pose = np.asarray(start, dtype=np.float64) if start is not None else \
            pose_from_xyz_yaw(np.array(DEFAULT_START), 0.0)
        # the compiled 1 kHz step (stepjit.py): compiled, or loaded from numba's cache, before "ready"
        self.step_warmup_seconds = stepjit.warm_up()
        self.sim = ControllerSimulation(self.robot, self.scene, self.config)
        self.sim.hold(self.start_pose)
        self.names = list(self.robot.cable_names)
        self.dt = self.config.prototype.dt
        self.chunk_steps = max(1, int(round(1.0 / (float(params["joint_state_rate"]) * self.dt))))
        self.status_every = max(1, int(round(1.0 / (float(params["status_rate"]) * self.dt))))
        self.clock_every = max(1, int(round(1.0 / (float(params["clock_rate"]) * self.dt))))
        self.sim_clock_steps = 0               # total steps since the node started
        self._apply_node_parameters(params)
        self._lock = threading.RLock()   # status publishing re-enters from the sim thread
        self._stop = threading.Event()
        self._reported = True
        self._run_serial = 0                   # runs finished (a deferred comparison belongs to one)
        self._final_comparison: PathComparison | None = None
        self.refused = 0
        self.last_refusal = ""
        self._loop_errors = 0
        self._reanchor = False
        self.intake = Intake(INTAKE_LIMIT)
        self._active: _Run | None = None
        self._goals: dict[bytes, _Goal] = {}
        self.scene_version = 0                 # 0 = the scenario file (no scene owner seen)
        self.last_scene_stop = ""
        self.scene_events: list[dict[str, Any]] = []   # every adopted change (tests, bench)
        self._vscene: Any = None
        self._msg_cache: dict[str, Any] = {}   # obstacle messages already parsed (scene_msgs)
        if self.scene is not None:
            from cdpr_model.scene_ops import VersionedScene
            self._vscene = VersionedScene(self.scene, version=0)
            warm_up(self.scene)       # the scene watch's compiled checks, loaded now, not at the first change

        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL, history=HistoryPolicy.KEEP_LAST)
        # The intake keeps a burst (a depth of 1 let a second message replace the first one
        # before it was taken: issue 26 item 4).
        intake_qos = QoSProfile(depth=INTAKE_LIMIT, reliability=ReliabilityPolicy.RELIABLE,
                                durability=DurabilityPolicy.TRANSIENT_LOCAL, history=HistoryPolicy.KEEP_LAST)
        # Reliable with a deep history: a reliable writer's keep-last history is also its resend
        # buffer, so with depth 10 a subscriber that stalls for 20 ms at real_time_factor 0
        # (600 messages/s) loses messages for good.
        stream = QoSProfile(depth=int(params.get("stream_depth", 2000)), history=HistoryPolicy.KEEP_LAST,
                            reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
        self.pub_joints = self.create_publisher(JointState, "/cdpr/joint_states", stream)
        self.pub_pose = self.create_publisher(PoseStamped, "/cdpr/platform_pose", stream)
        self.pub_status = self.create_publisher(ControllerStatus, "/cdpr/controller_status", latched)
        # an action goal's trajectory is republished on the topic when it starts (for viz, the
        # recorder and the review, as the planner's service publishes it); the intake ignores that echo
        self.pub_traj = self.create_publisher(JointTrajectory, "/cdpr/cable_trajectory", latched)
        self._echo: JointTrajectory | None = None
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.pub_clock = self.create_publisher(Clock, "/clock", stream)
        self.create_subscription(JointTrajectory, "/cdpr/cable_trajectory", self._on_trajectory,  # type: ignore[arg-type]
                                 intake_qos, raw=True)   # rclpy passes (bytes, message info) to a 2-argument callback
        self.create_subscription(PlanningScene, "/cdpr/planning_scene", self._on_planning_scene,  # type: ignore[arg-type]
                                 latched)    # 2 arguments: rclpy passes (message, message info)
        self._action = ActionServer(self, FollowCableTrajectory, "/cdpr/follow_cable_trajectory",
                                    execute_callback=self._execute_goal, goal_callback=self._on_goal,
                                    cancel_callback=self._on_cancel)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._after_set_parameters)
        self._worker = threading.Thread(target=self._intake_loop, name="cdpr_intake", daemon=True)
        self._worker.start()
        self._thread = threading.Thread(target=self._loop, name="cdpr_sim", daemon=True)
        self._thread.start()
        self.get_logger().info(
            f"holding {self.start_pose[:3].round(3).tolist()} (scene: {getattr(self.scene, 'name', 'none')}), "
            f"{1.0 / self.dt:.0f} Hz, real_time_factor {self.rtf:g}, winch/cable/PID constants x"
            f"{self.config.scale_factor(self.robot):.4g} for t_max {self.robot.t_max:g} N, "
            f"{self.sim.step_backend} step (warm-up {self.step_warmup_seconds:.2f} s)")
        print("controller_node ready", flush=True)

    # ------------------------------------------------------------------ parameters
    def _declare_parameters(self, values: dict[str, Any]) -> None:
        for spec in SPECS:
            value = values.get(spec.name)
            if value is not None:
                self.declare_parameter(spec.name, value, descriptor(spec))

    def _apply_node_parameters(self, p: dict[str, Any]) -> None:
        """The node's own settings (the simulation's are in self.config)."""
        m = len(self.names)
        self.rtf = float(p["real_time_factor"])
        self.frame_id = str(p["frame_id"])
        self.execute_latched = bool(p["execute_latched_trajectory"])
        self.max_points = int(p["max_trajectory_points"])
        self.feedback_every = max(1, int(round(1.0 / (float(p["feedback_rate"]) * self.dt * self.chunk_steps))))
        self.default_tolerances = GoalTolerances(
            path=Tolerances.uniform(m, p["path_position_tolerance"], p["path_velocity_tolerance"],
                                    p["path_acceleration_tolerance"]),
            goal=Tolerances.uniform(m, p["goal_position_tolerance"], p["goal_velocity_tolerance"],
                                    p["goal_acceleration_tolerance"]),
            goal_time=float(p["goal_time_tolerance"]))

    def _on_set_parameters(self, params: list) -> SetParametersResult:
        """Validate a set as a whole (rclpy has checked type, range and read-only already)."""
        try:
            new = {p.name: p.value for p in params}
            for name, value in new.items():
                spec = BY_NAME.get(name)
                if spec is None:
                    continue                     # rclpy's own (use_sim_time)
                if not spec.live:
                    return SetParametersResult(successful=False, reason=f"'{name}' is read-only (read at start)")
                why = problem(name, value)
                if why:
                    return SetParametersResult(successful=False, reason=why)
            merged = {s.name: self.get_parameter(s.name).value for s in SPECS}
            merged.update({k: v for k, v in new.items() if k in BY_NAME})
            why = config_problem(merged)
            if why:
                return SetParametersResult(successful=False, reason=why)
            return SetParametersResult(successful=True)
        except Exception as exc:  # noqa: BLE001 - the callback boundary
            return SetParametersResult(successful=False, reason=f"internal error while validating: {exc}")

    def _after_set_parameters(self, params: list) -> None:
        """Apply an accepted set (live parameters only get here)."""
        try:
            values = {s.name: self.get_parameter(s.name).value for s in SPECS}
            config = ControllerConfig.from_parameters(values, source="controller_node parameters")
            with self._lock:
                self.sim.reconfigure(config)
                self.config = config
                old_rtf = self.rtf
                self._apply_node_parameters(values)
                self._reanchor = self._reanchor or old_rtf != self.rtf
            self.get_logger().info("parameters set: " + ", ".join(f"{p.name}={p.value!r}" for p in params))
        except Exception as exc:  # noqa: BLE001 - the callback boundary
            self._internal(f"applying parameters: {type(exc).__name__}: {exc}")

    def _load_scene(self, name: str) -> Any:
        """The named scenario; ``none`` runs without obstacles and without collision monitoring.

        An unknown name is a configuration error (the node exits with a clear message): a safety
        monitor must not silently switch itself off because of a typo.
        """
        if name.lower() == "none":
            self.get_logger().warning("scenario 'none': no obstacles, no collision monitoring, no clearances")
            return None
        from cdpr_model import Scene
        return Scene.load(name, self.robot)

    # ------------------------------------------------------------------ inputs
    def _on_trajectory(self, data: bytes, info: Any) -> None:
        try:
            stale = ""
            src = info.get("source_timestamp") if isinstance(info, dict) else None
            if src and int(src) < self._start_ns and not self.execute_latched:
                age = (self._start_ns - int(src)) * 1e-9
                stale = (f"{STALE_TRAJECTORY}: published {age:.1f} s before this node started (a latched "
                         f"trajectory of an earlier session); set execute_latched_trajectory to run it")
            item = IntakeItem("topic", data, stale)
            count = cdr_point_count(data)
            if count is not None and count > self.max_points and not stale:
                self._refuse(item, TrajectoryError(f"{count} points, more than max_trajectory_points = "
                                                   f"{self.max_points}", reason="too many points"))
                return
            why = self.intake.put(item)
            if why:
                self._refuse(item, why)
        except Exception as exc:  # noqa: BLE001 - the callback boundary
            self._internal(f"trajectory callback: {type(exc).__name__}: {exc}")

    def _on_goal(self, _goal: Any) -> GoalResponse:
        return GoalResponse.REJECT if self._stop.is_set() else GoalResponse.ACCEPT

    def _on_cancel(self, goal_handle: Any) -> CancelResponse:
        try:
            key = bytes(goal_handle.goal_id.uuid)
            with self._lock:
                goal = self._goals.get(key)
                if goal is None:
                    return CancelResponse.REJECT
                goal.cancel_requested = True
                run = self._active
                if run is not None and run.goal is goal and run.stop_request is None:
                    run.stop_request = (ResultCode.CANCELED, "canceled: the platform was brought to rest")
            return CancelResponse.ACCEPT
        except Exception as exc:  # noqa: BLE001 - the callback boundary
            self._internal(f"cancel callback: {type(exc).__name__}: {exc}")
            return CancelResponse.REJECT

    async def _execute_goal(self, goal_handle: Any) -> Any:
        """Queue the goal's trajectory in the intake and wait (without holding the executor)
        for its outcome: the simulation thread resolves the future once the platform is at rest."""
        result = FollowCableTrajectory.Result()
        key = bytes(goal_handle.goal_id.uuid)
        future = Future(executor=self.executor)
        future.add_done_callback(lambda _f: None)      # scheduling it wakes the executor
        goal = _Goal(goal_handle, future)
        with self._lock:
            self._goals[key] = goal
        try:
            item = IntakeItem("action", goal_handle.request.trajectory, goal=goal)
            why = self.intake.put(item)
            if why:
                self._refuse(item, why)
            outcome: Outcome = await future
        finally:
            with self._lock:
                self._goals.pop(key, None)
        result.error_code = int(outcome.code)
        result.error_string = outcome.text
        result.progress = float(outcome.progress)
        result.min_tension = float(outcome.min_tension)
        result.max_tension = float(outcome.max_tension)
        result.stop_duration = float(outcome.stop_duration)
        if outcome.final_pose is not None:
            result.final_pose = _pose_msg(outcome.final_pose)
        if outcome.code == ResultCode.SUCCESSFUL:
            goal_handle.succeed()
        elif outcome.code == ResultCode.CANCELED and goal_handle.is_cancel_requested:
            goal_handle.canceled()
        else:
            goal_handle.abort()
        return result

    def abort_for_scene_change(self, reason: str, cap: float | None = None) -> bool:
        """End the running trajectory with SCENE_CHANGED (the scene watch): a decelerating stop
        along the remaining path (at most ``cap`` [s] long when given), then the result. False
        when nothing runs. The stop begins now (not at the next chunk) so that it is decided
        within the scene watch's budget."""
        with self._lock:
            run = self._active
            if run is None or run.decided is not None:
                return False
            run.stop_request = (ResultCode.SCENE_CHANGED, f"scene changed: {reason}")
            run.stop_scene_version = int(self.scene_version)
            if self.sim.state == STATE_RUNNING:
                self.sim.stop(cap=cap)
            return True

    # ------------------------------------------------------------------ scene watch
    def _on_planning_scene(self, msg: PlanningScene, info: Any) -> None:
        """Adopt model_node's scene; while a trajectory runs, check its remaining poses against
        what changed and stop with SCENE_CHANGED when they are no longer valid. ``info``: rclpy's
        message info (DDS source / reception timestamps, wall-clock ns: the latency before this
        callback is logged with the decision)."""
        t_recv = time.perf_counter()
        cpu_recv = time.thread_time()
        wall_recv = time.time_ns()
        try:
            if self._vscene is None:
                return                                   # scenario 'none': no collision monitoring
            if msg.scenario and msg.scenario != self.scenario_name:
                self.get_logger().warning(
                    f"/cdpr/planning_scene v{msg.version} is of scenario '{msg.scenario}', this controller "
                    f"monitors '{self.scenario_name}': ignored", throttle_duration_sec=5.0)
                return
            if int(msg.version) == self.scene_version:
                return
            from cdpr_model.scene_msgs import obstacles_from_planning_scene
            # adopting, the check and the stop hold the simulation lock: the simulated time stands
            # still meanwhile (the decision is made, and the stop begins, at the instant the change
            # is seen), and the simulation thread waits without competing for the interpreter (tens
            # of ms, then it catches up with the wall clock)
            with self._lock:
                obstacles = obstacles_from_planning_scene(msg, self._msg_cache)
                changed = self._vscene.adopt(obstacles, int(msg.version))
                scene = self._vscene.scene
                t_adopted = time.perf_counter()
                self.scene = scene
                self.sim.scene = scene                   # the collision monitor's scene from now on
                self.scene_version = int(msg.version)
                run = self._active
                tr = self.sim.trajectory if run is not None and run.decided is None else None
                t_now = float(self.sim.time) if tr is not None else 0.0
                event: dict[str, Any] = {"version": int(msg.version), "changed": list(changed),
                                         "running": tr is not None, "stopped": False,
                                         "adopt_seconds": t_adopted - t_recv,
                                         **_arrival(info, wall_recv)}
                stop_fb: Any = None
                stop_goal: _Goal | None = None
                if tr is not None and changed:
                    verdict = check_remaining(scene, tr.poses, tr.times, changed, t_now)
                    event.update(valid=verdict.valid, check_seconds=verdict.seconds)
                    event["decision_seconds"] = time.perf_counter() - t_recv    # valid or not: decided
                    event["decision_cpu_seconds"] = time.thread_time() - cpu_recv  # this thread's CPU time
                    if not verdict.valid:
                        event.update(self._scene_stop(tr, verdict, t_now))
                        if event.get("stopped"):
                            stop_fb, stop_goal = self._stop_feedback()
                event.setdefault("decision_seconds", time.perf_counter() - t_recv)
                event["stop_begun_seconds"] = time.perf_counter() - t_recv
            if stop_fb is not None and stop_goal is not None:
                try:
                    stop_goal.handle.publish_feedback(stop_fb)   # where and when the platform will rest
                except Exception:  # noqa: BLE001 - a goal that just ended
                    pass
                event["feedback_seconds"] = time.perf_counter() - t_recv
            self.scene_events.append(event)
            before = "" if "published_to_callback_seconds" not in event else \
                f"; published {event['published_to_callback_seconds'] * 1e3:.1f} ms before this callback"
            self.get_logger().info(
                f"scene v{msg.version} adopted (changed: {', '.join(changed) or 'none'})"
                + (f", decided in {event['decision_seconds'] * 1e3:.1f} ms (adopt {event['adopt_seconds'] * 1e3:.1f} ms, "
                   f"check {event.get('check_seconds', 0.0) * 1e3:.1f} ms; CPU "
                f"{event.get('decision_cpu_seconds', 0.0) * 1e3:.1f} ms{before})" if tr is not None else "")
                + (f"; stop begun {event['stop_begun_seconds'] * 1e3:.1f} ms after the change arrived ({event['stop_kind']} "
                   f"stop of {event['stop_duration']:.3f} s)" if event.get("stopped") else ""))
            self._publish_status(final=False)
        except Exception as exc:  # noqa: BLE001 - the callback boundary
            self._internal(f"planning scene callback: {type(exc).__name__}: {exc}")

    def _scene_stop(self, tr: Any, verdict: SceneVerdict, t_now: float) -> dict[str, Any]:
        """Stop the running trajectory for ``verdict`` (the stop :func:`choose_stop` picks)."""
        cfg = self.config
        with self._lock:
            tff = self.sim._current_tff()
        choice = choose_stop(self.robot, tr.times, tr.positions, tr.velocities, tr.accelerations, tr.poses,
                             t_now, verdict.contact_time, stop_time=cfg.stop_time, dt=self.dt, tension_ref=tff,
                             margin=cfg.pid.feedforward_tension_margin, gravity=cfg.pid.gravity_feedforward,
                             inertial=cfg.pid.inertial_feedforward)
        text = verdict.describe(self.scene_version)
        if choice.kind == "hard":
            text += (f"; contact {verdict.contact_time - t_now:.3f} s ahead: a {choice.duration:.3f} s stop instead "
                     f"of the {choice.default_duration:.3f} s decelerating one"
                     + ("" if choice.avoids_contact else " (no stop that short keeps the tensions in bounds)"))
        stopped = self.abort_for_scene_change(text, cap=choice.cap)
        if stopped:
            self.last_scene_stop = f"SCENE_CHANGED: {text}"
            self.get_logger().warning(self.last_scene_stop)
        return {"stopped": stopped, "stop_kind": choice.kind, "stop_duration": choice.duration,
                "contact_time": verdict.contact_time, "t_now": t_now, "obstacle": verdict.obstacle, "text": text}

    # ------------------------------------------------------------------ intake worker
    def _intake_loop(self) -> None:
        while not self._stop.is_set():
            item = self.intake.get(timeout=0.2)
            if item is None:
                continue
            try:
                self._take(item)
            except Exception as exc:  # noqa: BLE001 - the worker's boundary: report, answer, go on
                if self._stop.is_set():
                    return
                self._internal(f"intake: {type(exc).__name__}: {exc}")
                if item.goal is not None:
                    item.goal.resolve(self._outcome(ResultCode.CONTROLLER_FAULT,
                                                    f"INTERNAL_ERROR: {type(exc).__name__}: {exc}"))

    def _busy_text(self) -> str:
        """"" when nothing runs, else the BUSY refusal (call with the lock held)."""
        sim = self.sim
        if self._active is None and sim.state not in (STATE_RUNNING, STATE_STOPPING) and not sim.braking:
            return ""
        what = "a stop is under way" if sim.braking or sim.state == STATE_STOPPING else \
            f"another trajectory is running ({sim.progress:.0%} done)"
        return f"{BUSY}: {what}"

    def _take(self, item: IntakeItem) -> None:
        """Start ``item`` if nothing runs, else refuse it (the intake's policy)."""
        goal = item.goal
        if goal is not None and goal.cancel_requested:
            goal.resolve(self._outcome(ResultCode.CANCELED, "canceled before it started"))
            return
        msg = item.message
        if isinstance(msg, (bytes, bytearray, memoryview)):
            try:
                msg = deserialize_message(bytes(msg), JointTrajectory)
            except Exception as exc:  # noqa: BLE001 - a message rclpy cannot read
                self._refuse(item, TrajectoryError(f"cannot deserialize the message: {exc}", reason="undecodable"))
                return
            if self._echo is not None and msg == self._echo:
                self._echo = None             # our own republication of an action goal's trajectory
                return
        if item.stale:
            self._refuse(item, item.stale)
            return
        with self._lock:
            busy = self._busy_text()
        if busy:
            self._refuse(item, f"{busy}; {len(msg.points)} points ignored")
            return
        tolerances = None
        try:
            if goal is not None:
                req = goal.handle.request
                tolerances = resolve_tolerances(
                    self.default_tolerances, self.names,
                    [JointTolerance(t.name, t.position, t.velocity, t.acceleration) for t in req.path_tolerance],
                    [JointTolerance(t.name, t.position, t.velocity, t.acceleration) for t in req.goal_tolerance],
                    _seconds(req.goal_time_tolerance))
            arrays = trajectory_arrays(msg.joint_names, msg.points, self.names, max_points=self.max_points)
            with self._lock:
                pose0 = self.sim.proto.pose.copy()
                faults = self.config.faults
            traj = build_trajectory(self.robot, arrays, pose0, max_duration=faults.max_trajectory_duration,
                                    limit_tolerance=faults.limit_tolerance)
            with self._lock:
                busy = self._busy_text()
                if busy:
                    self._refuse(item, busy)
                    return
                checked = self.sim.load(traj)
                sup = Supervisor(tolerances, checked.duration, self.names) if tolerances is not None else None
                self._active = _Run(item=item, supervisor=sup, goal=goal)
                if goal is not None and goal.cancel_requested:
                    self._active.stop_request = (ResultCode.CANCELED, "canceled: the platform was brought to rest")
                self._reported = False
                self._final_comparison = None
        except GoalRefused as exc:
            self._refuse(item, f"{exc.text}", code=exc.code)
            return
        except CdprError as exc:
            self._refuse(item, exc)
            return
        if item.source == "action":
            self._echo = msg
            self._publish(self.pub_traj, msg)
        self.get_logger().info(f"executing a trajectory of {len(checked.times)} points, {checked.duration:.2f} s "
                               f"(from the {item.source})")

    def _refuse(self, item: IntakeItem, why: Any, code: ResultCode | None = None) -> None:
        """Count, report and log a refusal; answer the goal (if any) with its result code.
        ``why``: a TrajectoryError (MALFORMED_TRAJECTORY: the state becomes FAULTED with it when
        nothing runs, as before), a CdprError, or the refusal text (BUSY, STALE_TRAJECTORY, ...)."""
        if isinstance(why, CdprError):
            reason = getattr(why, "reason", "")
            text = f"{getattr(why, 'code', 'MALFORMED_TRAJECTORY')}: {reason}: {why}" if reason else \
                f"{getattr(why, 'code', 'MALFORMED_TRAJECTORY')}: {why}"
            code = code if code is not None else refusal_code(reason)
        else:
            text = str(why)
            code = code if code is not None else ResultCode.INVALID_GOAL
        with self._lock:
            if isinstance(why, CdprError) and not self._busy_text():
                self.sim.reject(why)
                self._final_comparison = None
            self.refused += 1
            self.last_refusal = text
        self.get_logger().warning(f"trajectory refused ({item.source}): {text}")
        self._publish_status(final=False)
        if item.goal is not None:
            item.goal.resolve(self._outcome(code, text))

    def _outcome(self, code: ResultCode, text: str, *, ran: bool = False) -> Outcome:
        """The result of a goal: of its run (``ran``: progress, tensions over the run, the stop),
        or of a goal that never started (the current tensions, no stop)."""
        with self._lock:
            sim = self.sim
            pose = sim.proto.pose.copy()
            if not ran:
                tens = sim.last_tensions
                return Outcome(code=code, text=text, min_tension=float(np.min(tens)), max_tension=float(np.max(tens)),
                               final_pose=pose)
            st = sim.status()
            stopped = sim.state in (STATE_STOPPED, STATE_FAULTED) and code != ResultCode.SUCCESSFUL
            return Outcome(code=code, text=text, progress=float(st.progress), min_tension=float(st.min_tension),
                           max_tension=float(st.max_tension),
                           stop_duration=float(sim.stop_duration) if stopped else 0.0, final_pose=pose)

    def _internal(self, text: str) -> None:
        if not rclpy.ok(context=self.context):
            return
        self.get_logger().error(text, throttle_duration_sec=1.0)
        with self._lock:
            self.sim.internal_fault(text[:300])
        try:
            self._publish_status(final=False)
        except Exception:  # noqa: BLE001 - reporting must not fail the boundary
            pass

    # ------------------------------------------------------------------ supervision (sim thread)
    def _actual(self, run: _Run, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """Measured cable lengths [m] (geometric, homed), their rates [m/s] (the encoder rates
        stretched as the cables are, λ̇ (1 + t/EA): within 0.1 % of l̇ here) and accelerations
        (finite difference of the rates since the last sample; None at first)."""
        proto = self.sim.proto
        lengths = proto.measured_cable_lengths
        rates = proto.free_length_rates * (1.0 + proto.tensions / self.sim.config.prototype.cable_ea)
        acc = None
        if run.last_rates is not None and t > run.last_t:
            acc = (rates - run.last_rates) / (t - run.last_t)
        run.last_rates, run.last_t = rates, t
        return lengths, rates, acc

    def _supervise(self) -> tuple[Any, _Goal | None, Outcome | None]:
        """After a chunk (lock held): decide and deliver the running trajectory's outcome, and the
        feedback due. Returns (feedback message or None, its goal, outcome to deliver or None)."""
        run = self._active
        if run is None:
            return None, None, None
        sim = self.sim
        st = sim.state
        run.chunks += 1
        # the first feedback at the first chunk (the client sees the trajectory executing at once), then
        # at feedback_rate
        feedback_due = run.goal is not None and (run.chunks == 1 or run.chunks % self.feedback_every == 0)
        t = sim.time
        sample = None
        if run.decided is None:
            if st == STATE_FAULTED:
                labels = sim.status().active_faults
                run.decided = (ResultCode.CONTROLLER_FAULT, "controller fault: " + ", ".join(labels))
            elif run.stop_request is not None:
                sim.stop()
                run.decided = run.stop_request
            elif run.supervisor is not None and st in (STATE_RUNNING, STATE_SUCCEEDED):
                sample = (sim.desired(), self._actual(run, t))
                verdict = run.supervisor.sample(t, *sample)
                if verdict is not None:
                    if verdict.stop:
                        sim.stop()
                    run.decided = (verdict.code, verdict.text)
        fb = None
        if feedback_due:
            if sample is None:
                sample = (sim.desired(), self._actual(run, t))
            fb = self._feedback(sample, t, run)
        outcome = None
        if run.decided is not None:
            if sim.finished or sim.state in (STATE_STOPPED, STATE_SUCCEEDED):
                outcome = self._outcome(*run.decided, ran=True)
        elif st == STATE_SUCCEEDED and (run.supervisor is None or run.supervisor.goal_reached):
            outcome = self._outcome(ResultCode.SUCCESSFUL, "trajectory executed, goal tolerance met", ran=True)
        if outcome is not None:
            self._active = None
        return fb, run.goal, outcome

    def _feedback(self, sample: tuple, t: float, run: _Run) -> Any:
        (dp, dv, da), (ap, av, aa) = sample
        fb = FollowCableTrajectory.Feedback()
        fb.header.stamp = _stamp(self.sim_clock_steps * self.dt)
        fb.header.frame_id = self.frame_id
        fb.joint_names = self.names
        tfs = _duration_msg(t)
        fb.desired = JointTrajectoryPoint(positions=dp.tolist(), velocities=dv.tolist(), accelerations=da.tolist(),
                                          time_from_start=tfs)
        fb.actual = JointTrajectoryPoint(positions=ap.tolist(), velocities=av.tolist(),
                                         accelerations=[] if aa is None else aa.tolist(), time_from_start=tfs)
        fb.error = JointTrajectoryPoint(positions=(dp - ap).tolist(), velocities=(dv - av).tolist(),
                                        accelerations=[] if aa is None else (da - aa).tolist(), time_from_start=tfs)
        fb.progress = float(self.sim.progress)
        tens = self.sim.last_tensions
        fb.min_tension, fb.max_tension = float(np.min(tens)), float(np.max(tens))
        fb.state = "STOPPING" if self.sim.braking or self.sim.state in (STATE_STOPPING, STATE_FAULTED) else "RUNNING"
        why = run.decided or run.stop_request
        predicted = self.sim.stop_prediction()
        if fb.state == "STOPPING" and predicted is not None:
            fb.stop_pose = _pose_msg(predicted[0])
            fb.stop_remaining = predicted[1]
            if why is not None:
                fb.stop_reason = f"{why[0].name}: {why[1]}"
            elif self.sim.state == STATE_FAULTED:
                fb.stop_reason = "CONTROLLER_FAULT: " + ", ".join(self.sim.status().active_faults)
            fb.stop_scene_version = run.stop_scene_version
        return fb

    def _stop_feedback(self) -> tuple[Any, _Goal | None]:
        """The feedback of the running goal now (lock held), sent as soon as a stop is decided:
        the client learns where and when the platform will come to rest without waiting for the
        next feedback period (docs/interfaces.md "Planning during the stop")."""
        run = self._active
        if run is None or run.goal is None:
            return None, None
        t = self.sim.time
        return self._feedback((self.sim.desired(), self._actual(run, t)), t, run), run.goal

    # ------------------------------------------------------------------ simulation thread
    def _loop(self) -> None:
        wall0 = time.monotonic()
        sim0 = 0
        while not self._stop.is_set() and rclpy.ok(context=self.context):
            try:
                with self._lock:
                    if self._reanchor:
                        self._reanchor = False
                        wall0, sim0 = time.monotonic(), self.sim_clock_steps
                    started = self._active is not None and self._active.chunks == 0
                    if started:
                        wall0, sim0 = time.monotonic(), self.sim_clock_steps   # re-anchor the pacing
                    self.sim.advance(self.chunk_steps * self.dt, stop_when_finished=False)
                    self.sim_clock_steps += self.chunk_steps
                    steps = self.sim_clock_steps
                    finished = self.sim.trajectory is not None and self.sim.finished and not self._reported
                    deferred: tuple | None = None
                    if finished:
                        # A run that ended in a stop is answered first: its executed-vs-planned
                        # comparison (0.4-0.5 s of CPU on a 10 s run) is computed afterwards, in a
                        # thread of its own, so that a replan's trajectory can start at once.
                        deferred = self._finish_run(defer=self.sim.state != STATE_SUCCEEDED)
                    fb, goal, outcome = self._supervise()
                if fb is not None and goal is not None:
                    try:
                        goal.handle.publish_feedback(fb)
                    except Exception:  # noqa: BLE001 - a goal that just ended
                        pass
                if outcome is not None and goal is not None:
                    goal.resolve(outcome)
                if deferred is not None:
                    threading.Thread(target=self._finish_deferred, args=deferred, name="cdpr_comparison",
                                     daemon=True).start()
                self._publish_measurements(steps)
                if steps % self.clock_every < self.chunk_steps:
                    self.pub_clock.publish(Clock(clock=_stamp(steps * self.dt)))
                if steps % self.status_every < self.chunk_steps:
                    self._publish_status(final=False)
                if self.rtf > 0:
                    ahead = (steps - sim0) * self.dt / self.rtf - (time.monotonic() - wall0)
                    if ahead > 0:
                        time.sleep(min(ahead, 0.5))
                    elif ahead < -1.0:
                        wall0, sim0 = time.monotonic(), steps     # do not sprint to catch up
                else:
                    time.sleep(0)
                self._loop_errors = 0
            except Exception as exc:  # noqa: BLE001 - the loop's boundary: report, stop, go on
                if self._stop.is_set() or not rclpy.ok(context=self.context):
                    return                    # shutting down: publishers may already be invalid
                self._loop_errors += 1
                self._internal(f"simulation loop: {type(exc).__name__}: {exc}")
                time.sleep(min(1.0, 0.01 * self._loop_errors))     # no busy loop on a persistent error

    def _finish_run(self, *, defer: bool = False) -> tuple | None:
        """The run's summary (lock held): logged and published with the final status. With
        ``defer``: only what the comparison needs is taken now; the returned arguments of
        :meth:`_finish_deferred` compute it (and the summary) without the lock."""
        self._reported = True                      # once, even if the summary below fails
        self._run_serial += 1
        if defer:
            quick: ExperimentResult = self.sim.result(compare=False)
            return (quick, self.sim.trajectory, self.sim.scene, self.sim.stop_duration, self.sim.progress,
                    self._run_serial)
        result: ExperimentResult = self.sim.result(compare=True)
        self._final_comparison = result.comparison
        self._log_summary(result, self.sim.stop_duration, self.sim.progress)
        self._publish_status(final=True)
        return None

    def _finish_deferred(self, quick: ExperimentResult, trajectory: Any, scene: Any, stop_duration: float,
                         progress: float, serial: int) -> None:
        """The comparison of a run answered before it (a thread of its own); published with the
        final status unless another run has started meanwhile (then only logged)."""
        try:
            comparison = self.sim.comparison_of(trajectory, quick.log_times, quick.log_poses, scene)
            result = quick
            result.comparison = comparison
            with self._lock:
                current = serial == self._run_serial and self._active is None and self._reported
                if current:
                    self._final_comparison = comparison
            self._log_summary(result, stop_duration, progress)
            if current and rclpy.ok(context=self.context) and not self._stop.is_set():
                self._publish_status(final=True)
        except Exception as exc:  # noqa: BLE001 - the thread's boundary
            if not self._stop.is_set():
                self._internal(f"run comparison: {type(exc).__name__}: {exc}")

    def _log_summary(self, result: ExperimentResult, stop_duration: float, progress: float) -> None:
        c = result.comparison
        text = (f"run {result.state_name}: tracking RMS {result.tracking_error_rms * 1e3:.3f} mm, "
                f"max {result.tracking_error_max * 1e3:.3f} mm, tensions {result.min_tension:.2f}..{result.max_tension:.2f} N")
        if stop_duration > 0 and result.state_name != "SUCCEEDED":
            text += f"; stopped in {stop_duration:.3f} s at {progress:.0%} of the trajectory"
        if c is not None:
            text += (f"; mean capacity executed {c.executed_mean_capacity:.4f} / planned {c.planned_mean_capacity:.4f}, "
                     f"dexterity {c.executed_mean_dexterity:.4f} / {c.planned_mean_dexterity:.4f}, "
                     f"min cable-obstacle {c.executed_min_cable_obstacle_clearance * 100:.2f} / "
                     f"{c.planned_min_cable_obstacle_clearance * 100:.2f} cm, platform-obstacle "
                     f"{c.executed_min_platform_obstacle_clearance * 100:.2f} / "
                     f"{c.planned_min_platform_obstacle_clearance * 100:.2f} cm")
        if result.faults:
            text += "; faults: " + ", ".join(dict.fromkeys(f.label for f in result.faults))
        self.get_logger().info(text)

    # ------------------------------------------------------------------ output
    def _publish(self, pub: Any, msg: Any) -> None:
        try:
            pub.publish(msg)
        except Exception:  # noqa: BLE001 - shutting down: the context may be gone
            if rclpy.ok(context=self.context):
                raise

    def _publish_measurements(self, steps: int) -> None:
        stamp = _stamp(steps * self.dt)
        with self._lock:
            lam, speed, tens, pose = self.sim.measurement()
        js = JointState()
        js.header.stamp = stamp
        js.name = self.names
        js.position = lam.tolist()
        js.velocity = speed.tolist()
        js.effort = tens.tolist()
        self.pub_joints.publish(js)
        ps = PoseStamped()
        ps.header.stamp = stamp
        ps.header.frame_id = self.frame_id
        ps.pose = _pose_msg(pose)
        self.pub_pose.publish(ps)

    def _publish_status(self, *, final: bool) -> None:
        with self._lock:
            st = self.sim.status()
            stamp = _stamp(self.sim_clock_steps * self.dt)
            refused, last_refusal = int(self.refused), self.last_refusal
            c = self._final_comparison if self._reported else None
        msg = ControllerStatus()
        msg.header.stamp = stamp
        msg.header.frame_id = self.frame_id
        msg.state = int(st.state)
        msg.state_name = st.state_name
        msg.progress = float(st.progress)
        msg.sim_time = float(st.sim_time)
        msg.tracking_error_rms = float(st.tracking_error_rms)
        msg.tracking_error_max = float(st.tracking_error_max)
        msg.min_tension = float(st.min_tension)
        msg.max_tension = float(st.max_tension)
        msg.active_faults = list(st.active_faults)
        msg.trajectories_refused = refused
        msg.last_refusal = last_refusal
        msg.scene_version = int(self.scene_version)
        msg.last_scene_stop = self.last_scene_stop
        if c is not None:
            msg.comparison_valid = bool(c.valid)
            msg.planned_mean_capacity = c.planned_mean_capacity
            msg.executed_mean_capacity = c.executed_mean_capacity
            msg.planned_mean_dexterity = c.planned_mean_dexterity
            msg.executed_mean_dexterity = c.executed_mean_dexterity
            msg.planned_min_cable_obstacle_clearance = c.planned_min_cable_obstacle_clearance
            msg.executed_min_cable_obstacle_clearance = c.executed_min_cable_obstacle_clearance
            msg.planned_min_platform_obstacle_clearance = c.planned_min_platform_obstacle_clearance
            msg.executed_min_platform_obstacle_clearance = c.executed_min_platform_obstacle_clearance
        self.pub_status.publish(msg)
        diag = DiagnosticStatus(name="cdpr_controller_sim: controller", hardware_id="virtual_prototype")
        if st.active_faults:
            diag.level, diag.message = DiagnosticStatus.ERROR, "; ".join(st.active_faults)
        else:
            diag.level, diag.message = DiagnosticStatus.OK, st.state_name
        diag.values = [KeyValue(key=k, value=v) for k, v in (
            ("state", st.state_name), ("progress", f"{st.progress:.3f}"), ("sim_time", f"{st.sim_time:.3f}"),
            ("tracking_error_rms_m", f"{st.tracking_error_rms:.6g}"),
            ("tracking_error_max_m", f"{st.tracking_error_max:.6g}"),
            ("min_tension_n", f"{st.min_tension:.4g}"), ("max_tension_n", f"{st.max_tension:.4g}"),
            ("final", str(final).lower()))]
        arr = DiagnosticArray()
        arr.header.stamp = stamp
        arr.status = [diag]
        self.pub_diag.publish(arr)

    def stop(self, timeout: float) -> bool:
        """End the simulation thread (at shutdown, before the publishers are drained: nothing is
        published after it); True once it has ended, within ``timeout`` [s]."""
        self._stop.set()
        for item in self.intake.close():
            if item.goal is not None:
                item.goal.resolve(Outcome(ResultCode.CONTROLLER_FAULT, "controller_node is shutting down"))
        deadline = time.monotonic() + timeout
        for thread in (self._thread, self._worker):
            if thread.is_alive():
                thread.join(timeout=max(0.0, deadline - time.monotonic()))
        with self._lock:
            run = self._active
        if run is not None and run.goal is not None:
            run.goal.resolve(Outcome(ResultCode.CONTROLLER_FAULT, "controller_node is shutting down"))
        return not (self._thread.is_alive() or self._worker.is_alive())

    def destroy_node(self) -> None:
        self.stop(2.0)
        super().destroy_node()


def _arrival(info: Any, wall_ns: int) -> dict[str, float]:
    """From rclpy's message info (source / reception timestamps, wall-clock ns, this host): how
    long before the callback began the message was published and received by DDS [s]."""
    out: dict[str, float] = {}
    if isinstance(info, dict):
        for key, name in (("source_timestamp", "published_to_callback_seconds"),
                          ("received_timestamp", "received_to_callback_seconds")):
            v = info.get(key)
            if isinstance(v, int) and v > 0:
                out[name] = (wall_ns - v) * 1e-9
    return out


def _duration_msg(t: float) -> DurationMsg:
    sec = int(math.floor(t))
    return DurationMsg(sec=sec, nanosec=min(int(round((t - sec) * 1e9)), 999_999_999))


def main(args: list[str] | None = None) -> int:
    return run_node("controller_node", ControllerNode, args)


if __name__ == "__main__":
    sys.exit(main())
