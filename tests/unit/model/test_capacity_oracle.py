"""γC by HSM against independent oracles: Qhull facets of all 2^m zonotope vertices, and an LP."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import linprog

from cdpr_model import margins as mg

from model_testlib import perturbed_default, qhull_capacity, random_poses, random_robot

# (m, robot kind, poses): ≥ 200 poses in all, inside and outside the frame, tilted, on
# robots that are mostly feasible (perturbed default) and mostly infeasible (random).
# Qhull needs ~0.04 s (m = 7), 0.08 s (m = 8), 0.23 s (m = 9) per pose: most poses use m = 7, 8.
CASES = [
    (8, "perturbed", 36), (8, "random", 20), (8, "default", 28),
    (7, "perturbed", 64), (7, "random", 40),
    (9, "perturbed", 8), (9, "random", 4),
]
REL = 1e-9


def _robot(kind: str, m: int, rng):
    if kind == "default":
        from cdpr_model import RobotModel
        return RobotModel.default()
    return perturbed_default(rng, m) if kind == "perturbed" else random_robot(rng, m)


def _poses(rng, robot, n):
    lo, hi = robot.frame_min, robot.frame_max
    inside = random_poses(rng, n - n // 4, lo + [0.2, 0.2, 0.1], hi - [0.2, 0.2, 0.3], max_tilt=0.5)
    outside = random_poses(rng, n // 4, lo - 1.0, hi + 1.0, max_tilt=1.5)   # mostly outside the frame
    return np.vstack([inside, outside])


@pytest.fixture(scope="module")
def oracle_results():
    rng = np.random.default_rng(20210530)
    rows = []
    for m, kind, n in CASES:
        robot = _robot(kind, m, rng)
        poses = _poses(rng, robot, n)
        W = robot.wrench_matrix(poses)
        tasks = robot.homogenized_task_wrenches()
        oracle = np.array([qhull_capacity(W[i], tasks, robot.t_min, robot.t_max) for i in range(n)])
        batch = robot.margins(poses)                                      # fast batched path
        single = np.array([robot.margins(p).capacity_raw[0] for p in poses])  # single-pose path
        rows.append((m, kind, robot, poses, W, oracle, batch, single))
    return rows


def test_enough_poses_of_both_signs(oracle_results):
    oracle = np.concatenate([r[5] for r in oracle_results])
    assert oracle.size >= 200
    assert (oracle > 0).sum() >= 60 and (oracle < 0).sum() >= 60


@pytest.mark.parametrize("which", ["batch", "single"])
def test_capacity_equals_qhull_signed_distance(oracle_results, which):
    for m, kind, robot, poses, W, oracle, batch, single in oracle_results:
        got = batch.capacity_raw if which == "batch" else single
        err = np.abs(got - oracle) / np.maximum(np.abs(oracle), 1.0)
        assert err.max() <= REL, (m, kind, int(err.argmax()), got[err.argmax()], oracle[err.argmax()])


def test_normalization_and_global_index(oracle_results):
    for m, kind, robot, poses, W, oracle, batch, single in oracle_results:
        norm = 2.0 * robot.characteristic_length * robot.t_max
        np.testing.assert_allclose(batch.capacity * norm, oracle, rtol=REL, atol=REL)
        np.testing.assert_allclose(batch.global_index, batch.capacity + batch.dexterity, rtol=0, atol=1e-15)
        np.testing.assert_array_equal(batch.wrench_feasible, batch.capacity_raw >= 0)
        np.testing.assert_allclose(robot.capacity_margin(poses), batch.capacity, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(robot.capacity_margin(poses, normalized=False), oracle, rtol=REL, atol=REL)


def test_feasibility_matches_linear_program(oracle_results):
    """γC >= 0 ⇔ ∃ t ∈ [t_min, t_max]^m with W t = w_e (skipping |γC| < 1e-6, too close to call)."""
    checked = 0
    for m, kind, robot, poses, W, oracle, batch, single in oracle_results:
        w_e = robot.homogenized_task_wrenches()[0]
        for i in range(0, len(poses), 2):
            if abs(batch.capacity_raw[i]) < 1e-6:
                continue
            lp = linprog(np.zeros(m), A_eq=W[i], b_eq=w_e, bounds=[(robot.t_min, robot.t_max)] * m,
                         method="highs")
            assert lp.status in (0, 2)
            assert (lp.status == 0) == bool(batch.wrench_feasible[i]), (m, kind, i, batch.capacity_raw[i])
            checked += 1
    assert checked >= 90


def test_multiple_task_wrench_vertices_is_min_over_vertices():
    """A box of task wrenches: γC equals the Qhull oracle over all its vertices, and the min of per-vertex γC."""
    rng = np.random.default_rng(7)
    robot = perturbed_default(rng, 8)
    poses = random_poses(rng, 10, [0.8, 0.8, 0.3], [2.8, 3.4, 1.8], max_tilt=0.2)
    W = robot.wrench_matrix(poses)
    weight = robot.homogenized_task_wrenches()[0]
    signs = np.array(np.meshgrid(*[[-1, 1]] * 3)).reshape(3, -1).T
    box = np.tile(weight, (8, 1))
    box[:, :3] += 4.0 * signs                     # ±4 N of disturbance force on each axis
    got = mg.hsm_capacity(W, box, robot.t_min, robot.t_max)
    oracle = np.array([qhull_capacity(W[i], box, robot.t_min, robot.t_max) for i in range(len(poses))])
    np.testing.assert_allclose(got, oracle, rtol=REL, atol=REL)
    per_vertex = np.min([mg.hsm_capacity(W, v, robot.t_min, robot.t_max) for v in box], axis=0)
    np.testing.assert_allclose(got, per_vertex, rtol=1e-12, atol=1e-12)
    # Robot-level: a YAML-style task polytope in raw units goes through the same path.
    raw_box = box.copy()
    raw_box[:, 3:] *= robot.characteristic_length
    from dataclasses import replace
    boxed = replace(robot, task_wrench_vertices=raw_box)
    np.testing.assert_allclose(boxed.margins(poses).capacity_raw, oracle, rtol=REL, atol=REL)


def test_zonotope_facets_match_hull():
    """The facet list of one W: every Qhull facet hyperplane is among the HSM hyperplanes."""
    rng = np.random.default_rng(3)
    robot = perturbed_default(rng, 8)
    W = robot.wrench_matrix(random_poses(rng, 1, [1, 1, 0.5], [2, 3, 1.5]))[0]
    A, b = mg.zonotope_facets(W, robot.t_min, robot.t_max)
    import itertools
    from scipy.spatial import ConvexHull
    corners = np.array(list(itertools.product((robot.t_min, robot.t_max), repeat=8))) @ W.T
    hull = ConvexHull(corners)
    for eq in hull.equations[::7]:
        match = np.abs(A @ eq[:6] - 1.0) < 1e-9
        assert match.any()
        np.testing.assert_allclose(b[match], -eq[6], rtol=1e-9, atol=1e-9)
    assert np.all(corners @ A.T <= b + 1e-9)


def test_task_space_capacity_equals_qhull(oracle_results):
    """wrench_space="task": the same poses against Qhull of the 2^m vertices projected on (fx, fy, fz, mz)."""
    rows = list(mg.TASK_ROWS)
    signs = []
    for m, kind, robot, poses, W, oracle, batch, single in oracle_results:
        tasks = robot.homogenized_task_wrenches()[:, rows]
        want = np.array([qhull_capacity(w[rows], tasks, robot.t_min, robot.t_max) for w in W])
        got = robot.margins(poses, wrench_space="task").capacity_raw
        err = np.abs(got - want) / np.maximum(np.abs(want), 1.0)
        assert err.max() <= REL, (m, kind, int(err.argmax()), got[err.argmax()], want[err.argmax()])
        signs.append(np.sign(want))
    signs = np.concatenate(signs)
    assert (signs > 0).sum() >= 60 and (signs < 0).sum() >= 20
