"""Samplers: Artificial Field Guide sampling (paper §IV-D, eqs. 14–16) and the uniform baseline.

A candidate node N = (p, Q) is drawn around a centre C (the goal with probability P_g, else a
uniform random pose in the frame):

* eq. 14: p = C(p) + D (sin ψ cos φ, sin ψ sin φ, cos ψ);
* eq. 15: P(D) ∝ 1/D on [D_min, D_max], drawn by inverse CDF D = D_min (D_max/D_min)^U;
* eq. 16 (under-specified in the paper, our reading): Q = slerp(C(Q), R_z(Ω_r)·C(Q), λ_r) with
  Ω_r ~ U(0, 2π) and λ_r ~ U(0, 1), i.e. a random partial turn about the base z axis
  (slerp takes the shorter arc, so the yaw offset is λ_r·wrap(Ω_r) ∈ (−π, π)).

Direction: ``direction_mode="paper"`` keeps ψ, φ ~ U(0, 2π) as written (it concentrates
directions near ±z); ``"sphere"`` draws uniformly on the unit sphere.

Both classes implement :class:`cdpr_planner.interfaces.Sampler`; :func:`make_sampler` picks one
from ``PlannerConfig.sampler`` (and is the default ``sampler_factory`` of
:class:`cdpr_planner.AfgRrtStar`). Candidates are only proposals: the planner rejects those
outside the frame, in collision or with γC below the threshold (bounded tries).
"""
from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from cdpr_model.rotations import quaternion_multiply, slerp, yaw_quaternion

from .backend import Backend, current
from .config import PlannerConfig


def random_quaternions(rng: np.random.Generator, n: int) -> NDArray[np.float64]:
    """Uniformly distributed unit quaternions (Shoemake's method): ``(n, 4)``."""
    u1, u2, u3 = rng.random((3, n))
    a, b = np.sqrt(1.0 - u1), np.sqrt(u1)
    q = np.stack([a * np.sin(2 * np.pi * u2), a * np.cos(2 * np.pi * u2),
                  b * np.sin(2 * np.pi * u3), b * np.cos(2 * np.pi * u3)], axis=-1)
    return q


class _BoxSampler:
    """Shared pieces: the frame box, the goal, the config and the generator."""

    def __init__(self, frame_min: NDArray[np.float64], frame_max: NDArray[np.float64],
                 goal: NDArray[np.float64], config: PlannerConfig, rng: np.random.Generator,
                 backend: Backend | None = None):
        self.lo = np.asarray(frame_min, dtype=np.float64)
        self.hi = np.asarray(frame_max, dtype=np.float64)
        self.goal = np.asarray(goal, dtype=np.float64)
        self.config = config
        self.rng = rng
        #: numba or numpy for the candidates' trigonometry (taken once, :mod:`cdpr_planner.backend`)
        self.backend: Backend = backend if backend is not None else current()

    def uniform_poses(self, n: int) -> NDArray[np.float64]:
        """Uniform positions in the frame box and uniform orientations (yaw, or SO(3))."""
        p = self.lo + self.rng.random((n, 3)) * (self.hi - self.lo)
        if self.config.space.rotation_mode == "yaw":
            q = yaw_quaternion(self.rng.uniform(-np.pi, np.pi, n))
        else:
            q = random_quaternions(self.rng, n)
        return np.concatenate([p, q], axis=1)

    def draw(self, n: int) -> NDArray[np.float64]:
        """``n`` candidate poses ``(n, 7)`` (not yet checked for validity)."""
        return self.draw_with_centres(n)[0]

    def draw_with_centres(self, n: int) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
        raise NotImplementedError


class UniformSampler(_BoxSampler):
    """Plain RRT* (``sampler="uniform"``): uniform poses in the frame; the goal itself with
    probability ``uniform_goal_bias`` (OMPL's RRT* default is 0.05)."""

    def draw_with_centres(self, n: int) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
        """Candidates, their 'centres' (the candidates themselves, D = 0) and the goal flags."""
        poses = self.uniform_poses(n)
        is_goal = self.rng.random(n) < self.config.sampling.uniform_goal_bias
        poses[is_goal] = self.goal
        return poses, poses.copy(), is_goal


