"""State checks and clearances against a brute-force oracle (dense points, analytic distances).

1000 random poses (all orientations up to 0.35 rad tilt, any yaw), concentrated near the
obstacles of a scene holding every shape (boxes axis-aligned/yawed/tilted, spheres,
cylinders upright/tilted). The oracle evaluates distances on points along the cables and on
the platform's surface (coarse grid, then 0.5-1 mm grids around the minimum; distances to
convex sets are convex along a segment and on a face, so the refinement finds the minimum to
the grid resolution) with closed-form point-to-box/sphere/cylinder/segment distances.
"""
from __future__ import annotations

import numpy as np
import pytest

import collision_oracle as orc

RES = 1e-3          # oracle resolution [m]: poses closer than this to a decision are not compared
N_POSES = 1000
WINDOW = 0.3        # platform/obstacle pairs whose bounding spheres are farther are not sampled [m]
GJK_TOL = 1e-3      # FCL's GJK may overestimate a distance by this much [m] (seen: 0.9 mm, capsule/tilted cylinder)


def random_poses(scene, n, rng):
    centres = np.array([o.pose[:3] for o in scene.obstacles])
    near = centres[rng.integers(0, len(centres), n)] + rng.normal(0.0, 0.35, (n, 3))
    uni = rng.uniform([0.3, 0.3, 0.1], [3.4, 3.9, 2.0], (n, 3))
    pos = np.where(rng.random((n, 1)) < 0.7, near, uni)
    pos = np.clip(pos, [0.2, 0.2, 0.09], [3.47, 4.04, 2.3])
    axis = rng.normal(size=(n, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    tilt = rng.uniform(0, 0.35, n)
    q_tilt = np.concatenate([np.sin(tilt / 2)[:, None] * axis * [1, 1, 0], np.cos(tilt / 2)[:, None]], 1)
    q_tilt /= np.linalg.norm(q_tilt, axis=1, keepdims=True)
    yaw = rng.uniform(-np.pi, np.pi, n)
    q_yaw = np.stack([np.zeros(n), np.zeros(n), np.sin(yaw / 2), np.cos(yaw / 2)], 1)
    # q = q_yaw * q_tilt (Hamilton), written out to stay independent of the library
    x1, y1, z1, w1 = q_yaw.T
    x2, y2, z2, w2 = q_tilt.T
    q = np.stack([w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2, w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
                  w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2, w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2], 1)
    return np.concatenate([pos, q], 1)


def oracle(scene, poses):
    rb = scene.robot
    r = rb.cable_radius
    R = orc.quat_to_matrix(poses[:, 3:])
    A = rb.exit_points
    b = rb.anchor_points
    B = poses[:, None, :3] + np.einsum("nij,mj->nmi", R, b)
    n, m = B.shape[:2]
    out = {}
    # cable / obstacle
    co = np.full(n, np.inf)
    for ob in scene.obstacles:
        def f(pts, ob=ob):
            return orc.shape_distance(pts, ob.shape, ob.dimensions, ob.pose)
        d = orc.segment_min(f, np.broadcast_to(A, B.shape), B) - r
        co = np.minimum(co, d.min(axis=1))
    out["cable_obstacle"] = co
    # platform / obstacle (only poses where the bounding spheres come close)
    half = 0.5 * rb.platform_size
    po = np.full(n, np.inf)
    for ob in scene.obstacles:
        near = np.linalg.norm(poses[:, :3] - ob.pose[:3], axis=1) - np.linalg.norm(half) - ob.bounding_radius < WINDOW
        idx = np.nonzero(near)[0]
        if idx.size == 0:
            continue
        Rn, pn = R[idx], poses[idx, :3]

        def f(x, ob=ob, Rn=Rn, pn=pn):
            x = np.broadcast_to(x, (len(pn),) + x.shape[-2:]) if x.ndim == 2 else x
            world = pn[:, None, :] + np.einsum("nij,npj->npi", Rn, x)
            return orc.shape_distance(world, ob.shape, ob.dimensions, ob.pose)
        po[idx] = np.minimum(po[idx], orc.box_min(f, half, coarse=0.01, fine=0.001))
    # obstacles skipped above are >= WINDOW away: a minimum >= WINDOW is not known exactly
    out["platform_obstacle"] = np.where(po < WINDOW, po, np.nan)
    # cable / cable, shared end points excluded by shared_end_exclusion on both cables
    e = scene.shared_end_exclusion
    cc = np.full(n, np.inf)
    for i in range(m):
        for k in range(i + 1, m):
            p1, q1 = np.broadcast_to(A[i], (n, 3)).copy(), B[:, i].copy()
            p2, q2 = np.broadcast_to(A[k], (n, 3)).copy(), B[:, k].copy()
            u1 = (p1 - q1) / np.linalg.norm(p1 - q1, axis=1, keepdims=True)
            u2 = (p2 - q2) / np.linalg.norm(p2 - q2, axis=1, keepdims=True)
            if np.allclose(b[i], b[k]):
                q1, q2 = q1 + e * u1, q2 + e * u2
            if np.allclose(A[i], A[k]):
                p1, p2 = p1 - e * u1, p2 - e * u2
            d = orc.segment_min(lambda pts: orc.point_segment(pts, p2[:, None], q2[:, None]), p1, q1) - 2 * r
            cc = np.minimum(cc, d)
    out["cable_cable"] = cc
    # cable / platform, beyond anchor_exclusion from the cable's own anchor (platform frame)
    Ap = np.einsum("nji,nmj->nmi", R, A[None] - poses[:, None, :3])
    u = (Ap - b) / np.linalg.norm(Ap - b, axis=2, keepdims=True)
    s0 = b + scene.anchor_exclusion * u
    cp = orc.segment_min(lambda pts: np.linalg.norm(np.maximum(np.abs(pts) - half, 0), axis=-1), s0, Ap) - r
    out["cable_platform"] = cp.min(axis=1)
    # platform / frame and floor: corners
    corners = poses[:, None, :3] + np.einsum("nij,cj->nci", R, orc.box_surface_points(half, 10.0))
    lo = rb.frame_min.copy()
    lo[2] = scene.floor_z
    out["platform_frame"] = np.minimum((corners - lo).min(axis=(1, 2)), (rb.frame_max - corners).min(axis=(1, 2)))
    return out


@pytest.fixture(scope="module")
def data(mixed_scene):
    rng = np.random.default_rng(20210530)
    poses = random_poses(mixed_scene, N_POSES, rng)
    return poses, oracle(mixed_scene, poses)


def test_pose_sample_is_informative(mixed_scene, data):
    """The sample must exercise both outcomes and near-contact distances for every class."""
    poses, ora = data
    valid = mixed_scene.state_valid(poses)
    assert 0.15 < valid.mean() < 0.85
    for key in ("cable_obstacle", "platform_obstacle", "cable_platform"):
        d = np.nan_to_num(ora[key], nan=WINDOW)
        assert np.sum((d > 0) & (d < 0.05)) >= 10, key
        assert np.sum(d <= 0) >= 10, key
    assert np.sum((ora["cable_cable"] > 0) & (ora["cable_cable"] < 0.05)) >= 10


@pytest.mark.parametrize("key", ["cable_obstacle", "platform_obstacle", "cable_cable", "cable_platform",
                                 "platform_frame"])
def test_clearance_matches_oracle(mixed_scene, data, key):
    poses, ora = data
    got = getattr(mixed_scene.clearances(poses), key)
    ref = ora[key]
    if key == "platform_frame":
        np.testing.assert_allclose(got, ref, atol=1e-9)
        return
    sep = ref > RES
    finite = np.isfinite(ref) & sep
    # separated pairs: exact distance within 1 mm; the oracle is an upper bound (a min over points)
    assert np.all(np.abs(got[finite] - ref[finite]) <= 1e-3), np.max(np.abs(got[finite] - ref[finite]))
    assert np.all(got[finite] <= ref[finite] + GJK_TOL)
    assert np.all(np.isinf(got[np.isinf(ref)]))
    # overlapping bodies are reported as -1
    over = ref <= -RES
    assert np.all(got[over] == -1.0)


def test_state_valid_matches_oracle(mixed_scene, data):
    poses, ora = data
    c = mixed_scene.safety_clearance
    po = np.nan_to_num(ora["platform_obstacle"], nan=WINDOW)
    margin = np.minimum.reduce([ora["cable_obstacle"] - c, po - c, ora["cable_cable"] - c,
                                ora["cable_platform"] - mixed_scene.cable_platform_clearance, ora["platform_frame"] + mixed_scene.contact_tolerance])
    decided = np.abs(margin) > RES
    assert decided.sum() >= 0.95 * len(poses)
    got = mixed_scene.state_valid(poses)
    np.testing.assert_array_equal(got[decided], margin[decided] > 0)


def test_collisions_agree_with_state_valid_and_name_pairs(mixed_scene, data):
    poses, ora = data
    valid = mixed_scene.state_valid(poses[:300])
    labels = set()
    for pose, ok in zip(poses[:300], valid):
        hits = mixed_scene.collisions(pose)
        assert (len(hits) == 0) == ok
        labels |= {h.label.split("/")[0].split("_")[0] + "/" + h.label.split("/")[1].split("_")[0] for h in hits}
    # every pair class shows up among the sampled collisions
    for cls in ("cable/box", "cable/ball", "cable/cyl", "platform/box", "cable/cable", "cable/platform"):
        assert cls in labels, (cls, labels)


def test_single_pose_calls_match_oracle(mixed_scene, data):
    """The one-pose path of state_valid (its own code) against the same oracle."""
    poses, ora = data
    c = mixed_scene.safety_clearance
    po = np.nan_to_num(ora["platform_obstacle"], nan=WINDOW)
    margin = np.minimum.reduce([ora["cable_obstacle"] - c, po - c, ora["cable_cable"] - c,
                                ora["cable_platform"] - mixed_scene.cable_platform_clearance,
                                ora["platform_frame"] + mixed_scene.contact_tolerance])
    decided = np.abs(margin) > RES
    single = np.array([mixed_scene.state_valid(p)[0] for p in poses])
    np.testing.assert_array_equal(single[decided], margin[decided] > 0)
    # a (1, 7) array takes the same path
    assert [mixed_scene.state_valid(p[None])[0] for p in poses[:50]] == single[:50].tolist()
