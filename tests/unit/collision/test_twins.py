"""The single-query fast paths against the batch implementations they twin (same answers).

``state_valid(pose)`` and ``motion_valid(a, b)`` run their own code (``collision.state.
state_valid_one`` / ``collision.motion.motion_valid_one``: a batch of one would be 3-4x
slower); the motion check's soundness depends on both agreeing. Checked on random poses and
motions (translations, yaws, tilts) and on near-contact ones found by bisection to within
0.1 mm of a decision, for the default robot (Gram-form cable/cable) and a robot whose cables
share anchors (general segment/segment routine). Also the scalar rotation fast paths of
``rotations`` against their batch forms.

Motions are compared up to GJK's accuracy: the two paths compute the swept sets' vertices
with different (equally exact) formulas, and libccd's GJK answers input changes of 1e-16 m
with distance changes of a few µm on curved shapes (seen: 6 µm, triangle vs tilted
cylinder). A motion whose GJK distance lies within ``GJK_BAND`` of its threshold in either
path may be decided either way; those (a few of the near-contact ones) are set aside.
"""
from __future__ import annotations

import numpy as np
import pytest
import yaml

from cdpr_model import RobotModel, Scene, rotations
from cdpr_model.collision import motion as motion_mod
from cdpr_model.collision.motion import motion_valid_one, motions_valid
from cdpr_model.collision import jit as collision_jit
from cdpr_model.collision import jit_motion
from cdpr_model.collision.state import state_valid_one, state_valid_one_fast, states_valid, states_valid_fast
from cdpr_model.paths import config_path
from cdpr_model.rotations import interpolate_poses


GJK_BAND = 2e-5     # [m]


class GjkMargins:
    """Wraps the motion narrow phase: the smallest |GJK distance - threshold| since reset."""

    def __init__(self, monkeypatch):
        self.least = np.inf
        inner = motion_mod._narrow_hit

        def hit(g, kind, verts, k, thr):
            obj = g.plat_local if kind == "quad" else g.fcl_obs[k]
            d = g.triangle_distance(*verts, obj) if kind == "tri" else g.convex_distance(verts, obj)
            self.least = min(self.least, abs(d - thr))
            return inner(g, kind, verts, k, thr)
        monkeypatch.setattr(motion_mod, "_narrow_hit", hit)

    def margin(self, fn, *args):
        self.least = np.inf
        out = fn(*args)
        return out, self.least


