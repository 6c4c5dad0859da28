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
from typing import TYPE_CHECKING, Any, Callable, Mapping, Protocol

from cdpr_model.errors import ConfigError
from cdpr_model.paths import config_path, read_yaml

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

Check = Callable[[Any], str]          # "" when the value is fine, else what it must be


# ---------------------------------------------------------------------------------- field rules
def _positive(v: Any) -> str:
    ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v > 0
    return "" if ok else "must be a positive number"


def _non_negative(v: Any) -> str:
    ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v >= 0
    return "" if ok else "must be a number >= 0"


def _finite(v: Any) -> str:
    return "" if isinstance(v, (int, float)) and math.isfinite(v) else "must be finite"


def _in(lo: float, hi: float, lo_open: bool = False) -> Check:
    def check(v: Any) -> str:
        ok = isinstance(v, (int, float)) and (lo < v if lo_open else lo <= v) and v <= hi
        return "" if ok else f"must be in {'(' if lo_open else '['}{lo:g}, {hi:g}]"
    return check


def _int_at_least(lo: int) -> Check:
    def check(v: Any) -> str:
        return "" if isinstance(v, int) and not isinstance(v, bool) and v >= lo else f"must be an integer >= {lo}"
    return check


def _one_of(choices: tuple[str, ...]) -> Check:
    def check(v: Any) -> str:
        return "" if v in choices else f"must be one of {choices}"
    return check


def _is_bool(v: Any) -> str:
    return "" if isinstance(v, bool) else "must be true or false"


def _str(v: Any) -> str:
    return "" if isinstance(v, str) else "must be a string"


def _field(default: Any, check: Check, flat: str | None = None) -> Any:
    """A group field: its default, its rule and (when it differs from the field name) its flat name."""
    return field(default=default, metadata={"check": check, "flat": flat})


def flat_name(f: Field[Any]) -> str:
    """The flat (YAML / ROS parameter) name of a group field."""
    flat = f.metadata.get("flat")
    return flat if isinstance(flat, str) else f.name


class _Group:
    """Validation shared by the groups: every field's rule, then :meth:`_cross` (cross-field rules)."""

    def __post_init__(self) -> None:
        for f in fields(self):  # type: ignore[arg-type]
            why = f.metadata["check"](getattr(self, f.name))
            if why:
                raise ConfigError(f"planner config: '{flat_name(f)}' {why}, got {getattr(self, f.name)!r}")
        self._cross()

    def _cross(self) -> None:
        pass


# ---------------------------------------------------------------------------------- the groups
@dataclass(frozen=True)
class SpaceConfig(_Group):
    """The state space: poses (x y z + unit quaternion) and the pose metric d = ‖Δp‖ + w·|Δθ|."""

    rotation_mode: str = _field("yaw", _one_of(ROTATION_MODES))   # "yaw": rotation about z only (paper); "full": 6-DoF
    angle_weight: float = _field(0.25, _positive)                  # w [m/rad] of the pose metric


@dataclass(frozen=True)
class ValidityConfig(_Group):
    """Wrench feasibility of states and edges (:class:`~cdpr_planner.validity.ValidityModel`)."""

    edge_resolution: float = _field(0.01, _positive)       # spacing of margin checks along an edge, pose metric [m]
    capacity_threshold: float = _field(0.0, _finite)       # γC (normalized) must stay >= this on states and edges
    wrench_space: str = _field("full", _one_of(WRENCH_SPACES))   # γC in "full" (6-D) or "task" (fx, fy, fz, mz)


@dataclass(frozen=True)
class RequestConfig(_Group):
    """The ``check`` stage: request validation and the default objective."""

    quaternion_tolerance: float = _field(1e-3, _positive)  # | |q| - 1 | beyond this is a malformed request
    tilt_tolerance: float = _field(1e-3, _positive)        # in yaw mode, tilt about x/y beyond this is malformed [rad]
    # the objective is validated per request (an unknown one is a request error, not a config error)
    objective: str = _field("combined", _str)               # combined | capacity | dexterity | length (or registered)
    length_weight: float = _field(0.1, _positive)          # η: cost per metre added to the margin-deficit integral


@dataclass(frozen=True)
class SamplingConfig(_Group):
    """The sampler (:mod:`cdpr_planner.samplers`): the AFG law (eqs. 14-16) or uniform."""

    d_min: float = _field(0.05, _positive)                 # D_min of eq. 15 [m] (Table I)
    goal_bias: float = _field(0.7, _in(0.0, 1.0))           # P_g: probability that the AFG centre is the goal (Table I)
    d_max: float = _field(0.0, _non_negative)              # D_max [m]; 0 = the frame's largest extent (paper)
    direction_mode: str = _field("paper", _one_of(DIRECTION_MODES))  # "paper": ψ, φ ~ U(0, 2π); "sphere": uniform on S²
    sampler: str = _field("afg", _one_of(SAMPLERS))         # "afg" (paper) or "uniform" (plain RRT* baseline)
    uniform_goal_bias: float = _field(0.05, _in(0.0, 1.0))  # "uniform" sampler: probability of sampling the goal
    sample_max_tries: int = _field(64, _int_at_least(1))    # rejection-sampling attempts per iteration
    sample_batch: int = _field(32, _int_at_least(1))        # candidates drawn and checked per vectorized batch

    def _cross(self) -> None:
        if self.d_max and self.d_max <= self.d_min:
            raise ConfigError(f"planner config: 'd_max' must be 0 (auto) or > d_min, got {self.d_max}")


