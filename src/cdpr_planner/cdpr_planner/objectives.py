"""Optimization objectives (OMPL's ``PathLengthOptimizationObjective``, ``StateCostIntegralObjective``,
...) and the ONE registry of their names.

RRT* needs a cost that is positive and additive along a path. The margin objectives use the
margin *deficit* integral plus a length term:

    c(motion) = ∫_motion (γ_max − γ(s))⁺ ds + η · L(motion),   γ = w_C γC + w_D γD

with s the pose-metric arc length [m], γ the rewarded index (``combined``: γ = γC + γD of eq. 17,
γ_max = 2; ``capacity``: γC, γ_max = 1; ``dexterity``: γD, γ_max = 1), and η > 0
(``length_weight``). ``length`` is plain L. The integral is the trapezoid rule on the samples
the edge check already evaluated, so it is exactly additive when a motion is split at one of
its samples, and ≥ η·L > 0 for any non-degenerate motion. η·L (L for ``length``) is an
admissible lower bound of a motion's cost from its length alone; the OMPL peers of
``bench/_planner_ompl.py`` use it as ``motionCostHeuristic``.

A built-in objective declares its weights (w_C, w_D, γ_max) in ONE place, its class attributes:
its ``index``, ``state_cost``, ``motion_cost(s)`` (numpy, the oracle) and its compiled form
(:meth:`MarginDeficitObjective.compiled`, a :class:`~cdpr_planner.interfaces.DeficitCost` the
search's kernel evaluates) all read them. A subclass that overrides a cost method loses the
compiled form (the planner then calls its own ``motion_costs``).

Names: :func:`make_objective` builds the objective a request names from the registry;
:func:`register_objective` adds one (a user's objective becomes plannable by name, e.g. from
``planner_node``'s ``objective`` parameter in the same process); :data:`OBJECTIVES` are the
built-in names.

Why a deficit integral and not the paper's "cumulative increment": increments of γ telescope
(their sum depends only on the end points) and can be negative, so they are not a valid RRT*
cost; the deficit integral rewards paths that stay where γ is high, for as long as they travel.
"""
from __future__ import annotations

from typing import Callable

import numpy as np
from numpy.typing import NDArray

from .interfaces import DeficitCost, Objective, Poses, StateMargins

__all__ = ["CapacityObjective", "CombinedObjective", "DexterityObjective", "MarginDeficitObjective",
           "OBJECTIVES", "ObjectiveFactory", "PathLengthObjective", "make_objective", "objective_names",
           "register_objective"]

Array = NDArray[np.float64]
#: ``factory(length_weight) -> Objective`` (what the registry holds per name)
ObjectiveFactory = Callable[[float], Objective]


def _trapezoid(values: Array, arc: Array) -> float:
    return float(np.sum(0.5 * (values[1:] + values[:-1]) * np.diff(arc)))


class PathLengthObjective(Objective):
    """c(motion) = L: the shortest path (OMPL's ``PathLengthOptimizationObjective``)."""

    name = "length"

    def state_cost(self, poses: Poses, margins: StateMargins) -> Array:
        return np.ones(np.asarray(poses).shape[0])

    def motion_cost(self, poses: Poses, arc: Array, margins: StateMargins) -> float:
        return float(arc[-1] - arc[0])

    def motion_costs(self, poses: Poses, arc: Array, margins: StateMargins, offsets: NDArray[np.int64]) -> Array:
        out: Array = arc[offsets[1:] - 1] - arc[offsets[:-1]]
        return out

    def lower_bound(self, length: float | Array) -> float | Array:
        return length

    def compiled(self) -> DeficitCost | None:
        if type(self) is not PathLengthObjective:      # a subclass may cost differently
            return None
        return DeficitCost(0.0, 0.0, 0.0, 1.0)

    @property
    def is_metric(self) -> bool:
        t = type(self)
        return t.motion_cost is PathLengthObjective.motion_cost and t.motion_costs is PathLengthObjective.motion_costs

    def __repr__(self) -> str:
        return "PathLengthObjective()"


