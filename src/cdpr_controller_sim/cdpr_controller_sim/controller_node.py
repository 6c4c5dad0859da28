"""controller_node: the simulated experiment as a ROS 2 node (thin adapter over
:class:`cdpr_controller_sim.ControllerSimulation`).

Subscribes ``/cdpr/cable_trajectory`` (trajectory_msgs/JointTrajectory, reliable +
transient-local, depth 1: a trajectory published before the node started is still
received). Publishes ``/cdpr/joint_states`` (sensor_msgs/JointState: encoder cable length as
position [m], its rate as velocity [m/s], tension as effort [N]), ``/cdpr/platform_pose``
(geometry_msgs/PoseStamped, frame ``cdpr_base``), ``/cdpr/controller_status``
(cdpr_interfaces/ControllerStatus, at ``status_rate`` and once more at the end of a run with
the executed-vs-planned comparison), ``/diagnostics`` and ``/clock`` (sim time).

The simulation runs in its own thread, paced at ``real_time_factor`` simulated seconds per
wall second (0 = as fast as possible); stamps are simulated time. While no trajectory runs
the platform holds the scenario's start pose (or the last commanded point).

Refusals, each logged and counted in ``ControllerStatus.trajectories_refused`` with the text
in ``last_refusal``: a trajectory arriving while another one runs (``BUSY``; the running one
goes on); one published before this node started (``STALE_TRAJECTORY``: a latched message of
an earlier session; executed only with ``execute_latched_trajectory: true``); a malformed one
(``MALFORMED_TRAJECTORY: <reason>``, also the state FAULTED with that fault when nothing runs;
limits: see :func:`~cdpr_controller_sim.faults.check_limits`). An unexpected exception in a
callback or in the simulation loop is logged and becomes an ``INTERNAL_ERROR`` fault (the
platform holds its measured pose); the node keeps running. Ctrl-C / SIGTERM (also repeated, as
under ``ros2 launch``) ends the simulation thread, drains the publishers and exits with code 0
(:func:`cdpr_model.node_main.run_node`).
"""
from __future__ import annotations

import math
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import rclpy
from builtin_interfaces.msg import Time as TimeMsg
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from cdpr_interfaces.msg import ControllerStatus
from cdpr_model import pose_from_xyz_yaw
from cdpr_model.errors import CdprError
from cdpr_model.node_main import run_node
from cdpr_model.paths import config_path

from .config import ControllerConfig, parameters_from_document
from .experiment import STATE_RUNNING, ControllerSimulation, ExperimentResult, PathComparison
from .trajectory import trajectory_from_lengths

DEFAULT_START = (1.8, 0.4, 0.1)

