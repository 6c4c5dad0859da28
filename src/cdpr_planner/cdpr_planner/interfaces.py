"""The planner's four seams, as small typed interfaces (OMPL style).

| here | OMPL | default implementation |
|---|---|---|
| :class:`StateValidator` | ``StateValidityChecker`` | :class:`SceneStateValidator` (``Scene.state_valid``) |
| :class:`MotionValidator` | ``MotionValidator`` | :class:`SceneMotionValidator` (``Scene.motion_valid[_batch]``) |
| :class:`Objective` | ``OptimizationObjective`` (``stateCost``, ``motionCost``) | :mod:`cdpr_planner.objectives` |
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
from dataclasses import dataclass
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
    shortest-arc slerp, :func:`cdpr_model.rotations.pose_motion`): ``(M,) bool``."""

    def valid(self, starts: Poses, ends: Poses) -> NDArray[np.bool_]: ...


@runtime_checkable
class Sampler(Protocol):
    """Candidate states (not yet checked): ``draw(n) -> (n, 7)``. All randomness from the
    generator the sampler was built with, so seeded plans are reproducible."""

    def draw(self, n: int) -> Poses: ...


#: ``factory(frame_min, frame_max, goal, config, rng) -> Sampler`` (what the planner calls).
SamplerFactory = Callable[[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], Any,
                           np.random.Generator], Sampler]


class MarginLike(Protocol):
    """What a margin function returns (``cdpr_model.margins.MarginSet`` for the real model):
    normalized γC and γD ``(N,)`` at the poses it was given."""

    @property
    def capacity(self) -> NDArray[np.float64]: ...

    @property
    def dexterity(self) -> NDArray[np.float64]: ...


@dataclass(frozen=True)
class StateMargins:
    """The margins at a run of states, already computed (what an :class:`Objective` is given):
    ``capacity`` = normalized γC, ``dexterity`` = γD, both ``(K,)``."""

    capacity: NDArray[np.float64]
    dexterity: NDArray[np.float64]


@dataclass(frozen=True)
class DeficitCost:
    """The compiled form of a built-in objective: the cost the search's kernel evaluates itself,

        c(motion) = ∫ max(γ_max − (w_C γC + w_D γD), 0) ds + η L

    (``combined`` = (1, 1, 2, η), ``capacity`` = (1, 0, 1, η), ``dexterity`` = (0, 1, 1, η),
    ``length`` = (0, 0, 0, 1)). An objective that returns one from :meth:`Objective.compiled`
    promises that its :meth:`~Objective.motion_costs` computes exactly this."""

    capacity_weight: float
    dexterity_weight: float
    gamma_max: float
    length_weight: float


class Objective(ABC):
    """An optimization objective that sees the states (OMPL's ``OptimizationObjective``).

    ``state_cost(poses, margins)`` is the cost per metre of travel at each state (OMPL's
    ``stateCost``; it must be > 0 so that every motion costs something); ``motion_cost(poses,
    arc, margins)`` the cost of one motion from its samples (OMPL's ``motionCost``): the poses
    ``(K, 7)`` along it (K ≥ 2, lerp + slerp, both ends included), their arc-length positions
    ``arc (K,)`` [m] (pose metric, increasing) and :class:`StateMargins` there, computed by the
    planner already. The default ``motion_cost`` integrates ``state_cost`` over the arc (the
    trapezoid rule: additive when a motion is split at one of its samples, as RRT* needs).
    Override ``motion_cost`` for a cost that is not a state-cost integral (keep it additive
    and positive); ``motion_costs`` to vectorize over many motions.
    """

    #: the name reported in ``PlannerStats.objective``
    name: str = "custom"

    @abstractmethod
    def state_cost(self, poses: Poses, margins: StateMargins) -> NDArray[np.float64]:
        """Cost per metre of travel at each of ``poses (K, 7)``: ``(K,)``, > 0."""

    def motion_cost(self, poses: Poses, arc: NDArray[np.float64], margins: StateMargins) -> float:
        """Cost of one motion sampled at ``poses`` / ``arc`` with ``margins`` there (see the class doc)."""
        rate = np.asarray(self.state_cost(poses, margins), dtype=np.float64).reshape(-1)
        return float(np.sum(0.5 * (rate[1:] + rate[:-1]) * np.diff(arc)))

    def motion_costs(self, poses: Poses, arc: NDArray[np.float64], margins: StateMargins,
                     offsets: NDArray[np.int64]) -> NDArray[np.float64]:
        """:meth:`motion_cost` of J motions stored back to back: motion j is rows
        ``[offsets[j], offsets[j + 1])`` of the flat ``poses``/``arc``/``margins`` (``offsets
        (J + 1,)``). Override to vectorize."""
        c, d = margins.capacity, margins.dexterity
        return np.array([self.motion_cost(poses[a:b], arc[a:b], StateMargins(c[a:b], d[a:b]))
                         for a, b in zip(offsets[:-1].tolist(), offsets[1:].tolist())], dtype=np.float64)

    def lower_bound(self, length: float | NDArray[np.float64]) -> float | NDArray[np.float64]:
        """Admissible lower bound of a motion's cost from its pose-metric length [m] alone
        (OMPL's ``motionCostHeuristic``). The default, 0, is always admissible."""
        return 0.0 * np.asarray(length, dtype=np.float64)

    def compiled(self) -> DeficitCost | None:
        """The :class:`DeficitCost` this objective's costs equal, for the compiled kernels; None
        (the default) has the planner call :meth:`motion_costs`."""
        return None

    @property
    def is_metric(self) -> bool:
        """True when the cost is the pose-metric length itself (``length``): a straight motion is
        then never dearer than a path it replaces, so the shortcut needs no cost check."""
        return False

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
        objectives): the path optimizer runs. False keeps the simplified path."""
        return False


# ---------------------------------------------------------------------- adapters
class SceneStateValidator:
    """``Scene.state_valid`` (or any ``fn(poses) -> bool array``) as a :class:`StateValidator`."""

    def __init__(self, fn: Callable[[Poses], Any]):
        self._fn = fn

    def valid(self, poses: Poses) -> NDArray[np.bool_]:
        out: NDArray[np.bool_] = np.asarray(self._fn(poses), dtype=bool).reshape(poses.shape[0])
        return out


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
            out: NDArray[np.bool_] = np.asarray(self._batch(starts, ends), dtype=bool).reshape(m)
            return out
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
