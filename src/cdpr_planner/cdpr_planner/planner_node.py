"""planner_node: the ``/cdpr/plan_path`` service around :class:`cdpr_planner.AfgRrtStar`.

A thin adapter: messages ↔ core types, parameters, publishing. Planning runs in the service
callback on a MultiThreadedExecutor. The service has its own mutually exclusive callback group,
so one plan runs at a time on one executor thread while the other threads keep serving the
parameter services and the rest. Requests that arrive during a plan wait, in arrival order, in
the service's request queue (reliable, KEEP_ALL history: none is dropped) and are taken up one
by one. A waiting request holds no thread, so no burst of requests can starve the executor.

Robustness (docs/interfaces.md lists every code with the input that produces it): every callback
runs inside the suite's one error boundary (:func:`cdpr_model.node_main.guarded`) that turns an
exception into a logged error with its traceback and, for the service, ``INTERNAL_ERROR`` with
the exception's text; the node keeps spinning. A request's ``time_limit`` is clamped to
[``TIME_LIMIT_MIN``, ``max_time_limit``] and post-processing has its own budget
(``postprocess_time_limit``), so an answer takes at most ``max_time_limit`` +
``postprocess_time_limit`` + :data:`ANSWER_MARGIN`; more than ``max_extra_obstacles`` extra
obstacles are refused (MALFORMED_REQUEST). Parameter changes are validated before they take
effect (choices, ranges, cross-field rules, the scenario must load); ``robot_file`` is read-only.

Shutdown (SIGINT / SIGTERM, :func:`cdpr_model.node_main.run_node`): :meth:`PlannerNode.stop` makes
the running search stop at its next iteration (the planner's ``should_stop``), nothing is
published any more, and it waits up to ``WORKER_TIMEOUT`` for that callback to return; a plan
that does not return by then (a loop that never looks at ``should_stop``) is abandoned, not
joined. Then the publishers are drained and the process exits with code 0.

Action ``/cdpr/compute_path`` (``cdpr_interfaces/action/ComputePath``): the goal is PlanPath's
request, the result PlanPath's response (+ ``canceled``), answered by the same implementation
(:meth:`PlannerNode._answer`). One plan runs at a time, service or action; action goals wait in
arrival order without holding a thread. Feedback at :data:`COMPUTE_FEEDBACK_RATE` (iterations,
tree size, solutions found, best cost, elapsed, stage). A cancel stops the plan at once (the
search at its next iteration, post-processing at its next stage or budget check): the goal ends
CANCELED (code CANCELED) with the best tree path found before the cancel in ``raw_path``
(``canceled`` true; nothing post-processed or timed), or with no path (``canceled`` false); a plan
that had already succeeded answers SUCCESS. The action publishes the path on ``/cdpr/planned_path`` but
not the trajectory on ``/cdpr/cable_trajectory`` (that topic starts execution: a ComputePath
client executes through ``/cdpr/follow_cable_trajectory`` when it decides to).

The live scene (docs/interfaces.md#the-live-scene-in-the-planner): ``/cdpr/planning_scene``
(model_node's scene, transient-local) is rebuilt here on every version
(:meth:`cdpr_model.scene_ops.VersionedScene.adopt`: unchanged obstacles keep their bodies, a new
mesh is decomposed once). A request whose ``scenario`` is empty or the live scene's scenario is
planned in the live scene (``stats.scene_version`` = its version); a request naming another
scenario is planned in that scenario's file (``scene_version`` 0, the message says so); with no
scene owner seen, every request uses the scenario file (``scene_version`` 0). The request's
``extra_obstacles`` (primitives or ``shape_msgs/Mesh``) are added on top.

Topics (frame ``cdpr_base``):
* ``/cdpr/planned_path`` (nav_msgs/Path, reliable, transient-local, depth 1) — last smoothed path;
* ``/cdpr/cable_trajectory`` (trajectory_msgs/JointTrajectory, reliable, transient-local, depth 1);
* ``/cdpr/plan_progress`` (std_msgs/String, one JSON object per message, ~``progress_rate`` Hz
  while planning: ``{"request": n, "iterations", "tree_size", "best_cost", "elapsed"}``);
* ``/cdpr/plan_events`` (std_msgs/String JSON, reliable, transient-local, depth 100) — each request
  and the summary of its response, so a recorder can bag them.
"""
from __future__ import annotations

import functools
import json
from collections import deque
import math
import threading
import time
from dataclasses import asdict

from typing import Any

import numpy as np

from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rcl_interfaces.msg import SetParametersResult

from geometry_msgs.msg import Pose, PoseStamped
from nav_msgs.msg import Path as PathMsg
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from cdpr_interfaces.action import ComputePath
from cdpr_interfaces.msg import Margins, PlannerStats as PlannerStatsMsg, PlanningScene
from cdpr_interfaces.srv import PlanPath

