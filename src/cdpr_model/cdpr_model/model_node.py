"""model_node: the robot model on ROS 2 (a thin adapter around :mod:`cdpr_model`).

Subscribes  ``/cdpr/platform_pose``   geometry_msgs/PoseStamped
Publishes   ``/cdpr/cable_lengths``   sensor_msgs/JointState (cable_1..m, position = lengths [m])
            ``/cdpr/margins``         cdpr_interfaces/Margins (same stamp as the pose)
            ``/cdpr/scene``           visualization_msgs/MarkerArray (frame, exit points, cables,
                                      platform, obstacles — meshes as TRIANGLE_LIST in ns
                                      ``obstacle_meshes`` — and the text ``scene v<version>``;
                                      reliable + transient local)
            ``/cdpr/planning_scene``  cdpr_interfaces/PlanningScene (the complete current scene
                                      and its version; reliable + transient local)
            ``/diagnostics``          diagnostic_msgs/DiagnosticArray (an ERROR entry when a
                                      callback failed or an input was refused)
Serves      ``/cdpr/evaluate_pose``   cdpr_interfaces/srv/EvaluatePose (against the current scene)
            ``/cdpr/apply_scene``     cdpr_interfaces/srv/ApplyScene (add / remove / move /
                                      replace-all obstacles, all or nothing, version + 1)
            ``/cdpr/check_path``      cdpr_interfaces/srv/CheckPath (a path or a cable-length
                                      trajectory against the current scene)

The node owns the scene: a :class:`~cdpr_model.scene_ops.VersionedScene` started from the
``scenario`` (version 1); overlap refusals use the latest pose received on
``/cdpr/platform_pose`` (the scenario's start before the first one).

Reliability: every callback runs inside the suite's one error boundary
(:class:`cdpr_model.node_main.ErrorBoundary`, via :meth:`ModelNode._guarded`): an unexpected
exception is logged with its traceback, published on ``/diagnostics`` and (for a service)
answered with ``INTERNAL_ERROR`` and the exception's text; the node keeps spinning. Poses farther than
:data:`~cdpr_model.robot.MAX_POSE_OFFSET` frame diagonals outside the frame are malformed
input (``MALFORMED_REQUEST``, via :meth:`RobotModel.checked_poses`; ignored with a warning on
the topic). A ``/cdpr/platform_pose`` whose ``header.frame_id`` is neither the node's
``frame_id`` nor empty (empty = the base frame) is ignored with a warning: the node has no
transforms, so it never republishes another frame's pose as ``cdpr_base``. A margin that comes
out NaN is never a result (``INTERNAL_ERROR`` from the service, ignored on the topic). A
request's scenario that cannot be used — absent, another robot's, malformed — is
``UNKNOWN_SCENARIO``, as from planner_node's PlanPath. Callbacks that fire while the context
shuts down (Ctrl-C) return quietly; the exit code is 0.

Parameters (see config/model.yaml): ``robot_file`` ("" = the default robot), ``wrench_space``
(γC in "full" 6-D or "task" fx, fy, fz, mz), ``scenario``
(the initial scene, version 1; default "icra2021"; "" = no obstacles), ``frame_id`` ("cdpr_base"),
``capacity_threshold`` (normalized γC CheckPath requires when the request gives 0; default 0),
``publish_rate`` [Hz] (how often the scene markers may be republished when the pose has
changed; 0 = only once at start). Each has a type and a range or choice set (:data:`SPECS`, the
table of docs/interfaces.md), checked at start (a bad value: exit 2) and on every set; only
``capacity_threshold`` may be set at run time (the next CheckPath uses it), the others are
read-only (read at start).

    ros2 run cdpr_model model_node --ros-args --params-file config/model.yaml
"""
from __future__ import annotations

import math
import sys
from typing import Any, Callable

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point, Pose, PoseStamped
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import ColorRGBA, Header
from visualization_msgs.msg import Marker, MarkerArray

from cdpr_interfaces.msg import Margins, PlanningScene
from cdpr_interfaces.srv import ApplyScene, CheckPath, EvaluatePose

