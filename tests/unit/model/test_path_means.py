"""Arc-length and time means along a path (cdpr_model.path_means, issue 22) against a uniform
1 mm (1 ms) resampling: the margins evaluated at the resampled poses, a plain mean of those."""
from __future__ import annotations

import numpy as np
import pytest

from cdpr_model import pose_from_xyz_yaw
from cdpr_model.errors import CdprError
from cdpr_model.path_means import arc_lengths, path_means, trapezoid_mean
from cdpr_model.rotations import slerp

ANGLE_WEIGHT = 0.25


def _resample(poses: np.ndarray, step: float, angle_weight: float) -> np.ndarray:
    """Poses every ``step`` of the pose metric along the lerp + slerp polyline (own code)."""
    out = [poses[:1]]
    for a, b in zip(poses[:-1], poses[1:]):
        dot = min(1.0, abs(float(a[3:] @ b[3:])))
        d = np.linalg.norm(b[:3] - a[:3]) + angle_weight * 2.0 * np.arccos(dot)
        n = max(1, int(round(d / step)))
        t = np.arange(1, n + 1) / n
        out.append(np.column_stack([a[:3] + t[:, None] * (b[:3] - a[:3]), slerp(a[3:], b[3:], t)]))
    return np.concatenate(out)


@pytest.fixture(scope="module")
def uneven_path() -> np.ndarray:
    """A lift and a traverse with a yaw change, sampled 8× denser on its first quarter (where
    γC is highest), as a smoothed path is denser where it turns."""
    xyz = np.array([[1.8, 0.5, 0.3], [1.6, 1.2, 1.4], [1.2, 2.4, 1.6], [1.9, 3.2, 0.6]])
    fine = np.linspace(0.0, 1.0, 81)
    coarse = np.linspace(1.0, 3.0, 21)[1:]
    u = np.concatenate([fine, coarse])
    pos = np.column_stack([np.interp(u, np.arange(4), xyz[:, k]) for k in range(3)])
    return pose_from_xyz_yaw(pos, 0.3 * np.sin(u))


def test_arc_length_mean_matches_a_uniform_1mm_resampling(robot, uneven_path):
    cap = np.asarray(robot.margins(uneven_path).capacity, dtype=float)
    dense = _resample(uneven_path, 0.001, ANGLE_WEIGHT)
    oracle = float(np.mean(np.asarray(robot.margins(dense).capacity, dtype=float)))
    got = path_means(uneven_path, cap, angle_weight=ANGLE_WEIGHT)
    assert got.by_time is None
    assert got.length == pytest.approx(arc_lengths(dense, ANGLE_WEIGHT)[-1], rel=1e-3)
    assert got.by_length == pytest.approx(oracle, abs=2e-3)
    # the plain mean of the uneven samples is biased by their spacing: the test can tell them apart
    assert abs(float(np.mean(cap)) - oracle) > 5 * abs(got.by_length - oracle)


def test_time_mean_matches_a_uniform_1ms_resampling(robot, uneven_path):
    """Samples at uneven instants (slow at the start): the time mean of the linear interpolation."""
    n = uneven_path.shape[0]
    times = np.cumsum(np.concatenate([[0.0], np.linspace(0.08, 0.01, n - 1)]))
    vals = np.column_stack([np.asarray(robot.margins(uneven_path).capacity), np.linspace(0.0, 1.0, n) ** 2])
    got = path_means(uneven_path, vals, times=times, angle_weight=ANGLE_WEIGHT)
    t = np.arange(0.0, times[-1], 1e-3)
    oracle = [np.mean(np.interp(t, times, vals[:, k])) for k in range(2)]
    np.testing.assert_allclose(got.by_time, oracle, atol=2e-4)
    assert got.duration == pytest.approx(times[-1])
    assert trapezoid_mean(vals[:, 1], times) == pytest.approx(float(got.by_time[1]), abs=1e-12)


def test_degenerate_and_bad_inputs():
    p = pose_from_xyz_yaw(np.array([[1.0, 1.0, 1.0]] * 3), 0.0)
    m = path_means(p, np.array([1.0, 2.0, 6.0]), times=np.array([0.0, 0.0, 0.0]))
    assert m.by_length == pytest.approx(3.0) and m.by_time == pytest.approx(3.0) and m.length == 0.0
    with pytest.raises(CdprError):
        path_means(p, np.ones(2))
    with pytest.raises(CdprError):
        path_means(p, np.ones(3), times=np.array([0.0, 2.0, 1.0]))
    with pytest.raises(CdprError):
        trapezoid_mean(np.ones(3), np.array([0.0, 1.0]))
