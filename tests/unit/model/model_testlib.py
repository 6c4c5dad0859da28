"""Helpers of the model tests (imported by name; conftest puts this folder on sys.path):
random robots and poses, and the Qhull oracle of γC."""
from __future__ import annotations

import itertools

import numpy as np
from scipy.spatial import ConvexHull

from cdpr_model import RobotModel


def random_robot(rng: np.random.Generator, m: int, *, mass: float | None = None) -> RobotModel:
    """A random suspended robot with m cables in a 3 × 3 × 2.5 m frame.

    Exit points: near the four top corners, jittered by up to 0.4 m (plus, for m > 8, at random
    points of the top rim); anchors: random points of a 0.3 × 0.3 × 0.2 m platform. Random
    enough to break every symmetry while keeping a wrench-feasible core, so random poses give
    both feasible and infeasible cases."""
    corners = np.array([[0, 0, 2.5], [3, 0, 2.5], [3, 3, 2.5], [0, 3, 2.5]], dtype=float)
    exits = corners[np.arange(m) % 4] + rng.uniform(-0.4, 0.4, (m, 3)) * [1, 1, 0.5]
    exits = np.clip(exits, [0, 0, 0], [3, 3, 2.5])
    anchors = rng.uniform(-1.0, 1.0, (m, 3)) * [0.15, 0.15, 0.1]
    return RobotModel.from_dict({
        "name": f"random_{m}",
        "frame": {"min": [0, 0, 0], "max": [3.0, 3.0, 2.5]},
        "exit_points": exits.tolist(),
        "anchor_points": anchors.tolist(),
        "platform": {"size": [0.3, 0.3, 0.2], "mass": float(mass if mass is not None else rng.uniform(2, 12)),
                     "center_of_mass": [0.0, 0.0, 0.0]},
        "tension": {"min": float(rng.uniform(0, 5)), "max": float(rng.uniform(40, 120))},
    })


def perturbed_default(rng: np.random.Generator, m: int, jitter: float = 0.1) -> RobotModel:
    """The default 8-cable layout with exit points and anchors jittered (up to ``jitter`` m and
    ``jitter``/4 m); m = 7 drops a cable, m = 9 adds one from the middle of a top edge."""
    base = RobotModel.default()
    exits, anchors = base.exit_points.copy(), base.anchor_points.copy()
    if m == 7:
        exits, anchors = exits[:7], anchors[:7]
    elif m == 9:
        exits = np.vstack([exits, [1.8, 4.24, 2.76]])
        anchors = np.vstack([anchors, [0.0, 0.14, 0.10]])
    exits = exits + rng.uniform(-jitter, jitter, exits.shape) * [1, 1, 0.2]
    anchors = anchors + rng.uniform(-jitter, jitter, anchors.shape) / 4
    return RobotModel.from_dict({
        "name": f"perturbed_{m}",
        "frame": {"min": base.frame_min.tolist(), "max": base.frame_max.tolist()},
        "exit_points": exits.tolist(),
        "anchor_points": anchors.tolist(),
        "platform": {"size": base.platform_size.tolist(), "mass": base.mass},
        "tension": {"min": base.t_min, "max": base.t_max},
    })


def random_poses(rng: np.random.Generator, n: int, lo, hi, max_tilt: float = 0.6) -> np.ndarray:
    """Uniform positions in [lo, hi] and rotations of random axis and angle up to ``max_tilt`` rad."""
    pos = rng.uniform(lo, hi, (n, 3))
    axis = rng.normal(size=(n, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    ang = rng.uniform(0, max_tilt, n)
    q = np.column_stack([axis * np.sin(ang / 2)[:, None], np.cos(ang / 2)])
    return np.column_stack([pos, q])


def qhull_capacity(W: np.ndarray, tasks: np.ndarray, t_min: float, t_max: float) -> float:
    """Oracle: min signed distance of the task wrenches to the facets of conv{W t : t ∈ {t_min, t_max}^m}."""
    m = W.shape[1]
    corners = np.array(list(itertools.product((t_min, t_max), repeat=m)))
    hull = ConvexHull(corners @ W.T)
    eq = hull.equations                        # unit outward normals: a·x + b <= 0 inside
    d = W.shape[0]                             # 6 (full) or 4 (task space)
    s = -(np.atleast_2d(tasks) @ eq[:, :d].T + eq[:, d])     # (k, F)
    return float(s.min())


def library_poses(robot, rng: np.random.Generator, n: int, max_angle: float = 0.3) -> np.ndarray:
    """Poses in the lower-middle part of a robot's frame, small rotations about random axes
    (the CASPR comparisons: tests/unit/model/test_caspr.py, scripts/check_caspr.py)."""
    lo, hi = robot.frame_min, robot.frame_max
    c, h = 0.5 * (lo + hi), 0.5 * (hi - lo)
    pos = np.column_stack([c[0] + rng.uniform(-0.6, 0.6, n) * h[0], c[1] + rng.uniform(-0.6, 0.6, n) * h[1],
                           lo[2] + rng.uniform(0.2, 0.6, n) * (hi[2] - lo[2])])
    axis = rng.normal(size=(n, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    th = rng.uniform(-max_angle, max_angle, n)
    return np.hstack([pos, axis * np.sin(th / 2)[:, None], np.cos(th / 2)[:, None]])