# name: (description, range or None); defaults come from config/controller.yaml
_DESCRIPTIONS: dict[str, tuple[str, tuple[float, float] | None]] = {
    "robot_file": ("robot description YAML; empty = config/robot/icra2021_8cable.yaml", None),
    "scenario": ("scenario name in config/scenarios (obstacles, start pose); 'none' = no obstacles and no collision monitoring", None),
    "real_time_factor": ("simulated seconds per wall second; 0 = as fast as possible", (0.0, 1000.0)),
    "joint_state_rate": ("rate of /cdpr/joint_states and /cdpr/platform_pose [Hz, sim time]", (1.0, 1000.0)),
    "status_rate": ("rate of /cdpr/controller_status and /diagnostics [Hz, sim time]", (0.1, 100.0)),
    "clock_rate": ("rate of /clock [Hz, sim time]", (1.0, 1000.0)),
    "stream_depth": ("keep-last depth of /cdpr/joint_states, /cdpr/platform_pose and /clock: a reliable "
                     "subscriber (the recorder) that stalls loses nothing while it is shorter than "
                     "this many messages", (1, 1_000_000)),
    "frame_id": ("frame of /cdpr/platform_pose", None),
    "scale_to_robot": ("scale the winch, cable and PID constants with the robot's t_max / reference_max_tension", None),
    "reference_max_tension": ("t_max of the robot the winch, cable and PID constants are tuned for [N]", (1e-3, 1e7)),
    "control_rate": ("PID and RK4 step rate [Hz]", (1000.0, 20000.0)),
    "drum_radius": ("winch drum radius rho [m]", (1e-4, 1.0)),
    "rotor_inertia": ("rotor inertia reflected to the drum [kg m^2]", (1e-8, 10.0)),
    "viscous_friction": ("winch viscous friction [N m s/rad]", (0.0, 10.0)),
    "torque_limit": ("motor torque limit [N m]", (1e-3, 1000.0)),
    "cable_ea": ("cable axial stiffness EA [N]; k = EA / length", (1.0, 1e8)),
    "cable_specific_damping": ("cable damping C [N s]; c = C / length", (0.0, 1e5)),
    "kp": ("PID proportional gain [N m / m]", (0.0, 1e6)),
    "ki": ("PID integral gain [N m / (m s)]", (0.0, 1e7)),
    "kd": ("PID derivative gain [N m s / m]", (0.0, 1e5)),
    "gravity_feedforward": ("add rho * t_ff, a feasible tension distribution of the weight", None),
    "inertial_feedforward": ("t_ff also balances -M a of the planned acceleration", None),
    "planned_tension_feedforward": ("t_ff = the trajectory's planned tensions (effort) when it carries them", None),
    "winch_feedforward": ("add the rotor inertia and friction feed-forward", None),
    "stretch_compensation": ("encoder reference l_ref / (1 + t_ff / EA)", None),
    "feedforward_reference_tension": ("reference tension of the distribution [N]; 0 = mid of the bounds", (0.0, 1e6)),
    "feedforward_tension_margin": ("own distributions (hold, feed-forward) in [t_min + margin, t_max - margin] where "
                                   "they can [N, for a robot of reference_max_tension]", (0.0, 1e6)),
    "slack_debounce": ("tension below t_min this long -> SLACK_CABLE [s]", (0.0, 10.0)),
    "over_tension_debounce": ("tension above t_max this long -> OVER_TENSION [s]", (0.0, 10.0)),
    "tracking_error_limit": ("|length error| above this -> TRACKING_ERROR [m]", (1e-6, 10.0)),
    "collision_check_rate": ("collision check of the executed pose [Hz]; 0 = off", (0.0, 1000.0)),
    "trajectory_start_tolerance": ("first point vs current cable lengths [m]", (1e-6, 10.0)),
    "trajectory_consistency_tolerance": ("not used by the node (poses come from forward kinematics) [m]",
                                         (1e-6, 10.0)),
    "settle_time": ("hold the final point before SUCCEEDED [s]", (0.0, 100.0)),
    "fault_hold_time": ("recording of the safe stop after a fault [s]", (0.0, 100.0)),
    "log_rate": ("executed-path recording rate [Hz]", (1.0, 1000.0)),
    "comparison_max_samples": ("poses per path in the executed-vs-planned comparison", None),
    "max_trajectory_duration": ("longer trajectories are refused (MALFORMED_TRAJECTORY) [s]", (1e-3, 1e7)),
    "limit_tolerance": ("speeds/accelerations may exceed the robot's limits by this fraction; .inf = no check", None),
    "collision_recovery": ("after a COLLISION, accept a trajectory that does not reduce clearance", None),
    "execute_latched_trajectory": ("execute a trajectory published before this node started "
                                   "(default false: refused as STALE_TRAJECTORY)", None),
}

_FALLBACK = {"robot_file": "", "scenario": "icra2021", "real_time_factor": 4.0, "joint_state_rate": 100.0,
             "status_rate": 10.0, "clock_rate": 100.0, "stream_depth": 2000, "frame_id": "cdpr_base", "execute_latched_trajectory": False}

#: Refusal codes of the node (besides the core's MALFORMED_TRAJECTORY).
BUSY = "BUSY"
STALE_TRAJECTORY = "STALE_TRAJECTORY"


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


