"""Planner parameters (the paper's Table I plus the knobs our implementation adds), in groups.

:class:`PlannerConfig` is one frozen dataclass per concern — the state space, the validity
model, the request check and each stage of the pipeline (:mod:`cdpr_planner.stages`):

| group | class | used by |
|---|---|---|
| ``space`` | :class:`SpaceConfig` | every stage: rotation mode, pose metric |
| ``validity`` | :class:`ValidityConfig` | :class:`~cdpr_planner.validity.ValidityModel` (γC threshold, edge resolution, wrench space) |
| ``request`` | :class:`RequestConfig` | the ``check`` stage (tolerances, default objective, η) |
| ``sampling`` | :class:`SamplingConfig` | :mod:`cdpr_planner.samplers` (AFG law, batches) |
| ``search`` | :class:`SearchConfig` | the ``search`` stage (Table I, steps, lazy checks, limits) |
| ``simplify`` | :class:`SimplifyConfig` | the ``simplify`` stage (shortcut, spline, dense re-check) |
| ``optimize`` | :class:`OptimizeConfig` | the ``optimize`` stage (the margin-raising path optimizer) |
| ``postprocess`` | :class:`PostprocessConfig` | the budget of ``simplify`` … ``stats`` |
| ``timing`` | :class:`TimingConfig` | the ``time`` stage (TOPP-RA, tension band) |

Every field also has a *flat name*, the key of ``config/planner.yaml`` and of ``planner_node``'s
ROS parameters (unchanged from the one flat dataclass this used to be; mostly the field's own
name, e.g. ``check_step``, else given by the field, e.g. ``optimize_length_slack`` for
``optimize.length_slack``). :meth:`PlannerConfig.from_mapping` / :meth:`~PlannerConfig.from_yaml`
read flat parameters, :meth:`~PlannerConfig.to_flat` writes them, ``PlannerConfig(check_step=0.01)``
and :meth:`~PlannerConfig.with_changes` take flat names too, and a flat name reads as an attribute
(``cfg.check_step``) for scripts. Each field documents its unit and is validated by its group
(:class:`ConfigError` naming the flat name); see ``docs/planner.md`` for the reasoning.
"""
from __future__ import annotations

import math
from dataclasses import MISSING, Field, dataclass, field, fields, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, Mapping, Protocol

from cdpr_model.errors import ConfigError
from cdpr_model.params import ParamSpec, spec
from cdpr_model.paths import config_path, read_yaml

ROTATION_MODES = ("yaw", "full")
SAMPLERS = ("afg", "uniform")
#: Wrench spaces of the capacity margin (cdpr_model.margins.WRENCH_SPACES).
WRENCH_SPACES = ("full", "task")
DIRECTION_MODES = ("paper", "sphere")
TIMING_METHODS = ("toppra", "kinematic")

#: Bounds of the optimizer's loops (issue 26 items 1-3), each about what the optimizer does in the
#: default 10 s post-processing budget with the other two at their defaults (measured on the
#: default query, 2 loaded cores, post-processing 2.8-3.8 s at the defaults: probe step 1e-3 ->
#: 157 s, 0.02 -> 5.3-10.5 s; 200 iterations -> 25 s, 100 -> 43 s (niced); 50 waypoints -> 36 s,
#: 20 -> 18 s (niced); docs/results.md). Their product is not bounded by this: the optimizer's
#: own budget is (#26 item 2).
#: ``optimize_waypoints 1e9`` used to wedge the planner, ``optimize_probe_step 1e-300`` to fail
#: with "Maximum allowed size exceeded".
OPTIMIZE_MAX_WAYPOINTS = 20
OPTIMIZE_MIN_PROBE_STEP = 0.02
OPTIMIZE_MAX_ITERATIONS = 50

#: Parameters of ``planner_node`` that are not planner settings (ignored by ``from_yaml``).
NODE_ONLY_KEYS = frozenset({
    "scenario", "robot_file", "progress_rate", "frame_id", "use_sim_time", "max_queue",
    "max_time_limit", "max_extra_obstacles",
})

