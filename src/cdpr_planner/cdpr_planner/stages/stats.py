"""Stage ``stats``: what the stages produced → the :class:`~cdpr_planner.result.PlanResult`
(for a success and for every failure alike).

:class:`~cdpr_planner.result.PlannerStats` from the records: the search's iterations, tree and
best cost; the raw and final path's nodes and lengths; the margins' means (by arc length) and
minima along the final path; the trajectory's duration; the work counters of the validity model; the wall time
of the search (``planning_time``), of post-processing (``simplify`` + ``optimize`` +
``recheck``), of timing and of the whole request. On success also the minimum clearances over
every pose of the final path when the scene offers distance queries (within the
post-processing budget; a note in the message when it ran out). The answer of a failure
carries what exists (the tree, the raw path) and, for INTERNAL_ERROR, the exception and its
traceback.
"""
from __future__ import annotations

import time
import traceback

import numpy as np
from numpy.typing import NDArray

from cdpr_model.path_means import path_means

from ..errors import PlanErrorCode
from ..guards import path_clearances
from ..result import PlannerStats, PlanResult
from .base import PlanContext, PlanOutcome

__all__ = ["Statistics", "path_length"]

POSTPROCESS_STAGES = ("simplify", "optimize", "recheck")

#: Poses per clearance-statistics call (the budget is checked between calls). The minima are
#: exact for any chunk (branch and bound); a larger chunk prunes more pairs by the first exact
#: distances: 1024 instead of the 256 of ``path_clearances`` costs 0.75x (icra2021 seeds 1-10,
#: 535-965 poses, ~25 ms a call at most, issue 24).
CLEARANCE_CHUNK = 1024


def path_length(poses: NDArray[np.float64]) -> float:
    """Length of the platform centre's polyline [m]."""
    if poses.shape[0] < 2:
        return 0.0
    return float(np.sum(np.linalg.norm(np.diff(poses[:, :3], axis=0), axis=1)))


class Statistics:
    """The ``stats`` stage (module doc)."""

    def run(self, ctx: PlanContext, outcome: PlanOutcome) -> PlanResult:
        stats = PlannerStats(seed=outcome.query.seed, objective=outcome.query.objective_name)
        found = outcome.search
        if found is not None:
            stats.iterations = found.iterations
            stats.tree_size = found.tree.size
            stats.planning_time = found.elapsed
            if found.found:
                stats.best_cost = found.best_cost
                stats.raw_path_nodes = found.raw_path.shape[0]
                stats.raw_path_length = path_length(found.raw_path)
        if any(s in outcome.times for s in POSTPROCESS_STAGES):
            stats.postprocess_time = sum(outcome.times.get(s, 0.0) for s in POSTPROCESS_STAGES)
        path, final = outcome.path, outcome.final
        if path is not None:
            if path.optimizer is not None:
                stats.optimizer_iterations = path.optimizer.iterations
                stats.optimizer_stopped_by = path.optimizer.stopped_by
            stats.optimized = path.optimized
        if final is not None and path is not None:
            stats.smoothed_path_nodes = int(path.knots.shape[0])
            stats.path_length = path_length(final.poses)
            capv = np.asarray(final.margins.capacity, dtype=np.float64)
            dexv = np.asarray(final.margins.dexterity, dtype=np.float64)
            # means by arc length of the platform centre (issue 22: the samples are uneven)
            means = path_means(final.poses, np.column_stack([capv, dexv, capv + dexv])).by_length
            stats.mean_capacity, stats.min_capacity = float(means[0]), float(capv.min())
            stats.mean_dexterity, stats.min_dexterity = float(means[1]), float(dexv.min())
            stats.mean_global_index = float(means[2])
        if "time" in outcome.times:
            stats.timing_time = outcome.times["time"]
        traj = outcome.trajectory
        if traj is not None:
            stats.trajectory_duration = traj.duration
        succeeded = outcome.failure is None and outcome.error is None
        note = self.clearances(ctx, final.poses, stats) if succeeded and final is not None else ""
        counters = ctx.validity.counters
        stats.state_checks = counters.state_checks
        stats.motion_checks = counters.motion_checks
        stats.margin_evaluations = counters.margin_evaluations
        tree = found.snapshot() if found is not None else None
        raw = found.raw_path if found is not None else np.empty((0, 7))
        stats.total_time = time.perf_counter() - ctx.t_start
        if outcome.error is not None:
            exc = outcome.error
            return PlanResult.failure(
                PlanErrorCode.INTERNAL_ERROR,
                f"internal error in the {outcome.failed_stage} stage: {type(exc).__name__}: {exc}", stats,
                raw_path=raw, tree=tree, stage=outcome.failed_stage, exception=exc,
                traceback="".join(traceback.format_exception(type(exc), exc, exc.__traceback__)))
        if outcome.failure is not None:
            return PlanResult.failure(outcome.failure.code, outcome.failure.message, stats, raw_path=raw, tree=tree,
                                      stage=outcome.failed_stage)
        assert found is not None and path is not None and final is not None
        duration = f", {traj.duration:.2f} s trajectory" if traj is not None else ", not timed"
        return PlanResult(success=True, error_code=int(PlanErrorCode.SUCCESS),
                          message=(f"path found: {found.iterations} iterations, {raw.shape[0]} raw nodes, "
                                   f"{path.knots.shape[0]} knots, {stats.path_length:.3f} m{duration}{note}"),
                          raw_path=raw, smoothed_path=final.poses, trajectory=traj, margins=final.margins,
                          stats=stats, knots=path.knots, tree=tree)

    @staticmethod
    def clearances(ctx: PlanContext, poses: NDArray[np.float64], stats: PlannerStats) -> str:
        """Minimum clearances over every pose of the final path, when the scene offers them
        (within the post-processing budget; a note for the message when it ran out)."""
        try:
            mins, done = path_clearances(ctx.scene, poses, ctx.budget, chunk=CLEARANCE_CHUNK)
        except Exception:   # statistics only; a scene without distance queries still plans
            return ""
        for name, value in mins.items():
            setattr(stats, name, value)
        if 0 < done < poses.shape[0]:
            return f" (clearance statistics over the first {done} of {poses.shape[0]} poses: time budget)"
        return ""
