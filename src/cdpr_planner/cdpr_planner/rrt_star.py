"""AFG-RRT* for a robot and a scene: :class:`AfgRrtStar`, the facade over the pipeline of stages.

``AfgRrtStar(robot, scene, config).plan(start, goal, seed=...)`` builds the request's context
(validity model, sampler factory, progress, stop) and runs its :class:`~cdpr_planner.stages.Pipeline`
(check → search → simplify → optimize → recheck → time → stats; :mod:`cdpr_planner.stages`).
The algorithm itself is described where it lives: one search iteration in
:mod:`cdpr_planner.search`, post-processing in :mod:`cdpr_planner.postprocess` and
:mod:`cdpr_planner.optimize`, the timing in :mod:`cdpr_planner.timing`. The seams (validators,
margin function, sampler factory, objective) are OMPL-style (:mod:`cdpr_planner.interfaces`).
"""
from __future__ import annotations

import functools
import time
from typing import Callable

from numpy.typing import ArrayLike

from cdpr_model.robot import RobotModel
from cdpr_model.robot_files import require_spatial
from cdpr_model.scene import Scene

from .config import PlannerConfig
from .interfaces import (MotionValidator, Objective, SamplerFactory, StateValidator, as_motion_validator,
                         as_state_validator)
from .result import PlanResult
from .samplers import make_sampler
from .search import ProgressFn
from .stages import Pipeline, PlanContext, PlanQuery
from .validity import MarginFn, MotionFn, StateFn, ValidityModel, search_band

__all__ = ["AfgRrtStar"]