# ---------------------------------------------------------------------------------- field rules
def _field(default: Any, description: str, low: float | None = None, high: float | None = None, *,
           flat: str | None = None, zero_ok: bool = False, low_open: bool = False,
           choices: tuple[str, ...] | None = None, non_empty: bool = False) -> Any:
    """A group field: its default and its :class:`~cdpr_model.params.ParamSpec` (type from the
    default, range or choice set, description; the flat name when it differs from the field's).
    The one table of the planner's ranges: the YAML check (the groups' ``__post_init__``) and
    ``planner_node``'s descriptors and on-set validator both read it (:func:`param_specs`)."""
    return field(default=default, metadata={"flat": flat, "spec": (type(default), description, low, high, zero_ok,
                                                                   low_open, choices, non_empty)})


def flat_name(f: Field[Any]) -> str:
    """The flat (YAML / ROS parameter) name of a group field."""
    flat = f.metadata.get("flat")
    return flat if isinstance(flat, str) else f.name


def field_spec(f: Field[Any]) -> ParamSpec:
    """The :class:`~cdpr_model.params.ParamSpec` of a group field (named by its flat name)."""
    kind, description, low, high, zero_ok, low_open, choices, non_empty = f.metadata["spec"]
    return spec(flat_name(f), kind, description, low, high, zero_ok=zero_ok, low_open=low_open, choices=choices,
                non_empty=non_empty)


class _Group:
    """Validation shared by the groups: every field's spec (type, range, choices; NaN and ±inf
    refused), then :meth:`_cross` (cross-field rules)."""

    def __post_init__(self) -> None:
        for f in fields(self):  # type: ignore[arg-type]
            s = field_spec(f)
            value = getattr(self, f.name)
            if s.kind is float and isinstance(value, int) and not isinstance(value, bool):
                object.__setattr__(self, f.name, float(value))      # 1 for 1.0 (YAML, Python callers)
                value = float(value)
            why = s.problem(value)
            if why:
                raise ConfigError(f"planner config: {why}")
        self._cross()

    def _cross(self) -> None:
        pass


# ---------------------------------------------------------------------------------- the groups
@dataclass(frozen=True)
class SpaceConfig(_Group):
    """The state space: poses (x y z + unit quaternion) and the pose metric d = ‖Δp‖ + w·|Δθ|."""

    rotation_mode: str = _field("yaw", "yaw (rotation about z only, the paper) | full (6-DoF)",
                                choices=ROTATION_MODES)
    angle_weight: float = _field(0.25, "w [m/rad] of the pose metric |dp| + w |dtheta|", 1e-4, 10.0)


@dataclass(frozen=True)
class ValidityConfig(_Group):
    """Wrench feasibility of states and edges (:class:`~cdpr_planner.validity.ValidityModel`)."""

    edge_resolution: float = _field(0.01, "spacing of the gammaC checks along an edge, pose metric [m]", 1e-3, 1.0)
    capacity_threshold: float = _field(0.0, "normalized gammaC required on states and edges (0 = wrench feasible)",
                                       0.0, 1.0)
    wrench_space: str = _field("full", "wrench space of the capacity margin: full (6-D) | task (fx, fy, fz, mz)",
                               choices=WRENCH_SPACES)


@dataclass(frozen=True)
class RequestConfig(_Group):
    """The ``check`` stage: request validation and the default objective."""

    quaternion_tolerance: float = _field(1e-3, "| |q| - 1 | beyond this is a malformed request", 1e-9, 0.5)
    tilt_tolerance: float = _field(1e-3, "in yaw mode, tilt about x/y beyond this is a malformed request [rad]", 1e-9,
                                   1.0)
    # the objective is validated per request (an unknown one is a request error, not a config error)
    objective: str = _field("combined",
                            "default objective: combined | capacity | dexterity | length (or a registered one)",
                            non_empty=True)
    length_weight: float = _field(0.1, "eta: cost per metre added to the margin-deficit integral", 1e-6, 100.0)


