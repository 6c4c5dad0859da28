"""Workspaces in 3-D (cdpr_model.workspace, workspace_map --3d) against brute-force grids.

The oracle is independent of the code under test: every node of a plain grid evaluated with
``robot.margins`` on the numpy kernels (the compiled ones switched off), the volume by
scikit-image's marching cubes on that field with linear interpolation (the box faces closed
by mirrored padding) and the divergence theorem in numpy, and its own error estimate from the
same volume on a grid twice as coarse (Richardson, second order). Grids are coarse enough to
run quickly; the acceptance figures at 2 cm / 5 cm are in bench/bench_workspace.py.
"""
from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
import trimesh
import yaml
from skimage.measure import marching_cubes

from cdpr_model import RobotModel, Scene
from cdpr_model import margins as mg
from cdpr_model.robot_files import load_robot
from cdpr_model.workspace import (Orientations, TaskWrenches, WorkspaceError, WorkspaceSpec, compute_workspace,
                                  workspace_grid)
from cdpr_model.workspace_map import main

IDENTITY = (0.0, 0.0, 0.0, 1.0)


def plain(robot: RobotModel, h: float, quats=(IDENTITY,), mode: str = "fixed", threshold: float = 0.0,
          box=None, scene=None):
    """γC − threshold on every cell-centred node of the box at step ≤ h (numpy kernels)."""
    lo, hi = (robot.frame_min, robot.frame_max) if box is None else (np.asarray(box[0]), np.asarray(box[1]))
    n = np.maximum(np.ceil((hi - lo) / h - 1e-9).astype(int), 1)
    step = (hi - lo) / n
    axes = [lo[a] + (np.arange(n[a]) + 0.5) * step[a] for a in range(3)]
    X = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    out = None
    mg.use_jit = False
    try:
        for q in quats:
            poses = np.hstack([X, np.broadcast_to(np.asarray(q, float), (X.shape[0], 4))])
            ms = robot.margins(poses)
            f = np.where(ms.wrench_feasible | (ms.capacity_raw < 0), ms.capacity_raw, -1e-9) - threshold
            if scene is not None:
                ok = f >= 0
                valid = np.asarray(scene.state_valid(poses[ok]), dtype=bool)
                f[np.flatnonzero(ok)[~valid]] = -1.0
            out = f if out is None else (np.minimum(out, f) if mode == "total" else np.maximum(out, f))
    finally:
        mg.use_jit = True
    return out.reshape(tuple(n)), step


def mc_volume(F: np.ndarray, step: np.ndarray) -> float:
    """Volume of {F >= 0} by marching cubes with linear interpolation; the padding mirrors the
    outer layer with a negative sign, so the surface closes at the box faces (half a cell out)."""
    P = np.pad(F, 1, mode="edge")
    for ax in range(3):
        sl = [slice(None)] * 3
        for k in (0, -1):
            sl[ax] = k
            P[tuple(sl)] = -np.abs(P[tuple(sl)]) - 1e-12
    P[P == 0] = 1e-12
    v, f, _, _ = marching_cubes(P, 0.0, spacing=tuple(step))
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    return float(abs(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0))


def reference_volume(robot, h, **kw):
    """The brute-force volume at h/2 and its Richardson error from h."""
    Fh, sh = plain(robot, h, **kw)
    F2, s2 = plain(robot, h / 2, **kw)
    v_h, v_2 = mc_volume(Fh, sh), mc_volume(F2, s2)
    return v_2, abs(v_2 - v_h) / 3.0, Fh


# The default robot, CoGiRo and the 6-cable suspended NIST RoboCrane, each at a coarse grid.
CASES = [("icra2021_8cable", 0.12), ("cogiro", 0.4), ("nist_robocrane", 0.15)]


@pytest.mark.parametrize("name, h", CASES)
def test_volume_agrees_with_the_brute_force_grid(name, h):
    robot = load_robot(name)
    ws = compute_workspace(robot, WorkspaceSpec(resolution=h))
    ref, ref_err, Fh = reference_volume(robot, h)
    # the stated error covers the difference (the reference's own error added)
    assert abs(ws.volume - ref) <= ws.volume_error + ref_err, (ws.volume, ws.volume_error, ref, ref_err)
    assert ws.volume_error < 0.04 * ws.volume and 0.2 * ws.box_volume < ws.volume < ws.box_volume
    # the octree missed nothing: the sampled field's sign is the brute force's at every node
    values, known, _ = ws.sampled.crop()
    assert values.shape == Fh.shape
    differ = (values >= 0) != (Fh >= 0)
    assert not np.any(differ & (np.abs(Fh) > 1e-9 * robot.t_max)), int(differ.sum())
    # ... at a fraction of the plain grid's poses
    assert ws.evaluations < ws.grid.nodes
    # the rigorous bounds bracket the volume
    lo, hi = ws.certified_bounds
    assert lo <= ws.volume <= hi


