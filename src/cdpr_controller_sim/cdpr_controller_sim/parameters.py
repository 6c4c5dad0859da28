"""Every parameter of ``controller_node``: type, range, whether it can be set at run time, and
its validator (issue 26 item 5), as :class:`cdpr_model.params.ParamSpec` (the one spec type of
every node). ROS-free: the node declares its parameters from :data:`SPECS`
and validates every set with :func:`problem`; ``docs/controller.md`` carries
:func:`markdown_table` (a test compares the two).

A *live* parameter set while the node runs takes effect from the next control step (limits,
tolerances, rates of the action feedback, real-time factor) or for the next trajectory (the
refusal limits, ``settle_time``); a *read-only* one (the robot, the scene, the winch, cable and
PID constants, the stream rates and QoS) is read at start: ``--ros-args -p`` or the parameter
file sets it, a set at run time is refused. Every set is checked as a whole: the merged values
must still form a valid :class:`~.config.ControllerConfig`.
"""
from __future__ import annotations

import math
from dataclasses import fields
from typing import Any

from cdpr_model.params import ParamSpec, by_name, spec
from cdpr_model.params import markdown_table as params_table

from .config import ControllerConfig


def _p(name: str, kind: type, description: str, low: float | None = None, high: float | None = None, *,
       live: bool = True, zero_ok: bool = False, inf_ok: bool = False, non_empty: bool = False) -> ParamSpec:
    return spec(name, kind, description, low, high, live=live, zero_ok=zero_ok, inf_ok=inf_ok, non_empty=non_empty)