from .errors import CdprError, NumericalError, PoseError, reject_nan
from .node_main import CaughtError, ErrorBoundary, error_text, run_node
from .node_params import check_set, declare, refuse_at_start, start_problems
from .params import ParamSpec, spec
from .params import markdown_table as params_table
from .margins import WRENCH_SPACES, MarginSet, task_rows
from .margins import jit as margins_jit
from .robot import SingularPoseError
from .robot_files import load_robot
from . import scene_msgs


def pose_to_array(pose: Pose) -> np.ndarray:
    """geometry_msgs/Pose -> (7,) [x y z qx qy qz qw]; an all-zero quaternion means identity."""
    q = pose.orientation
    quat = [q.x, q.y, q.z, q.w]
    if quat == [0.0, 0.0, 0.0, 0.0]:
        quat = [0.0, 0.0, 0.0, 1.0]
    p = pose.position
    return np.array([p.x, p.y, p.z, *quat], dtype=np.float64)


def check_margins(ms: MarginSet) -> None:
    """NumericalError unless every margin of ``ms`` is a number (NaN never leaves as SUCCESS)."""
    for name in ("capacity", "capacity_raw", "dexterity", "global_index"):
        reject_nan(f"margin '{name}'", getattr(ms, name))


#: The scene markers are republished when the platform pose (position [m], quaternion components)
#: has moved more than this since the markers last drawn: a held pose changes by ~1e-13 at every
#: controller sample, which republished the whole MarkerArray at ``publish_rate`` while at rest.
MARKER_DEADBAND = 1e-6


def margins_msg(ms: MarginSet, i: int, header: Header | None = None) -> Margins:
    """Entry ``i`` of a MarginSet as a cdpr_interfaces/Margins message."""
    msg = Margins()
    if header is not None:
        msg.header = header
    msg.capacity = float(ms.capacity[i])
    msg.capacity_raw = float(ms.capacity_raw[i])
    msg.dexterity = float(ms.dexterity[i])
    msg.global_index = float(ms.global_index[i])
    msg.wrench_feasible = bool(ms.wrench_feasible[i])
    msg.wrench_space = str(getattr(ms, "wrench_space", "full"))
    return msg


def _color(r: float, g: float, b: float, a: float = 1.0) -> ColorRGBA:
    return ColorRGBA(r=float(r), g=float(g), b=float(b), a=float(a))


