"""Per-cable PID on the cable-length error, acting on the winch motor torques.

Sign conventions follow :mod:`.prototype`: the error is ``e = λ_ref − λ_measured`` [m]
(positive: too little cable paid out) and the torque is positive when it reels in, so the
feedback *subtracts* the PID action from the feed-forward torque:

    τ = sat( τ_ff − (kp e + ki ∫e dt + kd ė) ),   |τ| <= τ_max

Anti-windup by conditional integration (clamping): where the output is saturated and the
error would drive it further into saturation, the integrator is not updated.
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
        self.m = int(num_cables)
        self.dt = float(dt)
        self.torque_limit = float(torque_limit)
        self.integral = np.zeros(self.m)          # ∫e dt [m s]
        self.saturated = np.zeros(self.m, dtype=bool)
        self._any_saturated = False
        self._kp, self._ki, self._kd = float(gains.kp), float(gains.ki), float(gains.kd)

    def reset(self) -> None:
        self.integral = np.zeros(self.m)
        self.saturated = np.zeros(self.m, dtype=bool)
        self._any_saturated = False

    def update(self, error: NDArray[np.float64], error_rate: NDArray[np.float64],
               feedforward: NDArray[np.float64]) -> NDArray[np.float64]:
        """One control step: errors [m], error rates [m/s], feed-forward torques [N m] -> torques [N m]."""
        integral = self.integral + error * self.dt
        raw = feedforward - self._kp * error
        raw -= self._kd * error_rate
        raw -= self._ki * integral
        lim = self.torque_limit
        rl = raw.tolist()
        if max(rl) <= lim and min(rl) >= -lim:       # the common case, without array ops
            self.integral = integral
            if self._any_saturated:
                self.saturated[:] = False
                self._any_saturated = False
            return raw
        tau = np.clip(raw, -lim, lim)
        sat = raw != tau
        # Integrating e > 0 lowers τ: keep it only if that leaves the saturation.
        winding_up = sat & (((raw > lim) & (error < 0)) | ((raw < -lim) & (error > 0)))
        self.integral = np.where(winding_up, self.integral, integral)
        self.saturated = sat
        self._any_saturated = True
        return tau