@dataclass(frozen=True)
class SearchConfig(_Group):
    """The ``search`` stage (:class:`~cdpr_planner.search.RrtStarSearch`, Algorithm 1)."""

    neighbor_radius: float = _field(0.15, _positive)       # D_N: choose-parent / rewire radius, pose metric [m] (Table I)
    goal_tolerance: float = _field(0.15, _positive)        # ε: goal region, platform-centre distance [m] (Table I)
    goal_angle_tolerance: float = _field(math.pi / 16, _positive)   # δ: goal region, rotation angle [rad] (Table I)
    transition_ratio: float = _field(0.05, _in(0.0, 1.0, lo_open=True))   # λ of eqs. 12–13 (Table I)
    min_step: float = _field(0.02, _positive)              # transition steps shorter than this are stretched to it [m]
    max_step: float = _field(0.30, _non_negative)          # and longer ones shortened to it [m] (0 = no cap)
    goal_tree: bool = _field(False, _is_bool)              # also grow a tree from the goal (cdpr_planner.bidirectional)
    connect_distance: float = _field(0.5, _positive)       # goal_tree: join to the other tree's nearest node within this [m]
    lazy_motion_checks: bool = _field(True, _is_bool)      # motion-check tree edges in batches, not one by one
    motion_check_batch: int = _field(16, _int_at_least(1))  # lazy mode: check the pending edges once this many are queued
    anytime: bool = _field(False, _is_bool)                # False: stop at the first solution (paper)
    time_limit: float = _field(30.0, _positive)            # planning time limit [s]
    max_iterations: int = _field(20000, _int_at_least(1))   # hard iteration cap (never hang)

    def _cross(self) -> None:
        if self.max_step and self.max_step < self.min_step:
            raise ConfigError(f"planner config: 'max_step' must be 0 (no cap) or >= min_step, got {self.max_step}")


@dataclass(frozen=True)
class SimplifyConfig(_Group):
    """The ``simplify`` stage (§IV-E): shortcut, spline, dense re-check
    (:func:`cdpr_planner.postprocess.smooth_path`'s keyword arguments)."""

    do_shortcut: bool = _field(True, _is_bool, "shortcut")
    do_spline: bool = _field(True, _is_bool, "spline")
    check_step: float = _field(0.005, _positive)           # dense re-check spacing of the smoothed path [m]
    output_step: float = _field(0.01, _positive)           # spacing of smoothed_path samples [m]
    max_refinements: int = _field(6, _int_at_least(0))     # knot-insertion rounds before a segment falls back to a line


@dataclass(frozen=True)
class OptimizeConfig(_Group):
    """The ``optimize`` stage (margin objectives only; ``length`` keeps the shortest path):
    :func:`cdpr_planner.optimize.optimize_path`'s keyword arguments, and whether it runs.
    ``bool(cfg.optimize)`` is ``enabled`` (the flat parameter ``optimize``)."""

    enabled: bool = _field(True, _is_bool, "optimize")     # raise the objective's margin index along the path
    length_slack: float = _field(0.2, _non_negative, "optimize_length_slack")    # κ: length <= (1 + κ) x the input's
    length_weight: float = _field(0.1, _non_negative, "optimize_length_weight")  # w: maximize mean γ − w (L/L0 − 1)
    n_waypoints: int = _field(3, _int_at_least(1), "optimize_waypoints")          # interior waypoints moved (at least)
    probe_step: float = _field(0.1, _positive, "optimize_probe_step")            # spacing of the margin probes [m]
    max_iterations: int = _field(10, _int_at_least(1), "optimize_max_iterations")  # SLSQP iterations
    capacity_margin: float = _field(0.02, _non_negative, "optimize_capacity_margin")  # probes keep γC >= threshold + this

    def __bool__(self) -> bool:
        return self.enabled


@dataclass(frozen=True)
class PostprocessConfig(_Group):
    """The wall-clock budget of everything after the search (simplify … statistics)."""

    time_limit: float = _field(10.0, _positive, "postprocess_time_limit")   # [s]; POSTPROCESS_FAILED beyond


@dataclass(frozen=True)
class TimingConfig(_Group):
    """The ``time`` stage: :func:`cdpr_planner.timing.time_parameterize`'s keyword arguments (the two
    tension margins before their scaling to the robot, :meth:`margins_for`)."""

    rate: float = _field(100.0, _positive, "trajectory_rate")              # sampling rate of the cable trajectory [Hz]
    speed_scale: float = _field(0.95, _in(0.0, 1.0, lo_open=True))          # fraction of each cable's max speed used
    acceleration_scale: float = _field(0.95, _in(0.0, 1.0, lo_open=True))   # fraction of each cable's max acceleration
    method: str = _field("toppra", _one_of(TIMING_METHODS), "timing_method")  # "toppra": limits + tensions; "kinematic": limits only
    tension_margin: float = _field(0.5, _non_negative)       # planned tensions in [t_min + margin, t_max − margin] [N]
    speed_margin: float = _field(1.0, _non_negative, "tension_speed_margin")   # β: + β ṡ² with the path speed [N s²/m²]
    tension_margin_reference: float = _field(86.0, _non_negative)   # the margins are for a robot of this t_max [N] (0 = absolute)
    smoothing_time: float = _field(0.1, _non_negative, "timing_smoothing")   # moving-average window of the time law [s]
    grid_step: float = _field(0.01, _positive, "timing_grid_step")          # TOPP-RA grid spacing along the path [m]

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
        if isinstance(optimize, bool):        # the flat parameter ``optimize`` (the optimizer's switch)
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
            if key in groups and not (key == "optimize" and isinstance(value, bool)):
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
        return cls.from_yaml(config_path("planner.yaml"))