class AfgSampler(_BoxSampler):
    """Draws AFG-RRT* candidate poses (``sampler="afg"``, eqs. 14–16).

    ``frame_min``/``frame_max``: the box where platform centres are drawn [m]; ``goal``: (7,).
    All randomness comes from ``rng`` so seeded runs are reproducible.
    """

    def __init__(self, frame_min: NDArray[np.float64], frame_max: NDArray[np.float64],
                 goal: NDArray[np.float64], config: PlannerConfig, rng: np.random.Generator,
                 backend: Backend | None = None):
        super().__init__(frame_min, frame_max, goal, config, rng, backend)
        extent = float(np.max(self.hi - self.lo))
        c = config.sampling
        self.d_min = c.d_min
        self.d_max = c.d_max if c.d_max > 0 else extent

    def distances(self, n: int) -> NDArray[np.float64]:
        """D on [D_min, D_max] with density ∝ 1/D (eq. 15), by inverse CDF."""
        u = self.rng.random(n)
        return self.d_min * (self.d_max / self.d_min) ** u

    def directions(self, n: int) -> NDArray[np.float64]:
        """Unit direction vectors of eq. 14: ``(n, 3)``."""
        psi, phi = self._angles(n)
        sp = np.sin(psi)
        return np.stack([sp * np.cos(phi), sp * np.sin(phi), np.cos(psi)], axis=1)

    def _angles(self, n: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """ψ, φ of eq. 14 (``direction_mode`` "paper": both U(0, 2π); "sphere": uniform on S²)."""
        if self.config.sampling.direction_mode == "paper":
            psi = self.rng.uniform(0.0, 2 * np.pi, n)
            phi = self.rng.uniform(0.0, 2 * np.pi, n)
        else:
            psi = np.arccos(self.rng.uniform(-1.0, 1.0, n))
            phi = self.rng.uniform(0.0, 2 * np.pi, n)
        return psi, phi

    def orientations(self, centre_q: NDArray[np.float64]) -> NDArray[np.float64]:
        """Eq. 16 as interpreted above: slerp(C(Q), R_z(Ω_r) C(Q), λ_r): ``(n, 4)``."""
        n = centre_q.shape[0]
        omega = self.rng.uniform(0.0, 2 * np.pi, n)
        lam = self.rng.random(n)
        turned = quaternion_multiply(yaw_quaternion(omega), centre_q)
        return slerp(centre_q, turned, lam)

    def draw_with_centres(self, n: int) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
        """Candidates ``(n, 7)``, their AFG centres ``(n, 7)`` and whether each centre is the goal."""
        to_goal = self.rng.random(n) < self.config.sampling.goal_bias
        centres = self.uniform_poses(n)
        centres[to_goal] = self.goal
        # the numbers in a fixed order (D, ψ, φ, Ω_r, λ_r); eqs. 14-16 from them by the backend
        dist = self.distances(n)
        psi, phi = self._angles(n)
        omega = self.rng.uniform(0.0, 2 * np.pi, n)
        lam = self.rng.random(n)
        return self.backend.afg_candidates(centres, dist, psi, phi, omega, lam), centres, to_goal


SAMPLER_CLASSES: dict[str, type[AfgSampler] | type[UniformSampler]] = {"afg": AfgSampler, "uniform": UniformSampler}


def make_sampler(frame_min: NDArray[np.float64], frame_max: NDArray[np.float64], goal: NDArray[np.float64],
                 config: PlannerConfig, rng: np.random.Generator) -> AfgSampler | UniformSampler:
    """The sampler named by ``config.sampling.sampler`` (a :data:`cdpr_planner.interfaces.SamplerFactory`)."""
    return SAMPLER_CLASSES[config.sampling.sampler](frame_min, frame_max, goal, config, rng)
