"""γC at a narrowed tension band [t_min + δ, t_max − δ] (issue #22: the timing's band).

``robot.margins(poses, tension_margin=δ).band_capacity_raw`` comes from the same facet
computation as γC (γC_δ = min_k (s_k − δ Σ|y_k| / ‖n_k‖)); the oracle is the plain γC of the
same robot rebuilt with its bounds narrowed by δ (``dataclasses.replace``), to 1e-9 N, on the
compiled and the numpy paths, both wrench spaces, ill-conditioned poses included (reference
kernel), and a rank-deficient pose (whose γC is a distance to the affine hull: no band in it).
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from cdpr_model import CdprError, RobotModel
from cdpr_model import margins as mg
from cdpr_model.poses import pose_from_xyz_yaw
from cdpr_model.robot_files import load_robot

from model_testlib import library_poses, perturbed_default, qhull_capacity, random_poses
from test_cable_count_kernels import twelve_cables

ABS = 1e-9      # N


def narrowed(robot: RobotModel, delta: float) -> RobotModel:
    """The robot with bounds [t_min + δ, t_max − δ]. (``replace`` keeps the task wrench vertices
    that __post_init__ filled in: a weight that turns with the platform must be asked again.)"""
    task = {"task_wrench_vertices": None} if robot.pose_dependent_task else {}
    return replace(robot, t_min=robot.t_min + delta, t_max=robot.t_max - delta, **task)


def _robots() -> dict[str, RobotModel]:
    rng = np.random.default_rng(99)
    out = {"default": RobotModel.default(), "m7": perturbed_default(rng, 7), "m12": twelve_cables(rng)}
    for name in ("cogiro", "caroca"):               # pose-dependent task wrench
        out[name] = load_robot(name)
    return out


ROBOTS = _robots()


def _poses(robot: RobotModel, n: int) -> np.ndarray:
    rng = np.random.default_rng(17)
    if robot.name in ("cogiro", "caroca"):
        return library_poses(robot, rng, n, max_angle=0.4)
    tilted = random_poses(rng, n - 6, robot.frame_min + [0.3, 0.3, 0.1], robot.frame_max - [0.3, 0.3, 0.5],
                          max_tilt=0.5)
    level = robot.exit_points[:, 2].mean() - robot.anchor_points[:, 2].mean()
    centre = 0.5 * (robot.frame_min + robot.frame_max)
    ceiling = pose_from_xyz_yaw(np.column_stack([centre[0] + np.linspace(-0.4, 0.4, 6), np.full(6, centre[1]),
                                                 level - np.array([0.0, 0.002, 0.005, 0.01, 0.02, 0.04])]),
                                np.linspace(-0.5, 0.5, 6))
    return np.vstack([tilted, ceiling])


def _delta(robot: RobotModel) -> float:
    return 0.013 * (robot.t_max - robot.t_min)        # ~1.1 N on the default robot


@pytest.mark.parametrize("use_jit", [True, False])
@pytest.mark.parametrize("wrench_space", ["full", "task"])
@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_band_equals_the_narrowed_robot(name: str, wrench_space: str, use_jit: bool,
                                        monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(mg, "use_jit", use_jit)
    robot = ROBOTS[name]
    poses = _poses(robot, 80)
    delta = _delta(robot)
    ms = robot.margins(poses, wrench_space, tension_margin=delta)
    want = narrowed(robot, delta).margins(poses, wrench_space)
    np.testing.assert_allclose(ms.band_capacity_raw, want.capacity_raw, rtol=0, atol=ABS)
    # the other fields stay those of the full band
    full = robot.margins(poses, wrench_space)
    np.testing.assert_array_equal(ms.capacity_raw, full.capacity_raw)
    np.testing.assert_array_equal(ms.dexterity, full.dexterity)
    np.testing.assert_array_equal(ms.band_feasible, want.wrench_feasible)
    # a narrower band can only lower γC, and it does on every well-conditioned pose
    assert np.all(ms.band_capacity_raw <= ms.capacity_raw + 1e-12)
    cap = robot.capacity_margin(poses, normalized=False, wrench_space=wrench_space, tension_margin=delta)
    np.testing.assert_array_equal(cap, ms.band_capacity_raw)


@pytest.mark.parametrize("name", ["default", "m7", "m12"])
def test_the_sample_crosses_the_band(name: str) -> None:
    """Not vacuous: poses feasible at the full band and infeasible at the narrowed one, and
    ill-conditioned poses (the reference kernel's band) where the layout has them (not m = 12:
    twelve cables keep W well-conditioned at the exit points' height)."""
    robot = ROBOTS[name]
    poses = _poses(robot, 80)
    ms = robot.margins(poses, tension_margin=_delta(robot))
    assert (ms.wrench_feasible & ~ms.band_feasible).sum() >= 2
    assert ms.band_feasible.sum() >= 5
    if name != "m12":
        assert (ms.dexterity < mg.FAST_PATH_MIN_DEXTERITY).any()


def test_band_per_pose_and_against_qhull(robot: RobotModel) -> None:
    """δ per pose; the narrowed band's γC against the Qhull oracle of the narrowed zonotope."""
    rng = np.random.default_rng(4)
    poses = random_poses(rng, 5, robot.frame_min + [0.6, 0.6, 0.2], robot.frame_max - [0.6, 0.6, 0.8], max_tilt=0.3)
    deltas = np.array([0.0, 0.5, 2.0, 10.0, 40.0])
    ms = robot.margins(poses, tension_margin=deltas)
    W = robot.wrench_matrix(poses)
    tasks = robot.homogenized_task_wrenches()
    for i, d in enumerate(deltas):
        want = qhull_capacity(W[i], tasks, robot.t_min + d, robot.t_max - d)
        assert ms.band_capacity_raw[i] == pytest.approx(want, abs=ABS)
        one = narrowed(robot, float(d)).margins(poses[i]).capacity_raw[0]
        assert ms.band_capacity_raw[i] == pytest.approx(one, abs=ABS)
    assert ms.band_capacity_raw[0] == ms.capacity_raw[0]


def test_zero_margin_is_the_full_band(robot: RobotModel) -> None:
    poses = random_poses(np.random.default_rng(3), 30, robot.frame_min + 0.4, robot.frame_max - 0.6)
    a, b = robot.margins(poses), robot.margins(poses, tension_margin=0.0)
    np.testing.assert_array_equal(a.band_capacity_raw, a.capacity_raw)
    np.testing.assert_array_equal(b.band_capacity_raw, a.capacity_raw)
    np.testing.assert_array_equal(a.band_feasible, a.wrench_feasible)
    sub = robot.margins(poses, tension_margin=1.0)[3:7]
    assert sub.band_capacity_raw.shape == (4,)


def test_rank_deficient_pose_keeps_its_distance() -> None:
    """All cables in one horizontal plane: W has rank < 6, γC = −dist(w_e, aff Z), the same for
    any band (and not wrench-feasible at either)."""
    base = RobotModel.default()
    exits = base.exit_points.copy()
    exits[:, 2] = 2.0
    anchors = base.anchor_points.copy()
    anchors[:, 2] = 0.0
    flat = replace(base, exit_points=exits, anchor_points=anchors, characteristic_length_override=0.25)
    pose = np.array([[1.8, 2.1, 2.0, 0, 0, 0, 1.0]])
    ms = flat.margins(pose, tension_margin=5.0)
    assert ms.dexterity[0] == 0.0 and not ms.wrench_feasible[0] and not ms.band_feasible[0]
    assert ms.band_capacity_raw[0] == ms.capacity_raw[0] < 0


@pytest.mark.parametrize("bad", [-0.1, 42.5, 100.0, float("nan"), float("inf"), [1.0, 2.0], "x"])
def test_bad_tension_margin_is_a_clear_error(robot: RobotModel, bad: object) -> None:
    poses = np.array([[1.8, 2.1, 1.0, 0, 0, 0, 1.0], [1.5, 2.0, 0.8, 0, 0, 0, 1.0], [1.2, 2.0, 0.8, 0, 0, 0, 1.0]])
    for call in (lambda: robot.margins(poses, tension_margin=bad),
                 lambda: robot.margins(poses.tolist(), tension_margin=bad),          # general path
                 lambda: robot.capacity_margin(poses, tension_margin=bad)):
        with pytest.raises(CdprError) as exc:
            call()
        assert exc.value.code == "BAD_TENSION_MARGIN"
        assert "tension_margin" in str(exc.value)


def test_wrench_model_narrowed(robot: RobotModel) -> None:
    model = robot.wrench_model.narrowed(3.0)
    assert (model.t_min, model.t_max) == (robot.t_min + 3.0, robot.t_max - 3.0)
    poses = random_poses(np.random.default_rng(1), 20, robot.frame_min + 0.4, robot.frame_max - 0.6)
    np.testing.assert_allclose(mg.margins(model, poses).capacity_raw,
                               robot.margins(poses, tension_margin=3.0).band_capacity_raw, rtol=0, atol=ABS)
    with pytest.raises(CdprError, match="tension_margin"):
        robot.wrench_model.narrowed(50.0)
