"""The compiled margins kernel (cdpr_model.margins.jit, numba) against the numpy kernel and the SVD reference.

The numpy fast kernel stays the oracle and the fallback: both paths must give the same γC, γD
and feasibility on tilted, yaw-only, near-floor and near-ceiling poses (γD down to 0.004, where
both hand the pose to the reference kernel), at every batch size, and the same errors.
"""
from __future__ import annotations

import numpy as np
import pytest

from cdpr_model import PoseError
from cdpr_model import margins as mg
from cdpr_model.margins import jit
from cdpr_model.poses import pose_from_xyz_yaw

from model_testlib import random_poses


@pytest.fixture
def numpy_kernel(monkeypatch):
    monkeypatch.setattr(mg, "use_jit", False)


@pytest.fixture(scope="module")
def poses(robot):
    rng = np.random.default_rng(5)
    tilted = random_poses(rng, 600, robot.frame_min + [0.2, 0.2, 0.1], robot.frame_max - [0.2, 0.2, 0.3],
                          max_tilt=0.6)
    xyz = rng.uniform(robot.frame_min + 0.02, robot.frame_max - 0.02, (400, 3))
    xyz[:200, 2] = rng.choice([0.03, 2.60, 2.70, 2.745, 2.752], 200)
    yaw = pose_from_xyz_yaw(xyz, rng.uniform(-np.pi, np.pi, 400))
    return np.vstack([tilted, yaw])[rng.permutation(1000)]


def test_numba_is_there_and_used(robot):
    """numba is pinned in requirements/lock.txt: the compiled kernel must be active."""
    assert jit.AVAILABLE and mg.use_jit
    jit.warm_up(robot)
    assert jit.compile_seconds is not None and jit.compile_seconds >= 0


def _both(robot, p, monkeypatch):
    a = robot.margins(p)
    monkeypatch.setattr(mg, "use_jit", False)
    b = robot.margins(p)
    monkeypatch.setattr(mg, "use_jit", True)
    return a, b


@pytest.mark.parametrize("n", [1, 2, 3, 16, 47, 129, 1000])
def test_compiled_equals_numpy_kernel(robot, poses, monkeypatch, n):
    a, b = _both(robot, poses[:n], monkeypatch)
    scale = np.maximum(np.abs(b.capacity_raw), 1.0)
    assert np.max(np.abs(a.capacity_raw - b.capacity_raw) / scale) <= 1e-10
    np.testing.assert_allclose(a.dexterity, b.dexterity, rtol=1e-9, atol=1e-13)
    np.testing.assert_array_equal(a.wrench_feasible, b.wrench_feasible)


def test_the_mix_has_both_signs_and_ill_conditioned_poses(robot, poses, numpy_kernel):
    ms = robot.margins(poses)
    assert (ms.capacity_raw > 0).sum() > 100 and (ms.capacity_raw < 0).sum() > 50
    assert (ms.dexterity < mg.FAST_PATH_MIN_DEXTERITY).any()


@pytest.mark.parametrize("use_jit", [True, False])
def test_both_kernels_match_the_svd_reference(robot, poses, monkeypatch, use_jit):
    monkeypatch.setattr(mg, "use_jit", use_jit)
    p = poses[:200]
    W = robot.wrench_matrix(p)
    raw = mg.hsm_capacity(W, robot.homogenized_task_wrenches_at(p)[0], robot.t_min, robot.t_max)
    ms = robot.margins(p)
    assert np.max(np.abs(ms.capacity_raw - raw) / np.maximum(np.abs(raw), 1.0)) <= 1e-9
    np.testing.assert_allclose(ms.dexterity, 1.0 / np.linalg.cond(W.transpose(0, 2, 1)), rtol=1e-9, atol=1e-15)


