"""The planner's four seams, as small typed interfaces (OMPL style).

| here | OMPL | default implementation |
|---|---|---|
| :class:`StateValidator` | ``StateValidityChecker`` | :class:`SceneStateValidator` (``Scene.state_valid``) |
| :class:`MotionValidator` | ``MotionValidator`` | :class:`SceneMotionValidator` (``Scene.motion_valid[_batch]``) |
| :class:`Objective` | ``OptimizationObjective`` | :mod:`cdpr_planner.objectives` |
| :class:`Sampler` | ``StateSampler`` | :mod:`cdpr_planner.samplers` (AFG, uniform) |

All are batched: a call takes ``(N, 7)`` poses (x y z qx qy qz qw) and answers for every row,
because the model's fixed cost per call dominates for small batches. Validators check
*collisions only*; the frame box and wrench feasibility (γC ≥ threshold) are added by
:class:`cdpr_planner.validity.ValidityModel`, which also counts the work. A user can implement
any of them in a notebook and hand it to :class:`cdpr_planner.AfgRrtStar`::

    class Halfspace:                       # a StateValidator: platform centre below z = 1.2 m
        def valid(self, poses):
            return poses[:, 2] < 1.2

    AfgRrtStar(robot, scene, cfg, state_validator=Halfspace()).plan(start, goal, objective=MyObjective())
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any, Callable, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

Poses = NDArray[np.float64]


@runtime_checkable
class StateValidator(Protocol):
    """Collision validity of states: ``valid(poses (N, 7)) -> (N,) bool``."""

    def valid(self, poses: Poses) -> NDArray[np.bool_]: ...


@runtime_checkable
class MotionValidator(Protocol):
    """Collision validity of the straight motions ``starts[k] -> ends[k]`` (lerp of position +
    shortest-arc slerp, :func:`cdpr_planner.transition.interpolate`): ``(M,) bool``."""

    def valid(self, starts: Poses, ends: Poses) -> NDArray[np.bool_]: ...


@runtime_checkable
class Sampler(Protocol):
    """Candidate states (not yet checked): ``draw(n) -> (n, 7)``. All randomness from the
    generator the sampler was built with, so seeded plans are reproducible."""

    def draw(self, n: int) -> Poses: ...


#: ``factory(frame_min, frame_max, goal, config, rng) -> Sampler`` (what the planner calls).
SamplerFactory = Callable[[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], Any,
                           np.random.Generator], Sampler]


class Objective(ABC):
    """An additive, positive edge cost (OMPL's ``OptimizationObjective.motionCost``).

    An edge is given by its samples: arc-length positions ``arc (K,)`` [m] (pose metric,
    increasing, K ≥ 2) and the normalized γC and γD there. ``edge_cost`` must be additive when
    an edge is split at one of its samples and positive for a non-degenerate edge.
    """

    #: the name reported in ``PlannerStats.objective``
    name: str = "custom"

    @abstractmethod
    def edge_cost(self, arc: NDArray[np.float64], capacity: NDArray[np.float64],
                  dexterity: NDArray[np.float64]) -> float:
        """Cost of one edge from its samples."""

    def lower_bound(self, length: float | NDArray[np.float64]) -> float | NDArray[np.float64]:
        """Admissible lower bound of an edge's cost from its pose-metric length [m] alone
        (OMPL's ``motionCostHeuristic``). The default, 0, is always admissible."""
        return 0.0 * np.asarray(length, dtype=np.float64)

    def edge_costs(self, arc: NDArray[np.float64], capacity: NDArray[np.float64],
                   dexterity: NDArray[np.float64], offsets: NDArray[np.int64]) -> NDArray[np.float64]:
        """:meth:`edge_cost` of J edges stored back to back: edge j is ``[offsets[j], offsets[j + 1])``
        of the flat ``arc``/``capacity``/``dexterity`` (``offsets (J + 1,)``). Override to vectorize."""
        return np.array([self.edge_cost(arc[a:b], capacity[a:b], dexterity[a:b])
                         for a, b in zip(offsets[:-1], offsets[1:])], dtype=np.float64)

    def index(self, capacity: NDArray[np.float64], dexterity: NDArray[np.float64]) -> NDArray[np.float64]:
        """The margin index γ this objective rewards at samples (0: it rewards none). The
        path optimizer (:mod:`cdpr_planner.optimize`) raises its mean along the path."""
        return np.zeros_like(np.asarray(capacity, dtype=np.float64))

    def index_terms(self, capacity: NDArray[np.float64], dexterity: NDArray[np.float64]) -> list[NDArray[np.float64]]:
        """The parts of :meth:`index` whose means the path optimizer raises, each relative to its
        own mean on the unoptimized path (default: the index itself)."""
        return [self.index(capacity, dexterity)]

    @property
    def shapes_path(self) -> bool:
        """True when post-processing should raise :meth:`index` along the path (margin
        objectives); False keeps the shortest path (``length``)."""
        return False

    def path_cost(self, arc: NDArray[np.float64], capacity: NDArray[np.float64],
                  dexterity: NDArray[np.float64]) -> float:
        """Cost of a whole path sampled like an edge (equal to the sum of its edges' costs
        when the samples include the edges' end points)."""
        return self.edge_cost(arc, capacity, dexterity)


# ---------------------------------------------------------------------- adapters
class SceneStateValidator:
    """``Scene.state_valid`` (or any ``fn(poses) -> bool array``) as a :class:`StateValidator`."""

    def __init__(self, fn: Callable[[Poses], Any]):
        self._fn = fn

    def valid(self, poses: Poses) -> NDArray[np.bool_]:
        return np.asarray(self._fn(poses), dtype=bool).reshape(poses.shape[0])


class SceneMotionValidator:
    """A single-motion ``fn(a, b) -> bool`` (and optionally a batched ``batch(starts, ends)``,
    e.g. ``Scene.motion_valid_batch``) as a :class:`MotionValidator`."""

    def __init__(self, fn: Callable[[Poses, Poses], Any],
                 batch: Callable[[Poses, Poses], Any] | None = None):
        self._fn = fn
        self._batch = batch

    def valid(self, starts: Poses, ends: Poses) -> NDArray[np.bool_]:
        m = starts.shape[0]
        if m == 0:
            return np.zeros(0, dtype=bool)
        if self._batch is not None:
            return np.asarray(self._batch(starts, ends), dtype=bool).reshape(m)
        return np.array([bool(self._fn(a, b)) for a, b in zip(starts, ends)], dtype=bool)


def as_state_validator(obj: Any) -> StateValidator:
    """A :class:`StateValidator` from itself or from a plain callable."""
    if isinstance(obj, StateValidator):
        return obj
    if callable(obj):
        return SceneStateValidator(obj)
    raise TypeError(f"expected a StateValidator or a callable, got {type(obj).__name__}")


def as_motion_validator(obj: Any, batch: Callable[[Poses, Poses], Any] | None = None) -> MotionValidator:
    """A :class:`MotionValidator` from itself or from a plain single-motion callable."""
    if isinstance(obj, MotionValidator):
        return obj
    if callable(obj):
        return SceneMotionValidator(obj, batch)
    raise TypeError(f"expected a MotionValidator or a callable, got {type(obj).__name__}")
