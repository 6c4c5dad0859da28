"""Dense, independent re-check of a planned path (used by test_default_scenario and bench/).

The smoothed path is a polyline of poses moved along by lerp + slerp. It is resampled here at
≤ ``step`` (5 mm) with this module's own interpolation (positions linear, quaternion slerp
written out, not the planner's code), and every sample is checked by

* ``Scene.state_valid`` (the production collision model),
* the brute-force collision oracle of the collision tests (dense points along cables and on
  the platform surface, closed-form point/shape distances, no FCL, no ``cdpr_model.geometry``):
  a sample fails when the oracle's smallest pair margin is ≤ −``ORACLE_RES`` (certain contact at
  the oracle's resolution), and counts as *undecided* when it is within ±``ORACLE_RES``,
* ``robot.capacity_margin`` ≥ 0 (the normalized capacity margin, wrench feasibility) and the
  frame box.
"""
from __future__ import annotations

import importlib.util
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

_COLLISION_TESTS = Path(__file__).resolve().parents[1] / "collision"
ORACLE_RES = 1e-3      # [m] resolution of the brute-force oracle (its own RES)


def _load_oracle():
    if str(_COLLISION_TESTS) not in sys.path:
        sys.path.insert(0, str(_COLLISION_TESTS))          # for `import collision_oracle`
    spec = importlib.util.spec_from_file_location("_planner_state_oracle", _COLLISION_TESTS / "test_state_oracle.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.oracle


def dense_samples(path: np.ndarray, step: float = 0.005) -> np.ndarray:
    """Poses along the polyline ``path (K, 7)``, consecutive ones ≤ ``step`` apart in position
    and ≤ ``step`` / 0.25 rad in rotation (0.25 m/rad ~ the platform's characteristic length)."""
    out = [path[:1]]
    for a, b in zip(path[:-1], path[1:]):
        qa, qb = a[3:], b[3:]
        dot = float(qa @ qb)
        if dot < 0.0:
            qb, dot = -qb, -dot
        angle = 2.0 * np.arccos(min(1.0, dot))
        n = max(1, int(np.ceil(max(np.linalg.norm(b[:3] - a[:3]), 0.25 * angle) / step)))
        t = np.arange(1, n + 1) / n
        pos = a[:3] + t[:, None] * (b[:3] - a[:3])
        om = np.arccos(min(1.0, dot))
        if om < 1e-9:
            q = qa + t[:, None] * (qb - qa)
        else:
            q = (np.sin((1 - t) * om)[:, None] * qa + np.sin(t * om)[:, None] * qb) / np.sin(om)
        q /= np.linalg.norm(q, axis=1, keepdims=True)
        out.append(np.concatenate([pos, q], axis=1))
    return np.concatenate(out)


@dataclass
class Recheck:
    samples: int
    state_invalid: int          # Scene.state_valid False
    oracle_invalid: int         # oracle margin <= -ORACLE_RES
    oracle_undecided: int       # |oracle margin| < ORACLE_RES
    capacity_negative: int      # γC < 0
    outside_frame: int
    min_capacity: float
    min_oracle_margin: float    # [m]

    @property
    def passed(self) -> bool:
        return not (self.state_invalid or self.oracle_invalid or self.capacity_negative or self.outside_frame)


_ORACLE = None


def recheck_path(robot, scene, path: np.ndarray, step: float = 0.005, use_oracle: bool = True) -> Recheck:
    global _ORACLE
    pts = dense_samples(np.asarray(path, dtype=float), step)
    state_bad = int(np.sum(~scene.state_valid(pts)))
    cap = np.asarray(robot.capacity_margin(pts), dtype=float)
    inside = np.all((pts[:, :3] >= robot.frame_min) & (pts[:, :3] <= robot.frame_max), axis=1)
    o_bad = o_und = 0
    o_min = float("nan")
    if use_oracle:
        if _ORACLE is None:
            _ORACLE = _load_oracle()
        ora = _ORACLE(scene, pts)
        c = scene.safety_clearance
        po = np.nan_to_num(ora["platform_obstacle"], nan=np.inf)
        margin = np.minimum.reduce([ora["cable_obstacle"] - c, po - c, ora["cable_cable"] - c,
                                    ora["cable_platform"] - scene.cable_platform_clearance,
                                    ora["platform_frame"] + scene.contact_tolerance])
        o_bad = int(np.sum(margin <= -ORACLE_RES))
        o_und = int(np.sum(np.abs(margin) < ORACLE_RES))
        o_min = float(margin.min())
    return Recheck(samples=pts.shape[0], state_invalid=state_bad, oracle_invalid=o_bad, oracle_undecided=o_und,
                   capacity_negative=int(np.sum(~(cap >= 0.0))), outside_frame=int(np.sum(~inside)),
                   min_capacity=float(cap.min()), min_oracle_margin=o_min)


def assert_plan_rechecks(robot, scene, res) -> np.ndarray:
    """A successful plan whose smoothed path runs from the scene's start to its goal and passes
    the dense re-check (5 mm samples, the fast checks): the dense samples, for more oracles."""
    assert res.success, res.message
    path = res.smoothed_path
    np.testing.assert_allclose(path[0], scene.start, atol=1e-9)
    np.testing.assert_allclose(path[-1], scene.goal, atol=1e-9)
    dense = dense_samples(path, 0.005)
    check = recheck_path(robot, scene, dense, step=1.0, use_oracle=False)
    assert check.passed, check
    return dense
