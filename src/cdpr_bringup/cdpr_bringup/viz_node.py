"""viz_node: the suite's live 3-D view over the Foxglove WebSocket protocol (no RViz needed).

A thin adapter: ROS messages in, :mod:`cdpr_bringup.viz.scene` builds the content, the
``foxglove-sdk`` server (subprotocol ``foxglove.sdk.v1``) sends it to Foxglove. Open
``ws://localhost:8765`` in Foxglove with ``config/foxglove/cdpr_layout.json``
(docs/visualization.md).

Subscribes  /cdpr/platform_pose, /cdpr/joint_states, /cdpr/margins, /cdpr/controller_status,
            /cdpr/planned_path, /cdpr/cable_trajectory, /cdpr/scene (obstacle markers)
Serves      /viz/scene               foxglove.SceneUpdate (protobuf): frame, exit points,
                                     obstacles, platform, cables coloured by tension, planned path,
                                     executed trail
            /cdpr/margins            JSON mirror of cdpr_interfaces/Margins
            /cdpr/joint_states       JSON mirror of sensor_msgs/JointState (effort = tensions [N])
            /cdpr/controller_status  JSON mirror of cdpr_interfaces/ControllerStatus (main fields)
            /viz/tracking_error      JSON: planned − executed straight-line cable lengths [m]
                                     (with each scene update)

Parameters (config/viz.yaml): host (127.0.0.1), port (8765), robot_file, frame_id,
scene_rate [Hz, wall] (default 60; 0 = one scene update per pose; the trail still takes every
pose), static_period [s], trail_max_points, trail_min_step [m], workspace_mesh (an STL/PLY of
``workspace_map --3d``, sent as entity ``workspace`` when a client subscribes). The plot channels carry every
message. Nothing is built for a channel without a subscribed client.

    ros2 run cdpr_bringup viz_node --ros-args --params-file config/viz.yaml
"""
from __future__ import annotations

import math
import sys
import threading
import time
from typing import Any, cast

from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path as PathMsg
from rclpy.executors import SingleThreadedExecutor
from rclpy.serialization import deserialize_message
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory
from visualization_msgs.msg import MarkerArray

from cdpr_interfaces.msg import ControllerStatus, Margins
from cdpr_model.errors import CdprError
from cdpr_model.node_main import CaughtError, ErrorBoundary, run_node
from cdpr_model.node_params import check_set, declare, refuse_at_start, start_problems
from cdpr_model.params import ParamSpec, spec
from cdpr_model.params import markdown_table as params_table
from cdpr_model.robot_files import load_robot

from .viz.scene import (JSON_CHANNELS, SCENE_TOPIC, SCHEMAS, TRACKING_TOPIC, ObstacleShape, SceneBuilder,
                        TrackingError, VizError, load_mesh, obstacle_from_marker, tracking_payload)


def _t(stamp: Any) -> float:
    return stamp.sec + 1e-9 * stamp.nanosec


def _header(h: Any) -> dict[str, Any]:
    return {"stamp": {"sec": int(h.stamp.sec), "nanosec": int(h.stamp.nanosec)}, "frame_id": h.frame_id}


def _pose7(p: Any) -> list[float]:
    return [p.position.x, p.position.y, p.position.z, p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w]


#: Keep-last depth of the viz node's subscriptions to the full-rate streams (see __init__).
STREAM_DEPTH = 2000
#: Exceptions that mean a bad message (logged as a warning, without traceback, and skipped).
_BAD_INPUT: tuple[type[BaseException], ...] = (CdprError, ValueError, TypeError)

#: Every parameter of viz_node (all read at start: read-only; docs/interfaces.md's table is
#: generated from these).
SPECS: tuple[ParamSpec, ...] = (
    spec("host", str, "address the Foxglove WebSocket server binds to (loopback by default)", live=False,
         non_empty=True),
    spec("port", int, "TCP port of the server (0 = any free port, printed in the ready line)", 1, 65535, live=False,
         zero_ok=True),
    spec("robot_file", str, "robot: a config/robot name, a YAML file or caspr:...; empty = the paper's robot",
         live=False),
    spec("frame_id", str, "frame of the scene entities", live=False, non_empty=True),
    spec("scene_rate", float, "max scene updates per wall second; 0 = one per platform pose", 0.1, 1000.0, live=False,
         zero_ok=True),
    spec("static_period", float, "frame, obstacles, planned path and whole trail are resent this often [s]", 0.05,
         3600.0, live=False),
    spec("trail_max_points", int, "executed trail: most recent positions kept", 2, 1_000_000, live=False),
    spec("trail_min_step", float, "executed trail: spacing of its points [m]", 0.0, 10.0, live=False),
    spec("workspace_mesh", str, "an STL/PLY workspace boundary (workspace_map --3d) shown as entity 'workspace'; "
         "empty = none", live=False),
)
DEFAULTS: dict[str, Any] = {"host": "127.0.0.1", "port": 8765, "robot_file": "", "frame_id": "cdpr_base",
                            "scene_rate": 60.0, "static_period": 2.0, "trail_max_points": 5000,
                            "trail_min_step": 0.002, "workspace_mesh": ""}


