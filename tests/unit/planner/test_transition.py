"""Transition law (eqs. 12-13) against scipy's slerp and closed forms."""
import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from cdpr_model import yaw_quaternion
from cdpr_planner import interpolate, pose_distance, rotation_angle, slerp
from cdpr_planner.transition import transition


def _random_quats(rng, n):
    return Rotation.random(n, random_state=rng.integers(1 << 30)).as_quat()


def test_slerp_matches_scipy_and_is_unit():
    rng = np.random.default_rng(1)
    qs = _random_quats(rng, 40)
    lam = np.linspace(0, 1, 11)
    for a, b in zip(qs[:-1], qs[1:]):
        ours = slerp(a, b, lam)
        ref = Slerp([0, 1], Rotation.from_quat([a, b]))(lam).as_quat()
        assert np.allclose(np.linalg.norm(ours, axis=1), 1.0, atol=1e-12)
        # same rotation (q and -q are equal rotations)
        assert np.allclose(np.abs(np.sum(ours * ref, axis=1)), 1.0, atol=1e-9)


def test_slerp_endpoints_and_shorter_arc():
    a = yaw_quaternion(0.3)
    b = -yaw_quaternion(0.3 + 1.0)          # same rotation as +q, negative hemisphere
    out = slerp(a, b, np.array([0.0, 0.5, 1.0]))
    assert np.allclose(out[0], a)
    assert np.isclose(abs(out[2] @ b), 1.0)
    # the shorter arc: the midpoint is the rotation by 0.8 rad, not 0.8 + π
    assert np.isclose(2 * np.arctan2(out[1, 2], out[1, 3]) % (2 * np.pi), 0.8, atol=1e-12)


def test_slerp_rowwise_batch_matches_pairwise():
    rng = np.random.default_rng(2)
    a, b = _random_quats(rng, 5), _random_quats(rng, 5)
    t = rng.random(5)
    batch = slerp(a, b, t)
    for i in range(5):
        assert np.allclose(batch[i], slerp(a[i], b[i], t[i]))


def test_transition_lambda_behaviour():
    p1 = np.array([1.0, 1.0, 1.0, *yaw_quaternion(0.2)])
    p2 = np.array([2.0, 3.0, 0.5, *yaw_quaternion(1.0)])
    for lam in (0.0, 0.05, 0.3, 1.0):
        x = transition(p1, p2, lam)
        assert np.allclose(x[:3], p1[:3] + lam * (p2[:3] - p1[:3]))
        # rotation angle from p1 grows linearly with λ (constant angular rate of slerp)
        assert np.isclose(rotation_angle(p1[3:], x[3:]), lam * 0.8, atol=1e-9)
        assert np.isclose(np.linalg.norm(x[3:]), 1.0)


def test_near_identical_quaternions_do_not_produce_nan():
    a = yaw_quaternion(0.5)
    b = yaw_quaternion(0.5 + 1e-12)
    out = slerp(a, b, np.array([0.25, 0.75]))
    assert np.all(np.isfinite(out))
    assert np.allclose(out, a, atol=1e-9)


def test_interpolate_and_metric():
    a = np.array([0.0, 0.0, 0.0, *yaw_quaternion(0.0)])
    b = np.array([3.0, 4.0, 0.0, *yaw_quaternion(np.pi / 2)])
    pts = interpolate(a, b, np.linspace(0, 1, 5))
    assert np.allclose(pts[0], a) and np.allclose(pts[-1][:3], b[:3])
    d = pose_distance(pts, a, 0.25)
    assert np.allclose(d, np.linspace(0, 1, 5) * (5.0 + 0.25 * np.pi / 2))
