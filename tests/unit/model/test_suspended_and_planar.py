"""Robots with m = n cables (suspended: FAST, NIST RoboCrane) and planar robots (CASPR PLANAR_XY,
P_XY): γC against the Qhull oracle of the zonotope (6-D with 6 generators; 3-D and 2-D for the
planar rows) and, for m = n, against the closed form of the unique tensions; γD against the
SVD; the CASPR import of planar models (hand-written XML and the export round trip)."""
from __future__ import annotations

import numpy as np
import pytest

from cdpr_model import ConfigError, PoseError, RobotModel
from cdpr_model import margins as mg
from cdpr_model.io.caspr import read_caspr, write_caspr
from cdpr_model.margins import jit as mjit
from cdpr_model.robot_files import load_robot

from model_testlib import qhull_capacity, random_poses

REL = 1e-9


def _six_cable(rng: np.random.Generator) -> RobotModel:
    """A random suspended 6-cable robot: exit points near a triangle of towers at 3 m, anchors
    on a random flat-ish platform (breaks the RoboCrane's symmetries)."""
    towers = np.array([[-3.0, -1.7, 3.0], [3.0, -1.7, 3.0], [0.0, 3.4, 3.0]])
    exits = towers[[0, 0, 1, 1, 2, 2]] + rng.uniform(-0.3, 0.3, (6, 3)) * [1, 1, 0.2]
    anchors = rng.uniform(-1, 1, (6, 3)) * [0.6, 0.6, 0.1]
    return RobotModel.from_dict({
        "name": "random_6", "frame": {"min": [-3.0, -1.8, 0.0], "max": [3.0, 3.5, 3.1]},
        "exit_points": exits.tolist(), "anchor_points": anchors.tolist(),
        "platform": {"size": [1.2, 1.2, 0.2], "mass": float(rng.uniform(5, 20))},
        "tension": {"min": 0.0, "max": 400.0}})


def _closed_form(W: np.ndarray, task: np.ndarray, t_min: float, t_max: float) -> np.ndarray:
    """γC of m = n: Z is the parallelotope W [t_min, t_max]^6, its facet pair i (cables j ≠ i)
    has normal row i of W⁻¹: distance (Δ/2 − |τ_i − t_mid|) / ‖(W⁻¹)_i‖, τ = W⁻¹ w_e."""
    Wi = np.linalg.inv(W)
    tau = np.einsum("nij,nkj->nki", Wi, task)                       # (n, k, 6)
    half, mid = 0.5 * (t_max - t_min), 0.5 * (t_max + t_min)
    s = (half - np.abs(tau - mid)) / np.linalg.norm(Wi, axis=2)[:, None, :]
    return s.min(axis=(1, 2))


@pytest.fixture(scope="module")
def m6_cases():
    rng = np.random.default_rng(6)
    out = []
    # boxes around each robot's hanging region (feasible and infeasible poses alike)
    for robot, c, h in ((load_robot("nist_robocrane"), [0.0, 0.0, 1.5], [1.2, 1.0, 1.0]),
                        (load_robot("fast"), [0.0, 0.0, 210.0], [60.0, 60.0, 50.0]),
                        (_six_cable(rng), [0.0, 0.0, 1.5], [1.0, 1.0, 1.0]),
                        (_six_cable(rng), [0.0, 0.0, 1.5], [1.0, 1.0, 1.0])):
        poses = random_poses(rng, 30, np.subtract(c, h), np.add(c, h), max_tilt=0.15)
        out.append((robot, poses))
    return out


def test_m6_robots_load_from_the_library_and_are_suspended():
    for name, lengths in (("nist_robocrane", 3.0), ("fast", 270.0)):
        robot = load_robot(name)
        assert robot.num_cables == robot.dof == 6 and not robot.planar
        assert np.all(robot.exit_points[:, 2] == lengths)            # every exit point at the top


