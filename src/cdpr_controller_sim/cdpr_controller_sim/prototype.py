"""Virtual prototype: 6-DoF platform, m winches and unilateral visco-elastic cables.

Model (pulleys are ignored, as in the paper: each cable runs straight from its exit point
A_i to its anchor B_i; the exit point is fixed and the cable between drum and A_i is rigid):

* Platform: rigid body, mass ``M``, inertia ``I`` about the centre of mass (F_p), gravity
  ``-g e_z``. State: CoM position ``c`` [m] and velocity ``v`` [m/s] in F_b, unit quaternion
  ``q`` (qx, qy, qz, qw; F_b -> F_p) and angular velocity ``ω`` [rad/s] **in F_p**, so the
  Newton–Euler equations use the constant body inertia:
  ``M v̇ = Σ f_i + M g``, ``I ω̇ = Σ b'_i × (Rᵀ f_i) − ω × I ω``, ``q̇ = ½ q ⊗ (ω, 0)``,
  with ``b'_i = b_i − c_p`` the anchor relative to the CoM in F_p.
* Winch i: drum radius ρ, rotor inertia J (motor + gearbox reflected to the drum), viscous
  friction b, motor torque τ. Sign convention: the drum angle θ **increases when cable is paid
  out**, the torque τ is **positive when it reels in** (so holding a tension needs τ > 0).
  Unwound free length ``λ = λ0 + ρ (θ − θ0)``; ``J θ̈ = ρ t − τ − b θ̇``. The state keeps λ and
  λ̇ (= ρ θ̇), i.e. the same equation divided by ρ: ``(J/ρ²) λ̈ = t − τ/ρ − (b/ρ²) λ̇``.
* Cable i: geometric length ``l = |c + R b'_i − a_i|``; unilateral Kelvin–Voigt spring with
  stiffness EA/λ and damping C/λ (C a specific damping [N s]):
  ``t = max(0, (EA (l − λ) + C (l̇ − λ̇)) / λ)`` — no push, slack when ``l < λ``. The force on
  the platform is ``f_i = −t u_i`` at B_i (u_i from A_i to B_i).

Integration: classic RK4 at a fixed step ``dt``, motor torques held constant over a step
(zero-order hold, as a digital controller does). Deterministic: no randomness, no adaptive
step. The derivative is written for speed (the simulation must run ≫ real time at 1 kHz):
the m cable lengths and their rates come from a single (2, 17) × (17, m) matrix product of
pose features with constant per-cable coefficients, and the cable wrench from one (m,) ×
(m, 16) product, the rest is scalar Python (see ``docs/controller.md``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cdpr_model import RobotModel, as_pose_batch
from cdpr_model.errors import CdprError, ConfigError

from .config import PrototypeParams


@dataclass(frozen=True)
class PrototypeState:
    """A copy of the prototype's state at one instant (SI units)."""

    time: float
    pose: NDArray[np.float64]            # (7,) platform reference point + quaternion
    twist: NDArray[np.float64]           # (6,) CoM velocity in F_b, angular velocity in F_p
    free_lengths: NDArray[np.float64]    # (m,) λ [m]
    free_length_rates: NDArray[np.float64]   # (m,) λ̇ [m/s]
    tensions: NDArray[np.float64]        # (m,) [N]
    cable_lengths: NDArray[np.float64]   # (m,) geometric l [m]


def _quat_to_rot(qx: float, qy: float, qz: float, qw: float) -> tuple[float, ...]:
    """Row-major rotation matrix of a (not necessarily unit) quaternion."""
    s = 2.0 / (qx * qx + qy * qy + qz * qz + qw * qw)
    xx, yy, zz = qx * qx * s, qy * qy * s, qz * qz * s
    xy, xz, yz = qx * qy * s, qx * qz * s, qy * qz * s
    wx, wy, wz = qw * qx * s, qw * qy * s, qw * qz * s
    return (1.0 - yy - zz, xy - wz, xz + wy,
            xy + wz, 1.0 - xx - zz, yz - wx,
            xz - wy, yz + wx, 1.0 - xx - yy)