def markdown_table() -> str:
    """The parameter table of docs/interfaces.md (viz_node)."""
    return params_table(SPECS, DEFAULTS)


class _Listener:
    """foxglove ServerListener: remembers that a client subscribed to the scene (called from the
    SDK's thread; the node resends the static entities from its own thread)."""

    def __init__(self) -> None:
        self.scene_subscribed = threading.Event()

    def on_subscribe(self, client: Any, channel: Any) -> None:
        if channel.topic == SCENE_TOPIC:
            self.scene_subscribed.set()

    def on_unsubscribe(self, client: Any, channel: Any) -> None:
        pass


class VizNode(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__("viz_node", **kwargs)
        import foxglove
        from foxglove.channels import SceneUpdateChannel

        from .viz.convert import scene_update

        self._to_msg = scene_update
        p = declare(self, SPECS, DEFAULTS)
        refuse_at_start("viz_node", start_problems(SPECS, p))     # error [BAD_PARAMETER], exit 2
        self.add_on_set_parameters_callback(lambda params: check_set(self, SPECS, params))
        self.robot = load_robot(str(p["robot_file"]))       # the same robot spec as the other nodes
        self.frame_id = str(p["frame_id"])
        rate = float(p["scene_rate"])
        self._min_interval = 1.0 / rate if rate > 0 else 0.0
        self.builder = SceneBuilder(self.robot, self.frame_id, int(p["trail_max_points"]), float(p["trail_min_step"]))
        self.tracking = TrackingError(self.robot)
        self._workspace = load_mesh(str(p["workspace_mesh"])) if str(p["workspace_mesh"]).strip() else None
        self._obstacles: list[ObstacleShape] = []
        self._path: list[list[float]] | None = None
        self._tensions: list[float] | None = None
        self._last_scene = -math.inf
        self._last_static = -math.inf
        self._static_period = float(p["static_period"])
        self.counts = {"poses": 0, "scene_updates": 0, "errors": 0}
        self._stats_at = (time.monotonic(), dict(self.counts))

        self._fox = foxglove.Context()
        self.listener = _Listener()
        try:
            self.server = foxglove.start_server(name="cdpr-afg viz_node", host=str(p["host"]), port=int(p["port"]),
                                                context=self._fox,
                                                # a duck-typed listener (the SDK calls the methods it defines)
                                                server_listener=cast(Any, self.listener))
        except (RuntimeError, ValueError, OverflowError, TypeError) as exc:   # taken port, bad host or port number
            raise VizError(f"cannot serve on {p['host']}:{p['port']}: {exc}", code="VIZ_SERVER_FAILED") from None
        self.port = int(self.server.port)
        self.host = str(p["host"])
        self.ch_scene = SceneUpdateChannel(SCENE_TOPIC, context=self._fox)
        self.ch_json = {
            topic: foxglove.Channel(topic, schema={"title": schema, **SCHEMAS[schema]}, message_encoding="json",
                                    context=self._fox)
            for topic, schema in JSON_CHANNELS.items()}

        latched = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        # The large, rare messages (a trajectory of ~1000 points, the planned path) arrive as raw
        # bytes and are deserialized in a worker thread, so the executor keeps taking the
        # full-rate topics meanwhile. One lock guards the state both touch, held only briefly.
        self._lock = threading.Lock()
        # every callback runs inside the suite's error boundary: a bad message is skipped with a
        # warning, a bug is logged with its traceback; the view goes on
        self.error_boundary = ErrorBoundary(self, on_caught=self._count_error, throttle=2.0)
        guard = self.error_boundary.wrap
        # Deep queues for the full-rate streams: while the worker thread deserializes a large
        # trajectory it holds the GIL for a few hundred ms, just when the controller starts
        # (~500 poses/s at real_time_factor 4); with 50 the first part of the run was dropped
        # from the view and its trail. 2000 = the controller's own stream_depth.
        self.create_subscription(PoseStamped, "/cdpr/platform_pose", self._on_pose, STREAM_DEPTH)
        self.create_subscription(JointState, "/cdpr/joint_states", guard("joint states", self._on_joints,
                                                                           expected=_BAD_INPUT), STREAM_DEPTH)
        self.create_subscription(Margins, "/cdpr/margins", guard("margins", self._on_margins, expected=_BAD_INPUT),
                                 STREAM_DEPTH)
        self.create_subscription(ControllerStatus, "/cdpr/controller_status",
                                 guard("controller status", self._on_status, expected=_BAD_INPUT), latched)
        self.create_subscription(PathMsg, "/cdpr/planned_path", self._in_background(PathMsg, self._on_path),
                                 latched, raw=True)
        self.create_subscription(JointTrajectory, "/cdpr/cable_trajectory",
                                 self._in_background(JointTrajectory, self._on_trajectory), latched, raw=True)
        self.create_subscription(MarkerArray, "/cdpr/scene", self._on_markers, latched)
        self.create_timer(0.1, guard("timer", self._on_timer))
        self.get_logger().info(f"robot '{self.robot.name}', frame '{self.frame_id}', "
                               f"scene {'every pose' if rate <= 0 else f'<= {rate:g} Hz'}")
        print(f"viz_node ready: serving ws://{self.host}:{self.port} (Foxglove WebSocket, foxglove.sdk.v1)",
              flush=True)

    # ------------------------------------------------------------------ helpers
    def _guard(self, what: str, fn: Any, *args: Any) -> None:
        """Run ``fn(*args)`` under the lock inside the error boundary (bad input: skipped)."""
        def locked() -> None:
            with self._lock:
                fn(*args)
        self.error_boundary.run(what, locked, expected=_BAD_INPUT)

    def _count_error(self, err: CaughtError) -> None:
        self.counts["errors"] += 1

    def _in_background(self, msg_type: Any, handler: Any) -> Any:
        """A raw-subscription callback that deserializes and handles the message in a thread."""
        what = f"a {msg_type.__name__} message"

        def work(data: bytes) -> None:
            self.error_boundary.run(what, lambda: handler(deserialize_message(data, msg_type)), expected=_BAD_INPUT)

        def callback(data: bytes) -> None:
            threading.Thread(target=work, args=(bytes(data),), name=f"viz-{msg_type.__name__}", daemon=True).start()
        return callback

    def _log_json(self, topic: str, doc: dict[str, Any]) -> None:
        ch = self.ch_json[topic]
        if ch.has_sinks():
            ch.log(doc)

    def _send_static(self, subscribed: bool = False) -> None:
        now = time.time()
        self._last_static = time.monotonic()
        if not self.ch_scene.has_sinks():
            return
        parts = [self.builder.static_update(self._obstacles, now), self.builder.trail_update(now)]
        if subscribed and self._workspace is not None:       # large and unchanging: once per subscription
            parts.append(self.builder.workspace_update(*self._workspace, now))
        if self._path is not None:
            parts.append(self.builder.path_update(self._path, now))
        self.ch_scene.log(self._to_msg({"deletions": [d for u in parts for d in u["deletions"]],
                                        "entities": [e for u in parts for e in u["entities"]]}))

    # ------------------------------------------------------------------ callbacks
    def _on_timer(self) -> None:
        now = time.monotonic()
        if now - self._stats_at[0] >= 10.0:         # a stats line every 10 s while poses arrive
            t0, c0 = self._stats_at
            if self.counts["poses"] > c0["poses"]:
                self.get_logger().info(
                    f"stats: {self.counts['poses']} poses in ({(self.counts['poses'] - c0['poses']) / (now - t0):.0f}/s), "
                    f"{self.counts['scene_updates']} scene updates out, {self.counts['errors']} bad messages")
            self._stats_at = (now, dict(self.counts))
        if self.listener.scene_subscribed.is_set():
            self.listener.scene_subscribed.clear()
            self._guard("static scene", self._send_static, True)
        elif self._static_period > 0 and time.monotonic() - self._last_static >= self._static_period:
            self._guard("static scene", self._send_static)

    def _on_pose(self, msg: PoseStamped) -> None:
        self._guard("platform pose", self._pose, msg)

    def _pose(self, msg: PoseStamped) -> None:
        self.counts["poses"] += 1
        t = _t(msg.header.stamp)
        pose = _pose7(msg.pose)
        now = time.monotonic()
        if now - self._last_scene < self._min_interval:
            self.builder.observe(pose, t)   # the trail takes every pose
            return
        self._last_scene = now
        if self.ch_scene.has_sinks():
            self.ch_scene.log(self._to_msg(self.builder.pose_update(pose, t, self._tensions)))
            self.counts["scene_updates"] += 1
        else:
            self.builder.observe(pose, t)   # keep the trail for a client that connects later
        if self.ch_json[TRACKING_TOPIC].has_sinks():   # at the scene rate: one kinematics call per update
            err = self.tracking.error(pose, t)
            if err is not None:
                self.ch_json[TRACKING_TOPIC].log(tracking_payload(err, t, self.frame_id))

    def _on_joints(self, msg: JointState) -> None:
        tensions = list(msg.effort) if len(msg.effort) == self.robot.num_cables else None
        with self._lock:
            self._tensions = tensions
        self._log_json("/cdpr/joint_states", {"header": _header(msg.header), "name": list(msg.name),
                                              "position": list(msg.position), "velocity": list(msg.velocity),
                                              "effort": list(msg.effort)})

    def _on_margins(self, msg: Margins) -> None:
        self._log_json("/cdpr/margins", {"header": _header(msg.header), "capacity": msg.capacity,
                                         "capacity_raw": msg.capacity_raw, "dexterity": msg.dexterity,
                                         "global_index": msg.global_index, "wrench_feasible": msg.wrench_feasible,
                                         "wrench_space": msg.wrench_space})

    def _on_status(self, msg: ControllerStatus) -> None:
        with self._lock:
            if msg.state == ControllerStatus.STATE_RUNNING and self.tracking.times is not None:
                self.tracking.start_time = _t(msg.header.stamp) - msg.sim_time
        self._log_json("/cdpr/controller_status", {
            "header": _header(msg.header), "state": msg.state, "state_name": msg.state_name, "progress": msg.progress,
            "sim_time": msg.sim_time, "tracking_error_rms": msg.tracking_error_rms,
            "tracking_error_max": msg.tracking_error_max, "min_tension": msg.min_tension,
            "max_tension": msg.max_tension, "active_faults": list(msg.active_faults)})

    def _on_path(self, msg: PathMsg) -> None:
        path = [[ps.pose.position.x, ps.pose.position.y, ps.pose.position.z] for ps in msg.poses]

        def load() -> None:
            self._path = path
            self._send_static()
        self._guard("planned path", load)

    def _on_trajectory(self, msg: JointTrajectory) -> None:
        times = [_t(pt.time_from_start) for pt in msg.points]      # outside the lock: ~1000 points
        lengths = [list(pt.positions) for pt in msg.points]

        def load() -> None:
            self.builder.reset_trail()
            self.tracking.set_trajectory(times, lengths)
        self._guard("cable trajectory", load)

    def _on_markers(self, msg: MarkerArray) -> None:
        obstacles = [m for m in msg.markers if m.ns == "obstacles"]

        def load() -> None:
            if obstacles or not self._obstacles:
                self._obstacles = [obstacle_from_marker(m.text or f"{m.ns}_{m.id}", m.type,
                                                        (m.scale.x, m.scale.y, m.scale.z), _pose7(m.pose))
                                   for m in obstacles]
                self._send_static()
        self._guard("scene markers", load)

    def destroy_node(self) -> None:
        print(f"viz_node stats: {self.counts['poses']} poses in, {self.counts['scene_updates']} scene updates out, "
              f"{self.counts['errors']} bad messages", flush=True)
        try:
            self.server.stop()
        finally:
            super().destroy_node()


def start_in_process(context: Any = None, parameter_overrides: list | None = None) -> tuple["VizNode", Any]:
    """A VizNode spun by its own executor thread (``cdpr-replay --viz``); returns (node, stop())."""
    kwargs: dict[str, Any] = {}
    if context is not None:
        kwargs["context"] = context
    if parameter_overrides:
        kwargs["parameter_overrides"] = parameter_overrides
    node = VizNode(**kwargs)
    executor = SingleThreadedExecutor(context=context) if context is not None else SingleThreadedExecutor()
    executor.add_node(node)
    thread = threading.Thread(target=executor.spin, name="viz_node", daemon=True)
    thread.start()

    def stop() -> None:
        executor.shutdown(timeout_sec=2.0)
        thread.join(timeout=2.0)
        node.destroy_node()
    return node, stop


def main(args: list[str] | None = None) -> int:
    return run_node("viz_node", VizNode, args)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
