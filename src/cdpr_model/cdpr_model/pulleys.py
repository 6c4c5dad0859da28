"""Swivelling exit pulleys: where a cable leaves the frame and how long it is.

Each cable i reaches its exit pulley along a fixed line: it enters the pulley at the fixed
point D_i travelling along the unit vector e_i (the pulley's swivel axis; CASPR's
``fixed_location`` and ``cable_entry_vector``). The pulley (radius ρ_i) swivels about that
axis so that its plane contains the anchor B_i; its centre is M_i = D_i + ρ_i w_i, with w_i
the unit component of B_i − D_i perpendicular to e_i. The cable wraps the pulley from D_i over
the side it travels to, by the angle β_i, and leaves it at the tangent point C_i straight
towards B_i. With, in the pulley plane (x along w_i, z along e_i, origin M_i), B_i at distance
d from M_i and polar angle α:

    φ_C = α + arccos(ρ/d),   β = π − φ_C,   l_i = ρ β + sqrt(d² − ρ²),

(the standard formulation, e.g. A. Pott, *Cable-Driven Parallel Robots: Theory and
Application*, Springer 2018, §7). The cable direction at the platform is
u_i = (B_i − C_i)/‖B_i − C_i‖, and the known result that l̇_i = u_i·(v + ω × R b_i) (the arc
and the moving tangent point cancel to first order) keeps W = [u; (R b × u)/r] with the
*moving* exit point C_i — checked by finite differences in the tests.

Degenerate poses (B_i on the swivel axis, or within a pulley radius of the centre) raise
:class:`cdpr_model.errors.CdprError` (code ``SINGULAR_POSE``).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import CdprError

Array = NDArray[np.float64]

#: Smallest distance [m] of an anchor from a swivel axis (the pulley plane is undefined there).
MIN_AXIS_DISTANCE = 1e-9


@dataclass(frozen=True)
class PulleyGeometry:
    """Per pose and cable: leaving points C ``(N, m, 3)``, cable vectors C → B ``(N, m, 3)``,
    their norms (free spans) ``(N, m)``, wrap angles β ``(N, m)`` [rad] and total lengths
    l = ρ β + span ``(N, m)`` [m]."""

    leave_points: Array
    vectors: Array
    spans: Array
    wraps: Array
    lengths: Array


@dataclass(frozen=True)
class Pulleys:
    """Exit pulleys of m cables: entry points D ``(m, 3)``, unit entry directions e ``(m, 3)``
    (direction of travel of the cable into the pulley) and radii ρ ``(m,)`` [m]."""

    entry_points: Array
    axes: Array
    radii: Array

    @classmethod
    def build(cls, entry_points: ArrayLike, axes: ArrayLike, radii: ArrayLike) -> "Pulleys":
        d = np.asarray(entry_points, dtype=np.float64)
        m = d.shape[0]
        e = np.broadcast_to(np.asarray(axes, dtype=np.float64), (m, 3)).copy()
        norms = np.linalg.norm(e, axis=1)
        if not np.all(np.isfinite(norms)) or np.any(norms < 1e-12):
            raise CdprError("pulley axes must be finite non-zero vectors", code="BAD_CONFIG")
        e /= norms[:, None]
        rho = np.broadcast_to(np.asarray(radii, dtype=np.float64), (m,)).copy()
        if not np.all(np.isfinite(rho)) or np.any(rho <= 0):
            raise CdprError(f"pulley radii must be positive and finite, got {rho.tolist()}", code="BAD_CONFIG")
        for arr in (d, e, rho):
            arr.flags.writeable = False
        return cls(d, e, rho)

    def geometry(self, anchors: ArrayLike) -> PulleyGeometry:
        """Pulley geometry for anchor positions B ``(N, m, 3)`` in F_b."""
        b = np.asarray(anchors, dtype=np.float64)
        rel = b - self.entry_points                                   # D → B
        along = np.einsum("nmk,mk->nm", rel, self.axes)
        perp = rel - along[..., None] * self.axes
        dist = np.linalg.norm(perp, axis=-1)
        if not dist.min() > MIN_AXIS_DISTANCE:
            n, i = np.argwhere(~(dist > MIN_AXIS_DISTANCE))[0]
            raise CdprError(f"pose {int(n)}: anchor B_{int(i) + 1} is on the swivel axis of pulley {int(i) + 1}",
                            code="SINGULAR_POSE")
        w = perp / dist[..., None]
        rho = self.radii
        bx = dist - rho                                               # B in the pulley plane, origin M
        bz = along
        d = np.hypot(bx, bz)
        if not (d > rho).all():
            n, i = np.argwhere(~(d > rho))[0]
            raise CdprError(f"pose {int(n)}: anchor B_{int(i) + 1} is inside pulley {int(i) + 1}",
                            code="SINGULAR_POSE")
        phi = np.arctan2(bz, bx) + np.arccos(rho / d)
        wrap = np.pi - phi
        span = np.sqrt(d * d - rho * rho)
        centre = self.entry_points + rho[:, None] * w
        leave = centre + rho[:, None] * (np.cos(phi)[..., None] * w + np.sin(phi)[..., None] * self.axes)
        return PulleyGeometry(leave, b - leave, span, wrap, rho * wrap + span)
