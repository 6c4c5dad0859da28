"""Fakes for the planner tests: an analytic sphere obstacle and analytic margin fields.

They are independent oracles: the collision test is the exact point/segment-to-sphere distance,
the margin field a closed-form function of the position, so a test can re-check a planned path
without any planner code.
"""
from __future__ import annotations

import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from cdpr_model import RobotModel

sys.path.insert(0, str(Path(__file__).resolve().parent))     # `import path_recheck` (importlib mode)

START = np.array([1.8, 0.4, 0.1, 0.0, 0.0, 0.0, 1.0])
GOAL = np.array([1.8, 3.6, 0.1, 0.0, 0.0, 0.0, 1.0])


class SphereWorld:
    """A sphere obstacle the platform centre must keep ``clearance`` away from."""

    def __init__(self, centre=(1.8, 2.0, 0.3), radius=0.5, clearance=0.2, x_sign=1.0,
                 infeasible_box=None):
        self.centre = np.asarray(centre, dtype=float)
        self.limit = radius + clearance
        self.x_sign = x_sign
        self.infeasible_box = infeasible_box     # (lo, hi) where γC < 0
        self.state_calls = 0
        self.motion_calls = 0

    # --- collision oracle
    def distance_to_segment(self, a, b):
        a, b = np.asarray(a, float)[..., :3], np.asarray(b, float)[..., :3]
        d = b - a
        dd = np.maximum(np.sum(d * d, axis=-1), 1e-18)
        t = np.clip(np.sum((self.centre - a) * d, axis=-1) / dd, 0.0, 1.0)
        return np.linalg.norm(a + t[..., None] * d - self.centre, axis=-1)

    def state_valid(self, poses):
        self.state_calls += 1
        p = np.atleast_2d(poses)
        return np.linalg.norm(p[:, :3] - self.centre, axis=1) > self.limit

    def motion_valid(self, a, b):
        self.motion_calls += 1
        return bool(self.distance_to_segment(a, b) > self.limit)

    # --- margin oracle
    def capacity(self, poses):
        p = np.atleast_2d(poses)
        cap = 0.2 + 0.4 / (1.0 + np.exp(-self.x_sign * (p[:, 0] - 1.8) / 0.2))
        if self.infeasible_box is not None:
            lo, hi = (np.asarray(v, float) for v in self.infeasible_box)
            inside = np.all((p[:, :3] >= lo) & (p[:, :3] <= hi), axis=1)
            cap = np.where(inside, -0.1, cap)
        return cap

    def margins(self, poses):
        p = np.atleast_2d(poses)
        cap = self.capacity(p)
        dex = 0.5 + 0.1 * np.cos(p[:, 2])
        return SimpleNamespace(capacity=cap, dexterity=dex, capacity_raw=cap * 40.0,
                               global_index=cap + dex, wrench_feasible=cap >= 0)


@pytest.fixture(scope="session")
def robot():
    return RobotModel.default()


@pytest.fixture
def world_cls():
    return SphereWorld


@pytest.fixture
def world():
    return SphereWorld()


@pytest.fixture
def make_planner(robot):
    """``make_planner(world, **config_fields)`` -> AfgRrtStar on the fake world."""
    from cdpr_planner import AfgRrtStar, PlannerConfig

    def make(world, **cfg):
        return AfgRrtStar(robot, None, PlannerConfig(**cfg), state_validity=world.state_valid,
                          motion_validity=world.motion_valid, margin_function=world.margins)
    return make


@pytest.fixture
def endpoints():
    return START.copy(), GOAL.copy()
