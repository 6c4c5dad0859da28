"""The simulated experiment (paper §V-B): execute a cable-length trajectory on the virtual
prototype with the cable-length PID, watch for faults, and compare executed vs planned path.

:class:`ControllerSimulation` is the stepwise engine the node drives (hold a pose, accept a
trajectory, advance by some simulated time, report status); :func:`run_trajectory` runs one
trajectory to completion and returns an :class:`ExperimentResult`.

Reference generation (computed for windows of ``REFERENCE_WINDOW`` control instants, so the
1 kHz loop only indexes arrays and memory does not grow with the trajectory's duration):

* desired geometric lengths ``l_ref`` and rates by cubic Hermite interpolation of the
  trajectory's positions/velocities, accelerations linearly;
* feed-forward tensions ``t_ff``: a feasible distribution (:mod:`.tension`) of the weight
  (and, with ``inertial_feedforward``, of ``−M a`` of the planned CoM acceleration) at the
  trajectory's poses, interpolated linearly;
* encoder reference ``λ_ref = l_ref / (1 + t_ff/EA)`` (``stretch_compensation``), i.e. the
  free length that stretches to ``l_ref`` under ``t_ff``;
* feed-forward torque ``τ_ff = ρ t_ff − (J/ρ) λ̈_ref − (b/ρ) λ̇_ref`` (reel-in positive).

Stops (:mod:`.stopping`): on a fault the controller brakes from the *measured* pose and twist
(not from the last reference, which may be what caused the fault) to rest within ``stop_time``
and then holds there, monitoring tensions, tracking error and collisions as while running; a
commanded :meth:`ControllerSimulation.stop` (cancel, tolerance abort, scene change) re-times the
remaining reference to rest along the planned path (state STOPPING, then STOPPED).

Collision recovery: after a ``COLLISION`` fault a trajectory that starts where the platform
is may be loaded when ``FaultLimits.collision_recovery`` is on and its planned poses never get
closer to collision than the start (by more than ``RECOVERY_TOLERANCE``); while the executed
pose is still in collision the check then faults only if the clearance decreases, and normal
checking resumes once the pose is collision-free. "Closer" means: a colliding pair that did not
collide at the start, or a smaller :func:`clearance_metric`; the trajectory must end
collision-free.
"""
from __future__ import annotations

import math
import time as _time
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cdpr_model import RobotModel, as_pose_batch, rotation_matrices
from cdpr_model.errors import CdprError, ConfigError

from .config import ControllerConfig
from .faults import (COLLISION, INTERNAL_ERROR, OVER_TENSION, SLACK_CABLE, TRACKING_ERROR, CheckedTrajectory,
                     Fault, TrajectoryError, validate_trajectory)
from . import stepjit
from .pid import CablePid
from .prototype import VirtualPrototype
from .results import (ControllerStatusData, ExperimentResult, PathComparison, clearance_metric,  # noqa: F401
                      compare_paths)
from .stopping import (StopReference, path_stop, reference_point_twist, sample_reference,
                       stop_duration, stop_feedforward, twist_stop)
from .tension import distribute_with_margin, gravity_wrenches, raw_wrench_matrices

STATE_IDLE, STATE_RUNNING, STATE_SUCCEEDED, STATE_FAULTED = 0, 1, 2, 3
#: A commanded stop (cancel, tolerance abort, scene change) decelerating to rest; then at rest.
STATE_STOPPING, STATE_STOPPED = 4, 5
STATE_NAMES = {STATE_IDLE: "IDLE", STATE_RUNNING: "RUNNING", STATE_SUCCEEDED: "SUCCEEDED", STATE_FAULTED: "FAULTED",
               STATE_STOPPING: "STOPPING", STATE_STOPPED: "STOPPED"}

#: Control instants of references computed at a time (memory ∝ this, not the duration).
REFERENCE_WINDOW = 2048
#: Recorded executed-path samples kept; beyond, every other one is dropped and the rate halved.
MAX_LOG_SAMPLES = 50_000
#: Log rows one compiled block may record before it returns to Python (stepjit._run_block_py).
JIT_LOG_ROWS = 64
#: Collision checks of one compiled block batched into one state_valid call (0.5 s at 50 Hz).
JIT_CHECK_BATCH = 25
#: A recovery trajectory may lose this much clearance [m] against its start (numerical slack).
RECOVERY_TOLERANCE = 0.002