def test_m6_capacity_equals_qhull_and_the_closed_form(m6_cases):
    signs = []
    for robot, poses in m6_cases:
        W = robot.wrench_matrix(poses)
        tasks, per_pose = robot.homogenized_task_wrenches_at(poses)
        tk = tasks if per_pose else np.broadcast_to(tasks, (poses.shape[0],) + tasks.shape)
        oracle = np.array([qhull_capacity(W[i], tk[i], robot.t_min, robot.t_max) for i in range(poses.shape[0])])
        closed = _closed_form(W, tk, robot.t_min, robot.t_max)
        np.testing.assert_allclose(closed, oracle, rtol=REL, atol=REL * robot.t_max)
        for use in (True, False):                                       # compiled and numpy kernels
            mg.use_jit = use
            try:
                ms = robot.margins(poses)
            finally:
                mg.use_jit = True
            np.testing.assert_allclose(ms.capacity_raw, oracle, rtol=REL, atol=REL * robot.t_max)
            np.testing.assert_array_equal(ms.wrench_feasible, oracle >= 0)
            sv = np.linalg.svd(W, compute_uv=False)
            np.testing.assert_allclose(ms.dexterity, sv[:, -1] / sv[:, 0], rtol=1e-9)
        signs.append(oracle)
    allv = np.concatenate(signs)
    assert (allv > 0).sum() >= 20 and (allv < 0).sum() >= 20            # both sides of the boundary


def test_m6_compiled_kernel_serves_the_call(m6_cases):
    robot, poses = m6_cases[0]
    if not mjit.AVAILABLE:
        pytest.skip("numba not installed: the numpy kernels serve every call (checked above)")
    before = mjit.calls["full"]
    robot.margins(poses)
    assert mjit.calls["full"] == before + 1


def test_m6_task_space_equals_qhull(m6_cases):
    robot, poses = m6_cases[2]
    W = robot.wrench_matrix(poses)[:, mg.TASK_ROWS, :]
    tasks = robot.homogenized_task_wrenches()[:, mg.TASK_ROWS]
    oracle = np.array([qhull_capacity(W[i], tasks, robot.t_min, robot.t_max) for i in range(poses.shape[0])])
    got = robot.margins(poses, wrench_space="task").capacity_raw
    np.testing.assert_allclose(got, oracle, rtol=REL, atol=REL * robot.t_max)


def test_m6_tension_band_is_the_narrowed_robot(m6_cases):
    robot, poses = m6_cases[2]
    ms = robot.margins(poses, tension_margin=20.0)
    narrowed = RobotModel.from_dict({
        "exit_points": robot.exit_points.tolist(), "anchor_points": robot.anchor_points.tolist(),
        "frame": {"min": robot.frame_min.tolist(), "max": robot.frame_max.tolist()},
        "platform": {"size": robot.platform_size.tolist(), "mass": robot.mass},
        "tension": {"min": robot.t_min + 20.0, "max": robot.t_max - 20.0},
        "characteristic_length": robot.characteristic_length})
    np.testing.assert_allclose(ms.band_capacity_raw, narrowed.margins(poses).capacity_raw, rtol=1e-9, atol=1e-9)


# ----------------------------------------------------------------------------- planar robots
def _planar_poses(rng: np.random.Generator, robot: RobotModel, n: int, turn: bool = True) -> np.ndarray:
    lo, hi = robot.frame_min, robot.frame_max
    p = np.zeros((n, 7))
    p[:, :2] = rng.uniform(lo[:2] + 0.1, hi[:2] - 0.1, (n, 2))
    p[:, 2] = robot.plane_offset
    th = rng.uniform(-0.8, 0.8, n) if turn else np.zeros(n)
    p[:, 5], p[:, 6] = np.sin(th / 2), np.cos(th / 2)
    return p


def test_planar_library_robot_matches_the_3d_zonotope_oracle():
    robot = load_robot("kntu_planar")
    assert robot.planar and robot.dof == 3 and robot.motion == "planar_xy"
    rows = robot.wrench_model.motion_info.rows
    assert rows == (0, 1, 5)
    poses = _planar_poses(np.random.default_rng(3), robot, 60)
    W = robot.wrench_matrix(poses)[:, rows, :]                          # (n, 3, 4)
    tasks = robot.homogenized_task_wrenches()[:, rows]
    oracle = np.array([qhull_capacity(W[i], tasks, robot.t_min, robot.t_max) for i in range(poses.shape[0])])
    assert (oracle > 0).sum() >= 10 and (oracle < 0).sum() >= 5
    for space in ("full", "task"):                                       # a planar robot: its rows in either
        ms = robot.margins(poses, wrench_space=space)
        np.testing.assert_allclose(ms.capacity_raw, oracle, rtol=REL, atol=REL * robot.t_max)
    sv = np.linalg.svd(W, compute_uv=False)
    np.testing.assert_allclose(ms.dexterity, sv[:, -1] / sv[:, 0], rtol=1e-9)
    np.testing.assert_allclose(robot.dexterity_margin(poses), ms.dexterity, rtol=1e-12)
    np.testing.assert_allclose(robot.capacity_margin(poses, normalized=False), oracle, rtol=REL, atol=REL * 60)