from cdpr_model import RobotModel
from cdpr_model.errors import CdprError
from cdpr_model.node_main import WORKER_TIMEOUT, error_text, run_node
from cdpr_model.node_main import guarded as _guarded
from cdpr_model.node_params import check_set, declare, refuse_at_start, start_problems
from cdpr_model.params import ParamSpec, spec
from cdpr_model.params import markdown_table as params_table
from cdpr_model.scene import Scene
from cdpr_model.scene_ops import VersionedScene

from .config import FLAT, PlannerConfig, param_specs
from .errors import PlanErrorCode
from .objectives import objective_names
from .rrt_star import AfgRrtStar
from .stages import Pipeline
from .stages.base import StageFailure
from .warmup import warm_up

#: Executor threads: one for the plan in progress, the others for everything else (parameter
#: services, a second node in the same process); waiting plan requests need none.
EXECUTOR_THREADS = 4

#: How long :meth:`PlannerNode.stop` waits at shutdown for the running plan callback to return
#: [s]. The search stops within one iteration (milliseconds); an anytime plan that already has a
#: solution still post-processes and times it (≈ 0.1–0.3 s) before returning.
SHUTDOWN_TIMEOUT = WORKER_TIMEOUT

#: Shortest request time limit [s] (a request below it is raised to it).
TIME_LIMIT_MIN = 1e-3

#: What an answer may take beyond ``time_limit`` + ``postprocess_time_limit`` [s]: request parsing,
#: scene with the extra obstacles, one validity call past the budget, time parameterization and
#: the response message (measured ≲ 0.5 s on the default scenario on 2 loaded cores).
ANSWER_MARGIN = 2.0

#: Feedback rate of a /cdpr/compute_path goal [Hz] (a timer: also during post-processing).
COMPUTE_FEEDBACK_RATE = 4.0

#: The node's own parameters (the planner settings' specs are in cdpr_planner.config, one per
#: PlannerConfig field: :func:`parameter_specs` joins the two; docs/planner.md's table is
#: generated from it).
NODE_SPECS: tuple[ParamSpec, ...] = (
    spec("scenario", str, "default scenario name (config/scenarios/<name>.yaml); a set must load", non_empty=True),
    spec("robot_file", str, "robot: a name of config/robot/ (e.g. icra2021_8cable_fast), a YAML path or "
         "caspr:<bodies.xml>; empty = icra2021_8cable", live=False),
    spec("max_time_limit", float, "a request's time_limit is clamped to [0.001, max_time_limit] [s]", TIME_LIMIT_MIN,
         3600.0),
    spec("max_extra_obstacles", int, "requests with more extra_obstacles are refused (MALFORMED_REQUEST)", 0, 100_000),
    spec("progress_rate", float, "plan_progress messages per second while planning [Hz]", 0.1, 100.0),
    spec("frame_id", str, "frame of the planned path", non_empty=True),
)
NODE_DEFAULTS: dict[str, Any] = {"scenario": "icra2021", "robot_file": "", "max_time_limit": 300.0,
                                 "max_extra_obstacles": 256, "progress_rate": 2.0, "frame_id": "cdpr_base"}


def parameter_specs() -> tuple[ParamSpec, ...]:
    """Every parameter of planner_node: the node's own, then the planner settings (file order)."""
    return NODE_SPECS + param_specs()


def parameter_defaults() -> dict[str, Any]:
    """Every parameter's default as the node declares it."""
    return {**NODE_DEFAULTS, **{n: PlannerConfig.flat_default(n) for n in PlannerConfig.flat_names()}}


def markdown_table() -> str:
    """The parameter table of docs/planner.md (a test compares the page with it)."""
    return params_table(parameter_specs(), parameter_defaults())


def _plan_error(node: "PlannerNode", exc: Exception, request: Any, response: Any) -> Any:
    """The service's answer when the boundary caught an exception: a fresh response (the one in
    progress may be half filled) with INTERNAL_ERROR and the exception's text."""
    fresh = PlanPath.Response()
    fresh.error_code = int(PlanErrorCode.INTERNAL_ERROR)
    fresh.message = f"internal error: {error_text(exc)}"
    return fresh


def _refuse(node: "PlannerNode", exc: Exception, params: Any) -> SetParametersResult:
    return SetParametersResult(successful=False, reason=f"internal error while validating: {error_text(exc)}")


def _pose_array(msg: Pose) -> np.ndarray:
    p, q = msg.position, msg.orientation
    return np.array([p.x, p.y, p.z, q.x, q.y, q.z, q.w], dtype=np.float64)