@pytest.mark.parametrize("bad", [
    [1.0, 1.0, np.nan, 0, 0, 0, 1],          # NaN
    [1.0, 1.0, 1.0, 0, 0, 0.3, 1],           # not a unit quaternion
    [1e4, 1.0, 1.0, 0, 0, 0, 1],             # far outside the frame
])
def test_unusual_poses_take_the_general_path_and_its_error(robot, monkeypatch, bad):
    p = np.array([[1.5, 1.5, 1.0, 0, 0, 0, 1], bad], dtype=np.float64)
    errors = []
    for flag in (True, False):
        monkeypatch.setattr(mg, "use_jit", flag)
        with pytest.raises(PoseError) as exc:
            robot.margins(p)
        errors.append(str(exc.value))
    assert errors[0] == errors[1]


@pytest.mark.parametrize("compiled", [False, True])
def test_eigenvalue_extremes_of_the_gram_matrix(robot, compiled):
    """γD's λ_min / λ_max by tridiagonal QL against LAPACK's eigvalsh: random Gram matrices W Wᵀ
    (well and badly conditioned, κ up to 1e4), diagonal ones, repeated eigenvalues, a tiny
    off-diagonal coupling. ``compiled=False`` runs the Python source numba compiles."""
    jit.warm_up(robot)
    fn = jit._sym_eig_fast if compiled else jit._sym_eig_ql
    if not compiled:
        assert fn is not jit._sym_eig_fast
    rng = np.random.default_rng(11)
    mats = []
    for t in range(300):
        w = rng.normal(size=(6, 8)) * np.logspace(0, -rng.uniform(0, 4), 6)[:, None]
        mats.append(w @ w.T)
    mats += [np.diag(rng.uniform(0.1, 2.0, 6)), 2.0 * np.eye(6), np.diag([1.0, 1.0, 1.0, 3.0, 3.0, 0.5])]
    g = np.diag(rng.uniform(0.1, 2.0, 6))
    g[0, 1] = g[1, 0] = 1e-20
    mats.append(g)
    for g in mats:
        lo, hi = fn(g, np.empty((6, 6)), np.empty((2, 6)))
        ev = np.linalg.eigvalsh(g)
        assert abs(lo - ev[0]) <= 1e-14 * ev[-1] and abs(hi - ev[-1]) <= 1e-14 * ev[-1]


@pytest.mark.parametrize("n", [1, 3, 50, 1000])
def test_compiled_task_space_equals_the_general_path(robot, poses, monkeypatch, n):
    """γC in the task space (fx, fy, fz, mz) by the compiled kernel (4-D facet normals directly)
    against the general batched path (Gale duality; reference kernel for flagged poses), on
    tilted, yaw-only, near-floor and near-ceiling poses, ill-conditioned ones included."""
    p = poses[:n]
    a = robot.margins(p, wrench_space="task")
    monkeypatch.setattr(mg, "use_jit", False)
    b = robot.margins(p, wrench_space="task")
    assert np.max(np.abs(a.capacity_raw - b.capacity_raw) / np.maximum(np.abs(b.capacity_raw), 1.0)) <= 1e-10
    np.testing.assert_allclose(a.dexterity, b.dexterity, rtol=1e-9, atol=1e-13)
    np.testing.assert_array_equal(a.wrench_feasible, b.wrench_feasible)
    if n == 1000:      # the sample has both signs and poses the kernel hands to the reference kernel
        assert (b.capacity_raw > 0).sum() > 100 and (b.capacity_raw < 0).sum() > 50
        assert (b.dexterity < mg.FAST_PATH_MIN_DEXTERITY).any()


def test_eigenvalue_ql_falls_back_and_ends_on_a_non_finite_matrix(robot):
    """QL cannot converge on NaN entries: after its 30 iterations it hands the matrix to the
    Jacobi sweeps, which end too (50 sweeps at most) — NaN out, no hang, no exception. A finite
    matrix never takes that path (the test above)."""
    jit.warm_up(robot)
    g = np.eye(6)
    g[2, 3] = g[3, 2] = np.nan
    lo, hi = jit._sym_eig_fast(g, np.empty((6, 6)), np.empty((2, 6)))
    assert np.isnan(lo) or np.isnan(hi)
    lo, hi = jit._sym_eig_fast(2.0 * np.eye(6), np.empty((6, 6)), np.empty((2, 6)))
    assert (lo, hi) == (2.0, 2.0)