def test_planar_poses_must_stay_in_the_plane():
    robot = load_robot("kntu_planar")
    good = _planar_poses(np.random.default_rng(1), robot, 3)
    robot.margins(good)
    off = good.copy()
    off[1, 2] = 0.05
    with pytest.raises(PoseError, match="pose 1: a planar_xy robot's pose must have z = 0 m"):
        robot.margins(off)
    tilted = good.copy()
    tilted[2, 3:] = [np.sin(0.1), 0.0, 0.0, np.cos(0.1)]                  # about x
    with pytest.raises(PoseError, match="turn only about z"):
        robot.margins(tilted)


BODIES_PXY = """<?xml version="1.0" encoding="utf-8"?>
<bodies_system><links display_range="-0.1 1.1 -0.1 0.6 -0.5 0.5">
  <link_rigid num="1" name="point">
    <joint type="P_XY"/>
    <physical><mass>1.5</mass><com_location>0 0 0</com_location><end_location>0 0 0</end_location>
      <inertia ref="com"><Ixx>0</Ixx><Iyy>0</Iyy><Izz>0</Izz></inertia></physical>
    <parent><num>0</num><location>0 0 0</location></parent>
  </link_rigid>
</links></bodies_system>
"""


def _pxy_cables(kind: str) -> str:
    exits = [(0.0, 0.0), (1.0, 0.0), (1.0, 0.5), (0.0, 0.5)]
    parts = [f"""<{kind} name="c{i + 1}" attachment_reference="com">
      <properties><K>13000</K><force_min>3</force_min><force_max>{80 + 10 * i}</force_max></properties>
      <attachments><attachment><link>0</link><location>{x} {y} 0.0</location></attachment>
      <attachment><link>1</link><location>0 0 0</location></attachment></attachments></{kind}>"""
             for i, (x, y) in enumerate(exits)]
    return '<?xml version="1.0"?>\n<cables default_cable_set="s"><cable_set id="s">' + "".join(parts) + \
        "</cable_set></cables>\n"


@pytest.mark.parametrize("kind", ["cable_ideal", "cable_linear_spring"])
def test_caspr_translational_model_loads_and_matches_the_2d_oracle(tmp_path, kind):
    (tmp_path / "p_bodies.xml").write_text(BODIES_PXY)
    (tmp_path / "p_cables.xml").write_text(_pxy_cables(kind))
    cm = read_caspr(tmp_path / "p_bodies.xml")
    robot = cm.robot()
    assert robot.motion == "translational_xy" and robot.dof == 2 and cm.joint_type == "P_XY"
    assert (robot.t_min, robot.t_max) == (3.0, 80.0)
    assert ("elastic cables read as ideal" in " ".join(cm.description.get("notes", []))) == (kind != "cable_ideal")
    np.testing.assert_allclose(robot.frame_min, [0.0, 0.0, -0.01])
    np.testing.assert_allclose(robot.frame_max, [1.0, 0.5, 0.01])
    poses = _planar_poses(np.random.default_rng(5), robot, 40, turn=False)
    W = robot.wrench_matrix(poses)[:, :2, :]
    oracle = np.array([qhull_capacity(W[i], robot.homogenized_task_wrenches()[:, :2], 3.0, 80.0)
                       for i in range(poses.shape[0])])
    np.testing.assert_allclose(robot.margins(poses).capacity_raw, oracle, rtol=REL, atol=REL * 80)
    turned = poses.copy()
    turned[0, 5:] = [np.sin(0.2), np.cos(0.2)]
    with pytest.raises(PoseError, match="not turn"):
        robot.margins(turned)