@dataclass(frozen=True)
class SamplingConfig(_Group):
    """The sampler (:mod:`cdpr_planner.samplers`): the AFG law (eqs. 14-16) or uniform."""

    d_min: float = _field(0.05, "D_min [m] of the AFG distance law, eq. 15 (Table I: 0.05)", 1e-4, 10.0)
    goal_bias: float = _field(0.7, "P_g: probability that the AFG centre is the goal (Table I: 0.7)", 0.0, 1.0)
    d_max: float = _field(0.0,
                          "D_max [m] of the AFG distance law; 0 = the frame's largest extent (paper); else > d_min",
                          1e-3, 100.0, zero_ok=True)
    direction_mode: str = _field("paper", "paper (psi, phi ~ U(0, 2 pi)) | sphere (uniform directions on S2)",
                                 choices=DIRECTION_MODES)
    sampler: str = _field("afg", "afg (paper) | uniform (plain RRT* baseline)", choices=SAMPLERS)
    uniform_goal_bias: float = _field(0.05, "uniform sampler: probability of drawing the goal", 0.0, 1.0)
    sample_max_tries: int = _field(64, "rejection-sampling attempts per iteration", 1, 10_000)
    sample_batch: int = _field(32, "candidates drawn and checked per vectorized batch", 1, 1024)

    def _cross(self) -> None:
        if self.d_max and self.d_max <= self.d_min:
            raise ConfigError(f"planner config: 'd_max' must be 0 (auto) or > d_min, got {self.d_max}")


@dataclass(frozen=True)
class SearchConfig(_Group):
    """The ``search`` stage (:class:`~cdpr_planner.search.RrtStarSearch`, Algorithm 1)."""

    neighbor_radius: float = _field(0.15, "D_N [m]: choose-parent / rewire radius, pose metric (Table I: 0.15)", 1e-3,
                                    10.0)
    goal_tolerance: float = _field(0.15, "epsilon [m]: goal region, platform-centre distance (Table I: 0.15)", 1e-4,
                                   10.0)
    goal_angle_tolerance: float = _field(math.pi / 16, "delta [rad]: goal region, rotation angle (Table I: pi/16)",
                                         1e-4, math.pi)
    transition_ratio: float = _field(0.05, "lambda of the transition law, eqs. 12-13 (Table I: 0.05)", 1e-4, 1.0)
    min_step: float = _field(0.04, "transition steps shorter than this are stretched to it [m] (Table II: 0.02)", 1e-4,
                             10.0)
    max_step: float = _field(0.30, "transition steps longer than this are shortened to it [m] (>= min_step)", 1e-3,
                             10.0)
    goal_tree: bool = _field(False,
                             "true: also grow a tree from the goal and join the two (bidirectional); false: the paper's single tree")
    connect_distance: float = _field(0.5, "goal_tree: join to the other tree's nearest node within this [m]", 1e-3,
                                     100.0)
    lazy_motion_checks: bool = _field(True,
                                      "true: motion-check new tree edges in batches (and a goal path before accepting it); false: one by one at insertion")
    motion_check_batch: int = _field(16, "lazy mode: pending edges per batched motion check", 1, 10_000)
    edge_cost_screening: bool = _field(True,
                                       "true: evaluate only the candidate edges whose estimated cost could decide choose-parent or a rewire; false: every candidate edge (Algorithm 1 literally)")
    edge_cost_slack: float = _field(1.0, "screening: the estimate's error bound per squared edge length [1/m]", 0.0,
                                    1000.0)
    anytime: bool = _field(False, "false: stop at the first solution (paper); true: improve until time_limit")
    time_limit: float = _field(30.0, "default planning time limit [s] (a request's own is clamped by max_time_limit)",
                               1e-3, 3600.0)
    max_iterations: int = _field(20000, "hard iteration cap of the search", 1, 100_000_000)

    def _cross(self) -> None:
        if self.max_step < self.min_step:
            raise ConfigError(f"planner config: 'max_step' must be >= min_step ({self.min_step:g}), got {self.max_step}")


