"""The compiled margins kernels for any cable count (m = 7, 8, 9, 12) and the library robots.

Twins: the compiled kernel (:mod:`cdpr_model.margins.jit`) against the numpy paths it replaces
(the general batched kernel for m ≠ 8, the numpy fast kernel for m = 8, both with the SVD
reference for flagged poses) and against the Qhull oracle (convex hull of the 2^m zonotope
vertices). A spy proves the compiled kernel served the call — not the general path it used
to fall back to for every m ≠ 8 and for a task wrench that turns with the platform.
"""
from __future__ import annotations

import numpy as np
import pytest

from cdpr_model import RobotModel
from cdpr_model import margins as mg
from cdpr_model.margins import jit
from cdpr_model.robot_files import load_robot

from model_testlib import library_poses, perturbed_default, qhull_capacity, random_poses, random_robot

LIBRARY = ("icra2021_8cable", "icra2021_8cable_fast", "cogiro", "ipanema1", "caroca")


def twelve_cables(rng: np.random.Generator) -> RobotModel:
    """The default robot with four more cables, from the middles of the top edges to the middles
    of the platform's top sides (jittered): a 12-cable suspended robot with a feasible core."""
    base = RobotModel.default()
    lo, hi = base.frame_min, base.frame_max
    c = 0.5 * (lo + hi)
    extra_exits = np.array([[c[0], lo[1], hi[2]], [hi[0], c[1], hi[2]], [c[0], hi[1], hi[2]], [lo[0], c[1], hi[2]]])
    half = 0.5 * base.platform_size
    extra_anchors = np.array([[0, -half[1], half[2]], [half[0], 0, half[2]], [0, half[1], half[2]],
                              [-half[0], 0, half[2]]])
    exits = np.vstack([base.exit_points, extra_exits + rng.uniform(-0.05, 0.05, (4, 3)) * [1, 1, 0]])
    anchors = np.vstack([base.anchor_points, extra_anchors + rng.uniform(-0.01, 0.01, (4, 3))])
    return RobotModel.from_dict({
        "name": "twelve", "frame": {"min": lo.tolist(), "max": hi.tolist()},
        "exit_points": exits.tolist(), "anchor_points": anchors.tolist(),
        "platform": {"size": base.platform_size.tolist(), "mass": base.mass},
        "tension": {"min": base.t_min, "max": base.t_max},
    })


def _robots() -> dict[str, RobotModel]:
    rng = np.random.default_rng(2024)
    return {"perturbed_7": perturbed_default(rng, 7), "random_7": random_robot(np.random.default_rng(5), 7),
            "perturbed_9": perturbed_default(rng, 9), "twelve": twelve_cables(rng), "random_12": random_robot(rng, 12)}


ROBOTS = _robots()


