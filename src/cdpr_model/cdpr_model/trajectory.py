"""The cable-length trajectory type shared by the planner (producer) and the controller (consumer).

It lives in ``cdpr_model`` because dependencies point one way (planner → model,
controller_sim → model): neither of the two may import the other.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray


@dataclass(frozen=True, eq=False)
class CableTrajectory:
    """Cable-length trajectory with joints ``cable_1..cable_m``.

    ``times (T,)`` [s], increasing (the planner's start at 0); ``positions (T, m)`` cable
    lengths [m]; ``velocities (T, m)`` [m/s]; ``accelerations (T, m)`` [m/s²];
    ``poses (T, 7)`` platform poses at those times (x y z qx qy qz qw); ``joint_names``;
    ``efforts (T, m)`` the planned cable tensions [N] (``JointTrajectory.points[].effort``), or
    ``None`` when the producer planned none (the controller then distributes its own).
    """

    times: NDArray[np.float64]
    positions: NDArray[np.float64]
    velocities: NDArray[np.float64]
    accelerations: NDArray[np.float64]
    poses: NDArray[np.float64]
    joint_names: list[str] = field(default_factory=list)
    efforts: NDArray[np.float64] | None = None

    @property
    def duration(self) -> float:
        """Time from the first to the last sample [s]."""
        return float(self.times[-1] - self.times[0]) if len(self.times) else 0.0