# ---------------------------------------------------------------------------------- engine
class ControllerSimulation:
    """Virtual prototype + PID + fault monitor, advanced in fixed control steps."""

    def __init__(self, robot: RobotModel, scene: Any = None, config: ControllerConfig | None = None, *,
                 plant: RobotModel | None = None, step_backend: str | None = None):
        """``plant``: the robot the prototype simulates when it differs from the controller's model
        ``robot`` (e.g. ``robot.with_pulleys(...)``: plan and control without pulleys, execute
        with them, the paper's §V-B); its encoders are homed against ``robot`` at each hold pose.
        ``step_backend``: ``"numba"`` (the compiled step, :mod:`.stepjit`), ``"numpy"`` (the
        oracle) or ``None``/``"auto"`` (:func:`.stepjit.current`); a prototype with pulleys or an
        encoder model always runs the numpy step."""
        self.robot = robot
        self.scene = scene
        # The winch, cable and PID constants scaled to this robot (ControllerConfig.for_robot).
        self.config = (config if config is not None else ControllerConfig.default()).for_robot(robot)
        cfg = self.config
        self.m = robot.num_cables
        self.proto = (VirtualPrototype(robot, cfg.prototype) if plant is None
                      else VirtualPrototype(plant, cfg.prototype, encoder_model=robot))
        self.dt = cfg.prototype.dt
        self.pid = CablePid(cfg.pid, self.m, self.dt, cfg.prototype.torque_limit)
        self.state = STATE_IDLE
        self.faults: list[Fault] = []
        self.trajectory: CheckedTrajectory | None = None
        self.time = 0.0                       # simulated time since the last load() [s]
        self._k = 0                           # control step index since load()
        self._stop_step: int | None = None
        self._ctl: np.ndarray = np.zeros((0, 0))      # the reference window (_load_window)
        self._win0 = self._win1 = 0
        self._n_ref = 0
        self._recovering = False
        self._recovery_floor = -math.inf
        self._recovery_labels: frozenset[str] = frozenset()
        self._reset_brake()
        self._set_hold(np.zeros(self.m), np.zeros(self.m))
        self._feedforward_infeasible = 0
        self._reset_stats()
        self._n_coll = (0 if cfg.faults.collision_check_rate <= 0 or scene is None
                        else max(1, int(round(1.0 / (cfg.faults.collision_check_rate * self.dt)))))
        self._n_log0 = max(1, int(round(1.0 / (cfg.log_rate * self.dt))))
        self._n_log = self._n_log0
        self._slack_steps = int(math.ceil(cfg.faults.slack_debounce / self.dt - 1e-9))
        self._over_steps = int(math.ceil(cfg.faults.over_tension_debounce / self.dt - 1e-9))
        self.last_tensions = np.zeros(self.m)
        self.last_error = np.zeros(self.m)
        backend = stepjit.resolve(step_backend)
        # the compiled step covers the point-exit prototype (prototype._stage), not _stage_general
        self.step_backend = backend if (plant is None and robot.pulleys is None) else "numpy"
        self._jit: dict[str, Any] | None = None

    def reconfigure(self, config: ControllerConfig) -> None:
        """Take the run settings of ``config`` (fault limits, collision check rate, stop times,
        settle/hold times, comparison samples) from the next control step on; ``settle_time``
        and the refusal limits apply from the next trajectory. The winch, cable and PID constants
        and the log rate cannot change here (raises :class:`~cdpr_model.errors.ConfigError`)."""
        cfg = config.for_robot(self.robot)
        old = self.config
        if cfg.prototype != old.prototype or cfg.pid != old.pid or cfg.log_rate != old.log_rate:
            raise ConfigError("reconfigure: the winch, cable, PID constants and log_rate are fixed at start")
        self.config = cfg
        self._n_coll = (0 if cfg.faults.collision_check_rate <= 0 or self.scene is None
                        else max(1, int(round(1.0 / (cfg.faults.collision_check_rate * self.dt)))))
        self._slack_steps = int(math.ceil(cfg.faults.slack_debounce / self.dt - 1e-9))
        self._over_steps = int(math.ceil(cfg.faults.over_tension_debounce / self.dt - 1e-9))

    # ------------------------------------------------------------------ feed-forward
    def _feedforward_tensions(self, poses: NDArray[np.float64], acc: NDArray[np.float64] | None) -> NDArray[np.float64]:
        robot, pid = self.robot, self.config.pid
        if not pid.gravity_feedforward:
            # No feed-forward at all (the inertial term only ever adds to the weight's).
            self._feedforward_infeasible = 0
            return np.zeros((poses.shape[0], self.m))
        w = gravity_wrenches(robot, poses)
        if acc is not None and pid.inertial_feedforward:
            rot = rotation_matrices(poses[:, 3:])
            rc = rot @ np.asarray(robot.center_of_mass, dtype=np.float64)
            f = -robot.mass * acc
            w[:, :3] += f
            w[:, 3:] += np.cross(rc, f)
        t_ref = pid.feedforward_reference_tension or None
        dist = distribute_with_margin(raw_wrench_matrices(robot, poses), w, robot.t_min, robot.t_max,
                                      pid.feedforward_tension_margin, t_ref)
        self._feedforward_infeasible = int(np.count_nonzero(~dist.feasible))
        return dist.tensions

    def _stretch_factor(self, tff: NDArray[np.float64]) -> NDArray[np.float64] | float:
        if not self.config.pid.stretch_compensation:
            return 1.0
        return 1.0 / (1.0 + tff / self.config.prototype.cable_ea)

    # ------------------------------------------------------------------ modes
    def hold(self, pose: ArrayLike, reference_tensions: ArrayLike | None = None) -> None:
        """Reset the prototype to static equilibrium at ``pose`` and hold it there (IDLE).

        ``reference_tensions`` (m,) [N], e.g. a trajectory's first planned tensions: the
        equilibrium distribution closest to them is used (with ``planned_tension_feedforward``)."""
        p = as_pose_batch(pose)
        robot = self.robot
        t_ref: Any = self.config.pid.feedforward_reference_tension or None
        planned = reference_tensions is not None and self.config.pid.planned_tension_feedforward
        if planned:
            t_ref = np.clip(np.asarray(reference_tensions, dtype=np.float64).reshape(-1), robot.t_min, robot.t_max)
        # The physical equilibrium always balances the weight, whatever the feed-forward settings.
        phys = self.proto.robot
        rest = distribute_with_margin(raw_wrench_matrices(phys, p), gravity_wrenches(phys, p), robot.t_min,
                                      robot.t_max, self.config.pid.feedforward_tension_margin, t_ref).tensions[0]
        tff = rest.copy() if planned and self.config.pid.gravity_feedforward else self._feedforward_tensions(p, None)[0]
        self.proto.reset(p[0], rest)
        self.pid.reset()
        self._set_hold(robot.cable_lengths(p)[0] * self._stretch_factor(tff), tff)
        self.state = STATE_IDLE
        self.faults = []
        self.trajectory = None
        self.time = 0.0
        self._k = 0
        self._reset_brake()
        self.last_tensions = rest.copy()

    def load(self, trajectory: Any) -> CheckedTrajectory:
        """Validate ``trajectory`` (raises :class:`~.faults.TrajectoryError` before any motion)
        and start executing it from the current state."""
        cfg = self.config
        current = self.proto.measured_cable_lengths
        checked = validate_trajectory(self.robot, trajectory,
                                      consistency_tolerance=cfg.faults.trajectory_consistency_tolerance,
                                      start_lengths=current, start_tolerance=cfg.faults.trajectory_start_tolerance,
                                      max_duration=cfg.faults.max_trajectory_duration,
                                      limit_tolerance=cfg.faults.limit_tolerance)
        recovering, floor, labels = self._recovery_check(checked)
        self._prepare_references(checked)
        self._recovering, self._recovery_floor, self._recovery_labels = recovering, floor, labels
        self.trajectory = checked
        self.state = STATE_RUNNING
        self.faults = []
        self.time = 0.0
        self._k = 0
        self._stop_step = None
        self._reset_brake()
        self._reset_stats()
        return checked

    def _labels(self, pose: NDArray[np.float64]) -> frozenset[str]:
        return frozenset(str(getattr(h, "label", h)) for h in self.scene.collisions(pose))

    def _recovery_check(self, tr: CheckedTrajectory) -> tuple[bool, float, frozenset[str]]:
        """(recovery run?, clearance floor, colliding pairs at the start) for a trajectory
        about to be loaded.

        A recovery run is one that starts in collision (the measured pose fails the scene's
        check). It is allowed only with ``collision_recovery``, when its last planned pose is
        collision-free and every planned pose still in collision collides with no pair that
        does not collide at the start and has at least the start's clearance minus
        :data:`RECOVERY_TOLERANCE`; anything else is refused before motion.
        """
        none: tuple[bool, float, frozenset[str]] = (False, -math.inf, frozenset())
        if self.scene is None or self._n_coll == 0 or not self._in_collision(self.proto.pose):
            return none
        if not self.config.faults.collision_recovery:
            raise TrajectoryError("the platform is in collision and collision_recovery is off: no trajectory "
                                  "is accepted", reason="in collision, recovery off")
        here = self.proto.pose
        start = float(clearance_metric(self.scene, here[None])[0])
        labels = self._labels(here)
        floor = start - RECOVERY_TOLERANCE
        if self._in_collision(tr.poses[-1]):
            raise TrajectoryError("recovery trajectory: its last pose is still in collision (a recovery must end "
                                  "collision-free)", reason="recovery ends in collision")
        planned = clearance_metric(self.scene, tr.poses)
        for k, pose in enumerate(tr.poses):
            if not self._in_collision(pose):
                continue
            new = self._labels(pose) - labels
            if new or planned[k] < floor:
                what = f"new colliding pairs {sorted(new)}" if new else \
                    f"clearance {planned[k] * 1000:.1f} mm < {start * 1000:.1f} mm at the start"
                raise TrajectoryError(f"recovery trajectory: planned pose {k} gets closer to collision ({what}); "
                                      "a recovery from a collision must not", reason="recovery reduces clearance")
        return True, floor, labels

    def _prepare_references(self, tr: CheckedTrajectory) -> None:
        cfg, dt = self.config, self.dt
        n_steps = int(math.ceil(tr.duration / dt - 1e-9)) + 1
        times = tr.times
        # Feed-forward tensions at the knots, then linear in time: the planned tensions when the
        # trajectory carries them (and the feed-forward is on), else a distribution of our own.
        if tr.efforts is not None and cfg.pid.gravity_feedforward and cfg.pid.planned_tension_feedforward:
            self._tff_knots = np.clip(tr.efforts, self.robot.t_min, self.robot.t_max)
            self._feedforward_infeasible = 0
        else:
            acc = None
            if cfg.pid.inertial_feedforward and times.size >= 3:
                rot = rotation_matrices(tr.poses[:, 3:])
                com = tr.poses[:, :3] + rot @ np.asarray(self.robot.center_of_mass, dtype=np.float64)
                acc = np.gradient(np.gradient(com, times, axis=0), times, axis=0)
            self._tff_knots = self._feedforward_tensions(tr.poses, acc)
        # knot slopes of the feed-forward tension: central differences, zero at both ends (a
        # trajectory starts and ends at rest; the reference held after the end must be static)
        slopes = np.gradient(self._tff_knots, times, axis=0) if times.size >= 3 else np.zeros_like(self._tff_knots)
        slopes[0] = 0.0
        slopes[-1] = 0.0
        self._tff_slopes = slopes
        self._ref_traj = tr
        self._n_ref = n_steps
        self._settle_steps = int(round(cfg.settle_time / dt))
        self._load_window(0)

    def _references(self, steps: NDArray[np.intp]) -> tuple[NDArray[np.float64], ...]:
        """``(λ_ref, λ̇_ref, τ_ff, t_ff, l_ref)`` at control instants ``steps`` of the loaded trajectory."""
        cfg, dt, tr = self.config, self.dt, self._ref_traj
        tk = np.minimum(np.asarray(steps) * dt, tr.duration)
        times = tr.times
        idx = np.clip(np.searchsorted(times, tk, side="right") - 1, 0, times.size - 2)
        h = (times[idx + 1] - times[idx])[:, None]
        s = ((tk - times[idx])[:, None]) / h
        p0, p1 = tr.positions[idx], tr.positions[idx + 1]
        v0, v1 = tr.velocities[idx] * h, tr.velocities[idx + 1] * h
        s2, s3 = s * s, s * s * s
        lref = (2 * s3 - 3 * s2 + 1) * p0 + (s3 - 2 * s2 + s) * v0 + (-2 * s3 + 3 * s2) * p1 + (s3 - s2) * v1
        lrefd = ((6 * s2 - 6 * s) * p0 + (3 * s2 - 4 * s + 1) * v0 + (-6 * s2 + 6 * s) * p1 + (3 * s2 - 2 * s) * v1) / h
        a0, a1 = tr.accelerations[idx], tr.accelerations[idx + 1]
        lrefdd = a0 + s * (a1 - a0)
        # t_ff: cubic Hermite through the knots with central-difference slopes (C¹: its rate, which
        # the stretch compensation below feeds forward, has no steps at the knots)
        k0, k1 = self._tff_knots[idx], self._tff_knots[idx + 1]
        d0, d1 = self._tff_slopes[idx] * h, self._tff_slopes[idx + 1] * h
        tff = (2 * s3 - 3 * s2 + 1) * k0 + (s3 - 2 * s2 + s) * d0 + (-2 * s3 + 3 * s2) * k1 + (s3 - s2) * d1
        p = cfg.prototype
        if cfg.pid.stretch_compensation:
            # λ_ref = l_ref f(t) with f = 1 / (1 + t_eff / EA): the free length that the
            # Kelvin–Voigt cable stretches to l_ref under t_ff. Its rates include ḟ (the stretch
            # changes with the tension: at 90 N/s and l = 3 m that is 14 mm/s of λ̇_ref, which the
            # PID's kd turned into ~1.7 N of tension error, issue 22), and t_eff = t_ff − (C/EA) ṫ_ff
            # cancels the damping's share C (l̇ − λ̇)/λ of the tension (a 3 ms lag).
            tffd = ((6 * s2 - 6 * s) * k0 + (3 * s2 - 4 * s + 1) * d0 + (-6 * s2 + 6 * s) * k1
                    + (3 * s2 - 2 * s) * d1) / h
            ea = p.cable_ea
            f = 1.0 / (1.0 + (tff - (p.cable_specific_damping / ea) * tffd) / ea)
            fd = -(f * f) * tffd / ea
            ref = lref * f
            refd = lrefd * f + lref * fd
            refdd = lrefdd * f + 2.0 * lrefd * fd
        else:
            ref, refd, refdd = lref, lrefd, lrefdd
        tau_ff = p.drum_radius * tff
        if cfg.pid.winch_feedforward:
            tau_ff = tau_ff - (p.rotor_inertia / p.drum_radius) * refdd - (p.viscous_friction / p.drum_radius) * refd
        return ref, refd, tau_ff, tff, lref

    def _load_window(self, k0: int) -> None:
        """References for the control instants ``k0 .. k0 + REFERENCE_WINDOW - 1``."""
        k1 = min(k0 + REFERENCE_WINDOW, self._n_ref)
        ref, refd, tau_ff, _, _ = self._references(np.arange(k0, k1))
        # What the PID reads at step k: [τ_ff | λ_ref | λ̇_ref] (see CablePid.command).
        self._ctl = np.ascontiguousarray(np.hstack([tau_ff, ref, refd]))
        self._win0, self._win1 = k0, k1

    def reject(self, error: CdprError) -> None:
        """Record a trajectory refused before motion (``MALFORMED_TRAJECTORY``): the state
        becomes FAULTED with that fault while the prototype keeps holding where it is."""
        reason = getattr(error, "reason", str(error))
        self.faults = [Fault(code=getattr(error, "code", "MALFORMED_TRAJECTORY"), time=self.time,
                             subject=str(reason), detail=str(error))]
        if self.state == STATE_RUNNING:
            self._stop_on_fault(self._k)
        self.state = STATE_FAULTED

    def _reset_stats(self) -> None:
        self._sum_sq = 0.0
        self._n_err = 0
        self._err_max = 0.0
        self._t_lo = math.inf
        self._t_hi = -math.inf
        self._geo_sum_sq = 0.0
        self._geo_n = 0
        self._geo_max = 0.0
        self._log: list[tuple] = []
        self._slack_count = np.zeros(self.m, dtype=np.int64)
        self._over_count = np.zeros(self.m, dtype=np.int64)
        self._counting = False
        self._wall = 0.0
        self._cpu = 0.0
        self._coll_checks = 0
        self._coll_cpu = 0.0
        self._steps = 0

    def _set_hold(self, ref: NDArray[np.float64], tff: NDArray[np.float64]) -> None:
        """Hold the free lengths ``ref`` [m] with the feed-forward tensions ``tff`` [N]."""
        self._hold_ref = np.array(ref, dtype=np.float64)
        self._hold_tff = np.array(tff, dtype=np.float64)
        self._hold_ctl = np.concatenate([self._hold_tff * self.config.prototype.drum_radius, self._hold_ref,
                                         np.zeros(self.m)])

    # ------------------------------------------------------------------ stops (stopping.py)
    def _reset_brake(self) -> None:
        self._brake_ctl: NDArray[np.float64] | None = None   # control rows of the stop under way
        self._brake_ref: StopReference | None = None
        self._brake_tff = np.zeros((1, self.m))
        self._brake_k0 = 0
        self._brake_n = 0
        self._frozen_time: float | None = None   # trajectory time the progress stays at after a stop
        self.stop_duration = 0.0                 # duration of the last stop [s] (0: none)
        self.stop_infeasible_points = 0          # stop samples whose feed-forward left the tension band

    @property
    def braking(self) -> bool:
        """True while a stop (commanded or after a fault) decelerates the platform."""
        return self._brake_ctl is not None

    def stop(self, cap: float | None = None) -> float:
        """A commanded stop of the running trajectory along its remaining path (cancel,
        path/goal-tolerance abort, scene change; :func:`.stopping.path_stop`): state STOPPING, and
        STOPPED once at rest; monitoring, and the fault stop if a fault occurs, go on meanwhile.
        ``cap`` [s]: at most this long (a scene change with contact ahead, :mod:`.scene_watch`).

        Returns the stop's duration [s]: 0 when nothing runs, or when the trajectory is already
        past its end (settling: it holds its last point, STOPPED at once)."""
        if self.state == STATE_STOPPING:
            return self.stop_duration
        tr = self.trajectory
        if self.state != STATE_RUNNING or tr is None:
            return 0.0
        k, dt = self._k, self.dt
        t0 = k * dt
        if t0 >= tr.duration - 0.5 * dt:
            last, _, _, tff, _ = self._references(np.array([self._n_ref - 1]))
            self._set_hold(last[0], tff[0])
            self.state = STATE_STOPPED
            self._frozen_time = tr.duration
            self.stop_duration = 0.0
            return 0.0
        try:
            _, rates, _ = sample_reference(tr.times, tr.positions, tr.velocities, tr.accelerations, t0)
            T = stop_duration(rates[0], self.robot.cable_max_acceleration, self.config.stop_time, cap)
            ref = path_stop(self.robot, tr.times, tr.positions, tr.velocities, tr.accelerations, tr.poses, t0, T, dt)
            self._begin_brake(ref, self._current_tff(), k)
        except (CdprError, ValueError, np.linalg.LinAlgError):
            self._begin_twist_stop(k, collision=False)
        self.state = STATE_STOPPING
        return self.stop_duration

    def stop_prediction(self) -> tuple[NDArray[np.float64], float] | None:
        """While a stop decelerates the platform: ``(rest pose (7,), time to rest [s])`` — the
        stop reference's last pose (a path stop: the trajectory's pose at ``σ₀ + T/2``) and the
        simulated time until its last sample; None when no stop is under way."""
        ref = self._brake_ref
        if self._brake_ctl is None or ref is None:
            return None
        left = max(self._brake_k0 + self._brake_n - 1 - self._k, 0) * self.dt
        return ref.poses[-1].copy(), float(left)

    def _current_tff(self) -> NDArray[np.float64]:
        """The feed-forward tensions [N] at the current step (where a stop starts from)."""
        if self._brake_ctl is not None:
            return self._brake_tff[min(max(self._k - self._brake_k0, 0), self._brake_n - 1)].copy()
        if self.state == STATE_RUNNING and self.trajectory is not None and self._n_ref:
            return self._references(np.array([min(self._k, self._n_ref - 1)]))[3][0]
        return self._hold_tff.copy()

    def _begin_twist_stop(self, k0: int, *, collision: bool) -> None:
        """A stop from the measured pose and twist (:func:`.stopping.twist_stop`); a COLLISION
        within ``collision_stop_time``. Holds the measured pose when the state is not usable."""
        x = self.proto.x
        if not np.all(np.isfinite(x)):
            self._hold_measured()
            return
        try:
            lin, ang = reference_point_twist(self.robot, x)
            cap = self.config.collision_stop_time if collision else None
            T = stop_duration(self.proto.free_length_rates, self.robot.cable_max_acceleration, self.config.stop_time, cap)
            ref = twist_stop(self.robot, self.proto.pose, lin, ang, T, self.dt)
            t_now = min(k0 * self.dt, self.trajectory.duration) if self.trajectory is not None else 0.0
            self._begin_brake(ref, self._current_tff(), k0)
            self._frozen_time = t_now
        except (CdprError, ValueError, np.linalg.LinAlgError):
            self._reset_brake()
            self._hold_measured()

    def _begin_brake(self, ref: StopReference, t_ref: NDArray[np.float64], k0: int) -> None:
        """Run the stop ``ref`` from control step ``k0`` on (its feed-forward: stop_feedforward)."""
        cfg = self.config
        dist = stop_feedforward(self.robot, ref, t_ref, cfg.pid.feedforward_tension_margin,
                                gravity=cfg.pid.gravity_feedforward, inertial=cfg.pid.inertial_feedforward)
        tff = dist.tensions
        f = self._stretch_factor(tff)
        lam, lamd = ref.lengths * f, ref.rates * f
        p = cfg.prototype
        tau = p.drum_radius * tff
        if cfg.pid.winch_feedforward:
            tau = tau - (p.rotor_inertia / p.drum_radius) * (ref.accelerations * f) - (p.viscous_friction / p.drum_radius) * lamd
        ctl = np.ascontiguousarray(np.hstack([tau, lam, lamd]))
        if not np.all(np.isfinite(ctl)):
            raise ValueError("stop reference is not finite")
        self._brake_ref, self._brake_tff, self._brake_ctl = ref, tff, ctl
        self._brake_k0, self._brake_n = int(k0), int(ctl.shape[0])
        self.stop_duration = ref.duration
        self.stop_infeasible_points = int(np.count_nonzero(~dist.feasible))
        self._frozen_time = None

    def _end_brake(self) -> None:
        """The stop has arrived at rest: hold its last point."""
        ctl, ref = self._brake_ctl, self._brake_ref
        if ctl is None or ref is None:
            return
        m = self.m
        self._set_hold(ctl[-1, m:2 * m].copy(), self._brake_tff[-1].copy())
        if ref.path_times is not None:
            self._frozen_time = float(ref.path_times[-1])
        elif self._frozen_time is None:
            self._frozen_time = self.time
        self._brake_ctl = None
        if self.state == STATE_STOPPING:
            self.state = STATE_STOPPED

    def desired(self) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """The geometric reference at the current instant, cables in the robot's order: lengths
        [m], rates [m/s], accelerations [m/s²] of the running trajectory, of the stop under
        way, or of the hold (rates and accelerations 0)."""
        zero = np.zeros(self.m)
        if self._brake_ctl is not None and self._brake_ref is not None:
            j = min(max(self._k - self._brake_k0, 0), self._brake_n - 1)
            r = self._brake_ref
            return r.lengths[j].copy(), r.rates[j].copy(), r.accelerations[j].copy()
        tr = self.trajectory
        if self.state == STATE_RUNNING and tr is not None:
            t = self._k * self.dt
            p, v, a = sample_reference(tr.times, tr.positions, tr.velocities, tr.accelerations, min(t, tr.duration))
            if t >= tr.duration:
                return p[0], zero, zero.copy()
            return p[0], v[0], a[0]
        return self._hold_ref / self._stretch_factor(self._hold_tff), zero, zero.copy()

    # ------------------------------------------------------------------ faults
    def _stop_on_fault(self, k: int) -> None:
        """The safe stop (FAULTED; monitoring goes on). While the platform moves: a stop from
        the measured state (:func:`.stopping.twist_stop`; a COLLISION stops within
        ``collision_stop_time``), or the commanded stop already decelerating (kept, except
        for a collision); at rest: hold the measured pose."""
        collision = any(f.code == COLLISION for f in self.faults)
        moving = self.state in (STATE_RUNNING, STATE_STOPPING)
        self._recovering = False
        if moving and collision and self.config.collision_stop_time == 0:
            self._reset_brake()
            self._hold_measured()           # collision_stop_time 0: the hardest stop, at once
            self._frozen_time = min(k * self.dt, self.trajectory.duration) if self.trajectory is not None else None
        elif moving and not (self._brake_ctl is not None and not collision):
            self._begin_twist_stop(k + 1, collision=collision)
        elif not moving:
            self._hold_measured()
        self.state = STATE_FAULTED
        end = self._brake_k0 + self._brake_n if self._brake_ctl is not None else k
        self._stop_step = end + int(round(self.config.fault_hold_time / self.dt))

    def _hold_measured(self) -> None:
        """Hold the executed pose: its geometric lengths (stretch-compensated) with the
        feed-forward tensions there. Keeps the previous hold if the state is not finite."""
        pose = self.proto.pose
        if not np.all(np.isfinite(pose)):
            return
        saved = self._feedforward_infeasible
        try:
            tff = self._feedforward_tensions(pose[None], None)[0]
            ref = self.robot.cable_lengths(pose[None])[0] * self._stretch_factor(tff)
        except CdprError:
            return
        finally:
            self._feedforward_infeasible = saved
        if np.all(np.isfinite(ref)) and np.all(np.isfinite(tff)):
            self._set_hold(ref, tff)

    def _add_fault(self, code: str, subject: str = "", value: float = math.nan, detail: str = "") -> bool:
        """Record a fault unless one with the same label is already active; True if new."""
        f = Fault(code=code, time=self.time, subject=subject, value=value, detail=detail)
        if any(g.label == f.label for g in self.faults):
            return False
        self.faults.append(f)
        return True

    def internal_fault(self, detail: str) -> None:
        """Record an ``INTERNAL_ERROR`` fault (e.g. an exception in the node's loop) and hold."""
        self._add_fault(INTERNAL_ERROR, detail=detail)
        self._stop_on_fault(self._k)

    def _in_collision(self, pose: NDArray[np.float64]) -> bool:
        quick = getattr(self.scene, "state_valid", None)
        if quick is not None:
            return not bool(quick(pose[None])[0])
        return bool(self.scene.collisions(pose))

    def _check_collision(self) -> bool:
        """Check the executed pose; True if a new COLLISION fault was recorded."""
        pose = self.proto.pose
        quick = getattr(self.scene, "state_valid", None)
        # The batched validity test is several times cheaper than the labelled query; the
        # labels are only needed once something collides.
        if quick is not None and bool(quick(pose[None])[0]):
            self._recovering = False          # out of collision: normal checking from now on
            return False
        if self._recovering:
            c = float(clearance_metric(self.scene, pose[None])[0])
            new = self._labels(pose) - self._recovery_labels
            if c >= self._recovery_floor and not new:
                return False
            return self._add_fault(COLLISION, "recovery", c,
                                   f"recovery got closer to collision: clearance {c * 1000:.1f} mm (start "
                                   f"{(self._recovery_floor + RECOVERY_TOLERANCE) * 1000:.1f} mm), new pairs {sorted(new)}")
        if self.state == STATE_FAULTED and any(f.code == COLLISION for f in self.faults):
            return False                      # already stopped in collision, labels reported
        hits = self.scene.collisions(pose)
        added = False
        if hits:
            labels = sorted({str(getattr(h, "label", h)) for h in hits})
            for lab in labels:
                added |= self._add_fault(COLLISION, lab, detail="at the executed pose")
        elif quick is not None:
            # state_valid and collisions disagree: stop anyway, it is the safe side.
            added = self._add_fault(COLLISION, "scene",
                                    detail="state_valid() reported a collision that collisions() did not list")
        return added

    # ------------------------------------------------------------------ stepping
    @property
    def finished(self) -> bool:
        """True once a loaded trajectory has ended (SUCCEEDED, STOPPED at rest, or FAULTED with
        the stop and the safe-stop hold done)."""
        if self.state in (STATE_SUCCEEDED, STATE_STOPPED):
            return True
        return self.state == STATE_FAULTED and self._stop_step is not None and self._k >= self._stop_step

    def advance(self, duration: float, *, stop_when_finished: bool = True) -> int:
        """Simulate ``duration`` [s] (rounded to control steps). Returns the steps taken."""
        n = int(round(duration / self.dt))
        t0 = _time.perf_counter()
        c0 = _time.process_time()
        if self.step_backend == "numba":
            done = self._run_steps_compiled(n, stop_when_finished)
        else:
            done = self._run_steps(n, stop_when_finished)
        self._wall += _time.perf_counter() - t0
        self._cpu += _time.process_time() - c0
        return done

    def _run_steps(self, n: int, stop_when_finished: bool) -> int:
        # The 1 kHz loop: attribute lookups hoisted, statistics kept in locals and stored back
        # at the end (every exit goes through the bottom), faults handled out of line.
        proto, pid, m = self.proto, self.pid, self.m
        command, step = pid.command, proto.step
        dt = self.dt
        t_min, t_max = self.robot.t_min, self.robot.t_max
        err_limit = self.config.faults.tracking_error_limit
        n_coll, n_log = self._n_coll, self._n_log
        ctl, n_ref = self._ctl, self._n_ref
        win0, win1 = self._win0, self._win1
        log = self._log
        sum_sq, n_err, err_max, t_lo, t_hi = self._sum_sq, self._n_err, self._err_max, self._t_lo, self._t_hi
        brake, brake_k0, brake_n = self._brake_ctl, self._brake_k0, self._brake_n
        taken = 0
        k = self._k
        for _ in range(n):
            running = self.state == STATE_RUNNING
            if stop_when_finished and not running and self.finished:
                break
            x = proto.x
            if running:
                kk = k if k < n_ref else n_ref - 1
                if not win0 <= kk < win1:
                    self._load_window(kk)
                    ctl, win0, win1 = self._ctl, self._win0, self._win1
                tau, e, emax = command(ctl[kk - win0], x[13:])
            elif brake is not None:        # a stop decelerating to rest (stopping.py)
                j = k - brake_k0
                tau, e, emax = command(brake[0 if j < 0 else j if j < brake_n else brake_n - 1], x[13:])
            else:
                tau, e, emax = command(self._hold_ctl, x[13:])
            moving = running or brake is not None
            tens = step(tau)
            tl = tens.tolist()
            lo = min(tl)
            hi = max(tl)
            # tension extremes in every step whatever the state: the run, a fault, the stop and
            # the hold after it (issue 22: counted only while RUNNING, a slack cable's 0 N was missed)
            if lo < t_lo:
                t_lo = lo
            if hi > t_hi:
                t_hi = hi
            if moving:
                sum_sq += e.dot(e)
                n_err += m
                if emax > err_max:
                    err_max = emax
            # Monitoring while running and after a fault: a safe stop must stay safe.
            if (moving or self.state == STATE_FAULTED) and (
                    lo < t_min or hi > t_max or emax > err_limit or self._counting or not emax == emax):
                self.time = k * dt
                self._monitor(k, tens, lo, hi, emax, e, t_min, t_max, err_limit)
                brake, brake_k0, brake_n = self._brake_ctl, self._brake_k0, self._brake_n
            if k % n_log == 0 and self.trajectory is not None and (running or (
                    self.state == STATE_FAULTED and self._stop_step is not None and k < self._stop_step)):
                log.append((k * dt, x.copy(), tens.copy(), tau.copy()))   # x: the state at k dt, as tens
                if len(log) >= MAX_LOG_SAMPLES:
                    log[:] = log[::2]            # bounded memory: halve the recording rate
                    self._n_log = n_log = 2 * n_log
            k += 1
            self._k = k
            taken += 1
            if n_coll and (k - 1) % n_coll == 0 and self.state in (STATE_RUNNING, STATE_STOPPING, STATE_FAULTED):
                self.time = k * dt
                if self._collision_check_timed() and self.state != STATE_FAULTED:
                    self._stop_on_fault(k - 1)
                    brake, brake_k0, brake_n = self._brake_ctl, self._brake_k0, self._brake_n
            if brake is not None and k - brake_k0 >= brake_n:
                self._end_brake()
                brake = None
            if self.state == STATE_RUNNING and k >= n_ref + self._settle_steps:
                ref, _, _, tff, _ = self._references(np.array([n_ref - 1]))
                self._set_hold(ref[0], tff[0])
                self.state = STATE_SUCCEEDED
        self._k = k
        self.time = k * dt
        if taken:
            self.last_tensions = tens
            self.last_error = e
        self._sum_sq, self._n_err, self._err_max, self._t_lo, self._t_hi = sum_sq, n_err, err_max, t_lo, t_hi
        self._steps += taken
        return taken

    def _collision_check_timed(self) -> bool:
        """:meth:`_check_collision` (the scene's query), counted and its CPU time measured: the
        boundary between the monitor's rate and cost (here) and its scene (``self.scene``)."""
        c0 = _time.process_time()
        try:
            return self._check_collision()
        finally:
            self._coll_cpu += _time.process_time() - c0
            self._coll_checks += 1

    def _jit_state(self) -> dict[str, Any]:
        """Constants and scratch buffers of the compiled step (:mod:`.stepjit`), built once."""
        if self._jit is None:
            proto, m = self.proto, self.m
            n = proto.n_state
            a, bc, pc = stepjit.prototype_constants(proto)
            rows = JIT_LOG_ROWS
            self._jit = {
                "kernel": stepjit.kernel(), "a": a, "bc": bc, "pc": pc, "gains": stepjit.pid_gains(self.pid),
                "norm": np.zeros(1, dtype=np.int64), "ptime": np.zeros(1), "flags": np.zeros(8, dtype=np.int64),
                "limits": np.zeros(3), "stats": np.zeros(5),
                "log_x": np.zeros((rows, n)), "log_tens": np.zeros((rows, m)), "log_tau": np.zeros((rows, m)),
                "log_k": np.zeros(rows, dtype=np.int64), "x_prev": np.zeros(n), "tens": np.zeros(m),
                "tau": np.zeros(m), "err": np.zeros(m), "sat": np.zeros(m, dtype=np.bool_), "work": np.zeros((7, n)),
                "chk_x": np.zeros((JIT_CHECK_BATCH, 7)), "chk_k": np.zeros(JIT_CHECK_BATCH, dtype=np.int64),
            }
        return self._jit

    def _run_steps_compiled(self, n: int, stop_when_finished: bool) -> int:
        """:meth:`_run_steps` with the step in compiled code (:func:`.stepjit.kernel`): the
        same decisions at the same steps. Blocks of steps run in the kernel up to the next step
        that needs Python (a monitor trigger, a collision check due, a reference window, the end
        of a stop, of the trajectory or of the fault hold, the log buffer full); that step's end
        (monitor, log, collision check, stop end, success) is the numpy loop's code."""
        js = self._jit_state()
        kern = js["kernel"]
        proto, pid, m, dt = self.proto, self.pid, self.m, self.dt
        flags, limits, stats = js["flags"], js["limits"], js["stats"]
        log_x, log_tens, log_tau, log_k = js["log_x"], js["log_tens"], js["log_tau"], js["log_k"]
        x_prev, tens, tau, err, sat = js["x_prev"], js["tens"], js["tau"], js["err"], js["sat"]
        norm, ptime = js["norm"], js["ptime"]
        chk_x, chk_k = js["chk_x"], js["chk_k"]
        t_min, t_max = self.robot.t_min, self.robot.t_max
        err_limit = self.config.faults.tracking_error_limit
        limits[:] = (t_min, t_max, err_limit)
        stats[:] = (self._sum_sq, self._n_err, self._err_max, self._t_lo, self._t_hi)
        x = np.array(proto.x, dtype=np.float64)          # the kernel steps this array in place
        proto.x = x
        integral = pid._b_integral
        norm[0] = proto._steps_since_normalize
        ptime[0] = proto.time
        log = self._log
        taken = 0
        k = self._k
        emax = 0.0
        while taken < n:
            if proto.x is not x:                      # a handler replaced the state: step that one
                x = np.array(proto.x, dtype=np.float64)
                proto.x = x
            state = self.state
            running = state == STATE_RUNNING
            if stop_when_finished and not running and self.finished:
                break
            brake = self._brake_ctl
            n_coll, n_log = self._n_coll, self._n_log
            nmax = n - taken
            if running:
                kk = k if k < self._n_ref else self._n_ref - 1
                if not self._win0 <= kk < self._win1:
                    self._load_window(kk)
                ctl, base = self._ctl, self._win0
                row_hi = min(self._n_ref, self._win1) - 1 - base
                if self._win1 < self._n_ref:
                    nmax = min(nmax, self._win1 - k)
                nmax = min(nmax, max(1, self._n_ref + self._settle_steps - k))
            elif brake is not None:
                ctl, base, row_hi = brake, self._brake_k0, self._brake_n - 1
            else:
                ctl, base, row_hi = self._hold_ctl.reshape(1, -1), k, 0
            if brake is not None:
                nmax = min(nmax, max(1, self._brake_k0 + self._brake_n - k))
            checking = bool(n_coll) and state in (STATE_RUNNING, STATE_STOPPING, STATE_FAULTED)
            # the checks of a block batched (see _batch_checks): not while recovering from a
            # collision or stopped in one (a hit there is likely, each would re-run the block)
            batch = (checking and self._batch_checks_possible() and len(log) + JIT_LOG_ROWS < MAX_LOG_SAMPLES)
            if checking and not batch:
                nmax = min(nmax, (-k) % n_coll + 1)  # up to and including the next step k ≡ 0 (mod n_coll)
            stop_step = self._stop_step
            faulted_hold = state == STATE_FAULTED and stop_step is not None and k < stop_step
            if faulted_hold and stop_step is not None:
                nmax = min(nmax, stop_step - k)
            moving = running or brake is not None
            flags[:] = (moving, moving or state == STATE_FAULTED, self._counting,
                        self.trajectory is not None and (running or faulted_hold), n_log,
                        min(JIT_LOG_ROWS, MAX_LOG_SAMPLES - len(log)), n_coll if batch else 0, JIT_CHECK_BATCH)
            if batch:
                snap = (x.copy(), integral.copy(), int(norm[0]), float(ptime[0]), stats.copy(), sat.copy())
            args = (ctl, base, row_hi, k)
            done, event, logged, checked, emax = kern(
                x, ctl, base, row_hi, k, nmax, integral, js["gains"], js["a"], js["bc"], js["pc"], norm, ptime, limits,
                flags, stats, log_x, log_tens, log_tau, log_k, x_prev, tens, tau, err, sat, js["work"], chk_x, chk_k)
            stepjit.calls["blocks"] += 1
            checked_last = False
            if batch and checked:
                bad = self._batch_checks(chk_x[:checked])
                if bad < 0:
                    checked_last = event == stepjit.EVENT_NONE and int(chk_k[checked - 1]) == k + done
                else:
                    # a hit at the bad-th check: back to the block's start, and run only up to that
                    # step (deterministic: the same steps again); its check is then the numpy loop's
                    x[:], integral[:], sat[:], stats[:] = snap[0], snap[1], snap[5], snap[4]
                    norm[0], ptime[0] = snap[2], snap[3]
                    flags[6] = 0
                    redo = int(chk_k[bad]) - k
                    done, event, logged, _, emax = kern(
                        x, *args, redo, integral, js["gains"], js["a"], js["bc"], js["pc"], norm, ptime, limits,
                        flags, stats, log_x, log_tens, log_tau, log_k, x_prev, tens, tau, err, sat, js["work"], chk_x,
                        chk_k)
                    if done != redo or event != stepjit.EVENT_NONE:
                        raise CdprError("compiled step: the re-run of a block diverged", code=INTERNAL_ERROR)
            for r in range(logged):
                log.append((int(log_k[r]) * dt, log_x[r].copy(), log_tens[r].copy(), log_tau[r].copy()))
            if len(log) >= MAX_LOG_SAMPLES:
                log[:] = log[::2]                     # bounded memory: halve the recording rate
                self._n_log = n_log = 2 * n_log
            k += done
            taken += done
            self._k = k
            if event == stepjit.EVENT_MONITOR:
                # the step's physics is done: its end is the numpy loop's code
                proto.time, proto._steps_since_normalize = float(ptime[0]), int(norm[0])
                proto.motor_torque = tau.copy()
                self._sync_pid(sat)
                t_now, e_now = tens.copy(), err.copy()
                tl = t_now.tolist()
                self.time = k * dt
                self._monitor(k, t_now, min(tl), max(tl), emax, e_now, t_min, t_max, err_limit)
                if k % n_log == 0 and self.trajectory is not None and (running or (
                        self.state == STATE_FAULTED and self._stop_step is not None and k < self._stop_step)):
                    log.append((k * dt, x_prev.copy(), t_now, tau.copy()))
                    if len(log) >= MAX_LOG_SAMPLES:
                        log[:] = log[::2]
                        self._n_log = 2 * n_log
                k += 1
                taken += 1
                self._k = k
            elif done == 0:
                break                                 # cannot happen (nmax >= 1, log room >= 1): no spin
            # the end of the block's last step (no-ops for the steps inside it, by its size)
            proto.time, proto._steps_since_normalize = float(ptime[0]), int(norm[0])
            if (n_coll and not checked_last and (k - 1) % n_coll == 0
                    and self.state in (STATE_RUNNING, STATE_STOPPING, STATE_FAULTED)):
                self.time = k * dt
                proto.motor_torque = tau.copy()
                if self._collision_check_timed() and self.state != STATE_FAULTED:
                    self._stop_on_fault(k - 1)
            if self._brake_ctl is not None and k - self._brake_k0 >= self._brake_n:
                self._end_brake()
            if self.state == STATE_RUNNING and k >= self._n_ref + self._settle_steps:
                ref, _, _, tff, _ = self._references(np.array([self._n_ref - 1]))
                self._set_hold(ref[0], tff[0])
                self.state = STATE_SUCCEEDED
        self._k = k
        self.time = k * dt
        proto.time, proto._steps_since_normalize = float(ptime[0]), int(norm[0])
        if taken:
            proto.motor_torque = tau.copy()
            self._sync_pid(sat)
            self.last_tensions = tens.copy()
            self.last_error = err.copy()
        self._sum_sq, self._n_err, self._err_max, self._t_lo, self._t_hi = (
            float(stats[0]), int(stats[1]), float(stats[2]), float(stats[3]), float(stats[4]))
        self._steps += taken
        return taken

    def _batch_checks_possible(self) -> bool:
        """The monitor's checks of a block can be batched: the scene has ``state_valid``, no
        recovery from a collision is under way and no COLLISION fault is active."""
        return (getattr(self.scene, "state_valid", None) is not None and not self._recovering
                and not any(f.code == COLLISION for f in self.faults))

    def _batch_checks(self, poses: NDArray[np.float64]) -> int:
        """The collision checks of a block, batched: the ``poses`` the compiled step recorded
        at the check instants (the arithmetic of :meth:`.prototype.VirtualPrototype.pose_of`,
        written per entry) in one ``scene.state_valid`` call. Returns −1 when every pose is valid
        (then each check would have returned False without side effects: the numpy loop's
        answer), else the index of the first pose that is not (or is not finite); counted and
        timed as the checks."""
        c0 = _time.process_time()
        try:
            finite = np.all(np.isfinite(poses), axis=1)
            n_ok = int(np.argmin(finite)) if not finite.all() else poses.shape[0]
            valid = np.zeros(poses.shape[0], dtype=bool)
            if n_ok:
                valid[:n_ok] = np.asarray(self.scene.state_valid(poses[:n_ok]), dtype=bool).reshape(-1)
            bad = -1 if valid.all() else int(np.argmin(valid))
            self._coll_checks += poses.shape[0] if bad < 0 else bad
            return bad
        finally:
            self._coll_cpu += _time.process_time() - c0

    def _sync_pid(self, sat: NDArray[np.bool_]) -> None:
        """The PID's saturation flags after a compiled block (its integral is stepped in place)."""
        self.pid.saturated = sat.copy()
        self.pid._any_saturated = bool(sat.any())

    def _monitor(self, k: int, tens: NDArray[np.float64], lo: float, hi: float, emax: float,
                 e: NDArray[np.float64], t_min: float, t_max: float, err_limit: float) -> None:
        faulted = False
        if lo < t_min:
            below = tens < t_min
            self._slack_count = np.where(below, self._slack_count + 1, 0)
            for i in np.flatnonzero(self._slack_count > self._slack_steps):
                faulted |= self._add_fault(SLACK_CABLE, f"cable_{i + 1}", float(tens[i]), f"tension below t_min = {t_min} N")
        elif self._slack_count.any():
            self._slack_count[:] = 0
        if hi > t_max:
            above = tens > t_max
            self._over_count = np.where(above, self._over_count + 1, 0)
            for i in np.flatnonzero(self._over_count > self._over_steps):
                faulted |= self._add_fault(OVER_TENSION, f"cable_{i + 1}", float(tens[i]), f"tension above t_max = {t_max} N")
        elif self._over_count.any():
            self._over_count[:] = 0
        if not emax <= err_limit:                     # also NaN: the simulation diverged
            worst = int(np.argmax(np.nan_to_num(np.abs(e), nan=np.inf)))
            faulted |= self._add_fault(TRACKING_ERROR, f"cable_{worst + 1}", emax, f"|error| above {err_limit} m")
        # Debounce counters in progress: keep calling until they are back to zero.
        self._counting = bool(self._slack_count.any() or self._over_count.any())
        if faulted and self.state != STATE_FAULTED:    # already holding the measured pose otherwise
            self._stop_on_fault(k)

    # ------------------------------------------------------------------ reporting
    def measurement(self) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Encoder lengths λ [m], speeds λ̇ [m/s], tensions [N], and the platform pose (7,)."""
        return self.proto.free_lengths, self.proto.free_length_rates, self.proto.tensions, self.proto.pose

    @property
    def progress(self) -> float:
        """Fraction of the trajectory's duration executed: during and after a path stop, the
        trajectory time the re-timed reference has reached; after a stop from a fault, the time
        of the fault."""
        if self.trajectory is None:
            return 0.0
        if self.state == STATE_SUCCEEDED:
            return 1.0
        duration = self.trajectory.duration
        if duration <= 0:
            return 1.0
        t = self.time
        ref = self._brake_ref
        if self._brake_ctl is not None and ref is not None and ref.path_times is not None:
            t = float(ref.path_times[min(max(self._k - self._brake_k0, 0), self._brake_n - 1)])
        elif self._frozen_time is not None:
            t = self._frozen_time
        return float(min(1.0, t / duration))

    def status(self, comparison: PathComparison | None = None) -> ControllerStatusData:
        rms = math.sqrt(self._sum_sq / self._n_err) if self._n_err else 0.0
        return ControllerStatusData(
            state=self.state, state_name=STATE_NAMES[self.state], progress=self.progress, sim_time=self.time,
            tracking_error_rms=rms, tracking_error_max=self._err_max,
            min_tension=self._t_lo if math.isfinite(self._t_lo) else float(np.min(self.last_tensions)),
            max_tension=self._t_hi if math.isfinite(self._t_hi) else float(np.max(self.last_tensions)),
            active_faults=tuple(dict.fromkeys(f.label for f in self.faults)), comparison=comparison)

    def result(self, *, compare: bool = True) -> ExperimentResult:
        """Summary of the run since :meth:`load` (logs, errors, tensions, comparison)."""
        if self.trajectory is None:
            raise CdprError("result: no trajectory was executed", code="NO_TRAJECTORY")
        tr = self.trajectory
        if self._log:
            lt = np.array([r[0] for r in self._log])
            xs = np.array([r[1] for r in self._log])
            lten = np.array([r[2] for r in self._log])
            ltor = np.array([r[3] for r in self._log])
        else:
            lt, xs = np.zeros(0), np.zeros((0, self.proto.n_state))
            lten = ltor = np.zeros((0, self.m))
        poses = self._poses_from_states(xs)
        m = self.m
        # Geometric error at the logged instants: planned l_ref vs the executed pose's lengths.
        geo_rms = geo_max = math.nan
        if lt.size:
            kk = np.minimum(np.round(lt / self.dt).astype(np.intp), self._n_ref - 1)
            diff = self._references(kk)[4] - self.robot.cable_lengths(poses)
            geo_rms = float(np.sqrt(np.mean(diff ** 2)))
            geo_max = float(np.max(np.abs(diff)))
        comparison = self.comparison_of(tr, lt, poses) if compare else None
        st = self.status()
        return ExperimentResult(
            success=self.state == STATE_SUCCEEDED, state_name=STATE_NAMES[self.state], faults=list(self.faults),
            duration=tr.duration, sim_time=self.time, tracking_error_rms=st.tracking_error_rms,
            tracking_error_max=st.tracking_error_max, length_error_rms=geo_rms, length_error_max=geo_max,
            min_tension=st.min_tension, max_tension=st.max_tension, wall_time=self._wall, steps=self._steps,
            cpu_time=self._cpu, step_backend=self.step_backend, collision_checks=self._coll_checks,
            collision_cpu_time=self._coll_cpu,
            log_times=lt, log_poses=poses, log_lengths=xs[:, 13:13 + m], log_speeds=xs[:, 13 + m:],
            log_tensions=lten, log_torques=ltor, comparison=comparison,
            feedforward_infeasible_points=self._feedforward_infeasible)

    def comparison_of(self, tr: Any, log_times: NDArray[np.float64], log_poses: NDArray[np.float64],
                      scene: Any = None) -> PathComparison | None:
        """The executed-vs-planned comparison of a run (:meth:`result`'s ``comparison``) from its
        trajectory and log (``ExperimentResult.log_times`` / ``log_poses``), in ``scene`` (default:
        the current one). Reads nothing else of the simulation: a caller may compute it later, in
        another thread, from :meth:`result` ``(compare=False)`` taken when the run ended."""
        if log_times.size < 2:
            return None
        # Executed poses at the trajectory's own instants (nearest log sample), up to the stop.
        sel = tr.times <= log_times[-1] + 1e-9
        if np.count_nonzero(sel) < 2:
            return None
        return compare_paths(self.robot, self.scene if scene is None else scene, tr.poses[sel],
                             _interpolate_poses(log_times, log_poses, tr.times[sel]),
                             max_samples=self.config.comparison_max_samples, times=tr.times[sel])

    def _poses_from_states(self, xs: NDArray[np.float64]) -> NDArray[np.float64]:
        out = np.empty((xs.shape[0], 7))
        if xs.shape[0] == 0:
            return out
        q = xs[:, 3:7] / np.linalg.norm(xs[:, 3:7], axis=1, keepdims=True)
        rot = rotation_matrices(q)
        out[:, :3] = xs[:, :3] - rot @ np.asarray(self.robot.center_of_mass, dtype=np.float64)
        out[:, 3:] = q
        return out


def _interpolate_poses(times: NDArray[np.float64], poses: NDArray[np.float64], at: NDArray[np.float64]
                       ) -> NDArray[np.float64]:
    """Poses at instants ``at`` by linear interpolation (normalized quaternion blend)."""
    i = np.clip(np.searchsorted(times, at, side="right") - 1, 0, max(times.size - 2, 0))
    if times.size < 2:
        return np.repeat(poses[:1], at.size, axis=0)
    s = np.clip((at - times[i]) / (times[i + 1] - times[i]), 0.0, 1.0)[:, None]
    a, b = poses[i], poses[i + 1].copy()
    b[:, 3:] *= np.where(np.sum(a[:, 3:] * b[:, 3:], axis=1, keepdims=True) < 0, -1.0, 1.0)
    out = a + s * (b - a)
    out[:, 3:] /= np.linalg.norm(out[:, 3:], axis=1, keepdims=True)
    return out


def run_trajectory(robot: RobotModel, scene: Any, trajectory: Any, config: ControllerConfig | None = None, *,
                   compare: bool = True, plant: RobotModel | None = None,
                   step_backend: str | None = None) -> ExperimentResult:
    """Execute ``trajectory`` from static equilibrium at its first pose; stop on a fault.

    Raises :class:`~.faults.TrajectoryError` (code ``MALFORMED_TRAJECTORY``) before motion
    for a malformed trajectory. ``scene`` may be ``None`` (no collision check, no clearances).
    ``plant``: simulate that robot instead (see :class:`ControllerSimulation`). ``step_backend``:
    ``"numba"`` / ``"numpy"`` / ``None`` (the default of :mod:`.stepjit`).
    """
    sim = ControllerSimulation(robot, scene, config, plant=plant, step_backend=step_backend)
    poses = getattr(trajectory, "poses", None)
    try:
        start = as_pose_batch(np.asarray(poses, dtype=np.float64)[0])
    except (TypeError, ValueError, IndexError):
        start = None
    if start is None:
        # Let the validator produce the precise reason.
        validate_trajectory(robot, trajectory)
        raise CdprError("trajectory has no usable first pose", code="MALFORMED_TRAJECTORY")
    efforts = getattr(trajectory, "efforts", None)
    first = None
    if efforts is not None and np.size(efforts):
        first = np.asarray(efforts, dtype=np.float64)[0]
        names = list(getattr(trajectory, "joint_names", robot.cable_names))
        if sorted(names) == sorted(robot.cable_names) and first.shape == (robot.num_cables,):
            first = first[[names.index(c) for c in robot.cable_names]]
        else:
            first = None                  # malformed: the validator reports it in load()
    sim.hold(start[0], first)
    checked = sim.load(trajectory)
    total = checked.duration + sim.config.settle_time + sim.config.fault_hold_time + 2 * sim.dt
    sim.advance(total)
    return sim.result(compare=compare)