def _poses(robot: RobotModel, n: int, seed: int) -> np.ndarray:
    """Tilted poses in the middle of the frame plus nearly level poses at the height of the exit
    points, where the cables turn horizontal (γD < FAST_PATH_MIN_DEXTERITY: the compiled kernel
    hands them to the reference kernel)."""
    rng = np.random.default_rng(seed)
    lo, hi = robot.frame_min, robot.frame_max
    span = hi - lo
    inner = random_poses(rng, n - n // 4, lo + 0.2 * span, hi - [0.2, 0.2, 0.35] * span, max_tilt=0.5)
    edge = random_poses(rng, n // 4, lo + 0.3 * span, hi - 0.3 * span, max_tilt=0.02)
    level = robot.exit_points[:, 2].mean() - robot.anchor_points[:, 2].mean()
    edge[:, 2] = level - rng.choice([0.0, 0.005, 0.02, 0.1], n // 4)
    return np.vstack([inner, edge])[rng.permutation(n)]


def _numpy_margins(robot: RobotModel, poses: np.ndarray, monkeypatch: pytest.MonkeyPatch, **kw: object) -> mg.MarginSet:
    with monkeypatch.context() as mp:
        mp.setattr(mg, "use_jit", False)
        return robot.margins(poses, **kw)


def _close(got: np.ndarray, want: np.ndarray, rel: float) -> None:
    err = np.abs(got - want) / np.maximum(np.abs(want), 1.0)
    assert err.max() <= rel, (int(err.argmax()), got[err.argmax()], want[err.argmax()], err.max())


@pytest.fixture
def compiled_only(monkeypatch: pytest.MonkeyPatch) -> dict[str, int]:
    """The general path and the numpy fast kernel raise: a call that returns was served by the
    compiled kernel (flagged poses still go to the reference kernel). Yields the call counter."""
    assert jit.AVAILABLE and mg.use_jit

    def refuse(*args: object, **kwargs: object) -> None:
        raise AssertionError("the general path ran")

    monkeypatch.setattr(mg, "_evaluate_general", refuse)
    monkeypatch.setattr(mg, "fast_kernel", refuse)
    return jit.calls


@pytest.mark.parametrize("name", sorted(ROBOTS))
@pytest.mark.parametrize("wrench_space", ["full", "task"])
def test_compiled_kernel_serves_any_cable_count(name: str, wrench_space: str, compiled_only: dict[str, int],
                                                monkeypatch: pytest.MonkeyPatch) -> None:
    robot = ROBOTS[name]
    poses = _poses(robot, 120, 1)
    key = "full" if wrench_space == "full" else "task"
    before = compiled_only[key]
    got = robot.margins(poses, wrench_space=wrench_space)
    assert compiled_only[key] == before + 1
    monkeypatch.undo()                                   # the numpy twin: general path + reference kernel
    want = _numpy_margins(robot, poses, monkeypatch, wrench_space=wrench_space)
    _close(got.capacity_raw, want.capacity_raw, 1e-10)
    np.testing.assert_allclose(got.dexterity, want.dexterity, rtol=1e-9, atol=1e-13)
    np.testing.assert_array_equal(got.wrench_feasible, want.wrench_feasible)


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_the_samples_have_both_signs_and_reference_poses(name: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """The comparison above is not vacuous: feasible and infeasible poses for every robot, and
    for the 7-cable ones poses the compiled kernel hands to the reference kernel (more cables
    keep W well-conditioned at these poses: min γD 0.013 for m = 9, 0.031 for m = 12)."""
    robot = ROBOTS[name]
    ms = _numpy_margins(robot, _poses(robot, 120, 1), monkeypatch)
    assert (ms.capacity_raw > 0).sum() >= 10 and (ms.capacity_raw < 0).sum() >= 3, name
    if robot.num_cables == 7:
        assert (ms.dexterity < mg.FAST_PATH_MIN_DEXTERITY).sum() >= 5, name


@pytest.mark.parametrize("name, n_hull", [("perturbed_7", 6), ("perturbed_9", 3), ("twelve", 1)])
def test_compiled_kernel_equals_qhull(name: str, n_hull: int, compiled_only: dict[str, int]) -> None:
    robot = ROBOTS[name]
    poses = _poses(robot, 40, 3)
    ms = robot.margins(poses)
    ms_task = robot.margins(poses, wrench_space="task")
    W = robot.wrench_matrix(poses)
    tasks = robot.homogenized_task_wrenches()
    pick = np.argsort(-ms.capacity_raw)[:: max(1, 40 // n_hull)][:n_hull]     # both signs when n_hull > 1
    for i in pick:
        assert ms.capacity_raw[i] == pytest.approx(qhull_capacity(W[i], tasks, robot.t_min, robot.t_max),
                                                   rel=1e-9, abs=1e-9)
    rows = list(mg.TASK_ROWS)
    for i in pick[:2]:
        want = qhull_capacity(W[i][rows], tasks[:, rows], robot.t_min, robot.t_max)
        assert ms_task.capacity_raw[i] == pytest.approx(want, rel=1e-9, abs=1e-9)


@pytest.mark.parametrize("name", LIBRARY)
def test_library_robots_on_the_compiled_kernel(name: str, compiled_only: dict[str, int],
                                               monkeypatch: pytest.MonkeyPatch) -> None:
    """CoGiRo and CAROCA carry an off-centre centre of mass (a task wrench that turns with the
    platform): they now take the compiled kernel too, and agree with the numpy kernels."""
    robot = load_robot(name)
    poses = library_poses(robot, np.random.default_rng(7), 200, max_angle=0.4)
    before = dict(compiled_only)
    full = robot.margins(poses)
    task = robot.margins(poses, wrench_space="task")
    assert compiled_only["full"] == before["full"] + 1 and compiled_only["task"] == before["task"] + 1
    monkeypatch.undo()
    for got, ws in ((full, "full"), (task, "task")):
        want = _numpy_margins(robot, poses, monkeypatch, wrench_space=ws)
        _close(got.capacity_raw, want.capacity_raw, 1e-10)
        np.testing.assert_allclose(got.capacity, want.capacity, rtol=1e-10, atol=1e-13)
        np.testing.assert_allclose(got.dexterity, want.dexterity, rtol=1e-9, atol=1e-13)
        np.testing.assert_array_equal(got.wrench_feasible, want.wrench_feasible)


@pytest.mark.parametrize("name", ["cogiro", "caroca"])
def test_pose_dependent_task_against_qhull(name: str, compiled_only: dict[str, int]) -> None:
    robot = load_robot(name)
    assert robot.pose_dependent_task
    poses = library_poses(robot, np.random.default_rng(8), 3, max_angle=0.5)
    ms = robot.margins(poses)
    W = robot.wrench_matrix(poses)
    task, per_pose = robot.homogenized_task_wrenches_at(poses)
    assert per_pose
    for i in range(3):
        want = qhull_capacity(W[i], task[i], robot.t_min, robot.t_max)
        assert ms.capacity_raw[i] == pytest.approx(want, rel=1e-9, abs=1e-9 * robot.t_max)


def test_a_pose_does_not_depend_on_its_batch_for_m_12() -> None:
    robot = ROBOTS["twelve"]
    poses = _poses(robot, 60, 5)
    full = robot.margins(poses)
    for lo, n in ((0, 1), (7, 9), (20, 40)):
        part = robot.margins(poses[lo:lo + n])
        np.testing.assert_allclose(part.capacity_raw, full.capacity_raw[lo:lo + n], rtol=1e-12, atol=1e-12)


def test_unusual_poses_for_m_7_take_the_general_path_and_its_error(monkeypatch: pytest.MonkeyPatch) -> None:
    robot = ROBOTS["perturbed_7"]
    p = np.array([[1.5, 1.5, 1.0, 0, 0, 0, 1], [1.5, 1.5, 1.0, 0, 0, 0.3, 1]], dtype=np.float64)
    messages = []
    for flag in (True, False):
        monkeypatch.setattr(mg, "use_jit", flag)
        with pytest.raises(Exception) as exc:
            robot.margins(p)
        messages.append((type(exc.value), str(exc.value)))
    assert messages[0] == messages[1] and "quaternion" in messages[0][1]
