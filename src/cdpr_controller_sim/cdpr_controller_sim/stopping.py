"""Decelerating stops of the simulated controller (issue 20): a cancel, a tolerance abort and
every fault bring the platform to rest within ``stop_time`` with the cable tensions kept in
their band, instead of jumping to a hold (which slackened cables for 25–100 ms).

Every stop follows one braking law in time: the speed factor

    r(τ) = 1 − (3x² − 2x³),  x = τ/T,    ṙ = −6 x (1 − x) / T,    S(τ) = ∫₀^τ r = T (x − x³ + x⁴/2)

falls from 1 to 0 in the stop's duration T with zero slope at both ends, so the acceleration
is continuous where the stop begins and the platform arrives at rest; the peak deceleration
is 1.5·v/T and the distance travelled v·T/2. Two references use it:

* **path stop** (a cancel, a path- or goal-tolerance abort, a scene change: the motion is
  fine, the goal is not wanted any more): the *remaining reference is re-timed*. The
  trajectory's own time σ advances at the rate r: ``σ(τ) = σ₀ + S(τ)``, so the platform keeps
  to the planned (collision-checked) path and stops at ``σ₀ + T/2``. References
  ``l(σ)``, ``l'(σ) r``, ``l''(σ) r² + l'(σ) ṙ`` with the trajectory's Hermite interpolation.
  If the trajectory ends before ``σ₀ + T/2``, T shrinks to ``2 (t_end − σ₀)`` so the stop
  ends exactly at the trajectory's end (a rest-to-rest trajectory decelerates there anyway).
* **twist stop** (a fault: the reference may be what caused it, so the stop does not follow
  it): from the *measured* pose and twist the platform keeps its direction of motion while its
  speed falls with the same law, ``P(τ) = P₀ + v₀ S(τ)``, ``q(τ) = exp(ω₀ S(τ)) q₀``; the cable
  references are the lengths of those poses and their rates ``u·(v + ω × R b)`` (braking in
  cable space along the current motion, consistent with a rigid platform).

Duration (:func:`stop_duration`): ``T = clamp(1.5 · max_i |l̇_i| / a_max,i, MIN_STOP_TIME,
stop_time)``: the shortest stop that keeps every cable's deceleration within the robot's
``cable_max_acceleration``, when ``stop_time`` allows it (at the default robot's full cable
speed, 0.5 m/s at 1 m/s², T = 0.75 s). A COLLISION stops harder: T is capped by
``collision_stop_time`` (docs/controller.md).

Feed-forward (:func:`stop_feedforward`): a tension distribution of the weight and of
``−M a`` of the stop's own centre-of-mass acceleration at the stop's poses, inside
``[t_min + margin, t_max − margin]`` where the band has one, and closest to the feed-forward
tensions at the stop's start (so the tensions do not jump when the stop begins).

ROS-free; :class:`cdpr_controller_sim.ControllerSimulation` turns a :class:`StopReference` into
control rows and runs it (``ControllerSimulation.stop``, the fault stop).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cdpr_model import RobotModel, as_pose_batch, rotation_matrices
from cdpr_model.rotations import rotate_quaternions, slerp

from .tension import TensionDistribution, distribute_with_margin, gravity_wrenches, raw_wrench_matrices
from .trajectory import cable_kinematics

#: Shortest stop [s] (a platform already at rest still gets a smooth, short hold-in).
MIN_STOP_TIME = 0.05
#: Peak deceleration of the braking law per unit initial speed and stop duration: max |ṙ| · T.
PEAK_DECELERATION_FACTOR = 1.5

PATH_STOP = "path"
TWIST_STOP = "twist"


@dataclass(frozen=True)
class BrakingLaw:
    """The braking law sampled at ``τ = 0, dt, …, T`` (``N = T/dt + 1`` samples)."""

    tau: NDArray[np.float64]     # (N,) [s]
    r: NDArray[np.float64]       # (N,) speed factor, 1 → 0
    r_dot: NDArray[np.float64]   # (N,) [1/s]
    s: NDArray[np.float64]       # (N,) ∫r [s], 0 → T/2

    @property
    def duration(self) -> float:
        return float(self.tau[-1])


def braking_law(duration: float, dt: float) -> BrakingLaw:
    """:class:`BrakingLaw` of duration ``duration`` [s] (rounded to a whole number ≥ 1 of ``dt``)."""
    if not (math.isfinite(duration) and duration > 0 and math.isfinite(dt) and dt > 0):
        raise ValueError(f"braking_law: duration and dt must be positive, got {duration}, {dt}")
    n = max(1, int(round(duration / dt)))
    total = n * dt
    tau = np.arange(n + 1, dtype=np.float64) * dt
    tau[-1] = total
    x = tau / total
    r = 1.0 - x * x * (3.0 - 2.0 * x)
    r_dot = -6.0 * x * (1.0 - x) / total
    s = total * (x - x ** 3 + 0.5 * x ** 4)
    return BrakingLaw(tau=tau, r=r, r_dot=r_dot, s=s)


def stop_duration(rates: ArrayLike, max_acceleration: ArrayLike, stop_time: float,
                  cap: float | None = None) -> float:
    """Duration [s] of a stop from cable rates ``rates (m,)`` [m/s]: the shortest one whose peak
    deceleration ``1.5 |l̇|/T`` stays within ``max_acceleration (m,)`` [m/s²], in
    [:data:`MIN_STOP_TIME`, ``stop_time``] (and at most ``cap`` when given)."""
    v = np.abs(np.asarray(rates, dtype=np.float64))
    a = np.asarray(max_acceleration, dtype=np.float64)
    need = float(np.max(PEAK_DECELERATION_FACTOR * v / a)) if v.size else 0.0
    if not math.isfinite(need):
        need = stop_time
    upper = float(stop_time) if cap is None else min(float(stop_time), float(cap))
    return float(min(max(upper, MIN_STOP_TIME), max(MIN_STOP_TIME, need)))


@dataclass(frozen=True)
class StopReference:
    """Geometric references of one stop at ``τ = 0, dt, …, T`` (cables in the robot's order)."""

    kind: str                              # PATH_STOP | TWIST_STOP
    duration: float                        # T [s]
    lengths: NDArray[np.float64]           # (N, m) geometric cable lengths [m]
    rates: NDArray[np.float64]             # (N, m) [m/s]
    accelerations: NDArray[np.float64]     # (N, m) [m/s²]
    poses: NDArray[np.float64]             # (N, 7)
    com_accelerations: NDArray[np.float64]  # (N, 3) platform CoM acceleration [m/s²] (feed-forward)
    path_times: NDArray[np.float64] | None  # (N,) trajectory time σ reached (path stops), else None


def sample_reference(times: NDArray[np.float64], positions: NDArray[np.float64], velocities: NDArray[np.float64],
                     accelerations: NDArray[np.float64], at: ArrayLike
                     ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Lengths, rates and accelerations of a trajectory at times ``at`` (clipped to its span):
    cubic Hermite positions from the knots' positions and velocities, linear accelerations —
    the interpolation the controller runs the trajectory with. A scalar ``at`` gives (1, m)
    arrays (a faster path: the node samples one instant per control chunk)."""
    if np.ndim(at) == 0:
        return _sample_one(times, positions, velocities, accelerations, float(np.asarray(at, dtype=np.float64)))
    t = np.clip(np.atleast_1d(np.asarray(at, dtype=np.float64)), times[0], times[-1])
    idx = np.clip(np.searchsorted(times, t, side="right") - 1, 0, times.size - 2)
    h = (times[idx + 1] - times[idx])[:, None]
    s = (t - times[idx])[:, None] / h
    p0, p1 = positions[idx], positions[idx + 1]
    v0, v1 = velocities[idx] * h, velocities[idx + 1] * h
    s2, s3 = s * s, s * s * s
    pos = (2 * s3 - 3 * s2 + 1) * p0 + (s3 - 2 * s2 + s) * v0 + (-2 * s3 + 3 * s2) * p1 + (s3 - s2) * v1
    vel = ((6 * s2 - 6 * s) * p0 + (3 * s2 - 4 * s + 1) * v0 + (-6 * s2 + 6 * s) * p1 + (3 * s2 - 2 * s) * v1) / h
    a0, a1 = accelerations[idx], accelerations[idx + 1]
    return pos, vel, a0 + s * (a1 - a0)


def _sample_one(times: NDArray[np.float64], positions: NDArray[np.float64], velocities: NDArray[np.float64],
                accelerations: NDArray[np.float64], at: float
                ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """:func:`sample_reference` at one instant (the same formulas on (m,) rows)."""
    t = min(max(at, float(times[0])), float(times[-1]))
    i = min(max(int(np.searchsorted(times, t, side="right")) - 1, 0), times.size - 2)
    t0, t1 = float(times[i]), float(times[i + 1])
    h = t1 - t0
    s = (t - t0) / h
    s2, s3 = s * s, s * s * s
    p0, p1 = positions[i], positions[i + 1]
    v0, v1 = velocities[i] * h, velocities[i + 1] * h
    pos = (2 * s3 - 3 * s2 + 1) * p0 + (s3 - 2 * s2 + s) * v0 + (-2 * s3 + 3 * s2) * p1 + (s3 - s2) * v1
    vel = ((6 * s2 - 6 * s) * p0 + (3 * s2 - 4 * s + 1) * v0 + (-6 * s2 + 6 * s) * p1 + (3 * s2 - 2 * s) * v1) / h
    acc = accelerations[i] + s * (accelerations[i + 1] - accelerations[i])
    return pos[None], vel[None], acc[None]


def _poses_at(times: NDArray[np.float64], poses: NDArray[np.float64], at: NDArray[np.float64]) -> NDArray[np.float64]:
    """Knot poses at times ``at``: positions linear, orientations by slerp."""
    idx = np.clip(np.searchsorted(times, at, side="right") - 1, 0, times.size - 2)
    lam = np.clip((at - times[idx]) / (times[idx + 1] - times[idx]), 0.0, 1.0)
    out = np.empty((at.size, 7))
    out[:, :3] = poses[idx, :3] + lam[:, None] * (poses[idx + 1, :3] - poses[idx, :3])
    out[:, 3:] = slerp(poses[idx, 3:], poses[idx + 1, 3:], lam)
    return out


def _com(robot: RobotModel, poses: NDArray[np.float64]) -> NDArray[np.float64]:
    rot = rotation_matrices(poses[:, 3:])
    return poses[:, :3] + rot @ np.asarray(robot.center_of_mass, dtype=np.float64)


def path_stop(robot: RobotModel, times: NDArray[np.float64], positions: NDArray[np.float64],
              velocities: NDArray[np.float64], accelerations: NDArray[np.float64], poses: NDArray[np.float64],
              start_time: float, duration: float, dt: float) -> StopReference:
    """The remaining trajectory from its time ``start_time`` [s] re-timed to rest in
    ``duration`` [s] (shortened so that it ends no later than the trajectory; module docs).

    The trajectory is given by its knots (``times`` from 0, cable ``positions``/``velocities``/
    ``accelerations`` in the robot's order, ``poses``); the references at the braking law's
    samples are ``l(σ)``, ``l'(σ) r`` and ``l''(σ) r² + l'(σ) ṙ``."""
    t0 = float(min(max(start_time, times[0]), times[-1]))
    remaining = float(times[-1]) - t0
    duration = min(float(duration), max(2.0 * remaining, dt))
    law = braking_law(duration, dt)
    sigma = np.minimum(t0 + law.s, float(times[-1]))
    p, v, a = sample_reference(times, positions, velocities, accelerations, sigma)
    r, rd = law.r[:, None], law.r_dot[:, None]
    rates = v * r
    acc = a * r * r + v * rd
    rates[-1] = 0.0
    # Centre-of-mass velocity and acceleration of the plan at the knots (as the controller's own
    # feed-forward takes them), linear in σ; the stop's acceleration is a r² + v ṙ.
    com = _com(robot, poses)
    if times.size >= 3:
        vk = np.gradient(com, times, axis=0)
        ak = np.gradient(vk, times, axis=0)
    else:
        vk = np.repeat(((com[-1] - com[0]) / (times[-1] - times[0]))[None], times.size, axis=0)
        ak = np.zeros_like(com)
    vc = np.column_stack([np.interp(sigma, times, vk[:, i]) for i in range(3)])
    ac = np.column_stack([np.interp(sigma, times, ak[:, i]) for i in range(3)])
    return StopReference(kind=PATH_STOP, duration=law.duration, lengths=p, rates=rates, accelerations=acc,
                         poses=_poses_at(times, poses, sigma), com_accelerations=ac * r * r + vc * rd,
                         path_times=sigma)


def twist_stop(robot: RobotModel, pose: ArrayLike, linear_velocity: ArrayLike, angular_velocity: ArrayLike,
               duration: float, dt: float) -> StopReference:
    """From ``pose (7,)`` moving with the reference-point velocity ``linear_velocity (3,)``
    [m/s] and ``angular_velocity (3,)`` [rad/s] (both in F_b): keep the direction, brake to
    rest in ``duration`` [s] (module docs)."""
    p0 = as_pose_batch(pose)[0]
    v0 = np.asarray(linear_velocity, dtype=np.float64).reshape(3)
    w0 = np.asarray(angular_velocity, dtype=np.float64).reshape(3)
    law = braking_law(duration, dt)
    n = law.tau.size
    poses = np.empty((n, 7))
    poses[:, :3] = p0[:3] + law.s[:, None] * v0
    speed = float(np.linalg.norm(w0))
    axis = w0 / speed if speed > 1e-12 else np.array([0.0, 0.0, 1.0])
    q = rotate_quaternions(np.repeat(p0[None, 3:], n, axis=0), np.repeat(axis[None], n, axis=0), law.s * speed)
    poses[:, 3:] = q / np.linalg.norm(q, axis=1, keepdims=True)
    r = law.r[:, None]
    lengths, rates = cable_kinematics(robot, poses, v0[None] * r, w0[None] * r)
    rates[-1] = 0.0
    acc = np.gradient(rates, law.tau, axis=0) if n >= 2 else np.zeros_like(rates)
    acc[0] = acc[-1] = 0.0
    com = _com(robot, poses)
    com_acc = np.gradient(np.gradient(com, law.tau, axis=0), law.tau, axis=0) if n >= 3 else np.zeros((n, 3))
    return StopReference(kind=TWIST_STOP, duration=law.duration, lengths=lengths, rates=rates,
                         accelerations=acc, poses=poses, com_accelerations=com_acc, path_times=None)


def reference_point_twist(robot: RobotModel, state: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``(v, ω)`` in F_b of the platform's reference point from a prototype state ``x``
    (``[c, q, v_c, ω in F_p, …]``, :class:`~.prototype.VirtualPrototype`): ``ω = R ω_p``,
    ``v = v_c − ω × (R c_p)``."""
    x = np.asarray(state, dtype=np.float64)
    q = x[3:7] / np.linalg.norm(x[3:7])
    rot = rotation_matrices(q[None])[0]
    w = rot @ x[10:13]
    return x[7:10] - np.cross(w, rot @ np.asarray(robot.center_of_mass, dtype=np.float64)), w


def stop_feedforward(robot: RobotModel, ref: StopReference, t_ref: ArrayLike, margin: float, *,
                     gravity: bool = True, inertial: bool = True) -> TensionDistribution:
    """Feed-forward tensions ``(N, m)`` [N] of a stop (module docs): the weight and, with
    ``inertial``, ``−M a`` of ``ref.com_accelerations``, distributed in ``[t_min + margin,
    t_max − margin]`` where possible, closest to ``t_ref (m,)``; zeros without ``gravity``."""
    n, m = ref.lengths.shape
    if not gravity:
        return TensionDistribution(tensions=np.zeros((n, m)), feasible=np.ones(n, dtype=bool), residual=np.zeros(n))
    w = gravity_wrenches(robot, ref.poses)
    if inertial:
        rot = rotation_matrices(ref.poses[:, 3:])
        rc = rot @ np.asarray(robot.center_of_mass, dtype=np.float64)
        f = -robot.mass * ref.com_accelerations
        w[:, :3] += f
        w[:, 3:] += np.cross(rc, f)
    t = np.clip(np.asarray(t_ref, dtype=np.float64).reshape(-1), robot.t_min, robot.t_max)
    return distribute_with_margin(raw_wrench_matrices(robot, ref.poses), w, robot.t_min, robot.t_max, margin, t)