# The response's large parts (issue 24): one tolist() per array (Python floats, no numpy scalar
# per element), then each message default-constructed and its fields set (a message constructor
# with keyword arguments builds every default it is given a replacement for: slower).
def _pose_stamped_list(poses: np.ndarray, header: Any) -> list[PoseStamped]:
    """A PoseStamped (sharing ``header``) per row ``[x y z qx qy qz qw]`` of ``poses``."""
    out = []
    for x, y, z, qx, qy, qz, qw in np.asarray(poses, dtype=np.float64).reshape(-1, 7).tolist():
        ps = PoseStamped()
        ps.header = header
        p, q = ps.pose.position, ps.pose.orientation
        p.x, p.y, p.z = x, y, z
        q.x, q.y, q.z, q.w = qx, qy, qz, qw
        out.append(ps)
    return out


def _trajectory_msg(traj: Any, header: Any) -> JointTrajectory:
    """The cable trajectory as a JointTrajectory (efforts = planned tensions [N], when present)."""
    jt = JointTrajectory()
    jt.header = header
    jt.joint_names = list(traj.joint_names)
    n = len(traj.times)
    positions = np.asarray(traj.positions, dtype=np.float64).tolist()
    velocities = np.asarray(traj.velocities, dtype=np.float64).tolist()
    accelerations = np.asarray(traj.accelerations, dtype=np.float64).tolist()
    efforts = np.asarray(traj.efforts, dtype=np.float64).tolist() if traj.efforts is not None else [None] * n
    nanos = np.rint(np.asarray(traj.times, dtype=np.float64) * 1e9).astype(np.int64).tolist()
    points = []
    for pos, vel, acc, eff, ns in zip(positions, velocities, accelerations, efforts, nanos):
        pt = JointTrajectoryPoint()
        pt.positions, pt.velocities, pt.accelerations = pos, vel, acc
        if eff is not None:
            pt.effort = eff
        d = pt.time_from_start
        d.sec, d.nanosec = divmod(ns, 1_000_000_000)
        points.append(pt)
    jt.points = points
    return jt


def _margins_list(m: Any) -> list[Margins]:
    """A Margins message per pose of the margin set ``m``."""
    space = str(getattr(m, "wrench_space", "full"))
    cols = [np.asarray(c, dtype=np.float64).tolist() for c in (m.capacity, m.capacity_raw, m.dexterity, m.global_index)]
    feasible = np.asarray(m.wrench_feasible, dtype=bool).tolist()
    out = []
    for c, r, d, g, f in zip(*cols, feasible):
        msg = Margins()
        msg.capacity, msg.capacity_raw, msg.dexterity, msg.global_index = c, r, d, g
        msg.wrench_feasible, msg.wrench_space = f, space
        out.append(msg)
    return out


def _finite(v: float) -> float | None:
    """JSON has no NaN/inf: non-finite numbers become null."""
    v = float(v)
    return v if math.isfinite(v) else None


def _finite_list(a: np.ndarray) -> list[float | None]:
    return [_finite(v) for v in np.asarray(a, dtype=np.float64).ravel()]


def _stats_dict(msg: PlannerStatsMsg) -> dict[str, Any]:
    """Every field of a PlannerStats message (non-finite floats as null)."""
    out: dict[str, Any] = {}
    for name in msg.get_fields_and_field_types():
        v = getattr(msg, name)
        out[name] = _finite(v) if isinstance(v, float) else v
    return out


def _unset(pose: np.ndarray) -> bool:
    """A pose the caller left out: all-zero quaternion (the .srv convention) or a
    default-constructed geometry_msgs/Pose (origin, identity: ROS 2 defaults w to 1), which is
    the frame's corner and never a meaningful platform pose."""
    return bool(np.all(pose[3:] == 0.0) or np.array_equal(pose, [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]))


class _ComputeGoal:
    """A /cdpr/compute_path goal: its handle, the cancel request and the search's progress (the
    feedback). ``stop_search()`` is the plan's stop request: True once canceled (the search stops at
    its next iteration, post-processing at its next budget check or stage, :class:`_CancelPoint`)."""

    def __init__(self, handle: Any) -> None:
        self.handle = handle
        self.t0 = time.monotonic()
        self.cancel = threading.Event()
        self.started = False
        self.stage = "check"
        self.iterations = 0
        self.tree_size = 0
        self.solutions = 0
        self.best_cost = math.inf
        self.canceled_at: float | None = None

    @property
    def canceled(self) -> bool:
        return self.cancel.is_set()

    def stop_search(self) -> bool:
        return self.cancel.is_set()

    def on_progress(self, info: dict) -> None:
        cost = float(info.get("best_cost", math.inf))
        if math.isfinite(cost) and cost < self.best_cost:
            self.solutions += 1          # an improvement seen by the progress reports (about 2 Hz)
        self.best_cost = min(self.best_cost, cost) if math.isfinite(cost) else self.best_cost
        self.iterations = int(info.get("iterations", self.iterations))
        self.tree_size = int(info.get("tree_size", self.tree_size))
        self.stage = str(info.get("stage") or "search")
        if info.get("done"):
            self.stage = "simplify"

    def feedback(self) -> Any:
        fb = ComputePath.Feedback()
        fb.iterations, fb.tree_size, fb.solutions_found = self.iterations, self.tree_size, self.solutions
        fb.best_cost = float(self.best_cost)
        fb.elapsed = time.monotonic() - self.t0
        fb.stage = self.stage
        return fb