def _quat(rng, n, max_tilt):
    axis = rng.normal(size=(n, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    ang = rng.uniform(0.0, max_tilt, n)
    tilt = np.concatenate([np.sin(ang / 2)[:, None] * axis, np.cos(ang / 2)[:, None]], 1)
    yaw = rotations.yaw_quaternion(rng.uniform(-0.6, 0.3, n))
    return rotations.quaternion_multiply(yaw, tilt)


def random_poses(scene, n, rng, max_tilt=0.3):
    centres = np.array([o.pose[:3] for o in scene.obstacles])
    pos = centres[rng.integers(0, len(centres), n)] + rng.normal(0.0, 0.35, (n, 3))
    pos = np.where(rng.random((n, 1)) < 0.3, rng.uniform([0.3, 0.3, 0.1], [3.4, 3.9, 2.0], (n, 3)), pos)
    pos = np.clip(pos, [0.2, 0.2, 0.09], [3.47, 4.04, 2.3])
    return np.concatenate([pos, _quat(rng, n, max_tilt)], 1)


def random_motions(scene, n, rng):
    a = random_poses(scene, n, rng, max_tilt=0.2)
    d = rng.normal(size=(n, 3))
    d *= rng.uniform(0.0, 0.25, (n, 1)) / np.linalg.norm(d, axis=1, keepdims=True)
    kind = rng.integers(0, 3, n)                     # 0: translation, 1: + yaw, 2: + tilt and yaw
    q = a[:, 3:].copy()
    yaw = rotations.yaw_quaternion(rng.uniform(-0.25, 0.25, n))
    q = np.where((kind >= 1)[:, None], rotations.quaternion_multiply(yaw, q), q)
    q = np.where((kind == 2)[:, None], rotations.quaternion_multiply(_quat(rng, n, 0.2), q), q)
    b = np.concatenate([np.clip(a[:, :3] + d, [0.2, 0.2, 0.09], [3.47, 4.04, 2.3]), q], 1)
    return a, b


def near_contact_poses(scene, poses, valid, rng, n_pairs):
    """Poses within ~0.1 mm of a state decision: bisection between a valid and an invalid pose."""
    good, bad = poses[valid], poses[~valid]
    ia = rng.integers(0, len(good), n_pairs)
    ib = rng.integers(0, len(bad), n_pairs)
    lo, hi = good[ia], bad[ib]                       # lo valid, hi invalid
    for _ in range(14):
        mid = np.array([interpolate_poses(x, y, [0.5])[0] for x, y in zip(lo, hi)])
        ok = states_valid(scene.model, mid)
        lo = np.where(ok[:, None], mid, lo)
        hi = np.where(ok[:, None], hi, mid)
    return np.concatenate([lo, hi])


def bisect_motion_ends(scene, a, b):
    """For rejected motions ``a -> b``: the last accepted end and the first rejected one, within
    1/1024 of the motion (10 bisections of ``motions_valid``): ``(end_ok, end_bad)``."""
    lo, hi = np.zeros(len(a)), np.ones(len(a))       # motion a -> end(lo) valid, a -> end(hi) not

    def end(t):
        return np.array([interpolate_poses(x, y, [s])[0] for x, y, s in zip(a, b, t)])
    for _ in range(10):
        mid = 0.5 * (lo + hi)
        good = motions_valid(scene.model, a, end(mid))
        lo, hi = np.where(good, mid, lo), np.where(good, hi, mid)
    return end(lo), end(hi)


def near_contact_motions(scene, a, b, ok, n_max):
    """Motions whose end is shortened to within 1/1024 of their length (<= 0.25 mm) of the
    decision (start state valid)."""
    start_ok = states_valid(scene.model, a)
    sel = np.nonzero(~ok & start_ok)[0][:n_max]
    a = a[sel]
    good, bad = bisect_motion_ends(scene, a, b[sel])
    return np.concatenate([a, a]), np.concatenate([good, bad])


@pytest.fixture(scope="module")
def shared_scene(mixed_scene):
    doc = yaml.safe_load(config_path("robot", "icra2021_8cable.yaml").read_text())
    doc["anchor_points"] = [doc["anchor_points"][j] for j in (0, 1, 1, 0, 4, 5, 5, 4)]   # shared anchors
    scene = Scene(RobotModel.from_dict(doc), mixed_scene.obstacles)
    assert not scene.model.cc_lean
    return scene


@pytest.mark.parametrize("which", ["mixed", "icra", "shared"])
def test_state_twins_agree(which, mixed_scene, icra, shared_scene):
    scene = {"mixed": mixed_scene, "icra": icra, "shared": shared_scene}[which]
    rng = np.random.default_rng({"mixed": 1, "icra": 2, "shared": 3}[which])
    poses = random_poses(scene, 1500, rng)
    batch = states_valid(scene.model, poses)
    assert 0.1 < batch.mean() < 0.9
    near = near_contact_poses(scene, poses, batch, rng, 150)
    near_batch = states_valid(scene.model, near)
    assert 0.3 < near_batch.mean() < 0.7              # both sides of the decisions
    allp = np.concatenate([poses, near])
    single = np.array([state_valid_one(scene.model, p) for p in allp])
    np.testing.assert_array_equal(single, np.concatenate([batch, near_batch]))
    # and through the facade, (7,) and (1, 7)
    assert [bool(scene.state_valid(p)[0]) for p in near[:40]] == near_batch[:40].tolist()
    assert [bool(scene.state_valid(p[None])[0]) for p in near[:40]] == near_batch[:40].tolist()


@pytest.mark.skipif(not collision_jit.AVAILABLE, reason="numba not installed (the numpy paths serve)")
@pytest.mark.parametrize("which", ["mixed", "icra", "shared"])
def test_compiled_state_broad_phase_agrees(which, mixed_scene, icra, shared_scene):
    """The numba broad phase (collision.jit) + GJK on its survivors = the numpy batch path, on
    random and near-contact poses, for a batch and pose by pose; each of its codes occurs."""
    scene = {"mixed": mixed_scene, "icra": icra, "shared": shared_scene}[which]
    rng = np.random.default_rng({"mixed": 21, "icra": 22, "shared": 23}[which])
    poses = random_poses(scene, 1500, rng)
    ref = states_valid(scene.model, poses)
    near = near_contact_poses(scene, poses, ref, rng, 150)
    allp = np.concatenate([poses, near])
    ref = np.concatenate([ref, states_valid(scene.model, near)])
    np.testing.assert_array_equal(states_valid_fast(scene.model, allp), ref)
    np.testing.assert_array_equal([state_valid_one_fast(scene.model, p) for p in allp], ref)
    codes = np.bincount(collision_jit.broad_phase(scene.model, allp)[0], minlength=4)
    if which == "shared":                      # no Gram form: every pose past the frame test falls back
        assert codes[collision_jit.FALLBACK] > 0 and codes[collision_jit.NARROW] == 0
    else:
        assert codes[collision_jit.INVALID] > 0 and codes[collision_jit.FREE] > 0
        assert codes[collision_jit.NARROW] > 20 and codes[collision_jit.FALLBACK] == 0
    # switched off at run time, the fast entry points are the numpy paths
    collision_jit.use_jit = False
    try:
        np.testing.assert_array_equal(states_valid_fast(scene.model, near), ref[len(poses):])
    finally:
        collision_jit.use_jit = True


@pytest.mark.parametrize("which", ["mixed", "icra", "shared"])
def test_motion_twins_agree(which, mixed_scene, icra, shared_scene, monkeypatch):
    scene = {"mixed": mixed_scene, "icra": icra, "shared": shared_scene}[which]
    rng = np.random.default_rng({"mixed": 11, "icra": 12, "shared": 13}[which])
    a, b = random_motions(scene, 600, rng)
    batch = motions_valid(scene.model, a, b)
    assert 0.1 < batch.mean() < 0.9
    na, nb = near_contact_motions(scene, a, b, batch, 60)
    near_batch = motions_valid(scene.model, na, nb)
    assert len(na) >= 30 and 0.3 < near_batch.mean() < 0.7
    gjk = GjkMargins(monkeypatch)
    A, B = np.concatenate([a, na]), np.concatenate([b, nb])
    rows = [(gjk.margin(motion_valid_one, scene.model, x, y), gjk.margin(motions_valid, scene.model, x[None], y[None]))
            for x, y in zip(A, B)]
    single = np.array([s for (s, _), _ in rows])
    alone = np.array([bool(m[0]) for _, (m, _) in rows])
    sure = np.array([min(ms, mb) > GJK_BAND for (_, ms), (_, mb) in rows])
    np.testing.assert_array_equal(alone, np.concatenate([batch, near_batch]))      # a batch of one = its row
    assert sure[:len(a)].mean() > 0.99 and sure[len(a):].sum() >= 15       # most near-contact ones are decided by GJK
    np.testing.assert_array_equal(single[sure], np.concatenate([batch, near_batch])[sure])
    assert [scene.motion_valid(x, y) for x, y in zip(na[:20], nb[:20])] == single[len(a):len(a) + 20].tolist()


@pytest.mark.skipif(not collision_jit.AVAILABLE, reason="numba not installed (the numpy paths serve)")
@pytest.mark.parametrize("which", ["mixed", "icra", "shared"])
def test_compiled_motion_broad_phase_agrees(which, mixed_scene, icra, shared_scene, monkeypatch):
    """The numba motion broad phase (collision.jit_motion) + GJK on its surviving swept sets =
    the numpy batch path, on random and near-contact motions (up to GJK's accuracy, as above);
    batched and one by one through the facade."""
    scene = {"mixed": mixed_scene, "icra": icra, "shared": shared_scene}[which]
    rng = np.random.default_rng({"mixed": 31, "icra": 32, "shared": 33}[which])
    a, b = random_motions(scene, 800, rng)
    ref = motions_valid(scene.model, a, b)
    na, nb = near_contact_motions(scene, a, b, ref, 60)
    A, B = np.concatenate([a, na]), np.concatenate([b, nb])
    ref = np.concatenate([ref, motions_valid(scene.model, na, nb)])
    assert 0.1 < ref.mean() < 0.9
    gjk = GjkMargins(monkeypatch)
    rows = [gjk.margin(jit_motion.motions_valid_fast, scene.model, x[None], y[None]) for x, y in zip(A, B)]
    single = np.array([bool(v[0]) for v, _ in rows])
    sure = np.array([mg > GJK_BAND for _, mg in rows])
    assert sure[:len(a)].mean() > 0.99
    np.testing.assert_array_equal(single[sure], ref[sure])
    batch = jit_motion.motions_valid_fast(scene.model, A, B)
    np.testing.assert_array_equal(batch[sure], ref[sure])
    assert [scene.motion_valid(x, y) for x, y in zip(A[:40], B[:40])] == single[:40].tolist()
    codes = np.bincount(jit_motion.broad_phase(scene.model, A, B)[0], minlength=4)
    if which == "shared":                 # no Gram form: motions past the swept-set tests fall back
        assert codes[collision_jit.FALLBACK] > 0
    else:
        assert codes[collision_jit.INVALID] > 0 and codes[collision_jit.FREE] > 0
        assert codes[collision_jit.NARROW] > 5 and codes[collision_jit.FALLBACK] == 0


@pytest.mark.skipif(not collision_jit.AVAILABLE, reason="numba not installed (the numpy paths serve)")
def test_compiled_motion_check_falls_back_when_its_work_buffer_is_full(icra, monkeypatch):
    """Motions whose swept sets do not fit the work buffer take the numpy path, same answers."""
    rng = np.random.default_rng(41)
    a, b = random_motions(icra, 400, rng)
    ref = motions_valid(icra.model, a, b)
    monkeypatch.setattr(jit_motion, "WORK_CAP", 3)
    codes = jit_motion.broad_phase(icra.model, a, b)[0]
    assert np.count_nonzero(codes == collision_jit.FALLBACK) > 5
    np.testing.assert_array_equal(jit_motion.motions_valid_fast(icra.model, a, b), ref)


def test_rotation_fast_paths_match_batch_forms():
    rng = np.random.default_rng(4)
    q = rng.normal(size=(200, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    p = rng.normal(size=(200, 4))
    p /= np.linalg.norm(p, axis=1, keepdims=True)
    mats = rotations.rotation_matrices(q)
    np.testing.assert_array_equal(np.array([rotations.rotation_matrix(x) for x in q]), mats)
    ang, ax = rotations.relative_rotation(q, p)
    for j in range(200):
        a1, x1 = rotations.relative_rotation_one(q[j], p[j])
        assert abs(a1 - ang[j]) < 1e-12 and np.allclose(x1, ax[j], atol=1e-12)
    # identical orientations: angle 0, axis +z in both forms
    a0, x0 = rotations.relative_rotation_one(q[0], q[0])
    assert a0 == 0.0 and x0.tolist() == [0.0, 0.0, 1.0] and rotations.relative_rotation(q[0], q[0])[0] == 0.0
    # Rodrigues on vectors (rows of R^T are the columns of R) == the slerp of the quaternion
    t = np.linspace(0.0, 1.0, 7)
    Rt = rotations.rotate_vectors(mats.transpose(0, 2, 1), ax, ang[:, None] * t)          # (200, 7, 3, 3)
    quats = rotations.rotate_quaternions(q[:, None], ax[:, None], ang[:, None] * t)        # (200, 7, 4)
    np.testing.assert_allclose(Rt.transpose(0, 1, 3, 2), rotations.rotation_matrices(quats).reshape(200, 7, 3, 3),
                               atol=1e-12)
    np.testing.assert_allclose(quats[:, -1] * np.sign(np.sum(quats[:, -1] * p, axis=1))[:, None], p, atol=1e-12)
    # the capsule frame of the narrow phase: an orthonormal matrix whose z column is +-u
    u = rng.normal(size=(50, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    for x in u:
        m = rotations.rotation_z_to(x)
        np.testing.assert_allclose(m.T @ m, np.eye(3), atol=1e-12)
        assert abs(np.linalg.det(m) - 1.0) < 1e-12 and abs(abs(m[:, 2] @ x) - 1.0) < 1e-12