class ControllerNode(Node):
    def __init__(self) -> None:
        super().__init__("controller_node")
        self._start_ns = time.time_ns()       # DDS source timestamps are wall-clock ns
        defaults = {**_FALLBACK, **self._config_defaults(), **_file_defaults()}
        for name, (desc, rng) in _DESCRIPTIONS.items():
            value = defaults.get(name)
            if value is None:
                continue
            d = ParameterDescriptor(description=desc)
            if rng is not None and isinstance(value, float):
                d.floating_point_range = [FloatingPointRange(from_value=rng[0], to_value=rng[1], step=0.0)]
            elif rng is not None and isinstance(value, int) and not isinstance(value, bool):
                d.integer_range = [IntegerRange(from_value=int(rng[0]), to_value=int(rng[1]), step=1)]
            self.declare_parameter(name, value, d)
        params = {n: self.get_parameter(n).value for n in _DESCRIPTIONS if self.has_parameter(n)}
        self.config = ControllerConfig.from_parameters(params, source="controller_node parameters")
        robot_file = str(params.get("robot_file") or "")
        from cdpr_model.robot_files import load_robot
        self.robot = load_robot(robot_file)
        self.scene = self._load_scene(str(params.get("scenario") or "icra2021"))
        start = getattr(self.scene, "start", None)
        self.start_pose = np.asarray(start, dtype=np.float64) if start is not None else \
            pose_from_xyz_yaw(np.array(DEFAULT_START), 0.0)
        self.rtf = float(params["real_time_factor"])
        self.frame_id = str(params["frame_id"])
        self.sim = ControllerSimulation(self.robot, self.scene, self.config)
        self.sim.hold(self.start_pose)
        self.names = list(self.robot.cable_names)
        self.dt = self.config.prototype.dt
        self.chunk_steps = max(1, int(round(1.0 / (float(params["joint_state_rate"]) * self.dt))))
        self.status_every = max(1, int(round(1.0 / (float(params["status_rate"]) * self.dt))))
        self.clock_every = max(1, int(round(1.0 / (float(params["clock_rate"]) * self.dt))))
        self.sim_clock_steps = 0               # total steps since the node started
        self._pending: JointTrajectory | None = None
        self._lock = threading.RLock()   # status publishing re-enters from the sim thread
        self._stop = threading.Event()
        self._reported = True
        self._final_comparison: PathComparison | None = None
        self.execute_latched = bool(params.get("execute_latched_trajectory", False))
        self.refused = 0
        self.last_refusal = ""
        self._pending_stale = ""
        self._loop_errors = 0

        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL, history=HistoryPolicy.KEEP_LAST)
        # Reliable with a deep history: a reliable writer's keep-last history is also its resend
        # buffer, so with depth 10 a subscriber that stalls for 20 ms at real_time_factor 0
        # (600 messages/s) loses messages for good.
        stream = QoSProfile(depth=int(params.get("stream_depth", 2000)), history=HistoryPolicy.KEEP_LAST,
                            reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
        self.pub_joints = self.create_publisher(JointState, "/cdpr/joint_states", stream)
        self.pub_pose = self.create_publisher(PoseStamped, "/cdpr/platform_pose", stream)
        self.pub_status = self.create_publisher(ControllerStatus, "/cdpr/controller_status", latched)
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.pub_clock = self.create_publisher(Clock, "/clock", stream)
        self.create_subscription(JointTrajectory, "/cdpr/cable_trajectory", self._on_trajectory, latched)
        self._thread = threading.Thread(target=self._loop, name="cdpr_sim", daemon=True)
        self._thread.start()
        self.get_logger().info(
            f"holding {self.start_pose[:3].round(3).tolist()} (scene: {getattr(self.scene, 'name', 'none')}), "
            f"{1.0 / self.dt:.0f} Hz, real_time_factor {self.rtf:g}, winch/cable/PID constants x"
            f"{self.config.scale_factor(self.robot):.4g} for t_max {self.robot.t_max:g} N")
        print("controller_node ready", flush=True)

    @staticmethod
    def _config_defaults() -> dict[str, Any]:
        c = ControllerConfig()
        out: dict[str, Any] = {"control_rate": 1.0 / c.prototype.dt}
        for group in (c.prototype, c.pid, c.faults):
            out.update({k: v for k, v in group.__dict__.items() if k != "dt"})
        out.update(settle_time=c.settle_time, fault_hold_time=c.fault_hold_time, log_rate=c.log_rate,
                   comparison_max_samples=c.comparison_max_samples, scale_to_robot=c.scale_to_robot,
                   reference_max_tension=c.reference_max_tension)
        return out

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

    # ------------------------------------------------------------------ input
    def _on_trajectory(self, msg: JointTrajectory, info: Any) -> None:
        try:
            stale = ""
            src = info.get("source_timestamp") if isinstance(info, dict) else None
            if src and int(src) < self._start_ns and not self.execute_latched:
                age = (self._start_ns - int(src)) * 1e-9
                stale = (f"{STALE_TRAJECTORY}: published {age:.1f} s before this node started (a latched "
                         f"trajectory of an earlier session); set execute_latched_trajectory to run it")
            with self._lock:
                self._pending = msg
                self._pending_stale = stale
        except Exception as exc:  # noqa: BLE001 - the callback boundary
            self._internal(f"trajectory callback: {type(exc).__name__}: {exc}")

    def _refuse(self, text: str) -> None:
        self.refused += 1
        self.last_refusal = text
        self.get_logger().warning(f"trajectory refused: {text}")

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

    def _start_pending(self) -> None:
        msg, self._pending = self._pending, None
        stale, self._pending_stale = self._pending_stale, ""
        if msg is None:
            return
        if stale:
            self._refuse(stale)
            self._publish_status(final=False)
            return
        if self.sim.state == STATE_RUNNING:
            self._refuse(f"{BUSY}: another trajectory is running ({self.sim.progress:.0%} done); "
                         f"{len(msg.points)} points ignored")
            self._publish_status(final=False)
            return
        try:
            traj = self._to_trajectory(msg)
            checked = self.sim.load(traj)
        except CdprError as exc:
            self.sim.reject(exc)
            reason = getattr(exc, "reason", "")
            self._refuse(f"{getattr(exc, 'code', 'MALFORMED_TRAJECTORY')}: {reason}: {exc}" if reason else str(exc))
            self._final_comparison = None
            self._publish_status(final=False)
            return
        except Exception as exc:
            self._refuse(f"INTERNAL_ERROR: {type(exc).__name__}: {exc}")
            raise                                  # the loop's boundary records the fault
        self._reported = False
        self._final_comparison = None
        self.get_logger().info(f"executing a trajectory of {len(checked.times)} points, {checked.duration:.2f} s")

    def _to_trajectory(self, msg: JointTrajectory):
        n = len(msg.points)
        m = len(msg.joint_names)
        times = np.array([p.time_from_start.sec + 1e-9 * p.time_from_start.nanosec for p in msg.points])

        def block(attr: str) -> np.ndarray:
            rows = [list(getattr(p, attr)) for p in msg.points]
            if not rows or all(len(r) == 0 for r in rows):
                return np.zeros((0, m))
            if any(len(r) != m for r in rows):
                raise CdprError(f"trajectory point {attr} must each have {m} values",
                                code="MALFORMED_TRAJECTORY")
            return np.array(rows, dtype=np.float64)

        from .faults import TrajectoryError
        try:
            pos = block("positions")
            vel = block("velocities")
            acc = block("accelerations")
            eff = block("effort")
        except CdprError as exc:
            raise TrajectoryError(str(exc), reason="ragged points") from None
        if n and pos.shape[0] != n:
            raise TrajectoryError("trajectory points have no positions", reason="missing positions")
        names = [str(x) for x in msg.joint_names]
        if n >= 2 and sorted(names) == sorted(self.robot.cable_names) and len(set(names)) == m:
            # The robot's limits before forward kinematics (absurd numbers are refused here).
            from .faults import check_limits
            order = [names.index(c) for c in self.robot.cable_names]
            finite = all(np.all(np.isfinite(a)) for a in (times, pos, vel, acc))
            if finite and np.all(np.diff(times) > 0):
                f = self.config.faults
                tol = f.limit_tolerance
                if math.isfinite(tol):
                    check_limits(self.robot, times, pos[:, order], vel[:, order] if vel.size else vel,
                                 acc[:, order] if acc.size else acc, max_duration=f.max_trajectory_duration,
                                 tolerance=tol)
        try:
            return trajectory_from_lengths(self.robot, times, pos, vel, acc, list(msg.joint_names), self.sim.proto.pose,
                                           efforts=eff if eff.size else None)
        except CdprError as exc:
            raise TrajectoryError(f"cannot recover poses from the cable lengths: {exc}", reason="unreachable lengths") from None

    # ------------------------------------------------------------------ simulation thread
    def _loop(self) -> None:
        wall0 = time.monotonic()
        sim0 = 0
        while not self._stop.is_set() and rclpy.ok(context=self.context):
            try:
                with self._lock:
                    if self._pending is not None:
                        self._start_pending()
                        wall0, sim0 = time.monotonic(), self.sim_clock_steps   # re-anchor the pacing
                    self.sim.advance(self.chunk_steps * self.dt, stop_when_finished=False)
                    self.sim_clock_steps += self.chunk_steps
                    steps = self.sim_clock_steps
                    finished = self.sim.trajectory is not None and self.sim.finished and not self._reported
                    if finished:
                        self._finish_run()
                self._publish_measurements(steps)
                if steps % self.clock_every < self.chunk_steps:
                    self.pub_clock.publish(Clock(clock=_stamp(steps * self.dt)))
                if steps % self.status_every < self.chunk_steps:
                    self._publish_status(final=False)
                if self.rtf > 0:
                    ahead = (steps - sim0) * self.dt / self.rtf - (time.monotonic() - wall0)
                    if ahead > 0:
                        time.sleep(ahead)
                    elif ahead < -1.0:
                        wall0, sim0 = time.monotonic(), steps     # do not sprint to catch up
                else:
                    time.sleep(0)
                self._loop_errors = 0
            except Exception as exc:  # noqa: BLE001 - the loop's boundary: report, hold, go on
                if self._stop.is_set() or not rclpy.ok(context=self.context):
                    return                    # shutting down: publishers may already be invalid
                self._loop_errors += 1
                self._internal(f"simulation loop: {type(exc).__name__}: {exc}")
                time.sleep(min(1.0, 0.01 * self._loop_errors))     # no busy loop on a persistent error

    def _finish_run(self) -> None:
        self._reported = True                      # once, even if the summary below fails
        result: ExperimentResult = self.sim.result(compare=True)
        self._final_comparison = result.comparison
        c = result.comparison
        text = (f"run {result.state_name}: tracking RMS {result.tracking_error_rms * 1e3:.3f} mm, "
                f"max {result.tracking_error_max * 1e3:.3f} mm, tensions {result.min_tension:.2f}..{result.max_tension:.2f} N")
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
        self._publish_status(final=True)

    # ------------------------------------------------------------------ output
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
        ps.pose.position.x, ps.pose.position.y, ps.pose.position.z = (float(v) for v in pose[:3])
        o = ps.pose.orientation
        o.x, o.y, o.z, o.w = (float(v) for v in pose[3:])
        self.pub_pose.publish(ps)

    def _publish_status(self, *, final: bool) -> None:
        with self._lock:
            st = self.sim.status()
            stamp = _stamp(self.sim_clock_steps * self.dt)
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
        msg.trajectories_refused = int(self.refused)
        msg.last_refusal = self.last_refusal
        c = self._final_comparison
        if c is not None and self._reported:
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
        if self._thread.is_alive():
            self._thread.join(timeout=timeout)
        return not self._thread.is_alive()

    def destroy_node(self) -> None:
        self.stop(2.0)
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    return run_node("controller_node", ControllerNode, args)


if __name__ == "__main__":
    sys.exit(main())