SPECS: tuple[ParamSpec, ...] = (
    # ---- node
    _p("robot_file", str, "robot description: a name of config/robot/, a YAML path or caspr:<bodies.xml>; '' = "
       "icra2021_8cable", live=False),
    _p("scenario", str, "scenario in config/scenarios (obstacles, start pose); 'none' = no obstacles and no collision "
       "monitoring; an unknown name stops the node (exit 2)", live=False, non_empty=True),
    _p("real_time_factor", float, "simulated seconds per wall second; 0 = as fast as possible", 0.0, 1000.0),
    _p("joint_state_rate", float, "rate of /cdpr/joint_states and /cdpr/platform_pose, and of the tolerance checks "
       "[Hz, sim time]", 1.0, 1000.0, live=False),
    _p("status_rate", float, "rate of /cdpr/controller_status and /diagnostics [Hz, sim time]", 0.1, 100.0, live=False),
    _p("clock_rate", float, "rate of /clock [Hz, sim time]", 1.0, 1000.0, live=False),
    _p("feedback_rate", float, "rate of the action feedback [Hz, sim time] (x real_time_factor in wall time)", 1.0,
       1000.0),
    _p("stream_depth", int, "keep-last depth of /cdpr/joint_states, /cdpr/platform_pose and /clock (reliable): a "
       "subscriber that stalls loses nothing while it is shorter than this many messages", 1, 1_000_000, live=False),
    _p("frame_id", str, "frame of /cdpr/platform_pose and of the results' final_pose", non_empty=True),
    _p("execute_latched_trajectory", bool, "execute a trajectory published before this node started (false: refused "
       "as STALE_TRAJECTORY)"),
    _p("max_trajectory_points", int, "trajectories with more points are refused at once (MALFORMED_TRAJECTORY: too "
       "many points), before they are deserialized", 2, 1_000_000),
    _p("max_trajectory_duration", float, "longer trajectories are refused (MALFORMED_TRAJECTORY: duration over the "
       "cap) [s]", 1e-3, 1e7),
    _p("limit_tolerance", float, "speeds/accelerations may exceed the robot's limits by this fraction; .inf = no "
       "speed, acceleration or length check", 0.0, math.inf, inf_ok=True),
    # ---- goals (FollowCableTrajectory defaults; 0 = not checked)
    _p("path_position_tolerance", float, "default path tolerance of a goal, per cable length [m]; 0 = not checked",
       0.0, 10.0),
    _p("path_velocity_tolerance", float, "default path tolerance, per cable speed [m/s]; 0 = not checked", 0.0, 10.0),
    _p("path_acceleration_tolerance", float, "default path tolerance, per cable acceleration [m/s^2]; 0 = not checked",
       0.0, 100.0),
    _p("goal_position_tolerance", float, "default goal tolerance, per cable length at the end [m]; 0 = not checked",
       0.0, 10.0),
    _p("goal_velocity_tolerance", float, "default goal tolerance, per cable speed at the end [m/s]; 0 = not checked",
       0.0, 10.0),
    _p("goal_acceleration_tolerance", float, "default goal tolerance, per cable acceleration [m/s^2]; 0 = not checked",
       0.0, 100.0),
    _p("goal_time_tolerance", float, "default time after the trajectory's end to get inside the goal tolerance [s]",
       0.0, 600.0),
    # ---- stops
    _p("stop_time", float, "a stop (cancel, tolerance abort, fault) brings the platform to rest within this [s]",
       0.05, 10.0),
    _p("collision_stop_time", float, "a COLLISION stops within this (harder than stop_time); 0 = hold the measured "
       "pose at once [s]", 0.05, 10.0, zero_ok=True),
    # ---- scaling, integration, winches, cables, PID (read at start)
    _p("scale_to_robot", bool, "scale the winch, cable and PID constants with the robot's t_max / "
       "reference_max_tension", live=False),
    _p("reference_max_tension", float, "t_max of the robot the winch, cable and PID constants are tuned for [N]",
       1e-3, 1e7, live=False),
    _p("control_rate", float, "PID and RK4 step rate [Hz]", 1000.0, 20000.0, live=False),
    _p("drum_radius", float, "winch drum radius rho [m]", 1e-4, 1.0, live=False),
    _p("rotor_inertia", float, "rotor inertia reflected to the drum [kg m^2]", 1e-8, 10.0, live=False),
    _p("viscous_friction", float, "winch viscous friction [N m s/rad]", 0.0, 10.0, live=False),
    _p("torque_limit", float, "motor torque limit [N m]", 1e-3, 1000.0, live=False),
    _p("cable_ea", float, "cable axial stiffness EA [N]; k = EA / length", 1.0, 1e8, live=False),
    _p("cable_specific_damping", float, "cable damping C [N s]; c = C / length", 0.0, 1e5, live=False),
    _p("kp", float, "PID proportional gain [N m / m]", 0.0, 1e6, live=False),
    _p("ki", float, "PID integral gain [N m / (m s)]", 0.0, 1e7, live=False),
    _p("kd", float, "PID derivative gain [N m s / m]", 0.0, 1e5, live=False),
    _p("gravity_feedforward", bool, "add rho * t_ff, a feasible tension distribution of the weight", live=False),
    _p("inertial_feedforward", bool, "t_ff also balances -M a of the planned acceleration", live=False),
    _p("planned_tension_feedforward", bool, "t_ff = the trajectory's planned tensions (effort) when it carries them",
       live=False),
    _p("winch_feedforward", bool, "add the rotor inertia and friction feed-forward", live=False),
    _p("stretch_compensation", bool, "encoder reference l_ref / (1 + t_ff / EA)", live=False),
    _p("feedforward_reference_tension", float, "reference tension of the distribution [N]; 0 = mid of the bounds",
       0.0, 1e6, live=False),
    _p("feedforward_tension_margin", float, "own distributions (hold, feed-forward, stops) in [t_min + margin, t_max - "
       "margin] where they can [N, for a robot of reference_max_tension]", 0.0, 1e6, live=False),
    # ---- faults
    _p("slack_debounce", float, "tension below t_min this long -> SLACK_CABLE [s]", 0.0, 10.0),
    _p("over_tension_debounce", float, "tension above t_max this long -> OVER_TENSION [s]", 0.0, 10.0),
    _p("tracking_error_limit", float, "|length error| above this -> TRACKING_ERROR [m]", 1e-6, 10.0),
    _p("collision_check_rate", float, "collision check of the executed pose [Hz]; 0 = off", 0.0, 1000.0),
    _p("trajectory_start_tolerance", float, "first point vs current cable lengths [m]", 1e-6, 10.0),
    _p("trajectory_consistency_tolerance", float, "positions vs the lengths of the poses (library callers; the node "
       "recovers poses from the lengths) [m]", 1e-6, 10.0),
    _p("collision_recovery", bool, "after a COLLISION, accept a trajectory that does not reduce clearance"),
    # ---- run / report
    _p("settle_time", float, "hold the final point this long before SUCCEEDED [s]", 0.0, 100.0),
    _p("fault_hold_time", float, "after a fault stop, simulate the hold this long before the run is reported "
       "finished [s]", 0.0, 100.0),
    _p("log_rate", float, "executed-path recording rate [Hz]", 1.0, 1000.0, live=False),
    _p("comparison_max_samples", int, "poses per path in the executed-vs-planned comparison", 2, 100_000),
)

