"""Edge costs (optimization objectives) for RRT*.

RRT* needs a cost that is positive and additive along a path. We use the margin *deficit*
integral plus a length term:

    c(edge) = ∫_edge (γ_max − γ(s)) ds + η · L(edge)

with s the pose-metric arc length [m], γ the chosen index (``combined``: γ = γC + γD of eq. 17,
γ_max = 2; ``capacity``: γC, γ_max = 1; ``dexterity``: γD, γ_max = 1), γ_max − γ clipped at 0,
and η > 0 (``length_weight``). ``length`` is plain L. The integral is the trapezoid rule on the
samples the edge check already evaluated, so it is exactly additive when an edge is split at
one of its samples, and ≥ η·L > 0 for any non-degenerate edge; that bound is also the lazy
lower bound used to skip edge checks that cannot improve a node.

Why a deficit integral and not the paper's "cumulative increment": increments of γ telescope
(their sum depends only on the end points) and can be negative, so they are not a valid RRT*
cost; the deficit integral rewards paths that stay where γ is high, for as long as they travel.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .config import OBJECTIVES


@dataclass(frozen=True)
class Objective:
    """An additive edge cost. ``name`` in :data:`cdpr_planner.config.OBJECTIVES`."""

    name: str = "combined"
    length_weight: float = 0.1   # η [1/m · m] = cost per metre of travel

    def __post_init__(self) -> None:
        if self.name not in OBJECTIVES:
            raise ValueError(f"unknown objective {self.name!r}; expected one of {OBJECTIVES}")
        if not (self.length_weight > 0):
            raise ValueError("length_weight must be positive")

    @property
    def gamma_max(self) -> float:
        return 2.0 if self.name == "combined" else 1.0

    def index(self, capacity: NDArray[np.float64], dexterity: NDArray[np.float64]) -> NDArray[np.float64]:
        """The rewarded index γ at samples (0 for ``length``)."""
        if self.name == "combined":
            return capacity + dexterity
        if self.name == "capacity":
            return capacity
        if self.name == "dexterity":
            return dexterity
        return np.zeros_like(capacity)

    def edge_cost(self, arc: NDArray[np.float64], capacity: NDArray[np.float64],
                  dexterity: NDArray[np.float64]) -> float:
        """Cost of an edge sampled at arc-length positions ``arc (K,)`` [m] (K ≥ 2, increasing)."""
        length = float(arc[-1] - arc[0])
        if self.name == "length":
            return length
        deficit = np.clip(self.gamma_max - self.index(capacity, dexterity), 0.0, None)
        integral = float(np.sum(0.5 * (deficit[1:] + deficit[:-1]) * np.diff(arc)))
        return integral + self.length_weight * length

    def lower_bound(self, length: float | NDArray[np.float64]) -> float | NDArray[np.float64]:
        """Admissible lower bound of an edge's cost from its length [m] alone."""
        return length if self.name == "length" else self.length_weight * length