def test_caspr_planar_export_round_trip(tmp_path):
    robot = load_robot("kntu_planar")
    bodies, _ = write_caspr(robot, tmp_path)
    assert 'type="PLANAR_XY"' in bodies.read_text()
    back = read_caspr(bodies, frame=(robot.frame_min, robot.frame_max)).robot()
    assert back.motion == "planar_xy" and back.plane_offset == robot.plane_offset
    poses = _planar_poses(np.random.default_rng(9), robot, 20)
    np.testing.assert_allclose(back.wrench_matrix(poses), robot.wrench_matrix(poses), atol=1e-12)
    np.testing.assert_allclose(back.margins(poses).capacity_raw, robot.margins(poses).capacity_raw, atol=1e-9)


def test_planar_model_off_the_origin_round_trips(tmp_path):
    """A planar_yz robot whose plane is x = 0.4: P's offset goes into CASPR's attachments and back."""
    doc = {"name": "yz", "motion": "planar_yz", "plane_offset": 0.4,
           "frame": {"min": [0.39, -1.0, 0.0], "max": [0.41, 1.0, 2.0]},
           "exit_points": [[0.4, -1.0, 2.0], [0.4, 1.0, 2.0], [0.4, -1.0, 0.0], [0.4, 1.0, 0.0]],
           "anchor_points": [[0.0, -0.1, 0.05], [0.0, 0.1, 0.05], [0.0, -0.1, -0.05], [0.0, 0.1, -0.05]],
           "platform": {"size": [0.02, 0.2, 0.1], "mass": 2.0}, "tension": {"min": 1.0, "max": 100.0}}
    robot = RobotModel.from_dict(doc)
    assert robot.wrench_model.motion_info.rows == (1, 2, 3)
    bodies, _ = write_caspr(robot, tmp_path)
    back = read_caspr(bodies, frame=(robot.frame_min, robot.frame_max)).robot()
    assert back.motion == "planar_yz" and back.plane_offset == pytest.approx(0.4)
    p = np.array([[0.4, 0.1, 1.0, np.sin(0.1), 0.0, 0.0, np.cos(0.1)]])
    np.testing.assert_allclose(back.margins(p).capacity_raw, robot.margins(p).capacity_raw, atol=1e-9)
    W = robot.wrench_matrix(p)[:, (1, 2, 3), :]
    oracle = qhull_capacity(W[0], robot.homogenized_task_wrenches()[:, (1, 2, 3)], 1.0, 100.0)
    assert robot.margins(p).capacity_raw[0] == pytest.approx(oracle, abs=1e-9)
    with pytest.raises(ConfigError, match="plane_offset"):
        RobotModel.from_dict({**doc, "plane_offset": "x"})


def test_planar_workspace_map_is_on_the_robots_plane(tmp_path):
    import json
    from cdpr_model.workspace_map import compute_map, main
    robot = load_robot("kntu_planar")
    wmap = compute_map(robot, "xz", resolution=0.1, yaw=0.3)        # the plane argument yields to the robot's
    assert wmap.plane == "xy" and wmap.offset == robot.plane_offset
    j, i = 4, 6
    pose = np.array([wmap.u[i], wmap.v[j], 0.0, 0.0, 0.0, np.sin(0.15), np.cos(0.15)])
    assert wmap.capacity[j, i] == pytest.approx(robot.margins(pose).capacity[0], abs=1e-12)
    assert main(["--robot", "kntu_planar", "--resolution", "0.1", "--out", str(tmp_path)]) == 0
    doc = json.loads((tmp_path / "map_xy.json").read_text())
    cells = doc["grid"][0] * doc["grid"][1]
    assert doc["motion"] == "planar_xy" and doc["feasible_area_m2"] == pytest.approx(
        doc["feasible_share"] * cells * 0.1 * 0.1, rel=1e-9)
    translational = read_caspr_translational(tmp_path)
    with pytest.raises(Exception, match="does not turn"):
        compute_map(translational, resolution=0.1, yaw=0.2)
    assert compute_map(translational, resolution=0.1).feasible.any()


def read_caspr_translational(tmp_path):
    (tmp_path / "p_bodies.xml").write_text(BODIES_PXY)
    (tmp_path / "p_cables.xml").write_text(_pxy_cables("cable_ideal"))
    return read_caspr(tmp_path / "p_bodies.xml").robot()