class VirtualPrototype:
    """The simulated CDPR. State vector ``x``: ``[c(3), q(4), v(3), ω(3), λ(m), λ̇(m)]``.

    ``params`` gives the winch and cable constants (see :class:`PrototypeParams`).
    """

    def __init__(self, robot: RobotModel, params: PrototypeParams | None = None):
        self.robot = robot
        self.params = params if params is not None else PrototypeParams()
        p = self.params
        m = robot.num_cables
        self.m = m
        if p.drum_radius <= 0 or p.rotor_inertia <= 0 or p.viscous_friction < 0 or p.torque_limit <= 0:
            raise ConfigError("prototype: drum_radius, rotor_inertia, torque_limit must be > 0, viscous_friction >= 0")
        if p.cable_ea <= 0 or p.cable_specific_damping < 0 or p.dt <= 0:
            raise ConfigError("prototype: cable_ea and dt must be > 0, cable_specific_damping >= 0")
        a = np.asarray(robot.exit_points, dtype=np.float64)
        com = np.asarray(robot.center_of_mass, dtype=np.float64)
        bc = np.asarray(robot.anchor_points, dtype=np.float64) - com     # anchors about the CoM, F_p
        self._com = com
        self._a = a
        self._bc = bc
        # Coefficients of l² and l·l̇ as linear forms in pose features (see _features).
        k_ab = np.einsum("ij,ik->ijk", a, bc).reshape(m, 9)             # a_i b'_iᵀ, row-major
        phi = np.hstack([(np.sum(a * a, 1) + np.sum(bc * bc, 1))[:, None], np.ones((m, 1)), a, bc, k_ab]).T
        # Block-diagonal so that one product gives both l² (first m) and l l̇ (last m).
        self._phi2 = np.zeros((34, 2 * m))
        self._phi2[:17, :m] = phi
        self._phi2[17:, m:] = phi
        # Wrench sums Σ w_i [1, b'_i, a_i, vec(b'_i a_iᵀ)] with w_i = t_i / l_i.
        k_ba = np.einsum("ij,ik->ijk", bc, a).reshape(m, 9)
        self._psi = np.hstack([np.ones((m, 1)), bc, a, k_ba]).copy()
        self._mass = float(robot.mass)
        self._inv_mass = 1.0 / self._mass
        self._weight = self._mass * float(robot.gravity)
        self._inertia = np.asarray(robot.inertia, dtype=np.float64)
        self._inertia_t = tuple(self._inertia.ravel().tolist())
        self._inertia_inv_t = tuple(np.linalg.inv(self._inertia).ravel().tolist())
        rho = p.drum_radius
        self._inv_mr = rho * rho / p.rotor_inertia                     # 1 / (J/ρ²) [1/kg]
        self._br_over_mr = p.viscous_friction / p.rotor_inertia        # (b/ρ²)/(J/ρ²) [1/s]
        self._ea = float(p.cable_ea)
        self._damp = float(p.cable_specific_damping)
        self._stiff_coef = np.array([self._ea, self._damp])
        self.n_state = 13 + 2 * m
        self.x = np.zeros(self.n_state)
        self.x[6] = 1.0
        self.time = 0.0
        self.motor_torque = np.zeros(m)                                 # [N m], reel-in positive
        self._tension = np.zeros(m)
        self._length = np.zeros(m)
        self._theta0 = np.zeros(m)
        self._lambda0 = np.zeros(m)
        # Separate arrays, not rows of one matrix: writing into row views measured ~10 % slower.
        self._k = [np.empty(self.n_state) for _ in range(4)]
        self._xs = np.empty(self.n_state)

    # ------------------------------------------------------------------ state access
    @property
    def pose(self) -> NDArray[np.float64]:
        """Platform pose ``(7,)``: reference point P = c − R c_p, and the unit quaternion."""
        x = self.x
        q = x[3:7] / math.sqrt(float(x[3:7] @ x[3:7]))
        rot = np.array(_quat_to_rot(*q.tolist())).reshape(3, 3)
        out = np.empty(7)
        out[:3] = x[:3] - rot @ self._com
        out[3:] = q
        return out

    @property
    def free_lengths(self) -> NDArray[np.float64]:
        """Unwound free lengths λ [m] (what the winch encoders measure, through θ)."""
        return self.x[13:13 + self.m].copy()

    @property
    def free_length_rates(self) -> NDArray[np.float64]:
        return self.x[13 + self.m:].copy()

    @property
    def drum_angles(self) -> NDArray[np.float64]:
        """Encoder angles θ [rad]: ``θ0 + (λ − λ0)/ρ`` with θ0 = 0 at :meth:`reset`."""
        return self._theta0 + (self.x[13:13 + self.m] - self._lambda0) / self.params.drum_radius

    @property
    def tensions(self) -> NDArray[np.float64]:
        """Cable tensions [N] at the current state."""
        self._derivative(self.x, self._zero_force(), self._k[0])
        return self._tension.copy()

    @property
    def cable_lengths(self) -> NDArray[np.float64]:
        """Geometric lengths l_i [m] at the current state."""
        self._derivative(self.x, self._zero_force(), self._k[0])
        return self._length.copy()

    def _zero_force(self) -> NDArray[np.float64]:
        return np.zeros(self.m)

    def snapshot(self) -> PrototypeState:
        t = self.tensions
        return PrototypeState(time=self.time, pose=self.pose, twist=self.x[7:13].copy(),
                              free_lengths=self.free_lengths, free_length_rates=self.free_length_rates,
                              tensions=t, cable_lengths=self._length.copy())

    # ------------------------------------------------------------------ initialisation
    def reset(self, pose: ArrayLike, tensions: ArrayLike, *, time: float = 0.0) -> None:
        """Put the prototype at rest at ``pose`` with cable tensions ``tensions`` [N].

        The free lengths are pre-stretched, ``λ = l / (1 + t/EA)``, so the cables pull with
        exactly ``tensions``; with a tension distribution that balances the weight (see
        :mod:`.tension`) this is a static equilibrium. The motor torques are set to ``ρ t``.
        """
        p = as_pose_batch(pose)[0]
        t = np.asarray(tensions, dtype=np.float64).reshape(-1)
        if t.shape != (self.m,) or not np.all(np.isfinite(t)) or np.any(t < 0):
            raise CdprError(f"reset: need {self.m} finite non-negative tensions, got {t.tolist()}", code="BAD_TENSIONS")
        lengths = self.robot.cable_lengths(p)[0]
        rot = np.array(_quat_to_rot(*p[3:].tolist())).reshape(3, 3)
        x = np.zeros(self.n_state)
        x[:3] = p[:3] + rot @ self._com
        x[3:7] = p[3:]
        lam = lengths / (1.0 + t / self._ea)
        x[13:13 + self.m] = lam
        self.x = x
        self.time = float(time)
        self._lambda0 = lam.copy()
        self._theta0 = np.zeros(self.m)
        self.motor_torque = t * self.params.drum_radius

    def set_state(self, x: ArrayLike, *, time: float | None = None) -> None:
        x = np.asarray(x, dtype=np.float64)
        if x.shape != (self.n_state,) or not np.all(np.isfinite(x)):
            raise CdprError(f"set_state: need a finite state of size {self.n_state}", code="BAD_STATE")
        self.x = x.copy()
        if time is not None:
            self.time = float(time)

    # ------------------------------------------------------------------ dynamics
    def _derivative(self, x: NDArray[np.float64], motor_force: NDArray[np.float64], out: NDArray[np.float64]) -> None:
        """``out = ẋ`` for state ``x``; ``motor_force`` is ``(τ/ρ) / (J/ρ²)`` [m/s²].

        Also stores the tensions and geometric lengths of ``x`` in ``_tension``/``_length``.
        """
        m = self.m
        cx, cy, cz, qx, qy, qz, qw, vx, vy, vz, wx, wy, wz = x[:13].tolist()
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = _quat_to_rot(qx, qy, qz, qw)
        # Rᵀ c, Rᵀ v
        pcx = r00 * cx + r10 * cy + r20 * cz
        pcy = r01 * cx + r11 * cy + r21 * cz
        pcz = r02 * cx + r12 * cy + r22 * cz
        pvx = r00 * vx + r10 * vy + r20 * vz
        pvy = r01 * vx + r11 * vy + r21 * vz
        pvz = r02 * vx + r12 * vy + r22 * vz
        # R Ω with Ω = skew(ω): column j of RΩ is R (ω × e_j)
        o00 = r01 * wz - r02 * wy; o01 = r02 * wx - r00 * wz; o02 = r00 * wy - r01 * wx
        o10 = r11 * wz - r12 * wy; o11 = r12 * wx - r10 * wz; o12 = r10 * wy - r11 * wx
        o20 = r21 * wz - r22 * wy; o21 = r22 * wx - r20 * wz; o22 = r20 * wy - r21 * wx
        # l² = |a|²+|b'|² + |c|² − 2 a·c + 2 b'·(Rᵀc) − 2 a·R b'
        # l l̇ = c·v − a·v + b'·(Rᵀc × ω + Rᵀv) − a·(RΩ) b'
        feats = np.array((
            1.0, cx * cx + cy * cy + cz * cz, -2.0 * cx, -2.0 * cy, -2.0 * cz,
            2.0 * pcx, 2.0 * pcy, 2.0 * pcz,
            -2.0 * r00, -2.0 * r01, -2.0 * r02, -2.0 * r10, -2.0 * r11, -2.0 * r12, -2.0 * r20, -2.0 * r21, -2.0 * r22,
            0.0, cx * vx + cy * vy + cz * vz, -vx, -vy, -vz,
            pcy * wz - pcz * wy + pvx, pcz * wx - pcx * wz + pvy, pcx * wy - pcy * wx + pvz,
            -o00, -o01, -o02, -o10, -o11, -o12, -o20, -o21, -o22))
        y = feats.dot(self._phi2).reshape(2, m)      # rows: l², l l̇
        length = np.sqrt(y[0], out=self._length)
        y[1] /= length
        y[0] = length
        lam_block = x[13:].reshape(2, m)             # rows: λ, λ̇
        y -= lam_block
        tension = self._stiff_coef.dot(y)            # EA (l − λ) + C (l̇ − λ̇)
        tension /= lam_block[0]
        np.maximum(tension, 0.0, out=tension)
        self._tension = tension
        s, sbx, sby, sbz, sax, say, saz, k00, k01, k02, k10, k11, k12, k20, k21, k22 = \
            (tension / length).dot(self._psi).tolist()
        # Σ w d = s c + R Σw b' − Σ w a ; force on the platform is minus that (+ weight).
        mass = self._mass
        fx = -(s * cx + r00 * sbx + r01 * sby + r02 * sbz - sax)
        fy = -(s * cy + r10 * sbx + r11 * sby + r12 * sbz - say)
        fz = -(s * cz + r20 * sbx + r21 * sby + r22 * sbz - saz) - self._weight
        # Body moment: −(Σw b') × Rᵀc + antisym(Σ w b' aᵀ R)
        n12 = k10 * r02 + k11 * r12 + k12 * r22
        n21 = k20 * r01 + k21 * r11 + k22 * r21
        n20 = k20 * r00 + k21 * r10 + k22 * r20
        n02 = k00 * r02 + k01 * r12 + k02 * r22
        n01 = k00 * r01 + k01 * r11 + k02 * r21
        n10 = k10 * r00 + k11 * r10 + k12 * r20
        mx = -(sby * pcz - sbz * pcy) + (n12 - n21)
        my = -(sbz * pcx - sbx * pcz) + (n20 - n02)
        mz = -(sbx * pcy - sby * pcx) + (n01 - n10)
        i00, i01, i02, i10, i11, i12, i20, i21, i22 = self._inertia_t
        hx = i00 * wx + i01 * wy + i02 * wz
        hy = i10 * wx + i11 * wy + i12 * wz
        hz = i20 * wx + i21 * wy + i22 * wz
        ex = mx - (wy * hz - wz * hy)
        ey = my - (wz * hx - wx * hz)
        ez = mz - (wx * hy - wy * hx)
        j00, j01, j02, j10, j11, j12, j20, j21, j22 = self._inertia_inv_t
        inv_m = self._inv_mass
        out[:13] = (vx, vy, vz,
                    0.5 * (qw * wx + qy * wz - qz * wy),
                    0.5 * (qw * wy + qz * wx - qx * wz),
                    0.5 * (qw * wz + qx * wy - qy * wx),
                    -0.5 * (qx * wx + qy * wy + qz * wz),
                    fx * inv_m, fy * inv_m, fz * inv_m,
                    j00 * ex + j01 * ey + j02 * ez,
                    j10 * ex + j11 * ey + j12 * ez,
                    j20 * ex + j21 * ey + j22 * ez)
        out[13:13 + m] = x[13 + m:]
        # motor_force arrives already divided by the reflected rotor mass (see step)
        lamdd = out[13 + m:]
        np.multiply(tension, self._inv_mr, out=lamdd)
        lamdd -= motor_force
        lamdd -= self._br_over_mr * x[13 + m:]

    def derivative(self, x: ArrayLike | None = None, motor_torque: ArrayLike | None = None) -> NDArray[np.float64]:
        """ẋ at state ``x`` (default: current) under ``motor_torque`` [N m] (default: current)."""
        xv = self.x if x is None else np.asarray(x, dtype=np.float64)
        tau = self.motor_torque if motor_torque is None else np.asarray(motor_torque, dtype=np.float64)
        out = np.empty(self.n_state)
        self._derivative(xv, tau * (self._inv_mr / self.params.drum_radius), out)
        return out

    def step(self, motor_torque: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
        """Advance by one RK4 step ``dt`` under ``motor_torque`` [N m] (held over the step).

        Returns the tensions [N] at the **start** of the step (the stage-1 evaluation), which
        is what a tension sensor sampled at the control instant reads.
        """
        if motor_torque is not None:
            self.motor_torque = motor_torque
        u = self.motor_torque * (self._inv_mr / self.params.drum_radius)
        h = self.params.dt
        x = self.x
        k1, k2, k3, k4 = self._k
        xs = self._xs
        self._derivative(x, u, k1)
        t_start = self._tension
        self._derivative(np.add(x, (0.5 * h) * k1, out=xs), u, k2)
        self._derivative(np.add(x, (0.5 * h) * k2, out=xs), u, k3)
        self._derivative(np.add(x, h * k3, out=xs), u, k4)
        k2 += k3
        k2 *= 2.0
        k1 += k4
        k1 += k2
        x_new = x + (h / 6.0) * k1
        q = x_new[3:7]
        q /= math.sqrt(q.dot(q))              # keep the quaternion on the unit sphere
        self.x = x_new
        self.time += h
        return t_start
