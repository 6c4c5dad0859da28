"""Controller and virtual-prototype parameters, loaded from ``config/controller.yaml``.

The file is a ROS 2 parameter file (``controller_node: ros__parameters: {...}``) with flat
keys; :meth:`ControllerConfig.from_parameters` maps those keys onto the dataclasses below,
so the library and the node read the same numbers. Every value is in SI units (m, s, N, N m,
kg m², rad). See ``docs/controller.md`` for how the gains were tuned.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any


from cdpr_model.errors import ConfigError
from cdpr_model.paths import config_path, read_yaml


@dataclass(frozen=True)
class PrototypeParams:
    """Winch and cable constants of the virtual prototype."""

    dt: float = 1e-3                       # integration step [s] (RK4)
    drum_radius: float = 0.025             # ρ [m]
    rotor_inertia: float = 2.0e-4          # J, motor + gearbox reflected to the drum [kg m²]
    viscous_friction: float = 2.0e-3       # b [N m s/rad]
    torque_limit: float = 4.0              # |τ| max [N m] (= 160 N of cable force at ρ = 25 mm)
    cable_ea: float = 2.0e4                # effective axial stiffness EA [N]; k_i = EA / λ_i
    cable_specific_damping: float = 60.0   # C [N s]; cable damping c_i = C / λ_i [N s/m]


@dataclass(frozen=True)
class PidGains:
    """Per-cable PID on the free-length error ``e = λ_ref − λ_measured`` [m] -> torque [N m]."""

    kp: float = 150.0       # [N m / m]
    ki: float = 1500.0      # [N m / (m s)]
    kd: float = 3.0         # [N m s / m]
    gravity_feedforward: bool = True     # + ρ t_ff, t_ff a feasible distribution of the weight
    inertial_feedforward: bool = True    # t_ff also balances M a of the planned CoM acceleration
    planned_tension_feedforward: bool = True   # t_ff = the trajectory's planned tensions (efforts) when it has them
    winch_feedforward: bool = True       # + (J/ρ) λ̈_ref + (b/ρ) λ̇_ref
    stretch_compensation: bool = True    # λ_ref = l_ref / (1 + t_ff / EA)
    feedforward_reference_tension: float = 0.0   # t_ref of the distribution [N]; 0 = mid of the bounds
    feedforward_tension_margin: float = 0.5      # own distributions (hold, feed-forward) in [t_min + margin, t_max − margin] where they can [N]


@dataclass(frozen=True)
class FaultLimits:
    """When a fault stops the motion."""

    slack_debounce: float = 0.02          # tension < t_min this long [s] -> SLACK_CABLE
    over_tension_debounce: float = 0.0    # tension > t_max this long [s] -> OVER_TENSION
    tracking_error_limit: float = 0.02    # |λ_ref − λ| [m] -> TRACKING_ERROR
    collision_check_rate: float = 50.0    # [Hz]; 0 disables the check
    trajectory_start_tolerance: float = 0.005        # first point vs current lengths [m]
    trajectory_consistency_tolerance: float = 0.01   # positions vs lengths of poses [m]
    max_trajectory_duration: float = 600.0           # longer trajectories are refused [s]
    limit_tolerance: float = 0.1          # speeds/accelerations may exceed the robot's limits by this fraction; inf = off
    collision_recovery: bool = True       # after a COLLISION, accept a trajectory that does not reduce clearance


@dataclass(frozen=True)
class ControllerConfig:
    """Everything :func:`cdpr_controller_sim.run_trajectory` needs besides robot and scene."""

    prototype: PrototypeParams = field(default_factory=PrototypeParams)
    pid: PidGains = field(default_factory=PidGains)
    faults: FaultLimits = field(default_factory=FaultLimits)
    settle_time: float = 0.5        # hold after the trajectory's end before SUCCEEDED [s]
    fault_hold_time: float = 0.2    # keep simulating the safe stop after a fault [s]
    log_rate: float = 100.0         # rate of the recorded executed path [Hz]
    comparison_max_samples: int = 300   # poses per path for the margin/clearance comparison
    scale_to_robot: bool = True         # scale the force-like constants with the robot's t_max (for_robot)
    reference_max_tension: float = 86.0  # t_max [N] of the robot the numbers above are tuned for
    stop_time: float = 1.0              # a stop (cancel, abort, fault) brings the platform to rest within this [s]
    collision_stop_time: float = 0.1    # a COLLISION fault stops within this (harder); 0 = hold the measured pose at once [s]

    @property
    def control_rate(self) -> float:
        """Control (= integration) rate [Hz]."""
        return 1.0 / self.prototype.dt

    def __post_init__(self) -> None:
        p = self.prototype
        checks = {
            "control_rate": 1.0 / p.dt if p.dt > 0 else -1.0,
            "drum_radius": p.drum_radius, "rotor_inertia": p.rotor_inertia, "torque_limit": p.torque_limit,
            "cable_ea": p.cable_ea, "log_rate": self.log_rate, "reference_max_tension": self.reference_max_tension,
        }
        for name, value in checks.items():
            if not (math.isfinite(value) and value > 0):
                raise ConfigError(f"controller config: {name} must be positive and finite, got {value}")
        non_negative = {
            "viscous_friction": p.viscous_friction, "cable_specific_damping": p.cable_specific_damping,
            "kp": self.pid.kp, "ki": self.pid.ki, "kd": self.pid.kd,
            "feedforward_reference_tension": self.pid.feedforward_reference_tension,
            "feedforward_tension_margin": self.pid.feedforward_tension_margin,
            "slack_debounce": self.faults.slack_debounce, "over_tension_debounce": self.faults.over_tension_debounce,
            "collision_check_rate": self.faults.collision_check_rate,
            "settle_time": self.settle_time, "fault_hold_time": self.fault_hold_time,
        }
        for name, value in non_negative.items():
            if not (math.isfinite(value) and value >= 0):
                raise ConfigError(f"controller config: {name} must be >= 0 and finite, got {value}")
        if not self.faults.limit_tolerance >= 0:       # inf = no speed/acceleration/length check
            raise ConfigError(f"controller config: limit_tolerance must be >= 0, got {self.faults.limit_tolerance}")
        for name in ("tracking_error_limit", "trajectory_start_tolerance", "trajectory_consistency_tolerance",
                     "max_trajectory_duration"):
            value = getattr(self.faults, name)
            if not (math.isfinite(value) and value > 0):
                raise ConfigError(f"controller config: {name} must be positive, got {value}")
        if not (math.isfinite(self.stop_time) and 0.05 <= self.stop_time <= 10.0):
            raise ConfigError(f"controller config: stop_time must be in [0.05, 10] s, got {self.stop_time}")
        c = self.collision_stop_time
        if not (math.isfinite(c) and (c == 0.0 or 0.05 <= c <= 10.0)):
            raise ConfigError(f"controller config: collision_stop_time must be 0 or in [0.05, 10] s, got {c}")
        if p.dt > 1e-3 + 1e-12:
            raise ConfigError(f"controller config: control_rate must be >= 1000 Hz, got {1.0 / p.dt:g}")
        if self.comparison_max_samples < 2:
            raise ConfigError("controller config: comparison_max_samples must be >= 2")

    # ------------------------------------------------------------------ robot scaling
    def scale_factor(self, robot: Any) -> float:
        """``s = t_max / reference_max_tension`` for ``robot`` (1 with ``scale_to_robot`` off)."""
        if not self.scale_to_robot:
            return 1.0
        t_max = float(robot.t_max)
        if not (math.isfinite(t_max) and t_max > 0):
            raise ConfigError(f"controller config: cannot scale to a robot with t_max = {t_max}")
        return t_max / self.reference_max_tension

    def for_robot(self, robot: Any) -> "ControllerConfig":
        """The configuration scaled to ``robot`` (docs/controller.md "Scaling to the robot").

        The numbers of this configuration are tuned for a robot of ``reference_max_tension``
        (the default robot's 86 N). For a robot of maximum tension ``t_max``, every force-like
        constant of the winch, the cable and the PID is multiplied by ``s = t_max /
        reference_max_tension``: torque limit, rotor inertia J, viscous friction b, cable
        stiffness EA and damping C, kp, ki, kd, ``feedforward_reference_tension`` and
        ``feedforward_tension_margin``; the drum
        radius ρ, the control rate, the fault limits (metres, seconds) and the run settings stay.
        Seen from the cable (J/ρ², b/ρ², kp/ρ, ...) the winch loop is then the tuned one with
        every force times s: the same natural frequencies and damping ratios per unit tension,
        the same relative cable stretch t/EA and torque headroom τ_max/(ρ t_max).

        The result is tuned for ``t_max`` (``reference_max_tension = t_max``), so scaling it
        again for the same robot changes nothing; with ``scale_to_robot`` off, or for a robot
        of the reference ``t_max``, it is this configuration unchanged.
        """
        s = self.scale_factor(robot)
        if s == 1.0:
            return self
        p, g = self.prototype, self.pid
        proto = replace(p, torque_limit=s * p.torque_limit, rotor_inertia=s * p.rotor_inertia,
                        viscous_friction=s * p.viscous_friction, cable_ea=s * p.cable_ea,
                        cable_specific_damping=s * p.cable_specific_damping)
        pid = replace(g, kp=s * g.kp, ki=s * g.ki, kd=s * g.kd,
                      feedforward_reference_tension=s * g.feedforward_reference_tension,
                      feedforward_tension_margin=s * g.feedforward_tension_margin)
        return replace(self, prototype=proto, pid=pid, reference_max_tension=float(robot.t_max))

    # ------------------------------------------------------------------ loading
    @classmethod
    def from_parameters(cls, params: dict[str, Any], *, source: str = "<parameters>") -> "ControllerConfig":
        """Build from the flat ROS parameter dictionary; unknown keys are ignored (node-only)."""
        if not isinstance(params, dict):
            raise ConfigError(f"{source}: parameters must be a mapping")
        base = cls()
        groups: dict[str, dict[str, Any]] = {"prototype": {}, "pid": {}, "faults": {}, "top": {}}
        owners = {f.name: "prototype" for f in fields(PrototypeParams)}
        owners.update({f.name: "pid" for f in fields(PidGains)})
        owners.update({f.name: "faults" for f in fields(FaultLimits)})
        owners.update({f.name: "top" for f in fields(cls) if f.name not in ("prototype", "pid", "faults")})
        types = {f.name: f.type for f in (*fields(PrototypeParams), *fields(PidGains), *fields(FaultLimits), *fields(cls))}
        for key, value in params.items():
            if key == "control_rate":
                try:
                    rate = float(value)
                except (TypeError, ValueError):
                    raise ConfigError(f"{source}: control_rate must be a number, got {value!r}") from None
                if not (math.isfinite(rate) and rate > 0):
                    raise ConfigError(f"{source}: control_rate must be positive, got {value!r}")
                groups["prototype"]["dt"] = 1.0 / rate
                continue
            if key == "dt" or key not in owners:
                continue
            typ = str(types[key])
            try:
                if typ == "bool":
                    if not isinstance(value, bool):
                        raise TypeError
                    conv: Any = value
                elif typ == "int":
                    if isinstance(value, bool) or int(value) != value:
                        raise TypeError
                    conv = int(value)
                else:
                    if isinstance(value, bool):
                        raise TypeError
                    conv = float(value)
            except (TypeError, ValueError):
                raise ConfigError(f"{source}: parameter '{key}' must be of type {typ}, got {value!r}") from None
            groups[owners[key]][key] = conv
        return replace(base, prototype=replace(base.prototype, **groups["prototype"]),
                       pid=replace(base.pid, **groups["pid"]), faults=replace(base.faults, **groups["faults"]),
                       **groups["top"])

    @classmethod
    def from_yaml(cls, path: str | Path, *, node_name: str = "controller_node") -> "ControllerConfig":
        """Load ``config/controller.yaml`` (the ROS parameter file)."""
        path = Path(path)
        doc = read_yaml(path, "controller config")
        return cls.from_parameters(parameters_from_document(doc, node_name, str(path)), source=str(path))

    @classmethod
    def default(cls) -> "ControllerConfig":
        """The tuned defaults of ``config/controller.yaml`` (falls back to the dataclass defaults)."""
        try:
            return cls.from_yaml(config_path("controller.yaml"))
        except ConfigError:
            return cls()


def parameters_from_document(doc: Any, node_name: str, source: str) -> dict[str, Any]:
    """The ``ros__parameters`` mapping of ``node_name`` (or of ``/**``) in a parameter file."""
    if not isinstance(doc, dict):
        raise ConfigError(f"{source}: a ROS parameter file must be a mapping")
    for key in (node_name, "/" + node_name, "/**"):
        node = doc.get(key)
        if isinstance(node, dict) and isinstance(node.get("ros__parameters"), dict):
            return dict(node["ros__parameters"])
    raise ConfigError(f"{source}: no '{node_name}: ros__parameters:' section")