BODIES_PLANAR_XY = """<?xml version="1.0" encoding="utf-8"?>
<bodies_system><links display_range="-1.5 1.5 -1.25 1.25 -0.25 0.25" view_angle="0 90">
  <link_rigid num="1" name="Link 1">
    <joint type="PLANAR_XY" q_initial="0 0 0" q_min="-1 -1 -3.1416" q_max="1 1 3.1416"/>
    <physical><mass>3.5</mass><com_location>0.02 -0.01 0.0</com_location><end_location>0 0 0</end_location>
      <inertia ref="com"><Ixx>0</Ixx><Iyy>0</Iyy><Izz>0.07</Izz><Ixy>0</Ixy><Ixz>0</Ixz><Iyz>0</Iyz></inertia>
    </physical>
    <parent><num>0</num><location>0 0 0</location></parent>
  </link_rigid>
</links></bodies_system>
"""


def test_caspr_planar_xy_model_loads_and_matches_the_3d_oracle(tmp_path):
    """A hand-written CASPR PLANAR_XY model (CASPR's file layout; 5 cables, anchors that differ,
    a turning platform): loaded, its γC on (fx, fy, mz/r) agrees with the 3-D Qhull zonotope
    oracle, computed here from the XML's own numbers (not from the model's W)."""
    exits = np.array([[-1.1, -1.0], [-1.0, 1.05], [1.12, -0.95], [1.05, 1.0], [0.0, 1.2]])
    anchors = np.array([[-0.15, -0.05], [-0.12, 0.06], [0.15, -0.04], [0.13, 0.05], [0.0, 0.08]])
    parts = [f"""<cable_ideal name="cable {i + 1}" attachment_reference="com">
      <properties><force_min>0.5</force_min><force_max>60</force_max></properties>
      <attachments><attachment><link>0</link><location>{a[0]} {a[1]} 0.0</location></attachment>
      <attachment><link>1</link><location>{b[0]} {b[1]} 0</location></attachment></attachments></cable_ideal>"""
             for i, (a, b) in enumerate(zip(exits, anchors))]
    (tmp_path / "k_bodies.xml").write_text(BODIES_PLANAR_XY)
    (tmp_path / "k_cables.xml").write_text('<?xml version="1.0" encoding="utf-8"?>\n<cables default_cable_set='
                                           '"original"><cable_set id="original">' + "".join(parts) +
                                           "</cable_set></cables>\n")
    cm = read_caspr(tmp_path / "k_bodies.xml")
    robot = cm.robot()
    assert cm.joint_type == "PLANAR_XY" and robot.motion == "planar_xy" and robot.dof == 3
    assert robot.num_cables == 5 and (robot.t_min, robot.t_max) == (0.5, 60.0) and robot.mass == 3.5
    rows = robot.wrench_model.motion_info.rows
    # the oracle from the XML: CASPR's attachments are about the CoM ("com"); our P is the
    # centre of the anchors' bounding box (docs/robot_model.md), so b_i = B_i − that centre
    centre = 0.5 * (anchors.min(axis=0) + anchors.max(axis=0))
    b = np.column_stack([anchors - centre, np.zeros(5)])
    np.testing.assert_allclose(robot.anchor_points, b, atol=1e-12)
    np.testing.assert_allclose(robot.center_of_mass, [-centre[0], -centre[1], 0.0], atol=1e-12)
    r = robot.characteristic_length
    poses = _planar_poses(np.random.default_rng(21), robot, 50)
    got = robot.margins(poses).capacity_raw
    task = np.zeros((1, 3))                      # the weight is normal to the plane: no in-plane wrench
    oracle = np.empty(poses.shape[0])
    for k, pose in enumerate(poses):
        th = 2.0 * np.arctan2(pose[5], pose[6])
        c, s = np.cos(th), np.sin(th)
        rb = b[:, :2] @ np.array([[c, s], [-s, c]])                       # rows R(θ) b_i
        u = exits - (pose[:2] + rb)
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        W = np.vstack([u[:, 0], u[:, 1], (rb[:, 0] * u[:, 1] - rb[:, 1] * u[:, 0]) / r])   # (3, 5)
        oracle[k] = qhull_capacity(W, task, 0.5, 60.0)
    assert (oracle > 0).sum() >= 10 and (oracle < 0).sum() >= 3
    np.testing.assert_allclose(got, oracle, rtol=REL, atol=REL * 60.0)
    assert rows == (0, 1, 5)
