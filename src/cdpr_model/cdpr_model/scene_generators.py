"""Seeded scenario generators: scene documents (dicts) that :meth:`Scene.from_dict` accepts.

ROS-free, deterministic per seed (all randomness from ``numpy.random.default_rng(seed)``).
Every generated document has the schema of ``config/scenarios/*.yaml`` (docs/collision.md) and
its start and goal are checked with the scene's own state validity (collision-free) and γC ≥ 0
(wrench feasible) while it is generated, so a generated scene always loads and plans from a
valid start to a valid goal (whether a path exists is the planner's question).

* :func:`random_clutter` — ``n_boxes`` boxes (single boxes and 2-stacks, random size and yaw)
  scattered over the floor between the start and the goal of ``icra2021``;
* :func:`shelf` — a pick-and-place shelf: a rack whose top tray holds the goal high in the
  frame, with lower trays and a counter in the way (the same document as
  ``config/scenarios/shelf.yaml``, which is generated from it);
* :data:`GENERATORS` / :func:`generate` — by name, for benches: ``generate("clutter", seed=3)``.

Usage::

    from cdpr_model import RobotModel, Scene
    from cdpr_model.scene_generators import random_clutter
    robot = RobotModel.default()
    scene = Scene.from_dict(random_clutter(seed=7, robot=robot), robot)
"""
from __future__ import annotations

import math
from typing import Any, Callable, Sequence

import numpy as np

from .errors import ConfigError

#: default start and goal of the generated clutter scenes (those of ``icra2021``) [m]
CLUTTER_START = (1.8, 0.4, 0.1)
CLUTTER_GOAL = (1.8, 3.6, 0.1)


def _robot(robot: Any) -> Any:
    if robot is not None:
        return robot
    from .robot import RobotModel
    return RobotModel.default()


def _pose_entry(position: Sequence[float], yaw: float = 0.0) -> dict[str, Any]:
    return {"position": [float(v) for v in position], "yaw": float(yaw)}


def _endpoints_ok(doc: dict[str, Any], robot: Any) -> tuple[bool, str]:
    """(True, '') when start and goal of ``doc`` are collision-free and wrench feasible."""
    from .scene import Scene
    scene = Scene.from_dict(doc, robot, source=f"<{doc.get('name', 'generated')}>", validate=False)
    assert scene.start is not None and scene.goal is not None     # generated documents have both
    poses = np.stack([scene.start, scene.goal])
    free = np.asarray(scene.state_valid(poses), dtype=bool)
    cap = np.asarray(robot.capacity_margin(poses), dtype=float)
    for k, name in enumerate(("start", "goal")):
        if not free[k]:
            return False, f"{name} in collision"
        if not cap[k] >= 0.0:
            return False, f"{name} not wrench feasible (γC = {cap[k]:.3g})"
    return True, ""


def random_clutter(seed: int, n_boxes: int = 12, *, robot: Any = None,
                   size_range: tuple[float, float] = (0.30, 0.50), stack_probability: float = 0.3,
                   keep_out: float = 0.45, max_tries: int = 2000,
                   start: tuple[float, float, float] = CLUTTER_START,
                   goal: tuple[float, float, float] = CLUTTER_GOAL) -> dict[str, Any]:
    """A scene document with ``n_boxes`` boxes resting on the floor, drawn from ``seed``.

    Each box: side ~ U(``size_range``) in x and y, height ~ U(``size_range``), yaw ~ U(0, π/2),
    centre uniform over the floor inside the frame (0.25 m from the walls); with probability
    ``stack_probability`` a second, equal box is stacked on it (same id prefix, ``_top``).
    A box is rejected (and redrawn) when its footprint comes within ``keep_out`` [m] of the
    start or goal centre, overlaps an earlier box's bounding circle, or makes the start or goal
    pose collide (cables included: checked with the scene's own state validity). Start/goal
    are the ``icra2021`` ones (yaw 0) unless given. ``ConfigError`` when ``n_boxes`` boxes do not
    fit in ``max_tries`` draws or the inputs are bad.
    """
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise ConfigError(f"random_clutter: seed must be an integer, got {seed!r}")
    if isinstance(n_boxes, bool) or not isinstance(n_boxes, (int, np.integer)) or n_boxes < 0:
        raise ConfigError(f"random_clutter: n_boxes must be an integer >= 0, got {n_boxes!r}")
    lo_s, hi_s = (float(v) for v in size_range)
    if not (0.0 < lo_s <= hi_s and math.isfinite(hi_s)):
        raise ConfigError(f"random_clutter: size_range must be 0 < low <= high, got {size_range!r}")
    robot = _robot(robot)
    rng = np.random.default_rng(int(seed))
    lo = np.asarray(robot.frame_min, dtype=float)
    hi = np.asarray(robot.frame_max, dtype=float)
    margin = 0.25
    doc: dict[str, Any] = {
        "name": f"clutter_{int(n_boxes)}_s{int(seed)}",
        "description": f"Random clutter: {int(n_boxes)} boxes on the floor (seed {int(seed)}, generated)",
        "reconstruction": False,
        "safety_clearance": 0.005,
        "floor": {"z": 0.0, "contact_tolerance": 0.001},
        "start": _pose_entry(start),
        "goal": _pose_entry(goal),
        "obstacles": [],
    }
    ok, why = _endpoints_ok(doc, robot)
    if not ok:
        raise ConfigError(f"random_clutter: {why} even without obstacles")
    circles: list[tuple[float, float, float]] = []
    ends = np.array([start[:2], goal[:2]], dtype=float)
    tries = 0
    while len(circles) < n_boxes:
        if tries >= max_tries:
            raise ConfigError(f"random_clutter: placed only {len(circles)} of {n_boxes} boxes in {max_tries} draws "
                              f"(seed {seed}); use fewer or smaller boxes")
        tries += 1
        sx, sy, sz = rng.uniform(lo_s, hi_s, 3)
        yaw = float(rng.uniform(0.0, math.pi / 2))
        x = float(rng.uniform(lo[0] + margin + sx / 2, hi[0] - margin - sx / 2))
        y = float(rng.uniform(lo[1] + margin + sy / 2, hi[1] - margin - sy / 2))
        stacked = bool(rng.random() < stack_probability)
        r = 0.5 * math.hypot(sx, sy)
        if np.min(np.hypot(ends[:, 0] - x, ends[:, 1] - y)) < keep_out + r:
            continue
        if any(math.hypot(cx - x, cy - y) < cr + r + 0.02 for cx, cy, cr in circles):
            continue
        k = len(circles) + 1
        new = [{"id": f"box_{k:02d}", "shape": "box", "dimensions": [float(sx), float(sy), float(sz)],
                "position": [x, y, float(sz / 2)], "yaw": yaw}]
        if stacked:
            new.append({"id": f"box_{k:02d}_top", "shape": "box", "dimensions": [float(sx), float(sy), float(sz)],
                        "position": [x, y, float(1.5 * sz)], "yaw": yaw})
        trial = dict(doc, obstacles=doc["obstacles"] + new)
        if not _endpoints_ok(trial, robot)[0]:
            continue
        doc = trial
        circles.append((x, y, r))
    return doc