@dataclass(frozen=True)
class SimplifyConfig(_Group):
    """The ``simplify`` stage (§IV-E): shortcut, spline, dense re-check
    (:func:`cdpr_planner.postprocess.smooth_path`'s keyword arguments)."""

    do_shortcut: bool = _field(True, "post-processing: shortcut the raw path", flat="shortcut")
    do_spline: bool = _field(True, "post-processing: fit a spline through the kept nodes", flat="spline")
    check_step: float = _field(0.005, "dense re-check spacing of the smoothed path [m]", 2.5e-3, 0.1)
    output_step: float = _field(0.01, "spacing of the smoothed path samples [m]", 1e-3, 0.5)
    max_refinements: int = _field(6, "knot-insertion rounds before a segment falls back to a line", 0, 20)


@dataclass(frozen=True)
class OptimizeConfig(_Group):
    """The ``optimize`` stage (margin objectives only; ``length`` keeps the shortest path):
    :func:`cdpr_planner.optimize.optimize_path`'s keyword arguments, and whether it runs.
    ``bool(cfg.optimize)`` is ``enabled`` (the flat parameter ``optimize``)."""

    enabled: bool = _field(True, "raise the objective's margin index along the smoothed path", flat="optimize")
    length_slack: float = _field(0.2, "kappa: optimized length <= (1 + kappa) x the input's", 0.0, 10.0,
                                 flat="optimize_length_slack")
    length_weight: float = _field(0.1, "w: maximize mean gamma - w (L/L0 - 1)", 0.0, 100.0,
                                  flat="optimize_length_weight")
    n_waypoints: int = _field(3, "interior waypoints the optimizer moves (at least)", 1, OPTIMIZE_MAX_WAYPOINTS,
                              flat="optimize_waypoints")
    probe_step: float = _field(0.1, "spacing of the optimizer's margin probes [m]", OPTIMIZE_MIN_PROBE_STEP, 1.0,
                               flat="optimize_probe_step")
    max_iterations: int = _field(10, "SLSQP iterations of the optimizer", 1, OPTIMIZE_MAX_ITERATIONS,
                                 flat="optimize_max_iterations")
    capacity_margin: float = _field(0.02, "the probes keep gammaC >= capacity_threshold + this", 0.0, 1.0,
                                    flat="optimize_capacity_margin")

    def __bool__(self) -> bool:
        return self.enabled


@dataclass(frozen=True)
class PostprocessConfig(_Group):
    """The wall-clock budget of everything after the search (simplify … statistics)."""

    time_limit: float = _field(10.0,
                               "wall-clock budget of post-processing and clearance statistics [s] (POSTPROCESS_FAILED beyond)",
                               1e-3, 3600.0, flat="postprocess_time_limit")