BY_NAME: dict[str, ParamSpec] = by_name(SPECS)

#: Node defaults that are not ControllerConfig fields (config/controller.yaml may override).
NODE_DEFAULTS: dict[str, Any] = {
    "robot_file": "", "scenario": "icra2021", "real_time_factor": 4.0, "joint_state_rate": 100.0,
    "status_rate": 10.0, "clock_rate": 100.0, "feedback_rate": 25.0, "stream_depth": 2000, "frame_id": "cdpr_base",
    "execute_latched_trajectory": False, "max_trajectory_points": 20_000,
    "path_position_tolerance": 0.01, "path_velocity_tolerance": 0.0, "path_acceleration_tolerance": 0.0,
    "goal_position_tolerance": 0.005, "goal_velocity_tolerance": 0.01, "goal_acceleration_tolerance": 0.0,
    "goal_time_tolerance": 0.5,
}


def config_defaults(config: ControllerConfig | None = None) -> dict[str, Any]:
    """The :class:`~.config.ControllerConfig` fields as flat parameters (``control_rate`` for dt)."""
    c = config if config is not None else ControllerConfig()
    out: dict[str, Any] = {"control_rate": 1.0 / c.prototype.dt}
    for group in (c.prototype, c.pid, c.faults):
        out.update({f.name: getattr(group, f.name) for f in fields(group) if f.name != "dt"})
    out.update({f.name: getattr(c, f.name) for f in fields(c) if f.name not in ("prototype", "pid", "faults")})
    return out


def defaults(file_values: dict[str, Any] | None = None) -> dict[str, Any]:
    """Every parameter's default: the built-in ones, then ``file_values`` (config/controller.yaml)."""
    out = {**NODE_DEFAULTS, **config_defaults()}
    for key, value in (file_values or {}).items():
        if key in BY_NAME:
            spec = BY_NAME[key]
            out[key] = float(value) if spec.kind is float and isinstance(value, int) and not isinstance(value, bool) \
                else value
    return out


def problem(name: str, value: Any) -> str:
    """Why ``value`` is not valid for parameter ``name`` ("" when it is)."""
    s = BY_NAME.get(name)
    if s is None:
        return f"'{name}' is not a parameter of controller_node"
    return s.problem(value)


def config_problem(values: dict[str, Any]) -> str:
    """Why the merged parameter ``values`` do not form a valid ControllerConfig ("" when they do)."""
    from cdpr_model.errors import CdprError
    try:
        ControllerConfig.from_parameters(values, source="controller_node parameters")
    except CdprError as exc:
        return str(exc)
    return ""


def markdown_table(file_values: dict[str, Any] | None = None) -> str:
    """The parameter table of docs/controller.md (defaults as the node gets them without overrides)."""
    return params_table(SPECS, defaults(file_values))
