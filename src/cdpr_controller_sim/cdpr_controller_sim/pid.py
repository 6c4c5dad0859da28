"""Per-cable PID on the cable-length error, acting on the winch motor torques.

Sign conventions follow :mod:`.prototype`: the error is ``e = λ_ref − λ_measured`` [m]
(positive: too little cable paid out) and the torque is positive when it reels in, so the
feedback *subtracts* the PID action from the feed-forward torque:

    τ = sat( τ_ff − (kp e + ki ∫e dt + kd ė) ),   |τ| <= τ_max

Anti-windup by conditional integration (clamping): where the output is saturated and the
error would drive it further into saturation, the integrator is not updated.

Implementation: the law is linear in ``[τ_ff, λ_ref, λ̇_ref, λ, λ̇, ∫e]`` until the
saturation, so one product with a constant matrix gives the raw torque and the error, each
with its negative (max |·| then needs no abs pass), and the updated integral. For m = 8 this is much
cheaper than a chain of small numpy operations (the loop runs at 1 kHz).
"""
from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from cdpr_model.errors import ConfigError

from .config import PidGains


class CablePid:
    """Vectorized PID for ``m`` cables, fixed sample time ``dt`` [s], torque limit [N m]."""

    def __init__(self, gains: PidGains, num_cables: int, dt: float, torque_limit: float):
        if dt <= 0 or torque_limit <= 0 or num_cables < 1:
            raise ConfigError("CablePid: dt, torque_limit and num_cables must be positive")
        self.gains = gains
        m = self.m = int(num_cables)
        self.dt = float(dt)
        self.torque_limit = float(torque_limit)
        kp, ki, kd = float(gains.kp), float(gains.ki), float(gains.kd)
        # B = [τ_ff | λ_ref | λ̇_ref | λ | λ̇ | ∫e] (6m)
        #   ->  Y = B·G = [τ_raw | −τ_raw | e | −e | ∫e + e dt] (5m), with
        # τ_raw = τ_ff − kp e − kd ė − ki (∫e + e dt) = τ_ff − (kp + ki dt) e − kd ė − ki ∫e.
        eye = np.eye(m)
        g = np.zeros((6 * m, 5 * m))
        raw = {0: 1.0, 1: -(kp + ki * self.dt), 2: -kd, 3: kp + ki * self.dt, 4: kd, 5: -ki}
        blocks = {(i, 0): c for i, c in raw.items()} | {(i, 1): -c for i, c in raw.items()} | {
            (1, 2): 1.0, (3, 2): -1.0,
            (1, 3): -1.0, (3, 3): 1.0,
            (5, 4): 1.0, (1, 4): self.dt, (3, 4): -self.dt,
        }  # (input block, output block): coefficient
        for (i, o), c in blocks.items():
            g[i * m:(i + 1) * m, o * m:(o + 1) * m] = c * eye
        self._gt = np.ascontiguousarray(g.T)
        self._b = np.zeros(6 * m)
        self._b_reference = self._b[:3 * m]
        self._b_measured = self._b[3 * m:5 * m]
        self._b_integral = self._b[5 * m:]
        self._zeros2 = np.zeros(2 * m)
        self.saturated = np.zeros(m, dtype=bool)
        self._any_saturated = False

    @property
    def integral(self) -> NDArray[np.float64]:
        """∫e dt per cable [m s] (a copy)."""
        return self._b_integral.copy()

    def reset(self) -> None:
        self._b_integral[:] = 0.0
        self.saturated = np.zeros(self.m, dtype=bool)
        self._any_saturated = False

    def command(self, reference: NDArray[np.float64], measured: NDArray[np.float64]
                ) -> tuple[NDArray[np.float64], NDArray[np.float64], float]:
        """One control step from ``reference = [τ_ff (m) N m, λ_ref (m) m, λ̇_ref (m) m/s]`` and
        ``measured = [λ (m) m, λ̇ (m) m/s]``. Returns the torques [N m], the errors
        ``e = λ_ref − λ`` [m] and ``max |e|`` [m]."""
        m = self.m
        self._b_reference[:] = reference
        self._b_measured[:] = measured
        y = self._gt.dot(self._b)
        yl = y.tolist()
        emax = max(yl[2 * m:4 * m])
        raw = y[:m]
        lim = self.torque_limit
        if max(yl[:2 * m]) <= lim:                   # the common case, without array ops
            self._b_integral[:] = y[4 * m:]
            if self._any_saturated:
                self.saturated[:] = False
                self._any_saturated = False
            return raw, y[2 * m:3 * m], emax
        error = y[2 * m:3 * m]
        tau = np.clip(raw, -lim, lim)
        sat = raw != tau
        # Integrating e > 0 lowers τ: keep it only if that leaves the saturation.
        winding_up = sat & (((raw > lim) & (error < 0)) | ((raw < -lim) & (error > 0)))
        self._b_integral[:] = np.where(winding_up, self._b_integral, y[4 * m:])
        self.saturated = sat
        self._any_saturated = True
        return tau, error, emax

    def update(self, error: NDArray[np.float64], error_rate: NDArray[np.float64],
               feedforward: NDArray[np.float64]) -> NDArray[np.float64]:
        """One control step: errors [m], error rates [m/s], feed-forward torques [N m] -> torques [N m]."""
        ref = np.concatenate([np.asarray(feedforward, dtype=np.float64), np.asarray(error, dtype=np.float64),
                              np.asarray(error_rate, dtype=np.float64)])
        return self.command(ref, self._zeros2)[0]