class _CancelPoint:
    """A post-search stage of a ComputePath goal, as a cancel point: any stage object (``run``
    takes the stage's own arguments) wrapped so that a canceled goal ends at the start of the
    stage with CANCELED (the best tree path found before the cancel stays in the result's
    ``raw_path``): the answer comes one search iteration or one stage after the cancel. The
    wrapped stage keeps its state (e.g. the optimizer's clearance proxy) across goals."""

    def __init__(self, stage: Any, goal: "_ComputeGoal") -> None:
        self._stage = stage
        self._goal = goal

    def run(self, *args: Any) -> Any:
        if self._goal.canceled:
            raise StageFailure(PlanErrorCode.CANCELED, "canceled")
        return self._stage.run(*args)


#: The post-search stages a ComputePath cancel stops at (each wrapped in a :class:`_CancelPoint`).
CANCEL_POINTS = ("simplify", "optimize", "recheck", "time")


def _goal_pipeline(base: Pipeline, goal: "_ComputeGoal") -> Pipeline:
    """The stages of a ComputePath goal: ``base``'s, each post-search stage a cancel point."""
    return base.replace(**{name: _CancelPoint(getattr(base, name), goal) for name in CANCEL_POINTS})


class PlannerNode(Node):
    def __init__(self) -> None:
        super().__init__("planner_node")
        self._declare_parameters()
        self.robot = self._load_robot()
        self._scenes: dict[str, Scene] = {}
        # the live scene of the scene owner: (scenario, VersionedScene), None until one is seen
        self._live: tuple[str, VersionedScene] | None = None
        self._live_lock = threading.Lock()
        self._msg_cache: dict[str, Any] = {}     # obstacle messages already parsed (scene_msgs)
        # the stages, kept across requests (one plan at a time): their caches (the optimizer's
        # clearance proxy of a robot and scene) are built once, not per request
        self._pipeline = Pipeline()
        # one plan at a time; the next request stays in the service queue until this group is free
        self._plan_group = MutuallyExclusiveCallbackGroup()
        self._stopping = threading.Event()
        self._request_count = 0
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        events = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                            durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.pub_path = self.create_publisher(PathMsg, "/cdpr/planned_path", latched)
        self.pub_traj = self.create_publisher(JointTrajectory, "/cdpr/cable_trajectory", latched)
        self.pub_progress = self.create_publisher(String, "/cdpr/plan_progress", 10)
        self.pub_events = self.create_publisher(String, "/cdpr/plan_events", events)
        # KEEP_ALL: requests queued behind a long plan are never overwritten (a KEEP_LAST depth
        # of 10, the services default, would drop the oldest of a larger burst)
        requests = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                              durability=DurabilityPolicy.VOLATILE)
        self.srv = self.create_service(PlanPath, "/cdpr/plan_path", self._on_plan, qos_profile=requests,
                                       callback_group=self._plan_group)
        # the action: goals wait in arrival order (no thread held); one plan at a time overall
        self._plan_lock = threading.Lock()
        self._compute_lock = threading.Lock()
        self._compute_active: _ComputeGoal | None = None
        self._compute_queue: deque[_ComputeGoal] = deque()
        self._compute_by_id: dict[bytes, _ComputeGoal] = {}
        self._compute_group = ReentrantCallbackGroup()
        self.compute_server = ActionServer(
            self, ComputePath, "/cdpr/compute_path", execute_callback=self._execute_compute,
            goal_callback=self._on_compute_goal, cancel_callback=self._on_compute_cancel,
            handle_accepted_callback=self._on_compute_accepted, callback_group=self._compute_group)
        self.create_timer(1.0 / COMPUTE_FEEDBACK_RATE, self._compute_feedback, callback_group=self._compute_group)
        # the scene owner's scene, also while a plan runs (its own group)
        self.create_subscription(PlanningScene, "/cdpr/planning_scene", self._on_planning_scene, latched,
                                 callback_group=MutuallyExclusiveCallbackGroup())
        # load the default scenario now so the first request is not slower, and so that a typo in
        # the parameter stops the node at start (main() exits with code 2 and the message)
        # instead of failing every goal-only request later
        default_scene = self._scene(self.get_parameter("scenario").value)
        self._check_start_config()
        self.add_on_set_parameters_callback(self._on_set_parameters)
        # toppra (and the matplotlib it pulls in), the margins kernels, the collision broad phases
        # and the search's kernels: compiled (first run after an install) or loaded now, not in the first plan
        warm_up(self.robot, default_scene)
        self.get_logger().info("planner_node ready")
        print("planner_node ready", flush=True)

    # ------------------------------------------------------------------ parameters
    def _declare_parameters(self) -> None:
        declare(self, parameter_specs(), parameter_defaults())

    def _config(self) -> PlannerConfig:
        params = {name: self.get_parameter(name).value for name in PlannerConfig.flat_names()}
        return PlannerConfig.from_mapping(params, source="planner_node parameters")

    def _check_start_config(self) -> None:
        """Stop at start (main: exit 2) on a parameter file whose values are invalid."""
        params = {s.name: self.get_parameter(s.name).value for s in parameter_specs()}
        refuse_at_start("planner_node", start_problems(NODE_SPECS, params) or self._config_problem(params))

    @staticmethod
    def _config_problem(params: dict[str, Any]) -> str:
        """Why ``params`` (planner settings) are not a valid configuration, or ""."""
        planner = {k: v for k, v in params.items() if k in FLAT}
        try:
            PlannerConfig.from_mapping(planner, source="planner_node parameters")
        except CdprError as exc:
            return str(exc)
        if planner.get("objective") not in objective_names():
            return f"'objective' must be one of {objective_names()}, got {planner.get('objective')!r}"
        return ""

    def _set_problem(self, new: dict[str, Any], merged: dict[str, Any]) -> str:
        """Cross-field rules of a set: the planner settings must form a valid
        :class:`PlannerConfig` with a known objective, a new ``scenario`` must load."""
        if FLAT.keys() & new.keys():
            why = self._config_problem(merged)
            if why:
                return why
        if "scenario" in new:
            try:
                self._scene(new["scenario"])
            except CdprError as exc:
                return f"scenario {new['scenario']!r} does not load: {exc}"
        return ""

    @_guarded("parameter validation", _refuse)
    def _on_set_parameters(self, params: list) -> SetParametersResult:
        """Validate a parameter change as a whole before it takes effect: each value against its
        spec (type, range or choices, NaN / inf), ``robot_file`` read-only, then
        :meth:`_set_problem`. An accepted set is used by the next request."""
        return check_set(self, parameter_specs(), params, self._set_problem)

    def _load_robot(self) -> RobotModel:
        from cdpr_model.robot_files import load_robot, require_spatial
        return require_spatial(load_robot(self.get_parameter("robot_file").value), "planner_node")

    def _scene(self, name: str) -> Scene:
        if name not in self._scenes:
            self._scenes[name] = Scene.load(name, self.robot)
        return self._scenes[name]

    # ------------------------------------------------------------------ the live scene
    @_guarded("planning scene")
    def _on_planning_scene(self, msg: PlanningScene) -> None:
        """Rebuild the scene owner's scene (incrementally: :meth:`VersionedScene.adopt`)."""
        from cdpr_model.scene_msgs import obstacles_from_planning_scene
        name = str(msg.scenario) or str(self.get_parameter("scenario").value)
        try:
            base = self._scene(name)
            obstacles = obstacles_from_planning_scene(msg, self._msg_cache)
        except CdprError as exc:
            self.get_logger().error(f"/cdpr/planning_scene v{msg.version} ignored: {exc}")
            return
        with self._live_lock:
            live = self._live
            if live is None or live[0] != name:
                live = (name, VersionedScene(base, version=0))
            changed = live[1].adopt(obstacles, int(msg.version))
            self._live = live
        self.get_logger().info(f"planning scene v{msg.version} ({name}): {len(obstacles)} obstacles, "
                               f"new geometry: {', '.join(changed) or 'none'}")

    def live_scene(self) -> tuple[str, Scene, int] | None:
        """(scenario, scene, version) of the scene owner's latest scene, or None."""
        with self._live_lock:
            if self._live is None:
                return None
            scene, version = self._live[1].snapshot()
            return self._live[0], scene, version

    # ------------------------------------------------------------------ shutdown
    def stopping(self) -> bool:
        """True once :meth:`stop` was called or the ROS context is shut down (e.g. by SIGINT)."""
        return self._stopping.is_set() or not self.context.ok()

    def stop(self, timeout: float = SHUTDOWN_TIMEOUT) -> bool:
        """Abort the plan in progress and refuse new ones, then wait up to ``timeout`` [s] until
        the plan callback has returned and rclpy has sent (or dropped) its response, so the
        node can be destroyed under no running callback. True if it has."""
        self._stopping.set()
        deadline = time.monotonic() + timeout
        # the group is busy from the take of a request until its response is sent; an action
        # plan holds the plan lock
        while not self._plan_group.can_execute(self.srv) or self._plan_lock.locked():
            if time.monotonic() >= deadline:
                return False
            time.sleep(0.01)
        return True

    def _publish(self, pub, msg) -> None:
        """Publish, except once shutting down: then the context may be gone, and a message
        nobody will act on is not worth a traceback."""
        if self.stopping():
            return
        try:
            pub.publish(msg)
        except Exception:
            if not self.stopping():
                raise

    # ------------------------------------------------------------------ service
    @_guarded("plan request", _plan_error)
    def _on_plan(self, request: PlanPath.Request, response: PlanPath.Response) -> PlanPath.Response:
        return self._answer(request, response)

    def _answer(self, request: Any, response: Any, goal: "_ComputeGoal | None" = None) -> Any:
        """The one request → response implementation of ``/cdpr/plan_path`` and (with ``goal``)
        ``/cdpr/compute_path``: the goal/result types have the request/response fields."""
        if self.stopping():
            response.error_code = int(PlanErrorCode.INTERNAL_ERROR)
            response.message = "planner_node is shutting down"
            return response
        with self._plan_lock:       # one plan at a time, service or action
            return self._answer_locked(request, response, goal)

    def _answer_locked(self, request: Any, response: Any, goal: "_ComputeGoal | None") -> Any:
        self._request_count += 1     # only one plan at a time touches it (the plan lock)
        number = self._request_count
        query = self._request_summary(request)
        if goal is not None:
            query["action"] = "compute_path"
        try:
            self._event({"event": "request", "request": number, **query})
            self._plan(request, response, number, query, action=goal)
        except Exception as exc:   # a node must answer; the error is in the response
            response.error_code = int(PlanErrorCode.INTERNAL_ERROR)
            response.message = f"internal error: {type(exc).__name__}: {exc}"
        self._event({"event": "response", "request": number, "query": query,
                     "error_code": int(response.error_code), "message": response.message,
                     "stats": _stats_dict(response.stats),
                     "iterations": int(response.stats.iterations), "total_time": _finite(response.stats.total_time),
                     "smoothed_poses": len(response.smoothed_path.poses),
                     "trajectory_points": len(response.trajectory.points)})
        return response

    # ------------------------------------------------------------------ action /cdpr/compute_path
    def _on_compute_goal(self, _goal: Any) -> GoalResponse:
        return GoalResponse.REJECT if self.stopping() else GoalResponse.ACCEPT

    def _on_compute_accepted(self, goal_handle: Any) -> None:
        """Start the goal now if no action goal runs, else queue it (arrival order)."""
        goal = _ComputeGoal(goal_handle)
        with self._compute_lock:
            start = self._compute_active is None
            if start:
                self._compute_active = goal
            else:
                self._compute_queue.append(goal)
            self._compute_by_id[bytes(goal_handle.goal_id.uuid)] = goal
        if start:
            goal_handle.execute()

    def _on_compute_cancel(self, goal_handle: Any) -> CancelResponse:
        """Accept: a running goal's search stops at its next iteration; a queued one ends now."""
        with self._compute_lock:
            goal = self._compute_by_id.get(bytes(goal_handle.goal_id.uuid))
            if goal is None:
                return CancelResponse.REJECT
            goal.cancel.set()
            goal.canceled_at = time.monotonic()
            queued = goal in self._compute_queue
            if queued:
                self._compute_queue.remove(goal)
        if queued:
            goal_handle.execute()            # ends at once, CANCELED (see _execute_compute)
        return CancelResponse.ACCEPT

    def _compute_feedback(self) -> None:
        goal = self._compute_active
        if goal is not None and goal.started and not self.stopping():
            try:
                goal.handle.publish_feedback(goal.feedback())
            except Exception:  # noqa: BLE001 - a goal that just ended
                pass

    def _execute_compute(self, goal_handle: Any) -> Any:
        key = bytes(goal_handle.goal_id.uuid)
        with self._compute_lock:
            goal = self._compute_by_id.get(key) or _ComputeGoal(goal_handle)
        result = ComputePath.Result()
        try:
            if goal.canceled and not goal.started:
                result.error_code = int(ComputePath.Result.CANCELED)
                result.message = "canceled before planning started"
            else:
                goal.started = True
                try:
                    self._answer(goal_handle.request, result, goal)
                except Exception as exc:  # noqa: BLE001 - the boundary: an answer, never a crash
                    result = ComputePath.Result()
                    result.error_code = int(PlanErrorCode.INTERNAL_ERROR)
                    result.message = f"internal error: {type(exc).__name__}: {exc}"
                    self.get_logger().error(f"compute_path goal: {result.message}")
            self._finish_compute(goal_handle, goal, result)
        finally:
            with self._compute_lock:
                self._compute_by_id.pop(key, None)
                nxt = None
                if self._compute_active is goal:
                    nxt = self._compute_queue.popleft() if self._compute_queue else None
                    self._compute_active = nxt
            if nxt is not None:
                nxt.handle.execute()
        return result

    def _finish_compute(self, goal_handle: Any, goal: _ComputeGoal, result: Any) -> None:
        """The goal's terminal state: SUCCEEDED / ABORTED by the error code; a canceled goal that
        had not succeeded yet is CANCELED (code CANCELED), with the best tree path found before the
        cancel in ``raw_path`` (``canceled`` true) if there was one."""
        ok = int(result.error_code) == int(PlanErrorCode.SUCCESS)
        if goal.canceled and not ok:
            # the cancel callback has returned before rclpy marks the goal CANCELING: wait for it
            deadline = time.monotonic() + 1.0
            while not goal_handle.is_cancel_requested and time.monotonic() < deadline:
                time.sleep(0.001)
            waited = f"{time.monotonic() - goal.canceled_at:.3f} s" if goal.canceled_at is not None else "?"
            have_path = len(result.raw_path.poses) >= 2
            before = result.message if int(result.error_code) != int(ComputePath.Result.CANCELED) else ""
            result.error_code = int(ComputePath.Result.CANCELED)
            result.canceled = have_path
            result.smoothed_path, result.trajectory, result.margins = PathMsg(), JointTrajectory(), []
            if not goal.started:
                pass                     # "canceled before planning started"
            elif have_path:
                result.message = (f"canceled, answered {waited} after the cancel: the best path found before it "
                                  f"({len(result.raw_path.poses)} tree nodes) is in raw_path, not post-processed "
                                  "or timed (for a timed best path by a deadline, set time_limit)")
            else:
                result.message = f"canceled before a path was found, answered {waited} after the cancel" + \
                    (f" ({before})" if before else "")
            if goal_handle.is_cancel_requested:
                goal_handle.canceled()
            else:
                goal_handle.abort()
            return
        if ok:
            goal_handle.succeed()
        else:
            goal_handle.abort()

    @staticmethod
    def _request_summary(req: PlanPath.Request) -> dict[str, Any]:
        return {"start": _finite_list(_pose_array(req.start)), "goal": _finite_list(_pose_array(req.goal)),
                "scenario": req.scenario, "extra_obstacles": len(req.extra_obstacles), "seed": int(req.seed),
                "time_limit": _finite(req.time_limit), "objective": req.objective, "anytime": bool(req.anytime)}

    def _event(self, doc: dict) -> None:
        try:
            data = json.dumps(doc, allow_nan=False)
        except ValueError:          # a stray non-finite number: still publish (as NaN tokens)
            data = json.dumps(doc, allow_nan=True)
        self._publish(self.pub_events, String(data=data))

    def _plan(self, req: Any, res: Any, number: int, query: dict, action: "_ComputeGoal | None" = None) -> None:
        live = self.live_scene()
        version, scene_note = 0, ""
        if live is not None and (not req.scenario or req.scenario == live[0]):
            name, scene, version = live                  # the scene owner's scene
        else:
            name = req.scenario or self.get_parameter("scenario").value
            try:
                scene = self._scene(name)
            except CdprError as exc:
                res.error_code = int(PlanErrorCode.UNKNOWN_SCENARIO)
                res.message = str(exc)
                return
            if live is not None:
                scene_note = (f" (scenario '{name}' is not the live scene's '{live[0]}' (v{live[2]}): planned in "
                              "the scenario file, scene_version 0)")
        query["scene_version"] = version
        cap = int(self.get_parameter("max_extra_obstacles").value)
        if len(req.extra_obstacles) > cap:
            res.error_code = int(PlanErrorCode.MALFORMED_REQUEST)
            res.message = (f"{len(req.extra_obstacles)} extra obstacles: at most {cap} per request "
                           "(parameter max_extra_obstacles)")
            return
        if req.extra_obstacles:
            try:
                scene = scene.with_obstacles([self._obstacle(o, i) for i, o in enumerate(req.extra_obstacles)])
            except (CdprError, ValueError) as exc:
                res.error_code = int(PlanErrorCode.MALFORMED_REQUEST)
                res.message = f"bad extra obstacle: {exc}"
                return
        start = _pose_array(req.start)
        goal = _pose_array(req.goal)
        if _unset(start):
            start = np.asarray(scene.start, dtype=np.float64)
        if _unset(goal):
            goal = np.asarray(scene.goal, dtype=np.float64)
        query.update(scenario_used=name, start_used=_finite_list(start), goal_used=_finite_list(goal))
        time_limit, clamp_note = self._time_limit(float(req.time_limit))
        if clamp_note:
            query["time_limit_used"] = time_limit
        cfg = self._config()
        margin_function = functools.partial(self.robot.margins, wrench_space=cfg.validity.wrench_space)
        planner = AfgRrtStar(self.robot, scene, cfg, margin_function=margin_function,
                             pipeline=self._pipeline if action is None else _goal_pipeline(self._pipeline, action))
        period = 1.0 / float(self.get_parameter("progress_rate").value)
        last = [0.0]

        def progress(info: dict) -> None:
            if action is not None:
                action.on_progress(info)
            now = time.monotonic()
            if now - last[0] >= period or info.get("done"):
                last[0] = now
                doc = {"request": number, **{k: (_finite(v) if isinstance(v, float) else v) for k, v in info.items()}}
                self._publish(self.pub_progress, String(data=json.dumps(doc)))

        should_stop = self.stopping if action is None else (lambda: self.stopping() or action.stop_search())
        result = planner.plan(start, goal, seed=int(req.seed) or None, time_limit=time_limit,
                              objective=req.objective or None, anytime=bool(req.anytime), progress=progress,
                              should_stop=should_stop)
        if result.traceback:      # an exception in the planner (or in code it called): the code and text answer
            self.get_logger().error(f"plan request {number}: {result.message}\n{result.traceback}")
        self._fill(res, result)
        res.stats.scene_version = int(version)
        if clamp_note:
            res.message += clamp_note
        res.message += scene_note
        if result.success:
            self._publish(self.pub_path, res.smoothed_path)
            if action is None:          # the topic starts execution; an action client decides itself
                self._publish(self.pub_traj, res.trajectory)

    def _time_limit(self, requested: float) -> tuple[float | None, str]:
        """(time limit to plan with, note for the message). 0 = the node's parameter; a finite
        positive request is clamped to [TIME_LIMIT_MIN, max_time_limit]; NaN, inf and negative
        values go to the core unchanged, which answers MALFORMED_REQUEST."""
        if requested == 0.0:
            return None, ""
        if not (math.isfinite(requested) and requested > 0):
            return requested, ""
        hi = float(self.get_parameter("max_time_limit").value)
        used = min(max(requested, TIME_LIMIT_MIN), hi)
        if used != requested:
            return used, f" (time_limit {requested:g} s clamped to {used:g} s: range [{TIME_LIMIT_MIN:g}, {hi:g}])"
        return used, ""

    @staticmethod
    def _obstacle(msg: Any, index: int) -> dict[str, Any]:
        """An extra obstacle as a scenario entry: a primitive, or a ``shape_msgs/Mesh`` when it has
        triangles or vertices (cdpr_model.scene_msgs; MeshError over the caps)."""
        from cdpr_model.scene_msgs import obstacle_doc
        doc = obstacle_doc(msg, f"extra_obstacles[{index}]")
        doc["id"] = msg.id or f"extra_{index + 1:02d}"
        return doc

    def _path_msg(self, poses: np.ndarray) -> PathMsg:
        msg = PathMsg()
        msg.header.frame_id = self.get_parameter("frame_id").value
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.poses = _pose_stamped_list(poses, msg.header)
        return msg

    def _fill(self, res: PlanPath.Response, result) -> None:
        res.error_code = int(result.error_code)
        res.message = result.message
        stats = PlannerStatsMsg()
        for k, v in asdict(result.stats).items():
            if hasattr(stats, k):
                cur = getattr(stats, k)
                setattr(stats, k, type(cur)(v) if not isinstance(cur, float) else float(v))
        res.stats = stats
        if result.raw_path.size:
            res.raw_path = self._path_msg(result.raw_path)
        if not result.success:
            return
        res.smoothed_path = self._path_msg(result.smoothed_path)
        res.trajectory = _trajectory_msg(result.trajectory, res.smoothed_path.header)
        res.margins = _margins_list(result.margins)


def main(args: list[str] | None = None) -> int:
    return run_node("planner_node", PlannerNode, args,
                    executor=lambda: MultiThreadedExecutor(num_threads=EXECUTOR_THREADS))


if __name__ == "__main__":
    raise SystemExit(main())