def _point(v) -> Point:
    return Point(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def _set_pose(pose: Pose, arr: np.ndarray) -> None:
    pose.position = _point(arr[:3])
    pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w = (float(v) for v in arr[3:7])


#: keep-last depth of /cdpr/cable_lengths and /cdpr/margins (as controller_node's stream_depth)
STREAM_DEPTH = 2000
#: most poses (or trajectory points) one CheckPath request may have (more: MALFORMED_REQUEST)
MAX_PATH_POSES = 100_000

#: Every parameter of model_node (docs/interfaces.md's table is generated from these). Only
#: ``capacity_threshold`` is live (the next CheckPath uses it); the others are read at start.
SPECS: tuple[ParamSpec, ...] = (
    spec("robot_file", str, "robot description: a name of config/robot/, a YAML path or caspr:<bodies.xml>; empty = "
         "the paper's 8-cable robot", live=False),
    spec("scenario", str, "scenario of config/scenarios whose obstacles are shown and checked; empty = none",
         live=False),
    spec("frame_id", str, "base frame of published headers and markers", live=False, non_empty=True),
    spec("publish_rate", float, "max rate [Hz] of scene-marker republishing after the pose changed; 0 = once at "
         "start", 0.1, 100.0, live=False, zero_ok=True),
    spec("wrench_space", str, "wrench space of the capacity margin: full (6-D) | task (fx, fy, fz, mz)",
         live=False, choices=WRENCH_SPACES),
    spec("capacity_threshold", float, "normalized gammaC CheckPath requires when a request gives 0 (0 = wrench "
         "feasible)", 0.0, 1.0),
)
DEFAULTS: dict[str, Any] = {"robot_file": "", "scenario": "icra2021", "frame_id": "cdpr_base", "publish_rate": 10.0,
                            "wrench_space": "full", "capacity_threshold": 0.0}


def markdown_table() -> str:
    """The parameter table of docs/interfaces.md (model_node)."""
    return params_table(SPECS, DEFAULTS)


class ModelNode(Node):
    """Publishes the kinematics and margins of each platform pose it receives."""

    def __init__(self) -> None:
        super().__init__("model_node")
        p = declare(self, SPECS, DEFAULTS)
        refuse_at_start("model_node", start_problems(SPECS, p))     # error [BAD_PARAMETER], exit 2
        self.add_on_set_parameters_callback(lambda params: check_set(self, SPECS, params))
        self.wrench_space = self.get_parameter("wrench_space").value
        task_rows(self.wrench_space)                      # an unknown value stops the node at start (code 2)
        robot_file = self.get_parameter("robot_file").value
        self.robot = load_robot(robot_file)
        self.frame_id = self.get_parameter("frame_id").value
        self.scene_name = self.get_parameter("scenario").value
        initial = self._load_scene(self.scene_name) if self.scene_name else None
        self._scenes: dict[str, Any] = {} if initial is None else {self.scene_name: initial}
        if initial is not None and getattr(initial, "start", None) is not None:
            self._pose = np.asarray(initial.start, dtype=np.float64)
        else:
            self._pose = np.asarray(self.robot.reference_pose, dtype=np.float64)
        from .scene import Scene
        from .scene_ops import VersionedScene
        self.live = VersionedScene(initial if initial is not None else Scene(self.robot, [], name="none"))
        self._marker_pose = self._pose.copy()   # the pose the last /cdpr/scene markers show
        self._scene_dirty = True

        latched = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        # one message per pose received; a deep history is the reliable writers' resend buffer, so
        # a recorder stalled for a few seconds still gets every computed sample
        stream = QoSProfile(depth=STREAM_DEPTH, history=HistoryPolicy.KEEP_LAST,
                            reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
        self.lengths_pub = self.create_publisher(JointState, "/cdpr/cable_lengths", stream)
        self.margins_pub = self.create_publisher(Margins, "/cdpr/margins", stream)
        self.scene_pub = self.create_publisher(MarkerArray, "/cdpr/scene", latched)
        self.planning_scene_pub = self.create_publisher(PlanningScene, "/cdpr/planning_scene", latched)
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.errors = 0                     # exceptions caught by the callback boundary
        self.error_boundary = ErrorBoundary(self, on_caught=self._on_caught)
        self.create_subscription(PoseStamped, "/cdpr/platform_pose", self._guarded(self._on_pose), 10)
        self.create_service(EvaluatePose, "/cdpr/evaluate_pose", self._guarded(self._on_evaluate, service=True))
        self.create_service(ApplyScene, "/cdpr/apply_scene", self._guarded(self._on_apply_scene, service=True))
        self.create_service(CheckPath, "/cdpr/check_path", self._guarded(self._on_check_path, service=True))
        self._publish_planning_scene()
        self._publish_scene()
        rate = float(self.get_parameter("publish_rate").value)
        if rate > 0:
            self.create_timer(1.0 / rate, self._guarded(self._on_timer))
        self.get_logger().info(
            f"robot '{self.robot.name}' ({self.robot.num_cables} cables, r = {self.robot.characteristic_length:.4f} m), "
            f"scenario '{self.scene_name or '(none)'}' (scene v{self.live.version}), frame '{self.frame_id}'")
        margins_jit.warm_up(self.robot)     # compile or load the margins kernel before the first pose
        print("model_node ready", flush=True)

    # ------------------------------------------------------------------ callback boundary
    def _guarded(self, fn: Callable[..., Any], *, service: bool = False) -> Callable[..., Any]:
        """``fn`` inside the node's error boundary (see the module docstring); a service's
        answer to an exception is :meth:`_internal_error`."""
        on_error = self._service_error if service else None
        return self.error_boundary.wrap(fn.__name__, fn, on_error=on_error)

    def _service_error(self, exc: Exception, *args: Any) -> Any:
        return self._internal_error(args[-2], args[-1], f"internal error: {error_text(exc)}")

    def _on_caught(self, err: CaughtError) -> None:
        self.errors += 1
        self._diagnose(DiagnosticStatus.ERROR, f"{err.what}: {err.message}")

    def _internal_error(self, request: Any, response: Any, text: str) -> Any:
        """``response`` of any of the node's services answering INTERNAL_ERROR (ApplyScene: one
        code per operation of ``request``; the scene is unchanged)."""
        if isinstance(response, ApplyScene.Response):
            n = max(len(getattr(request, "operations", [])), 1)
            response.codes = [ApplyScene.Response.INTERNAL_ERROR] * n
            response.messages = [text] * n
            response.version = int(self.live.version)
            return response
        response.error_code = type(response).INTERNAL_ERROR
        response.message = text
        return response

    def _diagnose(self, level: bytes, message: str) -> None:
        try:
            st = DiagnosticStatus(level=level, name="cdpr_model: model_node", message=message[:500],
                                  hardware_id="model", values=[KeyValue(key="errors", value=str(self.errors))])
            arr = DiagnosticArray(status=[st])
            arr.header.stamp = self.get_clock().now().to_msg()
            self.diag_pub.publish(arr)
        except Exception:  # noqa: BLE001 - a diagnostic must never take the node down
            pass

    def _validated_pose(self, pose: Pose) -> np.ndarray:
        """A message pose as a validated ``(1, 7)`` batch (raises PoseError: malformed/absurd)."""
        return self.robot.checked_poses(pose_to_array(pose))

    # ------------------------------------------------------------------ helpers
    def _load_scene(self, name: str):
        """The node's scenario; '' = none. An unknown name raises (main exits with code 2): the
        node's evaluate_pose answers and markers would otherwise silently omit every obstacle."""
        if not name:
            return None
        from .scene import Scene
        return Scene.load(name, self.robot)

    @property
    def scene(self):
        """The current scene (a snapshot; /cdpr/apply_scene replaces it)."""
        return self.live.scene

    def _scene_for(self, name: str):
        """Scene of a request: '' = the node's current one; raises CdprError(code=UNKNOWN_SCENARIO)."""
        if not name:
            return self.scene
        if name not in self._scenes:
            from .scene import Scene
            self._scenes[name] = Scene.load(name, self.robot)
        return self._scenes[name]

    # ------------------------------------------------------------------ callbacks
    def _on_pose(self, msg: PoseStamped) -> None:
        try:
            if msg.header.frame_id not in ("", self.frame_id):
                raise CdprError(f"header.frame_id '{msg.header.frame_id}' is not the base frame "
                                f"'{self.frame_id}' (or empty): the node has no transforms", code="WRONG_FRAME")
            pose = self._validated_pose(msg.pose)
            lengths = self.robot.cable_lengths(pose)[0]
            ms = self.robot.margins(pose[0], wrench_space=self.wrench_space)
            check_margins(ms)
        except CdprError as exc:
            self.get_logger().warning(f"ignoring platform pose: {exc}", throttle_duration_sec=2.0)
            self._diagnose(DiagnosticStatus.WARN, f"ignored platform pose: {exc}")
            return
        header = Header(stamp=msg.header.stamp, frame_id=self.frame_id)
        js = JointState(header=header, name=self.robot.cable_names, position=[float(v) for v in lengths])
        self.lengths_pub.publish(js)
        self.margins_pub.publish(margins_msg(ms, 0, header))
        if not np.array_equal(pose[0], self._pose):
            self._pose = pose[0]
            if np.max(np.abs(self._pose - self._marker_pose)) > MARKER_DEADBAND:
                self._scene_dirty = True        # a held pose jitters by ~1e-13: no markers for that

    def _on_timer(self) -> None:
        if self._scene_dirty:
            self._publish_scene()

    def _on_evaluate(self, request: EvaluatePose.Request, response: EvaluatePose.Response) -> EvaluatePose.Response:
        codes = EvaluatePose.Response
        try:        # as planner_node: a scenario that cannot be used (absent, another robot's, broken)
            scene = self._scene_for(request.scenario)
        except CdprError as exc:
            response.error_code, response.message = codes.UNKNOWN_SCENARIO, str(exc)
            return response
        try:
            pose = self._validated_pose(request.pose)
            lengths = self.robot.cable_lengths(pose)[0]
            ms = self.robot.margins(pose[0], wrench_space=self.wrench_space)
            check_margins(ms)
        except SingularPoseError as exc:
            response.error_code, response.message = codes.SINGULAR_POSE, str(exc)
            return response
        except NumericalError as exc:
            response.error_code, response.message = codes.INTERNAL_ERROR, f"internal error: {exc}"
            return response
        except CdprError as exc:
            response.error_code, response.message = codes.MALFORMED_REQUEST, str(exc)
            return response
        response.cable_names = self.robot.cable_names
        response.cable_lengths = [float(v) for v in lengths]
        response.margins = margins_msg(ms, 0, Header(stamp=self.get_clock().now().to_msg(), frame_id=self.frame_id))
        response.inside_frame = bool(self.robot.inside_frame(pose)[0])
        try:
            cols = scene.collisions(pose[0])
            clr = scene.clearance(pose[0])
        except CdprError as exc:
            response.error_code, response.message = codes.MALFORMED_REQUEST, str(exc)
            return response
        response.collisions = [c.label for c in cols]
        response.in_collision = bool(cols)
        response.min_cable_obstacle_clearance = float(clr.cable_obstacle)
        response.min_platform_obstacle_clearance = float(clr.platform_obstacle)
        response.min_cable_cable_clearance = float(clr.cable_cable)
        response.min_cable_platform_clearance = float(clr.cable_platform)
        response.message = "ok"
        response.error_code = codes.SUCCESS
        return response

    def _on_apply_scene(self, request: ApplyScene.Request, response: ApplyScene.Response) -> ApplyScene.Response:
        ops = scene_msgs.operations_from_msgs(request.operations)
        result = self.live.apply(ops, platform_pose=self._pose)
        response.version = int(result.version)
        response.codes = [int(c) for c in result.codes]
        response.messages = list(result.messages)
        if result.applied and (result.changed or result.removed):
            self.get_logger().info(
                f"scene v{result.version}: {len(result.changed)} added/moved {list(result.changed)[:8]}, "
                f"{len(result.removed)} removed {list(result.removed)[:8]} ({result.seconds * 1000:.1f} ms)")
            self._publish_planning_scene()
            self._publish_scene()
        elif not result.applied:
            refused = [m for c, m in zip(result.codes, result.messages) if c != ApplyScene.Response.NOT_APPLIED]
            self.get_logger().warning(f"apply_scene refused (scene stays v{result.version}): {'; '.join(refused)[:400]}",
                                      throttle_duration_sec=1.0)
            self._diagnose(DiagnosticStatus.WARN, f"apply_scene refused: {'; '.join(refused)}")
        return response

    def _on_check_path(self, request: CheckPath.Request, response: CheckPath.Response) -> CheckPath.Response:
        from .path_validity import check_path, poses_from_lengths
        codes = CheckPath.Response
        scene, version = self.live.snapshot()
        response.scene_version = int(version)
        has_path, has_traj = len(request.path.poses) > 0, len(request.trajectory.points) > 0
        times = None
        try:
            if has_path == has_traj:
                raise CdprError("give either a path or a trajectory (exactly one of them non-empty)")
            threshold = float(request.capacity_threshold) or float(self.get_parameter("capacity_threshold").value)
            if not math.isfinite(threshold):
                raise CdprError(f"capacity_threshold must be finite, got {request.capacity_threshold}")
            if has_path:
                frames = {request.path.header.frame_id} | {p.header.frame_id for p in request.path.poses}
                wrong = sorted(f for f in frames if f not in ("", self.frame_id))
                if wrong:
                    raise CdprError(f"frame {wrong[0]!r}: poses must be in {self.frame_id!r} (or '')")
                if len(request.path.poses) > MAX_PATH_POSES:
                    raise CdprError(f"{len(request.path.poses)} poses: at most {MAX_PATH_POSES} per request")
                poses = self.robot.checked_poses(np.array([pose_to_array(p.pose) for p in request.path.poses]))
            else:
                traj = request.trajectory
                if traj.header.frame_id not in ("", self.frame_id):
                    raise CdprError(f"frame {traj.header.frame_id!r}: the trajectory must be in {self.frame_id!r} (or '')")
                if len(traj.points) > MAX_PATH_POSES:
                    raise CdprError(f"{len(traj.points)} points: at most {MAX_PATH_POSES} per request")
                lengths = [list(pt.positions) for pt in traj.points]
                if any(len(row) != len(traj.joint_names) for row in lengths):
                    raise CdprError("every trajectory point needs one position per joint name")
                times = np.array([pt.time_from_start.sec + 1e-9 * pt.time_from_start.nanosec for pt in traj.points])
                poses = self.robot.checked_poses(poses_from_lengths(scene, traj.joint_names, lengths, self._pose))
        except CdprError as exc:
            response.error_code, response.message = codes.MALFORMED_REQUEST, str(exc)
            return response
        got = check_path(scene, poses, capacity_threshold=threshold, wrench_space=self.wrench_space, times=times)
        response.valid = bool(got.valid)
        response.first_invalid_index = int(got.first_invalid_index)
        response.first_invalid_arc_length = float(got.first_invalid_arc_length)
        response.reason = got.reason
        response.error_code = codes.SUCCESS
        response.message = (f"valid: {poses.shape[0]} poses in scene v{version}" if got.valid else
                            f"invalid at {got.at} {got.first_invalid_index} (arc length "
                            f"{got.first_invalid_arc_length:.3f} m): {got.reason}")
        return response

    # ------------------------------------------------------------------ markers
    def _publish_planning_scene(self) -> None:
        scene, version = self.live.snapshot()
        self.planning_scene_pub.publish(scene_msgs.planning_scene_msg(
            scene.obstacles, version, scenario=self.scene_name, robot=self.robot.name, frame_id=self.frame_id,
            stamp=self.get_clock().now().to_msg()))

    def _publish_scene(self) -> None:
        self.scene_pub.publish(self.scene_markers(self._pose))
        self._marker_pose = self._pose.copy()
        self._scene_dirty = False

    def scene_markers(self, pose: np.ndarray) -> MarkerArray:
        """Frame edges, exit points, cables and platform at ``pose``, plus the current scene's
        obstacles and its version (:func:`~cdpr_model.scene_msgs.obstacle_markers`)."""
        robot = self.robot
        stamp = self.get_clock().now().to_msg()
        out = MarkerArray()

        def marker(ns: str, mid: int, kind: int) -> Marker:
            m = Marker()
            m.header.frame_id = self.frame_id
            m.header.stamp = stamp
            m.ns, m.id, m.type, m.action = ns, mid, kind, Marker.ADD
            m.pose.orientation.w = 1.0
            return m

        lo, hi = robot.frame_min, robot.frame_max
        corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
        edges = [(i, j) for i in range(8) for j in range(i + 1, 8)
                 if np.count_nonzero(corners[i] != corners[j]) == 1]
        frame = marker("frame", 0, Marker.LINE_LIST)
        frame.scale.x = 0.01
        frame.color = _color(0.6, 0.6, 0.6)
        frame.points = [_point(corners[k]) for e in edges for k in e]
        out.markers.append(frame)

        exits = marker("exit_points", 0, Marker.SPHERE_LIST)
        exits.scale.x = exits.scale.y = exits.scale.z = 0.04
        exits.color = _color(0.1, 0.3, 0.9)
        exits.points = [_point(a) for a in robot.exit_points]
        out.markers.append(exits)

        cables = marker("cables", 0, Marker.LINE_LIST)
        cables.scale.x = max(2 * robot.cable_radius, 0.004)
        try:
            anchors = robot.anchor_positions(pose)[0]
            ms = robot.margins(pose, wrench_space=self.wrench_space)
            feasible = bool(ms.wrench_feasible[0])
        except CdprError:
            anchors, feasible = robot.exit_points.copy(), False
        cables.color = _color(0.1, 0.7, 0.1) if feasible else _color(0.9, 0.1, 0.1)
        cables.points = [_point(p) for a, b in zip(robot.exit_points, anchors) for p in (a, b)]
        out.markers.append(cables)

        platform = marker("platform", 0, Marker.CUBE)
        _set_pose(platform.pose, pose)
        platform.scale.x, platform.scale.y, platform.scale.z = (float(v) for v in robot.platform_size)
        platform.color = _color(0.9, 0.6, 0.1, 0.9)
        out.markers.append(platform)

        scene, version = self.live.snapshot()
        label = [0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1]), hi[2] + 0.2]
        out.markers += scene_msgs.obstacle_markers(scene.obstacles, version, frame_id=self.frame_id, stamp=stamp,
                                                   label_at=label)
        return out


def main(args: list[str] | None = None) -> int:
    return run_node("model_node", ModelNode, args)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
