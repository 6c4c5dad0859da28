"""The fast kernel of the margins (m = 8, chunks of STACKED_BATCH poses) against independent oracles.

γC: the Qhull facets of all 2^8 zonotope vertices (a few poses; 0.08 s each) and, for many
poses, the LP-free SVD kernel ``hsm_capacity`` on ``wrench_matrix`` (itself checked against
Qhull in test_capacity_oracle). γD: 1/cond(Wᵀ) from numpy's SVD. Batch sizes take different
branches (one SVD per pose for 1–2 poses, eigvalsh + solve above, several chunks above
STACKED_BATCH, the reference kernel for ill-conditioned poses, the general kernel for other
array types); a pose's margins must not depend on which one, nor on the other poses of its batch.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from cdpr_model import PoseError, RobotModel, SingularPoseError
from cdpr_model import margins as mg
from cdpr_model.poses import pose_from_xyz_yaw

from model_testlib import perturbed_default, qhull_capacity, random_poses

REL = 1e-9


def _reference(robot: RobotModel, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    W = robot.wrench_matrix(poses)
    task, per_pose = robot.homogenized_task_wrenches_at(poses)
    raw = mg.hsm_capacity(W, task, robot.t_min, robot.t_max)
    dex = 1.0 / np.linalg.cond(W.transpose(0, 2, 1))
    return raw, dex


def _close(got: np.ndarray, want: np.ndarray, rel: float = REL) -> None:
    err = np.abs(got - want) / np.maximum(np.abs(want), 1.0)
    assert err.max() <= rel, (int(err.argmax()), got[err.argmax()], want[err.argmax()], err.max())


@pytest.fixture(scope="module")
def mixed_poses(robot):
    """Tilted workspace poses and yaw-only poses near the floor and the exit points (γD down to 0.004)."""
    rng = np.random.default_rng(77)
    inside = random_poses(rng, 120, robot.frame_min + [0.3, 0.3, 0.1], robot.frame_max - [0.3, 0.3, 0.4],
                          max_tilt=0.5)
    xyz = rng.uniform(robot.frame_min + 0.02, robot.frame_max - 0.02, (80, 3))
    xyz[:, 2] = rng.choice([0.05, 2.60, 2.70, 2.745, 2.752], 80)
    edge = pose_from_xyz_yaw(xyz, rng.uniform(-np.pi, np.pi, 80))
    poses = np.vstack([inside, edge])[rng.permutation(200)]
    # Just below the exit points (γD ≈ 0.004–0.009 < FAST_PATH_MIN_DEXTERITY: redone by SVD).
    ceiling = pose_from_xyz_yaw([[1.8, 2.1, 2.752], [1.2, 1.5, 2.745], [2.4, 2.8, 2.750]], [0.3, -0.5, 1.0])
    return np.insert(poses, [3, 11, 30], ceiling, axis=0)


@pytest.mark.parametrize("n", [2, 3, 9, 16, 40, mg.STACKED_BATCH, mg.STACKED_BATCH + 1])
def test_batches_of_every_size_match_the_svd_kernel(robot, mixed_poses, n):
    poses = mixed_poses[:n]
    raw, dex = _reference(robot, poses)
    ms = robot.margins(poses)
    _close(ms.capacity_raw, raw)
    np.testing.assert_allclose(ms.dexterity, dex, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(ms.capacity, raw / (2 * robot.characteristic_length * robot.t_max), rtol=REL,
                               atol=REL)
    np.testing.assert_array_equal(ms.wrench_feasible, raw >= 0)
    assert ms.capacity.shape == ms.dexterity.shape == (n,)


def test_the_ill_conditioned_poses_are_really_in_the_mix(robot, mixed_poses):
    dex = _reference(robot, mixed_poses[:16])[1]
    assert (dex < mg.FAST_PATH_MIN_DEXTERITY).any() and (dex > 0.3).any()
    raw = _reference(robot, mixed_poses)[0]
    assert (raw > 0).sum() > 20 and (raw < 0).sum() > 20


def test_small_batch_equals_qhull(robot, mixed_poses):
    poses = mixed_poses[:12]
    W = robot.wrench_matrix(poses)
    tasks = robot.homogenized_task_wrenches()
    oracle = np.array([qhull_capacity(w, tasks, robot.t_min, robot.t_max) for w in W])
    _close(robot.margins(poses).capacity_raw, oracle)


def test_a_pose_does_not_depend_on_its_batch(robot, mixed_poses):
    """Alone, in a batch of 16, 8, 40 or 2, or in the whole 203: the same margins."""
    full = robot.margins(mixed_poses)
    for lo, n in ((0, 16), (16, 8), (24, 40), (100, 2)):
        part = robot.margins(mixed_poses[lo:lo + n])
        np.testing.assert_allclose(part.capacity_raw, full.capacity_raw[lo:lo + n], rtol=1e-11, atol=1e-11)
        np.testing.assert_allclose(part.dexterity, full.dexterity[lo:lo + n], rtol=1e-11, atol=1e-14)
    for i in (0, 5, 17):
        one = robot.margins(mixed_poses[i])
        assert one.capacity_raw[0] == pytest.approx(full.capacity_raw[i], rel=1e-11, abs=1e-11)
        one_b = robot.margins(mixed_poses[i:i + 1])
        assert one_b.capacity_raw[0] == pytest.approx(full.capacity_raw[i], rel=1e-11, abs=1e-11)


def test_quaternion_within_tolerance_is_renormalized(robot, mixed_poses):
    poses = mixed_poses[:16].copy()
    scaled = poses.copy()
    scaled[:, 3:] *= np.linspace(1 - 9e-4, 1 + 9e-4, 16)[:, None]
    a, b = robot.margins(poses), robot.margins(scaled)
    np.testing.assert_allclose(b.capacity_raw, a.capacity_raw, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(b.dexterity, a.dexterity, rtol=1e-12, atol=1e-15)


def test_other_array_types_give_the_same_numbers(robot, mixed_poses):
    poses = mixed_poses[:10]
    ref = robot.margins(poses).capacity_raw
    wide = np.zeros((10, 14))
    wide[:, ::2] = poses
    for variant in (poses.tolist(), np.asfortranarray(poses), wide[:, ::2]):
        np.testing.assert_allclose(robot.margins(variant).capacity_raw, ref, rtol=1e-12, atol=1e-12)
    # float32 input is valid too (general path), and agrees to float32 rounding of the poses.
    f32 = robot.margins(poses.astype(np.float32)).capacity_raw
    _close(f32, _reference(robot, poses.astype(np.float32).astype(np.float64))[0])


@pytest.mark.parametrize("bad, message", [
    ([1.8, 2.0, np.nan, 0, 0, 0, 1], "pose 5 contains NaN"),
    ([np.inf, 2.0, 1.0, 0, 0, 0, 1], "pose 5 contains NaN or inf"),
    ([1.8, 2.0, 1.0, 0, 0, 0, 1.5], "pose 5 has a quaternion of norm 1.5"),
])
def test_bad_pose_in_a_small_batch_is_named(robot, mixed_poses, bad, message):
    poses = mixed_poses[:12].copy()
    poses[5] = bad
    with pytest.raises(PoseError, match=message):
        robot.margins(poses)


def test_singular_pose_in_a_small_batch(robot, mixed_poses):
    poses = mixed_poses[:12].copy()
    poses[7] = [*(robot.exit_points[4] - robot.anchor_points[4]), 0, 0, 0, 1]
    with pytest.raises(SingularPoseError, match="pose 7: anchor B_5"):
        robot.margins(poses)


def test_dependent_generators_in_a_small_batch():
    """Cable 8 duplicates cable 7: the 20 facet candidates holding both are skipped (Qhull agrees)."""
    base = RobotModel.default()
    exits, anchors = base.exit_points.copy(), base.anchor_points.copy()
    exits[7], anchors[7] = exits[6], anchors[6]
    twin = replace(base, exit_points=exits, anchor_points=anchors, characteristic_length_override=0.25)
    rng = np.random.default_rng(12)
    poses = random_poses(rng, 6, [1.0, 1.0, 0.4], [2.6, 3.2, 1.6], max_tilt=0.3)
    W = twin.wrench_matrix(poses)
    tasks = twin.homogenized_task_wrenches()
    oracle = np.array([qhull_capacity(w, tasks, twin.t_min, twin.t_max) for w in W])
    ms = twin.margins(poses)
    _close(ms.capacity_raw, oracle)
    np.testing.assert_allclose(ms.dexterity, 1.0 / np.linalg.cond(W.transpose(0, 2, 1)), rtol=1e-9)


def test_constants_are_per_robot(robot, mixed_poses):
    """A second robot (other geometry, bounds, task) evaluated in between does not leak its constants."""
    rng = np.random.default_rng(5)
    other = replace(perturbed_default(rng, 8), t_max=60.0, t_min=3.0)
    boxed = replace(robot, task_wrench_vertices=np.array([[3.0, 0, -60, 0, 0.5, 0], [0, -3.0, -50, 0.4, 0, 0]]))
    poses = mixed_poses[:20]
    first = robot.margins(poses).capacity_raw
    for rb in (other, boxed):
        _close(rb.margins(poses).capacity_raw, _reference(rb, poses)[0])
    np.testing.assert_array_equal(robot.margins(poses).capacity_raw, first)


def test_off_centre_mass_in_a_small_batch(robot):
    """Pose-dependent task wrench (R c) × f through the small-batch path, against Qhull."""
    off = replace(robot, center_of_mass=np.array([0.02, -0.03, 0.04]), task_wrench_vertices=None)
    assert off.pose_dependent_task
    rng = np.random.default_rng(8)
    poses = random_poses(rng, 5, off.frame_min + 0.6, off.frame_max - 0.7, max_tilt=0.7)
    W = off.wrench_matrix(poses)
    task, per_pose = off.homogenized_task_wrenches_at(poses)
    assert per_pose
    oracle = np.array([qhull_capacity(W[i], task[i], off.t_min, off.t_max) for i in range(5)])
    _close(off.margins(poses).capacity_raw, oracle)


def test_fast_and_general_kernels_agree(robot, mixed_poses):
    """The 8-cable fast kernel (float64 arrays) and the general batched kernel (any m, here forced)
    give the same margins on the mixed poses, ill-conditioned ones included."""
    fast = robot.margins(mixed_poses)
    raw, _, dex, flat = mg._evaluate_general(robot.wrench_model, mixed_poses, None)
    np.testing.assert_allclose(fast.capacity_raw, raw, rtol=1e-11, atol=1e-11)
    np.testing.assert_allclose(fast.dexterity, dex, rtol=1e-11, atol=1e-14)
    assert not flat.any()