@dataclass(frozen=True)
class TimingConfig(_Group):
    """The ``time`` stage: :func:`cdpr_planner.timing.time_parameterize`'s keyword arguments (the two
    tension margins before their scaling to the robot, :meth:`margins_for`)."""

    rate: float = _field(100.0, "sampling rate of the cable trajectory [Hz]", 1.0, 1000.0, flat="trajectory_rate")
    speed_scale: float = _field(0.95, "fraction of each cable's max speed used", 0.1, 1.0)
    acceleration_scale: float = _field(0.95, "fraction of each cable's max acceleration used", 0.1, 1.0)
    method: str = _field("toppra",
                         "toppra (cable limits + tension bounds through the dynamics) | kinematic (cable limits only)",
                         choices=TIMING_METHODS, flat="timing_method")
    tension_margin: float = _field(0.5, "planned tensions within [t_min + margin, t_max - margin] [N]", 0.0, 1e4)
    speed_margin: float = _field(1.0, "beta: the margin grows by beta x (path speed)^2 [N s^2/m^2]", 0.0, 1e4,
                                 flat="tension_speed_margin")
    tension_margin_reference: float = _field(86.0,
                                             "t_max [N] of the robot the two tension margins are given for; they scale with t_max / this (0 = absolute)",
                                             1.0, 1e7, zero_ok=True)
    smoothing_time: float = _field(0.1, "moving-average window of the time law [s]", 0.0, 10.0,
                                   flat="timing_smoothing")
    grid_step: float = _field(0.02, "TOPP-RA grid spacing along the path (pose metric) [m]", 1e-3, 1.0,
                              flat="timing_grid_step")

    def margins_for(self, t_max: float) -> tuple[float, float]:
        """``(margin [N], β [N s²/m²])`` of the planned-tension band for a robot of max tension ``t_max``.

        ``tension_margin`` and ``speed_margin`` are given for a robot of maximum tension
        ``tension_margin_reference`` (the default robot's 86 N) and scale with
        ``t_max / tension_margin_reference``: the executed tensions ripple about the plan in
        proportion to the robot's forces (the controller's constants scale with t_max too,
        cdpr_controller_sim ``ControllerConfig.for_robot``), so 0.5 N is ≈ 0.6 % of t_max on
        every robot. ``tension_margin_reference = 0`` uses them as absolute values."""
        if not self.tension_margin_reference:
            return float(self.tension_margin), float(self.speed_margin)
        s = float(t_max) / float(self.tension_margin_reference)
        return float(self.tension_margin) * s, float(self.speed_margin) * s


#: (group attribute, class) in the order of the flat file
GROUPS: tuple[tuple[str, type[Any]], ...] = (
    ("space", SpaceConfig), ("validity", ValidityConfig), ("request", RequestConfig),
    ("sampling", SamplingConfig), ("search", SearchConfig), ("simplify", SimplifyConfig),
    ("optimize", OptimizeConfig), ("postprocess", PostprocessConfig), ("timing", TimingConfig),
)
#: flat name -> (group attribute, field name)
FLAT: dict[str, tuple[str, str]] = {}
for _g, _cls in GROUPS:
    for _f in fields(_cls):
        _flat = flat_name(_f)
        assert _flat not in FLAT, f"flat planner parameter {_flat!r} twice"
        FLAT[_flat] = (_g, _f.name)
_DEFAULTS: dict[str, Any] = {flat: next(f for f in fields(dict(GROUPS)[g]) if f.name == name).default
                             for flat, (g, name) in FLAT.items()}
assert all(v is not MISSING for v in _DEFAULTS.values())


def param_specs() -> tuple[ParamSpec, ...]:
    """The :class:`~cdpr_model.params.ParamSpec` of every flat planner parameter, in file order
    (``planner_node`` declares and validates its planner parameters from these)."""
    return tuple(field_spec(f) for _, cls in GROUPS for f in fields(cls))


class HasTMax(Protocol):
    @property
    def t_max(self) -> float: ...