class MarginDeficitObjective(Objective):
    """c(motion) = ∫(γ_max − γ)⁺ ds + η L with γ = w_C γC + w_D γD (a state-cost integral + length).

    Subclasses set ``name`` and the weights ``capacity_weight``, ``dexterity_weight`` and
    ``gamma_max``: nothing else (see the module doc)."""

    capacity_weight: float = 0.0
    dexterity_weight: float = 0.0
    gamma_max: float = 1.0

    def __init__(self, length_weight: float = 0.1):
        if not (length_weight > 0):
            raise ValueError("length_weight must be positive")
        self.length_weight = float(length_weight)     # η: cost per metre of travel

    # ------------------------------------------------------------------ the index
    def index_terms(self, capacity: Array, dexterity: Array) -> list[Array]:
        """w_C γC and w_D γD (the non-zero ones): the optimizer raises their relative means
        equally, so the capacity margin (≈ half of γD in size on our robot) counts as much as
        dexterity under ``combined``."""
        out = []
        for w, v in ((self.capacity_weight, capacity), (self.dexterity_weight, dexterity)):
            if w != 0.0:
                a = np.asarray(v, dtype=np.float64)
                out.append(a if w == 1.0 else w * a)
        return out

    def index(self, capacity: Array, dexterity: Array) -> Array:
        terms = self.index_terms(capacity, dexterity)
        if not terms:
            return np.zeros_like(np.asarray(capacity, dtype=np.float64))
        g = terms[0]
        for t in terms[1:]:
            g = g + t
        return g

    # ------------------------------------------------------------------ costs
    def _deficit(self, margins: StateMargins) -> Array:
        return np.clip(self.gamma_max - self.index(margins.capacity, margins.dexterity), 0.0, None)

    def state_cost(self, poses: Poses, margins: StateMargins) -> Array:
        out: Array = self._deficit(margins) + self.length_weight
        return out

    def motion_cost(self, poses: Poses, arc: Array, margins: StateMargins) -> float:
        length = float(arc[-1] - arc[0])
        return _trapezoid(self._deficit(margins), arc) + self.length_weight * length

    def motion_costs(self, poses: Poses, arc: Array, margins: StateMargins, offsets: NDArray[np.int64]) -> Array:
        """The trapezoid of :meth:`motion_cost` for every motion at once (segment sums by reduceat)."""
        deficit = self._deficit(margins)
        seg = 0.5 * (deficit[1:] + deficit[:-1]) * np.diff(arc)
        seg[offsets[1:-1] - 1] = 0.0                 # the gaps between consecutive motions
        starts = offsets[:-1]
        integral = np.add.reduceat(seg, np.minimum(starts, seg.size - 1)) if seg.size else np.zeros(starts.size)
        integral[offsets[1:] - offsets[:-1] < 2] = 0.0
        length = arc[offsets[1:] - 1] - arc[starts]
        out: Array = integral + self.length_weight * length
        return out

    def lower_bound(self, length: float | Array) -> float | Array:
        return self.length_weight * length

    def compiled(self) -> DeficitCost | None:
        t = type(self)
        for m in ("state_cost", "motion_cost", "motion_costs", "index", "index_terms", "_deficit"):
            if getattr(t, m) is not getattr(MarginDeficitObjective, m):
                return None                          # a subclass that costs differently
        return DeficitCost(float(self.capacity_weight), float(self.dexterity_weight), float(self.gamma_max),
                           self.length_weight)

    @property
    def shapes_path(self) -> bool:
        return True

    def __repr__(self) -> str:
        return f"{type(self).__name__}(length_weight={self.length_weight!r})"

    def __eq__(self, other: object) -> bool:
        return type(other) is type(self) and isinstance(other, MarginDeficitObjective) \
            and other.length_weight == self.length_weight

    def __hash__(self) -> int:
        return hash((type(self).__name__, self.length_weight))


class CombinedObjective(MarginDeficitObjective):
    """γ = γC + γD (eq. 17), γ_max = 2 — the paper's objective."""

    name = "combined"
    capacity_weight = 1.0
    dexterity_weight = 1.0
    gamma_max = 2.0


class CapacityObjective(MarginDeficitObjective):
    """γ = γC (normalized capacity margin), γ_max = 1."""

    name = "capacity"
    capacity_weight = 1.0


class DexterityObjective(MarginDeficitObjective):
    """γ = γD (dexterity), γ_max = 1."""

    name = "dexterity"
    dexterity_weight = 1.0


# ---------------------------------------------------------------------------------- the registry
def _length(length_weight: float) -> Objective:
    if not (length_weight > 0):
        raise ValueError("length_weight must be positive")
    return PathLengthObjective()


_REGISTRY: dict[str, ObjectiveFactory] = {}


def register_objective(name: str, factory: ObjectiveFactory) -> None:
    """Make ``make_objective(name, η)`` build ``factory(η)``; a name already taken is an error."""
    if not (isinstance(name, str) and name):
        raise ValueError("an objective name must be a non-empty string")
    if name in _REGISTRY:
        raise ValueError(f"objective {name!r} is already registered")
    _REGISTRY[name] = factory


for _name, _factory in (("combined", CombinedObjective), ("capacity", CapacityObjective),
                        ("dexterity", DexterityObjective), ("length", _length)):
    register_objective(_name, _factory)

#: The built-in objective names (:func:`objective_names` also lists registered ones).
OBJECTIVES: tuple[str, ...] = tuple(_REGISTRY)


def objective_names() -> tuple[str, ...]:
    """Every name :func:`make_objective` knows now."""
    return tuple(_REGISTRY)


def make_objective(name: str = "combined", length_weight: float = 0.1) -> Objective:
    """The objective called ``name`` with η = ``length_weight`` (ValueError for an unknown name)."""
    factory = _REGISTRY.get(name)
    if factory is None:
        raise ValueError(f"unknown objective {name!r}; expected one of {objective_names()}")
    return factory(length_weight)