#: the shelf scene's layout [m]: a rack of two trays between two side panels at the far end
SHELF_TOP = 1.85           # top face of the top tray (the goal rests on it)


def shelf(*, robot: Any = None, goal_x: float = 1.8) -> dict[str, Any]:
    """The pick-and-place shelf scene: pick on the floor at the start, place on a high tray.

    A rack stands at the far end of the frame (y ≈ 3.2–3.8): two side panels (x = 1.33 and
    2.27, 0.05 m thick, up to 1.95 m) hold a low tray (top at 0.95 m) and a top tray (top at
    ``SHELF_TOP`` = 1.85 m); the goal rests 2 cm above the top tray, between the panels, so
    the platform has to come down into the rack from above. A counter (0.7 m high) stands
    between start and rack and two crates flank the start. Deterministic (no seed); ``goal_x``
    moves the goal along the tray (within ±0.25 m of the centre).
    """
    robot = _robot(robot)
    if not (1.55 <= float(goal_x) <= 2.05):
        raise ConfigError(f"shelf: goal_x must be within 1.55..2.05 m (on the tray), got {goal_x!r}")
    half_h = 0.5 * float(robot.platform_size[2])
    top_t = 0.04
    doc = {
        "name": "shelf",
        "description": ("Pick-and-place shelf (ours): pick on the floor, place on the top tray of a rack "
                        f"(tray top {SHELF_TOP:.2f} m) between two side panels, a counter in between"),
        "reconstruction": False,
        "safety_clearance": 0.005,
        "floor": {"z": 0.0, "contact_tolerance": 0.001},
        "start": _pose_entry((1.8, 0.4, half_h)),
        "goal": _pose_entry((float(goal_x), 3.5, SHELF_TOP + half_h + 0.02)),
        "obstacles": [
            {"id": "panel_left", "shape": "box", "dimensions": [0.05, 0.6, 1.95], "position": [1.33, 3.5, 0.975]},
            {"id": "panel_right", "shape": "box", "dimensions": [0.05, 0.6, 1.95], "position": [2.27, 3.5, 0.975]},
            {"id": "tray_low", "shape": "box", "dimensions": [0.89, 0.6, top_t], "position": [1.8, 3.5, 0.95 - top_t / 2]},
            {"id": "tray_top", "shape": "box", "dimensions": [0.89, 0.6, top_t],
             "position": [1.8, 3.5, SHELF_TOP - top_t / 2]},
            {"id": "counter", "shape": "box", "dimensions": [1.2, 0.5, 0.7], "position": [1.8, 2.0, 0.35]},
            {"id": "crate_w", "shape": "box", "dimensions": [0.4, 0.4, 0.4], "position": [0.9, 0.8, 0.2]},
            {"id": "crate_e", "shape": "box", "dimensions": [0.4, 0.4, 0.4], "position": [2.7, 0.8, 0.2]},
        ],
    }
    ok, why = _endpoints_ok(doc, robot)
    if not ok:
        raise ConfigError(f"shelf: {why}")
    return doc


#: generator name -> ``fn(seed, robot) -> scene document`` (for the benches' ``--scenes``)
GENERATORS: dict[str, Callable[[int, Any], dict[str, Any]]] = {
    "clutter": lambda seed, robot: random_clutter(seed, robot=robot),
    "shelf": lambda seed, robot: shelf(robot=robot),
}


def generate(name: str, seed: int = 1, robot: Any = None) -> dict[str, Any]:
    """The document of generator ``name`` (:data:`GENERATORS`) for ``seed``."""
    if name not in GENERATORS:
        raise ConfigError(f"unknown scene generator '{name}'; available: {', '.join(GENERATORS)}",
                          code="UNKNOWN_SCENARIO")
    return GENERATORS[name](seed, _robot(robot))