@dataclass(frozen=True, init=False)
class PlannerConfig:
    """Settings of :class:`cdpr_planner.AfgRrtStar`, one group per concern (module doc).

    ``PlannerConfig(search=SearchConfig(...), simplify=...)`` builds it from groups (missing ones
    take their defaults); flat keyword arguments (``PlannerConfig(check_step=0.01,
    optimize=False)``) override single fields. Lengths in m, angles in rad, times in s."""

    space: SpaceConfig
    validity: ValidityConfig
    request: RequestConfig
    sampling: SamplingConfig
    search: SearchConfig
    simplify: SimplifyConfig
    optimize: OptimizeConfig
    postprocess: PostprocessConfig
    timing: TimingConfig

    def __init__(self, space: SpaceConfig | None = None, validity: ValidityConfig | None = None,
                 request: RequestConfig | None = None, sampling: SamplingConfig | None = None,
                 search: SearchConfig | None = None, simplify: SimplifyConfig | None = None,
                 optimize: OptimizeConfig | bool | None = None, postprocess: PostprocessConfig | None = None,
                 timing: TimingConfig | None = None, **flat: Any) -> None:
        if optimize is not None and not isinstance(optimize, OptimizeConfig):   # the flat switch ``optimize``
            flat["optimize"] = optimize
            optimize = None
        self._assign({"space": space, "validity": validity, "request": request, "sampling": sampling,
                      "search": search, "simplify": simplify, "optimize": optimize,
                      "postprocess": postprocess, "timing": timing}, flat)

    def _assign(self, given: Mapping[str, Any], flat: Mapping[str, Any]) -> None:
        changes: dict[str, dict[str, Any]] = {}
        for key, value in flat.items():
            if key not in FLAT:
                raise TypeError(f"PlannerConfig() got an unknown planner parameter {key!r}")
            group, name = FLAT[key]
            changes.setdefault(group, {})[name] = value
        for group, cls in GROUPS:
            value = given.get(group)
            if value is None:
                value = cls(**changes.get(group, {}))
            else:
                if not isinstance(value, cls):
                    raise TypeError(f"PlannerConfig(): '{group}' must be a {cls.__name__}, got {type(value).__name__}")
                if group in changes:
                    value = replace(value, **changes[group])
            object.__setattr__(self, group, value)

    if not TYPE_CHECKING:      # flat names as read-only attributes, for scripts (typed code reads the groups)
        def __getattr__(self, name: str) -> Any:
            where = FLAT.get(name)
            if where is None:
                raise AttributeError(f"'PlannerConfig' object has no attribute {name!r}")
            return getattr(object.__getattribute__(self, where[0]), where[1])

    # ------------------------------------------------------------------ flat views
    @staticmethod
    def flat_names() -> tuple[str, ...]:
        """Every flat parameter name (config/planner.yaml, planner_node's parameters), in file order."""
        return tuple(FLAT)

    @staticmethod
    def flat_default(name: str) -> Any:
        """The default value of the flat parameter ``name``."""
        return _DEFAULTS[name]

    def flat(self, name: str) -> Any:
        """The value of the flat parameter ``name`` (KeyError for an unknown name)."""
        group, attr = FLAT[name]
        return getattr(getattr(self, group), attr)

    def to_flat(self) -> dict[str, Any]:
        """``{flat name: value}`` of every setting (what ``from_mapping`` reads back)."""
        return {name: self.flat(name) for name in FLAT}

    # ------------------------------------------------------------------ construction
    def tension_margins(self, robot: HasTMax) -> tuple[float, float]:
        """``(margin [N], β [N s²/m²])`` of the planned-tension band for ``robot``
        (:meth:`TimingConfig.margins_for` of its ``t_max``)."""
        return self.timing.margins_for(float(robot.t_max))

    def with_changes(self, **changes: Any) -> "PlannerConfig":
        """A copy with some settings replaced: flat names (``check_step=0.01``, ``optimize=False``)
        or whole groups (``simplify=SimplifyConfig(...)``); validated."""
        groups: dict[str, Any] = {g: getattr(self, g) for g, _ in GROUPS}
        flat: dict[str, Any] = {}
        for key, value in changes.items():
            if key in groups and not (key == "optimize" and not isinstance(value, OptimizeConfig)):
                groups[key] = value
            else:
                flat[key] = value
        out = object.__new__(PlannerConfig)
        out._assign(groups, flat)
        return out

    @classmethod
    def from_mapping(cls, params: Mapping[str, Any], *, source: str = "<mapping>") -> "PlannerConfig":
        """Build from a flat mapping of parameter names (node-only keys are ignored)."""
        kwargs: dict[str, Any] = {}
        for key, value in params.items():
            if key in NODE_ONLY_KEYS:
                continue
            if key not in FLAT:
                raise ConfigError(f"{source}: unknown planner parameter '{key}'")
            default = _DEFAULTS[key]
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
        try:
            return cls(**kwargs)
        except ConfigError as exc:          # name the file (or the node) too
            raise ConfigError(f"{source}: {exc}") from None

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
        return cls.from_yaml(config_path("planner.yaml"))