def test_mesh_is_watertight_and_lies_on_the_boundary(tmp_path):
    robot = load_robot("")
    assert main(["--3d", "--resolution", "0.15", "--out", str(tmp_path), "--ply"]) == 0
    doc = json.loads((tmp_path / "workspace.json").read_text())
    for key in ("volume_m3", "volume_error_m3", "resolution_m", "orientation", "threshold", "wrench_space"):
        assert key in doc, key
    assert doc["resolution_m"] == 0.15 and doc["wrench_space"] == "full" and doc["threshold"]["raw_N"] == 0.0
    assert doc["orientation"]["mode"] == "fixed" and doc["orientation"]["quaternions"] == [list(IDENTITY)]
    assert doc["scenario"] is None and doc["mesh"]["watertight"] is True
    assert doc["box_min"] == robot.frame_min.tolist() and doc["box_max"] == robot.frame_max.tolist()
    for suffix in ("stl", "ply"):
        mesh = trimesh.load(tmp_path / f"workspace.{suffix}")            # vertices merged on load
        assert mesh.is_watertight and mesh.is_winding_consistent
        assert mesh.volume == pytest.approx(doc["volume_m3"], rel=1e-6)
    assert (tmp_path / "workspace.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # vertices off the box faces are boundary points: γC there is ~0 against its value at the
    # centre, within what each vertex's refinement move δ (its stated uncertainty) allows
    ws = compute_workspace(robot, WorkspaceSpec(resolution=0.15))
    assert ws.volume == pytest.approx(doc["volume_m3"], rel=1e-12)
    v, delta = ws.mesh.vertices, ws.mesh.delta
    lo, hi = robot.frame_min, robot.frame_max
    inner = np.all((v > lo + 1e-9) & (v < hi - 1e-9), axis=1)
    assert inner.sum() > 500 and np.all(delta[~inner] == 0.0)
    gamma = np.abs(robot.margins(np.hstack([v[inner], np.tile(IDENTITY, (int(inner.sum()), 1))])).capacity_raw)
    spread = robot.margins(np.array([[1.8, 2.1, 1.0, *IDENTITY]])).capacity_raw[0]
    assert np.median(gamma) < 1e-4 * spread and np.quantile(gamma, 0.95) < 1e-2 * spread
    assert np.all(gamma <= spread / 0.15 * delta[inner] + 1e-4 * spread)


def test_orientation_workspaces_are_the_min_and_max_over_the_set():
    robot = load_robot("")
    h = 0.25
    total = Orientations.yaw_tilt("total", (-0.3, 0.3), 3, tilt=0.1, tilt_directions=2)
    assert total.quaternions.shape == (9, 4)
    incl = replace(total, mode="inclusion")
    got = {}
    for orient in (total, Orientations.fixed(), incl):
        ws = compute_workspace(robot, WorkspaceSpec(resolution=h, orientations=orient))
        got[orient.mode] = ws
    assert got["total"].volume < got["fixed"].volume < got["inclusion"].volume
    for mode in ("total", "inclusion"):
        F, _ = plain(robot, h, quats=total.quaternions, mode=mode)
        values, _, _ = got[mode].sampled.crop()
        assert not np.any(((values >= 0) != (F >= 0)) & (np.abs(F) > 1e-9 * robot.t_max))
        assert got[mode].summary()["orientation"]["count"] == 9


def test_threshold_load_and_wrench_box_shrink_the_workspace():
    robot = load_robot("")
    h = 0.25
    base = compute_workspace(robot, WorkspaceSpec(resolution=h))
    thr = compute_workspace(robot, WorkspaceSpec(resolution=h, threshold=5.0))
    F, _ = plain(robot, h, threshold=5.0)
    values, _, _ = thr.sampled.crop()
    assert not np.any(((values >= 0) != (F >= 0)) & (np.abs(F) > 1e-9))
    assert thr.volume < base.volume
    # 3 kg at P = the same robot 3 kg heavier (its centre of mass is P)
    assert np.all(robot.center_of_mass == 0.0)
    loaded = compute_workspace(robot, WorkspaceSpec(resolution=h, task=TaskWrenches(load_mass=3.0)))
    doc = yaml.safe_load(open(robot.source))
    doc["platform"]["mass"] = robot.mass + 3.0
    doc["characteristic_length"] = robot.characteristic_length
    heavy = RobotModel.from_dict(doc)
    F, _ = plain(heavy, h)
    values, _, _ = loaded.sampled.crop()
    assert not np.any(((values >= 0) != (F >= 0)) & (np.abs(F) > 1e-9))
    assert loaded.volume < base.volume
    # a ±5 N lateral force box: every corner must be held
    box = TaskWrenches(wrench_min=(-5.0, -5.0, 0, 0, 0, 0), wrench_max=(5.0, 5.0, 0, 0, 0, 0))
    assert box.vertices(robot, np.array(IDENTITY)).shape == (4, 6)
    pushed = compute_workspace(robot, WorkspaceSpec(resolution=h, task=box))
    assert pushed.volume < base.volume
    assert pushed.summary()["task"]["wrench_max"] == [5.0, 5.0, 0.0, 0.0, 0.0, 0.0]


def test_intersection_with_a_scenario():
    robot = load_robot("")
    scene = Scene.load("icra2021", robot)
    h = 0.2
    free = compute_workspace(robot, WorkspaceSpec(resolution=h))
    ws = compute_workspace(robot, WorkspaceSpec(resolution=h), scene)
    F, _ = plain(robot, h, scene=scene)
    values, _, _ = ws.sampled.crop()
    assert not np.any(((values >= 0) != (F >= 0)) & (np.abs(F) > 1e-9))
    assert ws.volume < 0.9 * free.volume and ws.watertight
    assert ws.summary()["scenario"] == "icra2021"
    assert ws.sampled.certified_cells["inside"] == 0          # no inside certificate with obstacles


def test_certified_cells_hold_at_random_points():
    """The Lipschitz certificate (workspace_grid's proof) against γC at random points of the cells."""
    robot = load_robot("")
    box = ((1.5, 1.8, 2.2), (2.1, 2.4, 2.76))                      # straddles the top of the workspace
    ws = compute_workspace(robot, WorkspaceSpec(resolution=0.02, box=box, coarse_levels=0))
    lo, hi, inside = ws.sampled.certified_boxes
    assert inside.sum() > 1000 and (~inside).sum() > 1000
    rng = np.random.default_rng(7)
    pick = np.concatenate([rng.choice(np.flatnonzero(inside), 300), rng.choice(np.flatnonzero(~inside), 300)])
    pts = lo[pick, None, :] + rng.uniform(0, 1, (pick.size, 5, 3)) * (hi - lo)[pick, None, :]
    pts = np.concatenate([pts, lo[pick, None, :], hi[pick, None, :]], axis=1).reshape(-1, 3)  # + corners
    mg.use_jit = False
    try:
        gamma = robot.margins(np.hstack([pts, np.tile(IDENTITY, (pts.shape[0], 1))])).capacity_raw
    finally:
        mg.use_jit = True
    expect = np.repeat(inside[pick], 7)
    assert np.all(gamma[expect] >= 0.0) and np.all(gamma[~expect] < 0.0)
    v_lo, v_hi = ws.certified_bounds
    assert v_lo <= ws.volume <= v_hi and v_hi - v_lo < 0.5 * ws.volume


def test_caspr_spec_and_clear_errors(tmp_path, capsys):
    from cdpr_model.io.caspr import write_caspr
    bodies, _ = write_caspr(load_robot("nist_robocrane"), tmp_path / "caspr")
    out = tmp_path / "ws"
    assert main(["--3d", "--robot", f"caspr:{bodies}", "--resolution", "0.3", "--out", str(out), "--no-png"]) == 0
    doc = json.loads((out / "workspace.json").read_text())
    assert doc["robot"] == "nist_robocrane" and doc["volume_m3"] > 0 and doc["mesh"]["watertight"]
    assert not (out / "workspace.png").exists()
    cases = [
        (["--robot", "kntu_planar"], "PLANAR_ROBOT"),
        (["--robot", "fast"], "WORKSPACE_TOO_FINE"),                # 2 cm over 520 x 600 x 270 m
        (["--tilt", "0.1"], "need --orientation-workspace"),
        (["--orientation-workspace", "total", "--tilt", "2"], "tilt must be in"),
        (["--resolution", "0"], "resolution must be a positive length"),
        (["--load-mass", "-1"], "load_mass must be"),
        (["--box", "0", "0", "0", "1", "1", "-1"], "box must be"),
        (["--scenario", "nope"], "UNKNOWN_SCENARIO"),
    ]
    for args, needle in cases:
        capsys.readouterr()
        assert main(["--3d", "--out", str(tmp_path / "bad")] + args) == 2, args
        err = capsys.readouterr().err
        assert needle in err and err.startswith("workspace_map: error ["), err
    assert not (tmp_path / "bad" / "workspace.json").exists()
    afile = tmp_path / "a_file"                                       # --out names a file: refused before work
    afile.write_text("not a directory")
    for extra in (["--3d"], []):
        capsys.readouterr()
        assert main(extra + ["--resolution", "0.5", "--out", str(afile)]) == 2
        assert "workspace_map: error [BAD_OUTPUT]" in capsys.readouterr().err
    assert afile.read_text() == "not a directory"
    with pytest.raises(WorkspaceError, match="mode 'fixed' takes exactly one"):
        Orientations("fixed", np.array([IDENTITY, IDENTITY]))
    with pytest.raises(WorkspaceError) as exc:
        workspace_grid(load_robot("fast"), WorkspaceSpec(resolution=0.5))
    assert exc.value.code == "WORKSPACE_TOO_FINE" and "use a resolution of at least" in str(exc.value)