class AfgRrtStar:
    """The AFG-RRT* planner: ``AfgRrtStar(robot, scene, config).plan(start, goal, seed=...)``.

    ``robot``: a :class:`cdpr_model.RobotModel`; ``scene``: a :class:`cdpr_model.Scene` (or
    anything with ``state_valid``/``motion_valid``, or None when both validators are given).
    Seams (:mod:`cdpr_planner.interfaces`), each optional:

    * ``state_validator``: a :class:`StateValidator` (or ``state_validity(poses (N,7)) -> (N,)
      bool``), collisions only; default ``scene.state_valid``;
    * ``motion_validator``: a :class:`MotionValidator` (or ``motion_validity(a, b) -> bool``);
      default ``scene.motion_valid`` batched by ``scene.motion_valid_batch``;
    * ``margin_function(poses) -> MarginSet`` gives γC (normalized) and γD; default ``robot.margins``
      in ``config.validity.wrench_space``;
    * ``sampler_factory(frame_min, frame_max, goal, config, rng) -> Sampler``; default
      :func:`cdpr_planner.samplers.make_sampler` (``config.sampling.sampler``: afg | uniform);
    * ``pipeline``: the stages (:class:`~cdpr_planner.stages.Pipeline`; replace or skip any).

    The objective is chosen per request: ``plan(..., objective="combined" | an Objective)``.
    A planar robot is refused here (``ConfigError``, code ``PLANAR_ROBOT``).
    """

    def __init__(self, robot: RobotModel, scene: Scene | None = None, config: PlannerConfig | None = None, *,
                 state_validity: StateFn | StateValidator | None = None,
                 motion_validity: MotionFn | MotionValidator | None = None,
                 margin_function: MarginFn | None = None,
                 state_validator: StateValidator | None = None,
                 motion_validator: MotionValidator | None = None,
                 sampler_factory: SamplerFactory | None = None,
                 pipeline: Pipeline | None = None):
        self.robot = require_spatial(robot, "the planner")     # a planar robot: PLANAR_ROBOT
        self.scene = scene
        self.config = config if config is not None else PlannerConfig()
        state = state_validator if state_validator is not None else state_validity
        motion = motion_validator if motion_validator is not None else motion_validity
        if state is None:
            if scene is None:
                raise ValueError("AfgRrtStar needs a scene or a state validator")
            state = scene.state_valid
        if motion is None:
            if scene is None:
                raise ValueError("AfgRrtStar needs a scene or a motion validator")
            # the scene's batched motion check serves every batch (lazy edges, shortcut, re-check)
            motion = as_motion_validator(scene.motion_valid, getattr(scene, "motion_valid_batch", None))
        self.state_validator: StateValidator = as_state_validator(state)
        self.motion_validator: MotionValidator = as_motion_validator(motion)
        #: the default margin function (``robot.margins``), the one whose validity can be the timing's band
        self._model_margins: MarginFn | None = None
        if margin_function is None:
            ws = self.config.validity.wrench_space
            margin_function = robot.margins if ws == "full" else functools.partial(robot.margins, wrench_space=ws)
            self._model_margins = margin_function
        self.margin_function: MarginFn = margin_function
        self.sampler_factory: SamplerFactory = sampler_factory if sampler_factory is not None else make_sampler
        self.pipeline: Pipeline = pipeline if pipeline is not None else Pipeline()

    def validity_model(self) -> ValidityModel:
        """The frame + collision + γC model this planner checks states and edges with (a new one,
        with its own work counters). With the TOPP-RA timing and the default margin function its
        validity margin is γC of the timing's band (:func:`cdpr_planner.validity.search_band`);
        a ``margin_function`` of the caller's is its validity as given."""
        v = self.config.validity
        # a margin function set later (``planner.margin_function = f``) is the caller's too
        band = search_band(self.config, self.robot) if self.margin_function is self._model_margins else 0.0
        norm = self.robot.wrench_model.capacity_normalization if band else 1.0
        return ValidityModel(self.robot.frame_min, self.robot.frame_max, self.state_validator,
                             self.motion_validator, self.margin_function,
                             capacity_threshold=v.capacity_threshold, angle_weight=self.config.space.angle_weight,
                             edge_resolution=v.edge_resolution, tension_margin=band, capacity_normalization=norm)

    def context(self, *, progress: ProgressFn | None = None, should_stop: Callable[[], bool] | None = None,
                t_start: float | None = None) -> PlanContext:
        """A fresh context for one request (to run stages one by one, e.g. in a notebook)."""
        return PlanContext(config=self.config, robot=self.robot, scene=self.scene, validity=self.validity_model(),
                           sampler_factory=self.sampler_factory, progress=progress, should_stop=should_stop,
                           t_start=time.perf_counter() if t_start is None else t_start)

    def query(self, start: ArrayLike, goal: ArrayLike, *, seed: int | None = None, time_limit: float | None = None,
              objective: str | Objective | None = None, anytime: bool | None = None) -> PlanQuery:
        """The request :meth:`plan` would make (defaults from the config; a seed drawn for None/0)."""
        return PlanQuery.from_call(self.config, start, goal, seed=seed, time_limit=time_limit,
                                   objective=objective, anytime=anytime)

    def plan(self, start: ArrayLike, goal: ArrayLike, *, seed: int | None = None,
             time_limit: float | None = None, objective: str | Objective | None = None,
             anytime: bool | None = None, progress: ProgressFn | None = None,
             should_stop: Callable[[], bool] | None = None) -> PlanResult:
        """Plan start → goal (poses ``(7,)`` x y z qx qy qz qw) and time the result.

        ``seed``: None or 0 draws a random seed (reported in ``stats.seed``, as in PlanPath);
        ``time_limit`` [s], ``objective`` (a registered name, :func:`cdpr_planner.objectives.objective_names`,
        or an :class:`Objective` instance) and ``anytime`` default to the config. ``progress``
        gets dicts ``{stage, iterations, tree_size, solutions_found, best_cost, elapsed}``: about
        twice a second while searching, at the start of every later stage, and a last one with
        ``done: True`` (nothing for a request refused by the check); ``should_stop()`` returning True aborts the search (treated like
        the time limit) and post-processing (POSTPROCESS_FAILED). Never raises for a bad request:
        failures come back as ``error_code`` + ``message`` (INTERNAL_ERROR with the exception and
        its traceback on the result); only an ``objective`` of the wrong type is a TypeError.
        """
        t_start = time.perf_counter()
        query = self.query(start, goal, seed=seed, time_limit=time_limit, objective=objective, anytime=anytime)
        ctx = self.context(progress=progress, should_stop=should_stop, t_start=t_start)
        return self.pipeline.run(ctx, query)
