"""Planner parameters (the paper's Table I plus the knobs our implementation adds).

``config/planner.yaml`` is a ROS 2 parameter file (``planner_node: ros__parameters: {...}``);
:meth:`PlannerConfig.from_yaml` reads the same file so scripts and the node share one source of
defaults. Every field is documented with its unit; see ``docs/planner.md`` for the reasoning.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any, Mapping


from cdpr_model.errors import ConfigError
from cdpr_model.paths import read_yaml

#: Objectives the planner understands (edge costs in :mod:`cdpr_planner.cost`).
OBJECTIVES = ("combined", "capacity", "dexterity", "length")
ROTATION_MODES = ("yaw", "full")
SAMPLERS = ("afg", "uniform")
#: Wrench spaces of the capacity margin (cdpr_model.margins.WRENCH_SPACES).
WRENCH_SPACES = ("full", "task")
DIRECTION_MODES = ("paper", "sphere")
TIMING_METHODS = ("toppra", "kinematic")

#: Parameters of ``planner_node`` that are not planner settings (ignored by ``from_yaml``).
NODE_ONLY_KEYS = frozenset({
    "scenario", "robot_file", "progress_rate", "frame_id", "use_sim_time", "max_queue",
    "max_time_limit", "max_extra_obstacles",
})


@dataclass(frozen=True)
class PlannerConfig:
    """Settings of :class:`cdpr_planner.AfgRrtStar`. Lengths in m, angles in rad, times in s."""

    # --- Table I (Mishra, Métillon, Caro, ICRA 2021)
    neighbor_radius: float = 0.15          # D_N: choose-parent / rewire radius, in the pose metric [m]
    goal_tolerance: float = 0.15           # ε: goal region, platform-centre distance [m]
    goal_angle_tolerance: float = math.pi / 16  # δ: goal region, rotation angle [rad]
    transition_ratio: float = 0.05         # λ of eqs. 12–13
    d_min: float = 0.05                    # D_min of eq. 15 [m]
    goal_bias: float = 0.7                 # P_g: probability that the AFG centre is the goal
    # --- AFG details the paper leaves open
    d_max: float = 0.0                     # D_max [m]; 0 = the frame's largest extent (paper)
    direction_mode: str = "paper"          # "paper": ψ, φ ~ U(0, 2π) (eq. 14); "sphere": uniform on S²
    sampler: str = "afg"                   # "afg" (paper) or "uniform" (plain RRT* baseline)
    uniform_goal_bias: float = 0.05        # "uniform" sampler: probability of sampling the goal itself
    sample_max_tries: int = 64             # rejection-sampling attempts per iteration
    sample_batch: int = 32                 # candidates drawn and checked per vectorized batch
    # --- completeness (not in the paper; off = the paper's single tree), see cdpr_planner.bidirectional
    goal_tree: bool = False                # grow a second tree from the goal and join the two (RRT-Connect style)
    connect_distance: float = 0.5          # goal_tree: join attempts to the other tree's nearest node within this [m]
    # --- RRT*
    rotation_mode: str = "yaw"             # "yaw": rotation about z only (paper); "full": 6-DoF
    angle_weight: float = 0.25             # w in d = ‖Δp‖ + w·|Δθ| [m/rad]
    min_step: float = 0.02                 # transition steps shorter than this are stretched to it [m]
    max_step: float = 0.30                 # and longer ones shortened to it [m] (0 = no cap)
    lazy_motion_checks: bool = True        # motion-check tree edges in batches, not one by one (see docs)
    motion_check_batch: int = 16           # lazy mode: check the pending edges once this many are queued
    edge_resolution: float = 0.01          # spacing of margin checks along an edge, pose metric [m]
    capacity_threshold: float = 0.0        # γC (normalized) must stay >= this on states and edges
    wrench_space: str = "full"             # γC in "full" (6-D) or "task" (fx, fy, fz, mz) wrench space
    objective: str = "combined"            # combined | capacity | dexterity | length
    length_weight: float = 0.1             # η: cost per metre added to the margin deficit integral
    anytime: bool = False                  # False: stop at the first solution (paper)
    time_limit: float = 30.0               # planning time limit [s]
    max_iterations: int = 20000            # hard iteration cap (never hang)
    # --- request validation
    quaternion_tolerance: float = 1e-3     # | |q| - 1 | beyond this is a malformed request
    tilt_tolerance: float = 1e-3           # in yaw mode, tilt about x/y beyond this is malformed [rad]
    # --- post-processing (§IV-E)
    shortcut: bool = True
    spline: bool = True
    check_step: float = 0.005              # dense re-check spacing of the smoothed path [m]
    output_step: float = 0.01              # spacing of smoothed_path samples [m]
    max_refinements: int = 6               # knot-insertion rounds before a segment falls back to a line
    # --- path optimizer (margin objectives only; `length` keeps the shortest path), see optimize.py
    optimize: bool = True                  # raise the objective's margin index along the smoothed path
    optimize_length_slack: float = 0.2     # κ: optimized length <= (1 + κ) x the unoptimized length
    optimize_length_weight: float = 0.1    # w: maximize mean γ − w (L/L0 − 1) (margin/length weight)
    optimize_waypoints: int = 3            # interior waypoints the optimizer moves (at least)
    optimize_probe_step: float = 0.1       # spacing of the optimizer's margin probes [m]
    optimize_max_iterations: int = 10      # SLSQP iterations
    optimize_capacity_margin: float = 0.02  # probes keep γC >= capacity_threshold + this
    postprocess_time_limit: float = 10.0   # wall-clock budget of post-processing + clearance stats [s]
    # --- time parameterization
    trajectory_rate: float = 100.0         # sampling rate of the cable trajectory [Hz]
    speed_scale: float = 0.95              # fraction of each cable's max speed the timing may use
    acceleration_scale: float = 0.95       # fraction of each cable's max acceleration
    timing_method: str = "toppra"          # "toppra": cable limits + tension bounds (dynamics); "kinematic": cable limits only (old)
    tension_margin: float = 0.5            # planned tensions stay in [t_min + margin, t_max − margin] [N]
    tension_speed_margin: float = 1.0      # β: the margin grows by β ṡ² with the path speed ṡ [N s²/m²]
    tension_margin_reference: float = 86.0  # the two margins are for a robot of this t_max [N]; they scale with t_max / this (0 = absolute)
    timing_smoothing: float = 0.1          # moving-average window of the time law (continuous acceleration) [s]
    timing_grid_step: float = 0.01         # TOPP-RA grid spacing along the path [m]

    def __post_init__(self) -> None:
        self.validate()

    # ------------------------------------------------------------------ validation
    def validate(self) -> None:
        """Raise :class:`ConfigError` naming the first bad field."""
        def positive(name: str) -> None:
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ConfigError(f"planner config: '{name}' must be a positive number, got {v!r}")

        for name in ("neighbor_radius", "goal_tolerance", "goal_angle_tolerance", "d_min",
                     "angle_weight", "min_step", "edge_resolution", "length_weight", "time_limit",
                     "check_step", "output_step", "trajectory_rate", "optimize_probe_step", "postprocess_time_limit",
                     "quaternion_tolerance", "tilt_tolerance", "connect_distance"):
            positive(name)
        if not (0.0 < self.transition_ratio <= 1.0):
            raise ConfigError(f"planner config: 'transition_ratio' must be in (0, 1], got {self.transition_ratio}")
        if not (0.0 <= self.uniform_goal_bias <= 1.0):
            raise ConfigError(f"planner config: 'uniform_goal_bias' must be in [0, 1], got {self.uniform_goal_bias}")
        if not (0.0 <= self.goal_bias <= 1.0):
            raise ConfigError(f"planner config: 'goal_bias' must be in [0, 1], got {self.goal_bias}")
        if self.timing_method not in TIMING_METHODS:
            raise ConfigError(f"planner config: 'timing_method' must be one of {TIMING_METHODS}, got {self.timing_method!r}")
        for name in ("tension_margin", "tension_speed_margin", "tension_margin_reference", "timing_smoothing"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ConfigError(f"planner config: '{name}' must be a number >= 0, got {v!r}")
        positive("timing_grid_step")
        for name in ("speed_scale", "acceleration_scale"):
            v = getattr(self, name)
            if not (0.0 < v <= 1.0):
                raise ConfigError(f"planner config: '{name}' must be in (0, 1], got {v}")
        if self.d_max < 0 or (self.d_max and self.d_max <= self.d_min):
            raise ConfigError(f"planner config: 'd_max' must be 0 (auto) or > d_min, got {self.d_max}")
        if self.max_step < 0 or (self.max_step and self.max_step < self.min_step):
            raise ConfigError(f"planner config: 'max_step' must be 0 (no cap) or >= min_step, got {self.max_step}")
        for name in ("optimize_length_slack", "optimize_length_weight", "optimize_capacity_margin"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ConfigError(f"planner config: '{name}' must be a number >= 0, got {v!r}")
        for name in ("sample_max_tries", "sample_batch", "max_iterations", "motion_check_batch",
                     "optimize_waypoints", "optimize_max_iterations"):
            v = getattr(self, name)
            if not (isinstance(v, int) and v >= 1):
                raise ConfigError(f"planner config: '{name}' must be an integer >= 1, got {v!r}")
        if not (isinstance(self.max_refinements, int) and self.max_refinements >= 0):
            raise ConfigError(f"planner config: 'max_refinements' must be an integer >= 0")
        if self.rotation_mode not in ROTATION_MODES:
            raise ConfigError(f"planner config: 'rotation_mode' must be one of {ROTATION_MODES}, got {self.rotation_mode!r}")
        if self.sampler not in SAMPLERS:
            raise ConfigError(f"planner config: 'sampler' must be one of {SAMPLERS}, got {self.sampler!r}")
        if self.direction_mode not in DIRECTION_MODES:
            raise ConfigError(f"planner config: 'direction_mode' must be one of {DIRECTION_MODES}, got {self.direction_mode!r}")
        if self.wrench_space not in WRENCH_SPACES:
            raise ConfigError(f"planner config: 'wrench_space' must be one of {WRENCH_SPACES}, got {self.wrench_space!r}")
        # objective is validated per request (an unknown one is a request error, not a config error)
        if not math.isfinite(self.capacity_threshold):
            raise ConfigError("planner config: 'capacity_threshold' must be finite")

    # ------------------------------------------------------------------ construction
    def tension_margins(self, robot: Any) -> tuple[float, float]:
        """``(margin [N], β [N s²/m²])`` of the planned-tension band for ``robot``.

        ``tension_margin`` and ``tension_speed_margin`` are given for a robot of maximum
        tension ``tension_margin_reference`` (the default robot's 86 N) and scale with
        ``t_max / tension_margin_reference``: the executed tensions ripple about the plan in
        proportion to the robot's forces (the controller's constants scale with t_max too,
        cdpr_controller_sim ``ControllerConfig.for_robot``), so 0.5 N is ≈ 0.6 % of t_max on
        every robot. ``tension_margin_reference = 0`` uses them as absolute values."""
        if not self.tension_margin_reference:
            return float(self.tension_margin), float(self.tension_speed_margin)
        s = float(robot.t_max) / float(self.tension_margin_reference)
        return float(self.tension_margin) * s, float(self.tension_speed_margin) * s

    def with_changes(self, **changes: Any) -> "PlannerConfig":
        """A copy with some fields replaced (validated)."""
        return replace(self, **changes)

    @classmethod
    def from_mapping(cls, params: Mapping[str, Any], *, source: str = "<mapping>") -> "PlannerConfig":
        """Build from a flat mapping of parameter names (node-only keys are ignored)."""
        known = {f.name: f for f in fields(cls)}
        kwargs: dict[str, Any] = {}
        for key, value in params.items():
            if key in NODE_ONLY_KEYS:
                continue
            if key not in known:
                raise ConfigError(f"{source}: unknown planner parameter '{key}'")
            default = known[key].default
            try:
                if isinstance(default, bool):
                    if not isinstance(value, bool):
                        raise TypeError
                    kwargs[key] = value
                elif isinstance(default, int):
                    if isinstance(value, bool) or int(value) != value:
                        raise TypeError
                    kwargs[key] = int(value)
                elif isinstance(default, float):
                    kwargs[key] = float(value)
                else:
                    kwargs[key] = str(value)
            except (TypeError, ValueError):
                raise ConfigError(f"{source}: parameter '{key}' has the wrong type: {value!r}") from None
        return cls(**kwargs)

    @classmethod
    def from_yaml(cls, path: str | Path, node_name: str = "planner_node") -> "PlannerConfig":
        """Read the ``<node_name>: ros__parameters:`` section of a ROS 2 parameter file."""
        path = Path(path)
        doc = read_yaml(path, "planner parameter file")
        if not isinstance(doc, dict):
            raise ConfigError(f"{path}: expected a mapping at the top level")
        section = doc.get(node_name, doc.get("/**"))
        if not isinstance(section, dict) or not isinstance(section.get("ros__parameters"), dict):
            raise ConfigError(f"{path}: missing '{node_name}: ros__parameters:' section")
        return cls.from_mapping(section["ros__parameters"], source=str(path))

    @classmethod
    def default_file(cls) -> "PlannerConfig":
        """Load ``config/planner.yaml`` (found like the robot files)."""
        from cdpr_model.paths import config_path
        return cls.from_yaml(config_path("planner.yaml"))
