"""Optimization objectives: one small class per objective (OMPL's ``PathLengthOptimizationObjective``,
``StateCostIntegralObjective``, ...).

RRT* needs a cost that is positive and additive along a path. The margin objectives use the
margin *deficit* integral plus a length term:

    c(edge) = ∫_edge (γ_max − γ(s)) ds + η · L(edge)

with s the pose-metric arc length [m], γ the rewarded index (``combined``: γ = γC + γD of eq. 17,
γ_max = 2; ``capacity``: γC, γ_max = 1; ``dexterity``: γD, γ_max = 1), γ_max − γ clipped at 0,
and η > 0 (``length_weight``). ``length`` is plain L. The integral is the trapezoid rule on the
samples the edge check already evaluated, so it is exactly additive when an edge is split at
one of its samples, and ≥ η·L > 0 for any non-degenerate edge. η·L (L for ``length``) is an
admissible lower bound of an edge's cost from its length alone; the OMPL peers of
``bench/_planner_ompl.py`` use it as ``motionCostHeuristic`` (our RRT* evaluates every
candidate edge's margins in one call anyway and does not need it).

Why a deficit integral and not the paper's "cumulative increment": increments of γ telescope
(their sum depends only on the end points) and can be negative, so they are not a valid RRT*
cost; the deficit integral rewards paths that stay where γ is high, for as long as they travel.
"""
from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .config import OBJECTIVES
from .interfaces import Objective

__all__ = ["CapacityObjective", "CombinedObjective", "DexterityObjective", "MarginDeficitObjective",
           "PathLengthObjective", "make_objective"]


def _trapezoid(values: NDArray[np.float64], arc: NDArray[np.float64]) -> float:
    return float(np.sum(0.5 * (values[1:] + values[:-1]) * np.diff(arc)))


class PathLengthObjective(Objective):
    """c(edge) = L: the shortest path (OMPL's ``PathLengthOptimizationObjective``)."""

    name = "length"

    def edge_cost(self, arc, capacity, dexterity) -> float:
        return float(arc[-1] - arc[0])

    def lower_bound(self, length):
        return length

    def edge_costs(self, arc, capacity, dexterity, offsets):
        return arc[offsets[1:] - 1] - arc[offsets[:-1]]

    def __repr__(self) -> str:
        return "PathLengthObjective()"


class MarginDeficitObjective(Objective):
    """c(edge) = ∫(γ_max − γ)⁺ ds + η L for a margin index γ (a state-cost integral + length).

    Subclasses set ``name``, ``gamma_max`` and :meth:`index`."""

    gamma_max: float = 1.0

    def __init__(self, length_weight: float = 0.1):
        if not (length_weight > 0):
            raise ValueError("length_weight must be positive")
        self.length_weight = float(length_weight)     # η: cost per metre of travel

    def edge_cost(self, arc, capacity, dexterity) -> float:
        length = float(arc[-1] - arc[0])
        deficit = np.clip(self.gamma_max - self.index(capacity, dexterity), 0.0, None)
        return _trapezoid(deficit, arc) + self.length_weight * length

    def lower_bound(self, length):
        return self.length_weight * length

    def edge_costs(self, arc, capacity, dexterity, offsets):
        """The trapezoid of :meth:`edge_cost` for every edge at once (segment sums by reduceat)."""
        deficit = np.clip(self.gamma_max - self.index(capacity, dexterity), 0.0, None)
        seg = 0.5 * (deficit[1:] + deficit[:-1]) * np.diff(arc)
        seg[offsets[1:-1] - 1] = 0.0                 # the gaps between consecutive edges
        starts = offsets[:-1]
        integral = np.add.reduceat(seg, np.minimum(starts, seg.size - 1)) if seg.size else np.zeros(starts.size)
        integral[offsets[1:] - offsets[:-1] < 2] = 0.0
        length = arc[offsets[1:] - 1] - arc[starts]
        return integral + self.length_weight * length

    @property
    def shapes_path(self) -> bool:
        return True

    def __repr__(self) -> str:
        return f"{type(self).__name__}(length_weight={self.length_weight!r})"

    def __eq__(self, other: object) -> bool:
        return type(other) is type(self) and other.length_weight == self.length_weight  # type: ignore[attr-defined]

    def __hash__(self) -> int:
        return hash((type(self).__name__, self.length_weight))


class CombinedObjective(MarginDeficitObjective):
    """γ = γC + γD (eq. 17), γ_max = 2 — the paper's objective."""

    name = "combined"
    gamma_max = 2.0

    def index(self, capacity, dexterity):
        return np.asarray(capacity, dtype=np.float64) + np.asarray(dexterity, dtype=np.float64)

    def index_terms(self, capacity, dexterity):
        """γC and γD separately: the optimizer raises their relative means equally, so the
        capacity margin (≈ half of γD in size on our robot) counts as much as dexterity."""
        return [np.asarray(capacity, dtype=np.float64), np.asarray(dexterity, dtype=np.float64)]


class CapacityObjective(MarginDeficitObjective):
    """γ = γC (normalized capacity margin), γ_max = 1."""

    name = "capacity"

    def index(self, capacity, dexterity):
        return np.asarray(capacity, dtype=np.float64)


class DexterityObjective(MarginDeficitObjective):
    """γ = γD (dexterity), γ_max = 1."""

    name = "dexterity"

    def index(self, capacity, dexterity):
        return np.asarray(dexterity, dtype=np.float64)


_BY_NAME = {"combined": CombinedObjective, "capacity": CapacityObjective,
            "dexterity": DexterityObjective}
assert set(_BY_NAME) | {"length"} == set(OBJECTIVES)


def make_objective(name: str = "combined", length_weight: float = 0.1) -> Objective:
    """The objective called ``name`` (one of :data:`cdpr_planner.config.OBJECTIVES`)."""
    if name == "length":
        if not (length_weight > 0):
            raise ValueError("length_weight must be positive")
        return PathLengthObjective()
    cls = _BY_NAME.get(name)
    if cls is None:
        raise ValueError(f"unknown objective {name!r}; expected one of {OBJECTIVES}")
    return cls(length_weight)
