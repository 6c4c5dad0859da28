"""Virtual prototype: 6-DoF platform, m winches and unilateral visco-elastic cables.

Model (by default pulleys are ignored, as in the paper: each cable runs straight from its exit
point A_i to its anchor B_i; the exit point is fixed and the cable between drum and A_i is rigid;
for a robot with exit pulleys see *Pulleys* below):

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

Pulleys: when ``robot.pulleys`` is set (swivelling exit pulleys, :mod:`cdpr_model.pulleys`),
the geometric length the winch pays out is the wrapped one, ``l = ρ_p β + ‖B − C‖``, with the
moving leaving (tangent) point C, and the cable pulls the platform along ``u = (B − C)/‖B − C‖``;
``l̇ = u · Ḃ`` (the arc and the moving tangent point cancel to first order). The pulleys are
massless and frictionless and the wrapped part stretches like the rest of the cable.

Encoders: with ``encoder_model`` (another :class:`RobotModel`, e.g. the planner's model without
pulleys), :meth:`VirtualPrototype.reset` homes the encoders at the reset pose against *that*
model: the state's λ is what the encoder reads, ``λ_enc = l_model / (1 + t/EA)``, and the true
free length is ``λ_enc + δ`` with a constant per-cable offset δ (as a real robot calibrated at
a known pose). Without it δ = 0 and λ is the true free length.

Robots with pulleys or an encoder model use :meth:`VirtualPrototype._stage_general` (plain
numpy on (m, 3) arrays, ~2x the cost of a step); the feature-matrix stage below is the point-exit
path, unchanged.

Integration: classic RK4 at a fixed step ``dt``, motor torques held constant over a step
(zero-order hold, as a digital controller does). Deterministic: no randomness, no adaptive
step. The derivative is written for speed (the simulation must run ≫ real time at 1 kHz; for
m = 8 numpy's per-call overhead, not arithmetic, is the cost): the stage state, the motor
inputs and 26 pose features sit in one feature vector ``F``, and a single ``F · P`` product
with a constant matrix ``P`` gives l², l² + κ l·l̇ (κ = C/EA), the λ terms of the tension
law *and* every linear entry of ẋ. The cable wrench is one (m,) × (m, 16) product; the rest
is scalar Python. The derivative returns ``(dt/2) ẋ`` (the scale is folded into the
constants) so the RK4 stages need no extra multiplications (see ``docs/controller.md``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cdpr_model import RobotModel, as_pose_batch
from cdpr_model.rotations import matrix_entries, rotation_matrix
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


class VirtualPrototype:
    """The simulated CDPR. State vector ``x``: ``[c(3), q(4), v(3), ω(3), λ(m), λ̇(m)]``.

    ``params`` gives the winch and cable constants (see :class:`PrototypeParams`).
    """

    def __init__(self, robot: RobotModel, params: PrototypeParams | None = None, *,
                 encoder_model: RobotModel | None = None):
        self.robot = robot
        if encoder_model is not None and encoder_model.num_cables != robot.num_cables:
            raise ConfigError(f"prototype: the encoder model has {encoder_model.num_cables} cables, "
                              f"the robot {robot.num_cables}")
        self.encoder_model = encoder_model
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
        n = 13 + 2 * m
        self.n_state = n
        self._mass = float(robot.mass)
        self._inertia = np.asarray(robot.inertia, dtype=np.float64)
        if not np.all(np.isfinite(self._inertia)) or np.any(np.linalg.eigvalsh(self._inertia) <= 0):
            raise ConfigError("prototype: the platform inertia must be symmetric positive definite")
        rho = p.drum_radius
        self._inv_mr = rho * rho / p.rotor_inertia                     # 1 / (J/ρ²) [1/kg]
        self._br_over_mr = p.viscous_friction / p.rotor_inertia        # (b/ρ²)/(J/ρ²) [1/s]
        self._ea = float(p.cable_ea)
        self._damp = float(p.cable_specific_damping)
        # _stage returns g = (dt/2) ẋ: every constant that scales an entry of ẋ carries dt/2.
        g = 0.5 * p.dt
        self._half_dt = g
        self._ginv_mass = g / self._mass
        self._ggravity = g * float(robot.gravity)
        self._gquat = 0.5 * g                                          # q̇ = ½ q ⊗ ω
        self._ginertia_inv_t = tuple((g * np.linalg.inv(self._inertia)).ravel().tolist())
        self._inertia_t = tuple(self._inertia.ravel().tolist())
        self._diagonal_inertia = bool(np.all(self._inertia == np.diag(np.diag(self._inertia))))
        self._inertia_diag = tuple(np.diag(self._inertia).tolist())
        self._ginertia_diag_inv = tuple((g / np.diag(self._inertia)).tolist())
        # Feature vector F = [stage state x (n) | τ (m) | 1 | 26 pose features] (see _stage):
        # τ the motor torques [N m]; features |c|², Rᵀc, R (row-major), c·v, Rᵀc × ω + Rᵀv,
        # RΩ (row-major, Ω = skew(ω)). Z = F · P = [l² | l² + κ l l̇ | −λ − κ λ̇ | (dt/2) ẋ],
        # κ = C/EA; the nonlinear entries of ẋ (q̇, v̇, ω̇, the tension in λ̈) are filled in after.
        kap = self._damp / self._ea
        nf = n + m + 1 + 26
        e0, one, d0 = n + m + 1, n + m, 3 * m
        k_ab = np.einsum("ij,ik->ijk", a, bc).reshape(m, 9)             # a_i b'_iᵀ, row-major
        P = np.zeros((nf, 3 * m + n))
        # l² = |a|² + |b'|² + |c|² − 2 a·c + 2 b'·(Rᵀc) − 2 a·R b'
        P[one, :m] = np.sum(a * a, 1) + np.sum(bc * bc, 1)
        P[e0, :m] = 1.0
        P[0:3, :m] = -2.0 * a.T
        P[e0 + 1:e0 + 4, :m] = 2.0 * bc.T
        P[e0 + 4:e0 + 13, :m] = -2.0 * k_ab.T
        # κ l l̇ = κ [c·v − a·v + b'·(Rᵀc × ω + Rᵀv) − a·(RΩ) b']
        P[e0 + 13, m:2 * m] = kap
        P[7:10, m:2 * m] = -kap * a.T
        P[e0 + 14:e0 + 17, m:2 * m] = kap * bc.T
        P[e0 + 17:e0 + 26, m:2 * m] = -kap * k_ab.T
        P[:, m:2 * m] += P[:, :m]        # l² + κ l l̇, so that (l − λ) + κ (l̇ − λ̇) = that / l + block 2
        idx = np.arange(m)
        P[13 + idx, 2 * m + idx] = -1.0
        P[13 + m + idx, 2 * m + idx] = -kap
        # linear entries of (dt/2) ẋ: ċ = v, λ̇ = λ̇, λ̈ = −(ρ/J) τ − (b/J) λ̇ (+ t/(J/ρ²), added later)
        P[7 + np.arange(3), d0 + np.arange(3)] = g
        P[13 + m + idx, d0 + 13 + idx] = g
        P[n + idx, d0 + 13 + m + idx] = -g * self._inv_mr / rho
        P[13 + m + idx, d0 + 13 + m + idx] = -g * self._br_over_mr
        self._PT = np.ascontiguousarray(P.T)                           # PT·F is a little faster than F·P
        self._F = np.zeros(nf)
        self._F[one] = 1.0
        self._F_state = self._F[:n]
        self._F_u = self._F[n:n + m]
        self._F_feat = self._F[e0:]
        self._F_platform = self._F[:13]
        self._F_lambda = self._F[13:13 + m]
        # Wrench sums EA Σ w_i [1, b'_i, a_i, vec(b'_i a_iᵀ)] with w_i = (t_i/EA) / l_i.
        k_ba = np.einsum("ij,ik->ijk", bc, a).reshape(m, 9)
        self._psi = self._ea * np.hstack([np.ones((m, 1)), bc, a, k_ba])
        # Constants as arrays: numpy's array·array path is faster than array·Python-scalar.
        self._gtension = np.full(m, g * self._ea * self._inv_mr)      # (dt/2) t/(J/ρ²) per unit t/EA
        self._ea_m = np.full(m, self._ea)
        self._zero_m = np.zeros(m)
        self._third_n = np.full(n, 1.0 / 3.0)
        self.x = np.zeros(n)
        self.x[6] = 1.0
        self.time = 0.0
        self.motor_torque = np.zeros(m)                                 # [N m], reel-in positive
        self._tension_ea = np.zeros(m)                                  # t/EA of the last stage
        self._length = np.zeros(m)
        self._theta0 = np.zeros(m)
        self._lambda0 = np.zeros(m)
        self._steps_since_normalize = 0
        # Pulleys / encoder offsets: the general stage (an instance attribute shadowing the
        # method, so the point-exit path keeps its plain method lookup).
        self._lambda_offset = np.zeros(m)                               # δ: true λ = state λ + δ
        self._length_offset = np.zeros(m)                               # l_true − l_model at the reset pose
        self.pulleys = robot.pulleys
        if self.pulleys is not None or encoder_model is not None:
            self._gen_bc_t = np.ascontiguousarray(bc.T)                 # (3, m)
            self._gen_neg_a_t = np.ascontiguousarray(-a.T)
            if self.pulleys is not None:
                self._gen_axes_t = np.ascontiguousarray(np.asarray(self.pulleys.axes, dtype=np.float64).T)
                self._gen_rho = np.asarray(self.pulleys.radii, dtype=np.float64).copy()
            self._gen_skew = np.zeros((3, 4))
            self._gen_rb1 = np.ones((4, m))
            self._gen_kappa = np.full(m, kap)
            self._gen_gtau = np.full(m, g * self._inv_mr / rho)           # (dt/2) τ / (J/ρ)
            self._gen_gfric = np.full(m, g * self._br_over_mr)
            self._stage = self._stage_general  # type: ignore[method-assign]  # the general-m derivative in its place

    # ------------------------------------------------------------------ state access
    @property
    def pose(self) -> NDArray[np.float64]:
        """Platform pose ``(7,)``: reference point P = c − R c_p, and the unit quaternion."""
        return self.pose_of(self.x)

    def pose_of(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """:attr:`pose` of the state ``x`` (the same arithmetic, e.g. for states recorded by the compiled step)."""
        q = x[3:7] / math.sqrt(float(x[3:7] @ x[3:7]))
        rot = rotation_matrix(q)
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
        self._evaluate(self.x)
        return self._tension_ea * self._ea_m

    @property
    def cable_lengths(self) -> NDArray[np.float64]:
        """Geometric lengths l_i [m] at the current state (with pulleys: including the wrapped arc)."""
        self._evaluate(self.x)
        return self._length.copy()

    @property
    def measured_cable_lengths(self) -> NDArray[np.float64]:
        """The geometric lengths as the homed controller sees them: ``l − (l₀ − l₀_model)``, the
        offset taken at the last :meth:`reset` pose against ``encoder_model`` (= :attr:`cable_lengths`
        without one)."""
        return self.cable_lengths - self._length_offset

    @property
    def encoder_offsets(self) -> NDArray[np.float64]:
        """δ [m]: true free length minus encoder reading, per cable (zero without ``encoder_model``)."""
        return self._lambda_offset.copy()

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
        rot = rotation_matrix(p[3:])
        x = np.zeros(self.n_state)
        x[:3] = p[:3] + rot @ self._com
        x[3:7] = p[3:]
        lam = lengths / (1.0 + t / self._ea)
        if self.encoder_model is not None:
            # Home the encoders here against the encoder model: they read its free lengths.
            model_lengths = self.encoder_model.cable_lengths(p)[0]
            enc = model_lengths / (1.0 + t / self._ea)
            self._lambda_offset = lam - enc
            self._length_offset = lengths - model_lengths
            lam = enc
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
    def _stage(self) -> NDArray[np.float64]:
        """``(dt/2) ẋ`` of the stage state in ``F[:n]`` under the inputs in ``F[n:n+m]``.

        Returns a view of a fresh array. Also leaves ``t/EA`` and the geometric lengths of the
        stage state in ``_tension_ea`` / ``_length``.
        """
        m = self.m
        cx, cy, cz, qx, qy, qz, qw, vx, vy, vz, wx, wy, wz = self._F_platform.tolist()
        # Rotation of the (not necessarily unit: RK4 drifts) stage quaternion, normalized first.
        k = 1.0 / math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = matrix_entries(qx * k, qy * k, qz * k, qw * k)
        pcx = r00 * cx + r10 * cy + r20 * cz                              # Rᵀ c
        pcy = r01 * cx + r11 * cy + r21 * cz
        pcz = r02 * cx + r12 * cy + r22 * cz
        self._F_feat[:] = (
            cx * cx + cy * cy + cz * cz, pcx, pcy, pcz, r00, r01, r02, r10, r11, r12, r20, r21, r22,
            cx * vx + cy * vy + cz * vz,
            pcy * wz - pcz * wy + r00 * vx + r10 * vy + r20 * vz,     # Rᵀc × ω + Rᵀv
            pcz * wx - pcx * wz + r01 * vx + r11 * vy + r21 * vz,
            pcx * wy - pcy * wx + r02 * vx + r12 * vy + r22 * vz,
            r01 * wz - r02 * wy, r02 * wx - r00 * wz, r00 * wy - r01 * wx,   # R Ω: column j is R (ω × e_j)
            r11 * wz - r12 * wy, r12 * wx - r10 * wz, r10 * wy - r11 * wx,
            r21 * wz - r22 * wy, r22 * wx - r20 * wz, r20 * wy - r21 * wx)
        z = self._PT.dot(self._F)
        length = np.sqrt(z[:m])
        tn = z[m:2 * m] / length                    # l + κ l̇
        tn += z[2 * m:3 * m]                        # (l − λ) + κ (l̇ − λ̇)
        np.maximum(tn, self._zero_m, out=tn)        # a cable cannot push
        tn /= self._F_lambda                        # t / EA
        self._length = length
        self._tension_ea = tn
        s, sbx, sby, sbz, sax, say, saz, k00, k01, k02, k10, k11, k12, k20, k21, k22 = \
            (tn / length).dot(self._psi).tolist()
        # Σ t_i u_i = s c + R Σw b' − Σ w a ; the force on the platform is minus that (+ weight).
        gm = self._ginv_mass
        fx = -(s * cx + r00 * sbx + r01 * sby + r02 * sbz - sax) * gm
        fy = -(s * cy + r10 * sbx + r11 * sby + r12 * sbz - say) * gm
        fz = -(s * cz + r20 * sbx + r21 * sby + r22 * sbz - saz) * gm - self._ggravity
        # Body moment: −(Σw b') × Rᵀc + antisym(Σ w b' aᵀ R)
        mx = (sbz * pcy - sby * pcz) + (k10 * r02 + k11 * r12 + k12 * r22) - (k20 * r01 + k21 * r11 + k22 * r21)
        my = (sbx * pcz - sbz * pcx) + (k20 * r00 + k21 * r10 + k22 * r20) - (k00 * r02 + k01 * r12 + k02 * r22)
        mz = (sby * pcx - sbx * pcy) + (k00 * r01 + k01 * r11 + k02 * r21) - (k10 * r00 + k11 * r10 + k12 * r20)
        if self._diagonal_inertia:
            i0, i1, i2 = self._inertia_diag
            j0, j1, j2 = self._ginertia_diag_inv
            hx, hy, hz = i0 * wx, i1 * wy, i2 * wz
            ax = (mx - (wy * hz - wz * hy)) * j0
            ay = (my - (wz * hx - wx * hz)) * j1
            az = (mz - (wx * hy - wy * hx)) * j2
        else:
            i00, i01, i02, i10, i11, i12, i20, i21, i22 = self._inertia_t
            hx = i00 * wx + i01 * wy + i02 * wz
            hy = i10 * wx + i11 * wy + i12 * wz
            hz = i20 * wx + i21 * wy + i22 * wz
            ex = mx - (wy * hz - wz * hy)
            ey = my - (wz * hx - wx * hz)
            ez = mz - (wx * hy - wy * hx)
            j00, j01, j02, j10, j11, j12, j20, j21, j22 = self._ginertia_inv_t
            ax = j00 * ex + j01 * ey + j02 * ez
            ay = j10 * ex + j11 * ey + j12 * ez
            az = j20 * ex + j21 * ey + j22 * ez
        gq = self._gquat
        d = 3 * m
        z[d + 3:d + 13] = (gq * (qw * wx + qy * wz - qz * wy), gq * (qw * wy + qz * wx - qx * wz),
                           gq * (qw * wz + qx * wy - qy * wx), -gq * (qx * wx + qy * wy + qz * wz),
                           fx, fy, fz, ax, ay, az)
        lam_dd = z[d + 13 + m:]                     # not `z[...] += ...`: that writes the slice back again
        lam_dd += tn * self._gtension
        return z[d:]

    def _stage_general(self) -> NDArray[np.float64]:
        """:meth:`_stage` for exit pulleys and/or encoder offsets, in plain numpy on (3, m)
        arrays (same state, inputs, outputs and side effects)."""
        m = self.m
        xs = self._F_state
        cx, cy, cz, qx, qy, qz, qw, vx, vy, vz, wx, wy, wz = self._F_platform.tolist()
        k = 1.0 / math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = ent = matrix_entries(qx * k, qy * k, qz * k, qw * k)
        rot = np.array(ent).reshape(3, 3)
        rb = rot.dot(self._gen_bc_t)                                   # R b' (3, m), about the CoM
        ox = r00 * wx + r01 * wy + r02 * wz                            # R ω (ω in F_p)
        oy = r10 * wx + r11 * wy + r12 * wz
        oz = r20 * wx + r21 * wy + r22 * wz
        # Ḃ = v + (R ω) × R b' as one product [skew(R ω) | v] · [R b'; 1]
        sk = self._gen_skew
        sk[0, 1], sk[0, 2], sk[0, 3] = -oz, oy, vx
        sk[1, 0], sk[1, 2], sk[1, 3] = oz, -ox, vy
        sk[2, 0], sk[2, 1], sk[2, 3] = -oy, ox, vz
        rb1 = self._gen_rb1
        rb1[:3] = rb
        vb = sk.dot(rb1)
        rel = rb + self._gen_c_minus_a(cx, cy, cz)                    # A (or D) → B, (3, m)
        if self.pulleys is None:
            length = np.sqrt((rel * rel).sum(axis=0))
            u = rel / length
        else:
            et, rho = self._gen_axes_t, self._gen_rho
            along = (rel * et).sum(axis=0)
            perp = rel - along * et
            dist = np.sqrt((perp * perp).sum(axis=0))
            bx = dist - rho                                            # B in the pulley plane, origin M
            d2 = bx * bx + along * along
            phi = np.arctan2(along, bx) + np.arccos(rho / np.sqrt(d2))
            span = np.sqrt(d2 - rho * rho)
            # B − C = rel − ρ ((1 + cos φ) w + sin φ e), w = perp / dist
            vec = rel - (rho * (1.0 + np.cos(phi)) / dist) * perp - (rho * np.sin(phi)) * et
            u = vec / span
            length = rho * (math.pi - phi) + span
        ldot = (u * vb).sum(axis=0)
        lam = xs[13:13 + m] + self._lambda_offset
        lamd = xs[13 + m:]
        tn = (length - lam + self._gen_kappa * (ldot - lamd)) / lam
        np.maximum(tn, self._zero_m, out=tn)                          # t / EA, a cable cannot push
        self._length = length
        self._tension_ea = tn
        tu = u * (tn * self._ea_m)                                     # t_i u_i (3, m)
        fx, fy, fz = (-tu.sum(axis=1)).tolist()                        # force on the platform, F_b
        # moment about the CoM, F_b: −Σ R b'_i × t_i u_i from K = Σ R b'_i (t_i u_i)ᵀ, then into F_p
        k00, k01, k02, k10, k11, k12, k20, k21, k22 = rb.dot(tu.T).ravel().tolist()
        mwx, mwy, mwz = k21 - k12, k02 - k20, k10 - k01
        mx = r00 * mwx + r10 * mwy + r20 * mwz
        my = r01 * mwx + r11 * mwy + r21 * mwz
        mz = r02 * mwx + r12 * mwy + r22 * mwz
        i00, i01, i02, i10, i11, i12, i20, i21, i22 = self._inertia_t
        hx = i00 * wx + i01 * wy + i02 * wz
        hy = i10 * wx + i11 * wy + i12 * wz
        hz = i20 * wx + i21 * wy + i22 * wz
        ex = mx - (wy * hz - wz * hy)
        ey = my - (wz * hx - wx * hz)
        ez = mz - (wx * hy - wy * hx)
        j00, j01, j02, j10, j11, j12, j20, j21, j22 = self._ginertia_inv_t
        gq, gm = self._gquat, self._ginv_mass
        g = self._half_dt
        out = np.empty(self.n_state)
        out[:13] = (g * vx, g * vy, g * vz,
                    gq * (qw * wx + qy * wz - qz * wy), gq * (qw * wy + qz * wx - qx * wz),
                    gq * (qw * wz + qx * wy - qy * wx), -gq * (qx * wx + qy * wy + qz * wz),
                    fx * gm, fy * gm, fz * gm - self._ggravity,
                    j00 * ex + j01 * ey + j02 * ez, j10 * ex + j11 * ey + j12 * ez, j20 * ex + j21 * ey + j22 * ez)
        out[13:13 + m] = lamd * g
        out[13 + m:] = tn * self._gtension - self._F_u * self._gen_gtau - lamd * self._gen_gfric
        return out

    def _gen_c_minus_a(self, cx: float, cy: float, cz: float) -> NDArray[np.float64]:
        """c − A as a (3, m) array (A the exit points, or the pulleys' entry points D)."""
        out = self._gen_neg_a_t.copy()
        out[0] += cx
        out[1] += cy
        out[2] += cz
        return out

    def _evaluate(self, x: NDArray[np.float64], motor_torque: NDArray[np.float64] | None = None
                  ) -> NDArray[np.float64]:
        """``(dt/2) ẋ`` at ``x`` (default inputs: the current torques)."""
        self._F_u[:] = self.motor_torque if motor_torque is None else motor_torque
        self._F_state[:] = x
        return self._stage()

    def derivative(self, x: ArrayLike | None = None, motor_torque: ArrayLike | None = None) -> NDArray[np.float64]:
        """ẋ at state ``x`` (default: current) under ``motor_torque`` [N m] (default: current)."""
        xv = self.x if x is None else np.asarray(x, dtype=np.float64)
        tau = self.motor_torque if motor_torque is None else np.asarray(motor_torque, dtype=np.float64)
        if xv.shape != (self.n_state,) or tau.shape != (self.m,):
            raise CdprError(f"derivative: need a state of size {self.n_state} and {self.m} torques", code="BAD_STATE")
        return self._evaluate(xv, tau) / self._half_dt

    def step(self, motor_torque: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
        """Advance by one RK4 step ``dt`` under ``motor_torque`` [N m] (held over the step).

        Returns the tensions [N] at the **start** of the step (the stage-1 evaluation), which
        is what a tension sensor sampled at the control instant reads.
        """
        if motor_torque is not None:
            self.motor_torque = motor_torque
        self._F_u[:] = self.motor_torque
        x = self.x
        xs = self._F_state
        stage = self._stage
        # With g_i = (dt/2) k_i: x2 = x + g1, x3 = x + g2, x4 = x + 2 g3,
        # x_new = x + (g1 + 2 g2 + 2 g3 + g4) / 3.
        xs[:] = x
        g1 = stage()
        t_start = self._tension_ea * self._ea_m
        np.add(x, g1, out=xs)
        g2 = stage()
        np.add(x, g2, out=xs)
        g3 = stage()
        np.add(x, g3, out=xs)
        xs += g3
        g4 = stage()
        g2 += g3
        g1 += g4
        g1 += g2
        g1 += g2
        x_new = x + g1 * self._third_n
        # Keep the quaternion on the unit sphere. RK4 shrinks |q| by ~(|ω| dt/2)⁶/144 per step
        # and R is computed for any |q|, so doing it every 64 steps is plenty (and cheaper).
        self._steps_since_normalize += 1
        if self._steps_since_normalize >= 64:
            q = x_new[3:7]
            q /= math.sqrt(q.dot(q))
            self._steps_since_normalize = 0
        self.x = x_new
        self.time += self.params.dt
        return t_start
