"""Mesh obstacles: validation codes, convex parts that contain the surface, checks against an exact
triangle oracle (mesh_oracle: point and segment tests on the triangles, no convex parts, no FCL),
the incremental collision model, scenario files, and a plan around a mesh checked densely."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh
from scipy.spatial import ConvexHull, QhullError

import mesh_oracle as mo
from cdpr_model import Obstacle, RobotModel, Scene
from cdpr_model.collision import jit as collision_jit
from cdpr_model.collision import jit_motion
from cdpr_model.collision.motion import motions_valid
from cdpr_model.collision.state import states_valid, states_valid_fast
from cdpr_model.errors import ConfigError
from cdpr_model.meshes import MAX_TRIANGLES, MeshError, TriangleMesh, convex_parts
from cdpr_model.scenario import Obstacle as ScenarioObstacle

ROOT = Path(__file__).resolve().parents[3]
STL = ROOT / "config" / "scenarios" / "meshes" / "machine_part.stl"
ID = np.array([0.0, 0.0, 0.0, 1.0])


def torus(n_major=100, n_minor=50, R=0.3, r=0.08):
    t = trimesh.creation.torus(R, r, major_sections=n_major, minor_sections=n_minor)
    return TriangleMesh.from_arrays(t.vertices, t.faces)


def open_sheet():
    """A half cylinder surface (open, not closed): both sides count in the concavity."""
    t = trimesh.creation.cylinder(radius=0.3, height=0.8, sections=40)
    keep = t.triangles_center[:, 1] > 0.05
    return TriangleMesh.from_arrays(t.vertices, t.faces[keep])


@pytest.fixture(scope="module")
def part() -> TriangleMesh:
    return TriangleMesh.load(STL)


# ============================================================================ validation
GOOD_V = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]]
GOOD_T = [[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]]


@pytest.mark.parametrize("vertices, triangles, words", [
    ([[0, 0, np.nan], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]], "not finite"),
    ([[0, 0, np.inf], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]], "not finite"),
    (GOOD_V, np.zeros((0, 3), dtype=int), "no triangles"),
    (np.zeros((0, 3)), [[0, 1, 2]], "no vertices"),
    (GOOD_V, [[0, 1, 4]], "out of range"),
    (GOOD_V, [[0, -1, 2]], "out of range"),
    ([[0, 0, 0], [1, 0, 0], [2, 0, 0]], [[0, 1, 2]], "degenerate"),          # collinear: zero area
    (GOOD_V, [[0, 0, 1], [2, 2, 3]], "degenerate"),                          # repeated indices
    (GOOD_V, [[0, 1]], "shape"),
    ([[0, 0], [1, 0], [0, 1]], [[0, 1, 2]], "shape"),
    (GOOD_V, [[0, 1.5, 2]], "integers"),
    ([[0, 0, 0], [1e5, 0, 0], [0, 1, 0]], [[0, 1, 2]], "beyond"),
])
def test_malformed_meshes_are_refused_with_the_mesh_code(vertices, triangles, words):
    with pytest.raises(MeshError) as exc:
        TriangleMesh.from_arrays(vertices, triangles)
    assert exc.value.code == "MALFORMED_MESH" and words in str(exc.value)


def test_the_triangle_cap_refuses_a_million_triangles():
    with pytest.raises(MeshError, match="cap") as exc:
        TriangleMesh.from_arrays(GOOD_V, np.zeros((10 ** 6, 3), dtype=np.int64))
    assert exc.value.code == "MALFORMED_MESH" and str(MAX_TRIANGLES) in str(exc.value)
    assert MAX_TRIANGLES < 10 ** 6
    TriangleMesh.from_arrays(GOOD_V, np.tile(GOOD_T, (MAX_TRIANGLES // 4, 1)))       # at the cap: accepted


def test_degenerate_triangles_next_to_good_ones_are_dropped_and_vertices_merged():
    m = TriangleMesh.from_arrays(GOOD_V + [[0, 0, 0]], GOOD_T + [[0, 0, 1], [4, 1, 2]])
    assert m.num_triangles == 5 and m.dropped == 1              # [0, 0, 1] dropped; vertex 4 merged into 0
    assert m.vertices.shape == (4, 3)
    assert m.closed is False                                     # [0, 1, 2] repeats the edge 0 -> 1 of [0, 1, 3]
    tet = TriangleMesh.from_arrays(GOOD_V, GOOD_T)
    assert tet.closed and len(tet.parts) == 1 and tet.parts[0].concavity == pytest.approx(0.0, abs=1e-12)


def test_mesh_files_load_scaled_and_bad_files_name_the_file(tmp_path, part):
    assert part.num_triangles == 84 and part.closed
    twice = TriangleMesh.load(STL, scale=2.0)
    np.testing.assert_allclose(twice.extent, 2.0 * part.extent)
    stretched = TriangleMesh.load(STL, scale=[1.0, 2.0, 3.0])
    np.testing.assert_allclose(stretched.extent, part.extent * [1, 2, 3])
    for fmt in ("obj", "ply"):
        path = tmp_path / f"part.{fmt}"
        trimesh.Trimesh(part.vertices, part.triangles, process=False).export(path)
        again = TriangleMesh.load(path)
        assert again.num_triangles == 84
        np.testing.assert_allclose(np.sort(again.vertices, axis=0), np.sort(part.vertices, axis=0), atol=1e-6)
    with pytest.raises(MeshError, match="not found"):
        TriangleMesh.load(tmp_path / "nope.stl")
    junk = tmp_path / "junk.stl"
    junk.write_text("solid nothing\nendsolid\n")
    with pytest.raises(MeshError, match="junk.stl"):
        TriangleMesh.load(junk)
    for bad in (0.0, -1.0, [1.0, 2.0], float("nan"), "big"):
        with pytest.raises(MeshError, match="scale"):
            TriangleMesh.load(STL, scale=bad)


def test_shipped_machine_part_is_the_script_output():
    out = subprocess.run([sys.executable, str(ROOT / "scripts" / "make_machine_part.py"), "--check"],
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr
    assert STL.stat().st_size < 10_000


# ============================================================================ convex parts
def _inside_hull(points, verts, tol=1e-9):
    """Points (P, 3) within ``tol`` of the convex hull of ``verts`` (full-dimensional or flat)."""
    scale = max(float(np.ptp(verts, axis=0).max()), 1.0)
    try:
        eq = ConvexHull(verts).equations
        return (points @ eq[:, :3].T + eq[:, 3]).max(axis=1) <= tol * scale
    except QhullError:
        c = verts.mean(axis=0)
        _, _, vt = np.linalg.svd(verts - c)
        off = np.abs((points - c) @ vt[2]) <= tol * scale
        eq2 = ConvexHull((verts - c) @ vt[:2].T).equations
        return off & ((((points - c) @ vt[:2].T) @ eq2[:, :2].T + eq2[:, 2]).max(axis=1) <= tol * scale)


def _surface_samples(mesh, n_tri=None, per=4, seed=0):
    rng = np.random.default_rng(seed)
    tri = mesh.triangle_corners()
    if n_tri is not None and n_tri < len(tri):
        tri = tri[rng.choice(len(tri), n_tri, replace=False)]
    w = rng.dirichlet([1.0, 1.0, 1.0], size=(len(tri), per))
    pts = np.einsum("tkv,tvc->tkc", w, tri).reshape(-1, 3)
    return np.concatenate([tri.reshape(-1, 3), tri.mean(axis=1), pts])      # corners, centroids, random


@pytest.mark.parametrize("make, n_tri", [(lambda: TriangleMesh.load(STL), None), (torus, 1500), (open_sheet, None)])
def test_convex_parts_contain_the_whole_surface(make, n_tri):
    mesh = make()
    parts = mesh.parts
    pts = _surface_samples(mesh, n_tri)
    covered = np.zeros(len(pts), dtype=bool)
    for p in parts:
        covered |= _inside_hull(pts, p.vertices)
    assert covered.all(), f"{(~covered).sum()} of {len(pts)} surface points outside every part"
    assert all(p.concavity <= 0.01 + 1e-12 for p in parts) and len(parts) <= 128
    # the box and sphere the broad phase uses hold each part
    for p in parts:
        assert np.all(np.abs(p.vertices - p.centre) <= p.half_extents + 1e-12)
        assert np.linalg.norm(p.vertices - p.centre, axis=1).max() <= p.radius + 1e-12


def test_what_the_parts_add_beyond_the_solid_is_bounded_by_the_tolerance(part):
    """Points of the parts' hulls outside the solid are within the concavity tolerance of the
    surface (measured by sampling each hull's faces; docs/collision.md quotes the numbers)."""
    rng = np.random.default_rng(3)
    tri = part.triangle_corners()
    worst = 0.0
    for p in part.parts:
        faces = p.vertices[p.faces]
        w = rng.dirichlet([1.0, 1.0, 1.0], size=(len(faces), 20))
        pts = np.einsum("fkv,fvc->fkc", w, faces).reshape(-1, 3)
        out = ~mo.inside_solid(pts, tri)
        if out.any():
            worst = max(worst, float(mo.point_triangle(pts[out], tri).min(axis=1).max()))
    assert worst <= 0.01, worst


def test_parts_are_cached_and_deterministic(part):
    assert convex_parts(part) is part.parts
    again = TriangleMesh.load(STL)
    assert again.digest == part.digest and again.parts is part.parts            # shared by content
    fresh = convex_parts(again, tolerance=0.0099)
    assert len(fresh) == len(part.parts)
    for a, b in zip(fresh, part.parts):
        np.testing.assert_array_equal(a.vertices, b.vertices)


def test_oracle_agrees_with_brute_force_sampling():
    rng = np.random.default_rng(7)
    tri = rng.normal(size=(6, 3, 3))
    s0, s1 = rng.normal(size=(5, 3)), rng.normal(size=(5, 3))
    w = rng.dirichlet([1, 1, 1], size=4000)
    t = np.linspace(0, 1, 801)
    for k in range(6):
        cloud = w @ tri[k]                                                      # (4000, 3) on triangle k
        for j in range(5):
            seg = s0[j] + t[:, None] * (s1[j] - s0[j])
            brute = np.sqrt(((seg[:, None] - cloud[None]) ** 2).sum(-1)).min()
            exact = mo.segment_triangle(s0[j:j + 1], s1[j:j + 1], tri[k:k + 1])[0, 0]
            assert exact <= brute + 1e-12 and brute - exact < 0.05
            pt = mo.point_triangle(s0[j:j + 1], tri[k:k + 1])[0, 0]
            bp = np.sqrt(((cloud - s0[j]) ** 2).sum(-1)).min()
            assert pt <= bp + 1e-12 and bp - pt < 0.05
    # a segment through a triangle is at distance 0, a box around a triangle too
    tri0 = np.array([[[0, 0, 0], [1, 0, 0], [0, 1, 0.0]]])
    assert mo.segment_triangle(np.array([[0.2, 0.2, -1.0]]), np.array([[0.2, 0.2, 1.0]]), tri0)[0, 0] == 0.0
    assert mo.box_triangle(np.array([0.3, 0.3, 0.0]), np.eye(3), np.array([0.05, 0.05, 0.05]), tri0)[0] == 0.0
    d = mo.box_triangle(np.array([0.3, 0.3, 0.5]), np.eye(3), np.array([0.05, 0.05, 0.05]), tri0)[0]
    assert d == pytest.approx(0.45)


# ============================================================================ checks vs the oracle
@pytest.fixture(scope="module")
def mesh_scene(part):
    robot = RobotModel.default()
    yaw = np.array([0.0, 0.0, np.sin(0.1), np.cos(0.1)])
    tilt = np.array([np.sin(0.2), 0.0, 0.0, np.cos(0.2)])
    obs = [Obstacle("fixture", "mesh", [], [1.8, 2.0, 0.0, *yaw], part),
           Obstacle("donut", "mesh", [], [1.0, 1.2, 1.2, *tilt], torus(40, 16, R=0.3, r=0.1))]
    return Scene(robot, obs, name="meshes")


def _world_triangles(ob):
    rot = ob.rotation
    return ob.mesh.triangle_corners() @ rot.T + ob.pose[:3]


def _poses_near(scene, n, seed):
    rng = np.random.default_rng(seed)
    centres = np.array([o.pose[:3] for o in scene.obstacles])
    c = centres[rng.integers(0, len(centres), n)] + rng.normal(scale=[0.5, 0.5, 0.4], size=(n, 3))
    c[:, 2] = np.clip(c[:, 2], 0.12, 2.4)
    yaw = rng.uniform(-0.4, 0.4, n)
    return np.column_stack([c, np.zeros(n), np.zeros(n), np.sin(yaw / 2), np.cos(yaw / 2)])


def test_state_checks_never_accept_a_pose_the_triangle_oracle_finds_colliding(mesh_scene):
    """Conservative against the mesh itself; and a pose whose exact clearance to every mesh is
    above the threshold plus the parts' tolerance is accepted (as far as the meshes go)."""
    scene = mesh_scene
    poses = _poses_near(scene, 500, seed=11)
    tris = {o.id: _world_triangles(o) for o in scene.obstacles}
    r, c = scene.robot.cable_radius, scene.safety_clearance
    tol = max(p.concavity for o in scene.obstacles for p in o.mesh.parts)
    hits = {"colliding": 0, "clear": 0}
    for pose in poses:
        labels = {x.second for x in scene.collisions(pose) if x.second in tris}
        for oid, tri in tris.items():
            cab, plat = mo.robot_mesh_clearance(scene, pose, tri, r, cutoff=c + tol + 0.01)
            if min(cab, plat) < c - 1e-6:
                hits["colliding"] += 1
                assert oid in labels, (pose, oid, cab, plat)
            elif min(cab, plat) > c + tol + 1e-6:
                hits["clear"] += 1
                assert oid not in labels, (pose, oid, cab, plat)
    assert hits["colliding"] > 30 and hits["clear"] > 250, hits
    # the batched state check agrees with the per-pose collision lists on the meshes
    free = scene.state_valid(poses)
    assert not np.any(free & np.array([any(x.second in tris for x in scene.collisions(p)) for p in poses]))


def test_compiled_and_numpy_checks_agree_on_meshes(mesh_scene):
    scene = mesh_scene
    poses = _poses_near(scene, 400, seed=5)
    ref = states_valid(scene.model, poses)
    np.testing.assert_array_equal(states_valid_fast(scene.model, poses), ref)
    assert 0.1 < ref.mean() < 0.9
    a = poses[:150]
    b = a.copy()
    b[:, :3] += np.random.default_rng(2).normal(scale=0.15, size=(150, 3))
    b[:, 2] = np.clip(b[:, 2], 0.12, 2.4)
    ref_m = motions_valid(scene.model, a, b)
    fast_m = jit_motion.motions_valid_fast(scene.model, a, b)
    assert (ref_m != fast_m).sum() <= 2                  # the GJK band of test_twins (distances within µm)
    assert 0.1 < ref_m.mean() < 0.95
    if collision_jit.enabled():
        # the compiled broad phase decides most cable/part and platform/part pairs by the parts'
        # face planes (separated, or crossing): far fewer GJK calls for the same answers
        scene.fcl_calls = 0
        states_valid(scene.model, poses)
        numpy_calls = scene.fcl_calls
        scene.fcl_calls = 0
        states_valid_fast(scene.model, poses)
        assert scene.fcl_calls < 0.2 * numpy_calls, (scene.fcl_calls, numpy_calls)


def test_part_planes_hold_the_part_and_bound_it(part):
    from cdpr_model.collision.model import part_planes
    rng = np.random.default_rng(6)
    for p in part.parts + torus(40, 16).parts:
        pl = part_planes(p)
        assert pl.shape[0] >= 4 and np.allclose(np.linalg.norm(pl[:, :3], axis=1), 1.0)
        assert (p.vertices @ pl[:, :3].T - pl[:, 3]).max() <= 1e-12         # every vertex behind every plane
        w = rng.dirichlet(np.ones(len(p.vertices)), size=50)
        inside = w @ p.vertices
        assert (inside @ pl[:, :3].T - pl[:, 3]).max() <= 1e-12
        # a point 1 cm beyond a face (along its normal) is in front of that plane
        out = pl[:, :3] * (pl[:, 3:] + 0.01)
        assert np.all(np.einsum("fc,fc->f", out, pl[:, :3]) - pl[:, 3] > 0.009)


def test_motion_checks_are_conservative_against_the_triangles(mesh_scene):
    """Motions accepted by the swept checks: every dense sample clears each mesh (exact oracle)."""
    scene = mesh_scene
    rng = np.random.default_rng(9)
    a = _poses_near(scene, 300, seed=21)
    b = a.copy()
    b[:, :3] += rng.normal(scale=0.2, size=(300, 3))
    b[:, 2] = np.clip(b[:, 2], 0.12, 2.4)
    ok = scene.state_valid(a) & scene.state_valid(b) & scene.motion_valid_batch(a, b)
    assert ok.sum() >= 25
    tris = [_world_triangles(o) for o in scene.obstacles]
    r, c = scene.robot.cable_radius, scene.safety_clearance
    from cdpr_model.rotations import interpolate_poses
    for pa, pb in zip(a[ok], b[ok]):
        n = int(np.ceil(np.linalg.norm(pb[:3] - pa[:3]) / 0.01)) + 1                # samples <= 1 cm apart
        for q in interpolate_poses(pa, pb, np.linspace(0, 1, n)):
            for tri in tris:
                assert min(mo.robot_mesh_clearance(scene, q, tri, r, cutoff=0.05)) >= c - 1e-6


# ============================================================================ the incremental model
def test_replaced_obstacles_give_the_same_model_as_a_fresh_build(mesh_scene, part):
    robot = mesh_scene.robot
    icra = Scene.default(robot)
    moved = icra.obstacles[3].with_pose([2.9, 3.1, 0.2225, 0, 0, 0, 1])
    new_obs = icra.obstacles[:3] + [moved] + icra.obstacles[4:] + [mesh_scene.obstacles[0]]
    fast = icra.replace_obstacles(new_obs)
    fresh = Scene(robot, new_obs, name=icra.name, start=icra.start, goal=icra.goal)
    for key in ("oc", "oR", "oh", "orad", "OA", "OA2", "A_loc", "sph_thr2", "near_thr2", "plat_thr2"):
        np.testing.assert_array_equal(getattr(fast.model, key), getattr(fresh.model, key))
    assert fast.model.body_ids == fresh.model.body_ids and fast.model.K == 18 + len(part.parts)
    poses = _poses_near(mesh_scene, 300, seed=4)
    np.testing.assert_array_equal(fast.state_valid(poses), fresh.state_valid(poses))
    np.testing.assert_array_equal(fast.motion_valid_batch(poses[:-1], poses[1:]),
                                  fresh.motion_valid_batch(poses[:-1], poses[1:]))
    # the old scene is untouched (its own FCL scratch objects and kernel constants)
    assert len(icra.obstacles) == 18 and icra.model.K == 18
    assert icra.model._cap_obj is not fast.model._cap_obj
    np.testing.assert_array_equal(icra.state_valid(poses), Scene.default(robot).state_valid(poses))


# ============================================================================ scenario files
def test_machine_part_scenario_loads_its_stl_relative_to_the_file(part):
    robot = RobotModel.default()
    scene = Scene.load("machine_part", robot)
    fixture = scene.obstacle("fixture")
    assert fixture is not None and fixture.shape == "mesh" and fixture.mesh.digest == part.digest
    assert np.all(scene.state_valid(np.array([scene.start, scene.goal])))
    assert not scene.motion_valid(scene.start, scene.goal)                  # the fixture is in the way
    hits = {h.second for h in scene.collisions(np.array([1.8, 2.0, 0.3, *ID]))}
    assert "fixture" in hits


@pytest.mark.parametrize("entry, words", [
    ({"id": "m", "mesh": {"file": "meshes/nope.stl"}, "position": [1, 1, 1]}, "not found"),
    ({"id": "m", "mesh": {"file": "meshes/machine_part.stl"}, "dimensions": [1, 1, 1], "position": [1, 1, 1]},
     "no dimensions"),
    ({"id": "m", "shape": "box", "mesh": {"file": "meshes/machine_part.stl"}, "position": [1, 1, 1]}, "not both"),
    ({"id": "m", "mesh": {"file": "meshes/machine_part.stl", "colour": 1}, "position": [1, 1, 1]}, "unknown"),
    ({"id": "m", "mesh": {"vertices": [[0, 0, 0]]}, "position": [1, 1, 1]}, "vertices and triangles"),
    ({"id": "m", "mesh": {"vertices": [[0, 0, 0], [1, 0, 0], [0, 1, 0]], "triangles": [[0, 1, 5]]},
      "position": [1, 1, 1]}, "out of range"),
])
def test_bad_mesh_entries_are_config_errors(entry, words):
    with pytest.raises(ConfigError, match=words):
        ScenarioObstacle.from_dict(entry, where="x.yaml: obstacles[0]", base_dir=ROOT / "config" / "scenarios")


# ============================================================================ a plan around the mesh
def test_a_plan_around_the_mesh_clears_its_triangles_everywhere():
    from cdpr_planner import AfgRrtStar, PlannerConfig
    robot = RobotModel.default()
    scene = Scene.load("machine_part", robot)
    res = AfgRrtStar(robot, scene, PlannerConfig(time_limit=30.0)).plan(scene.start, scene.goal, seed=2)
    assert res.success, res.message
    from cdpr_model.rotations import interpolate_poses
    path = res.smoothed_path
    dense = np.concatenate([interpolate_poses(a, b, np.linspace(0, 1, max(2, int(np.ceil(
        np.linalg.norm(b[:3] - a[:3]) / 0.005)) + 1))[:-1]) for a, b in zip(path[:-1], path[1:])] + [path[-1:]])
    assert np.linalg.norm(np.diff(dense[:, :3], axis=0), axis=1).max() <= 0.005 + 1e-9
    tri = _world_triangles(scene.obstacle("fixture"))
    r, c = robot.cable_radius, scene.safety_clearance
    clear = np.array([mo.robot_mesh_clearance(scene, q, tri, r, cutoff=0.05) for q in dense])
    assert clear.min() >= c - 1e-6, clear.min(axis=0)
    # the path really goes around the part: its straight line would not
    straight = interpolate_poses(scene.start, scene.goal, np.linspace(0, 1, 200))
    assert min(min(mo.robot_mesh_clearance(scene, q, tri, r, cutoff=0.05)) for q in straight) < 0
