#!/usr/bin/env python3
"""Check the robot library against CASPR's own model files (issues 15 and 25 acceptance, by hand).

CASPR's files are not shipped (read-only public source, not ours to copy), so this is a script,
not a test that would be skipped in `make test`. Point it at the SCDM models folder of a
darwinlau/CASPR checkout (its spatial_manipulators folder, as before, also works):

    scripts/in_env.sh python scripts/check_caspr.py <CASPR>/data/model_config/models/SCDM

For each library robot with a CASPR model (cogiro, ipanema1, caroca, fast, nist_robocrane,
kntu_planar) it imports CASPR's ``<Name>_bodies.xml`` + ``<Name>_cables.xml`` with
:func:`cdpr_model.io.caspr.read_caspr` and compares it with our YAML: cable lengths and raw
wrench matrices at 100 poses (1e-12), the characteristic length r (1e-7 relative, unless our
file sets another reference pose), t_max; for CoGiRo, FAST, the RoboCrane and KNTU also mass,
t_min, inertia, centre of mass, and γC of the imported model against the Qhull oracle
(tests/unit/model/model_testlib.py; the planar robot on its 3 rows). Then every model and cable
set of the folder: loaded or the reason it is not, and for those that load γC against Qhull at
a few poses of their hanging region (the table of docs/robot_model.md).
Prints one line per robot; exit status 1 if any check fails, 2 if the folder is missing.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
for sub in ("src/cdpr_model", "tests/unit/model"):
    sys.path.insert(0, str(REPO / sub))

from cdpr_model.io.caspr import read_caspr  # noqa: E402
from cdpr_model.robot_files import load_robot  # noqa: E402
from model_testlib import library_poses as poses, qhull_capacity  # noqa: E402

FOLDERS = {"cogiro": "spatial_manipulators/CoGiRo/CoGiRo", "ipanema1": "spatial_manipulators/IPAnema_1/IPAnema_1",
           "caroca": "spatial_manipulators/CAROCA/CAROCA", "fast": "spatial_manipulators/FAST/FAST",
           "nist_robocrane": "spatial_manipulators/NIST_ROBOCRANE/NIST_RoboCrane",
           "kntu_planar": "planar_manipulators/KNTU_planar/KNTU_planar"}
#: robots whose mass, t_min, inertia and centre of mass are CASPR's (the others differ on purpose)
SAME_PHYSICS = ("cogiro", "fast", "nist_robocrane", "kntu_planar")
#: our file sets a reference pose of its own (r differs from CASPR's frame-centre default)
OWN_REFERENCE = ("fast",)


def planar_poses(robot, rng, n):
    """Poses in a planar robot's plane, turned about its normal (up to 0.5 rad)."""
    mo = robot.wrench_model.motion_info
    lo, hi = robot.frame_min, robot.frame_max
    p = np.zeros((n, 7))
    p[:, :3] = lo + rng.uniform(0.2, 0.8, (n, 3)) * (hi - lo)
    p[:, mo.normal] = robot.plane_offset
    th = rng.uniform(-0.5, 0.5, n) if mo.rotates else np.zeros(n)
    p[:, 3 + mo.normal], p[:, 6] = np.sin(th / 2), np.cos(th / 2)
    return p


def check(name: str, root: Path) -> list[str]:
    stem = root / FOLDERS[name]
    ours = load_robot(name)
    robot = read_caspr(Path(f"{stem}_bodies.xml"), frame=(ours.frame_min, ours.frame_max)).robot()
    P = planar_poses(ours, np.random.default_rng(3), 100) if ours.planar else poses(ours, np.random.default_rng(3), 100)
    dl = float(np.max(np.abs(ours.cable_lengths(P) - robot.cable_lengths(P))))
    dW = float(np.max(np.abs(ours.wrench_matrix(P, homogenized=False) - robot.wrench_matrix(P, homogenized=False))))
    dr = abs(robot.characteristic_length / ours.characteristic_length - 1.0)
    bad = [f"lengths {dl:.1e} m"] if dl > 1e-12 else []
    bad += [f"W {dW:.1e}"] if dW > 1e-12 else []
    bad += [f"r {dr:.1e} rel"] if dr > 1e-7 and name not in OWN_REFERENCE else []
    bad += ["t_max"] if robot.t_max != ours.t_max else []
    line = f"{name:9s} lengths {dl:.1e} m  W {dW:.1e}  r {dr:.1e} rel"
    if name in SAME_PHYSICS:   # the others' mass / t_min differ on purpose (their YAML files say why)
        bad += ["mass/t_min"] if (robot.mass, robot.t_min) != (ours.mass, ours.t_min) else []
        bad += ["inertia"] if not np.allclose(robot.inertia, ours.inertia, rtol=0, atol=1e-12) else []
        bad += ["centre of mass"] if not np.allclose(robot.center_of_mass, ours.center_of_mass, rtol=0, atol=1e-6) else []
        Q = planar_poses(ours, np.random.default_rng(11), 6) if ours.planar else \
            poses(ours, np.random.default_rng(11), 6, max_angle=0.0)
        rows = list(robot.wrench_model.motion_info.rows)
        W = robot.wrench_matrix(Q)[:, rows, :]
        tasks = robot.homogenized_task_wrenches()[:, rows]
        if name == "fast":     # the cabin hangs high: poses of its hanging region
            Q = np.array([[x, y, z, 0, 0, 0, 1.0] for x, y, z in ((0, 0, 220), (20, -10, 200), (-30, 15, 240),
                                                                   (5, 40, 190), (-10, -30, 230), (0, 0, 160))])
            W = robot.wrench_matrix(Q)
        oracle = np.array([qhull_capacity(W[i], tasks, robot.t_min, robot.t_max) for i in range(Q.shape[0])])
        dg = float(np.max(np.abs(robot.margins(Q).capacity_raw - oracle)))
        bad += [f"γC vs Qhull {dg:.1e} N"] if dg > 1e-9 * robot.t_max else []
        line += f"  γC vs Qhull {dg:.1e} N"
    print(line + ("  FAIL: " + ", ".join(bad) if bad else "  ok"))
    return bad


def sweep(root: Path) -> list[str]:
    """Every model and cable set under ``root``: loads (m, motion, feasible share, γC vs Qhull) or why not."""
    import xml.etree.ElementTree as ET
    bad = []
    for bodies in sorted(root.glob("*/*/*_bodies.xml")):
        cables = bodies.with_name(bodies.name.replace("_bodies.xml", "_cables.xml"))
        for cset in [c.get("id") for c in ET.parse(cables).getroot().findall("cable_set")]:
            label = f"{bodies.parent.parent.name}/{bodies.parent.name} [{cset}]"
            try:
                robot = read_caspr(bodies, cables, cable_set=cset).robot()
            except Exception as exc:                       # the reason is the row
                print(f"  {label:62s} refused: {type(exc).__name__}: {str(exc).split(': ', 1)[-1][:110]}")
                continue
            rng = np.random.default_rng(5)
            if robot.planar:
                Q = planar_poses(robot, rng, 400)
            else:
                lo, hi = robot.frame_min, robot.frame_max
                Q = np.zeros((4000, 7))
                Q[:, :3] = rng.uniform(lo, hi, (4000, 3))
                Q[:, 6] = 1.0
            try:
                ms = robot.margins(Q)
            except Exception as exc:
                print(f"  {label:62s} loads (m = {robot.num_cables}, {robot.motion}); margins failed: {exc}")
                bad.append(label)
                continue
            feas = ms.wrench_feasible
            pick = np.concatenate([np.flatnonzero(feas)[:3], np.flatnonzero(~feas)[:2]])
            rows = list(robot.wrench_model.motion_info.rows)
            dg = 0.0
            if robot.pulleys is None and pick.size:
                W = robot.wrench_matrix(Q[pick])[:, rows, :]
                tasks, per = robot.homogenized_task_wrenches_at(Q[pick])
                tk = tasks if per else np.broadcast_to(tasks, (pick.size,) + tasks.shape)
                oracle = np.array([qhull_capacity(W[i], tk[i][:, rows], robot.t_min, robot.t_max)
                                   for i in range(pick.size)])
                dg = float(np.max(np.abs(ms.capacity_raw[pick] - oracle)))
            ok = dg <= 1e-9 * robot.t_max
            bad += [] if ok else [label]
            print(f"  {label:62s} loads: m = {robot.num_cables}, {robot.motion}, t {robot.t_min:g}..{robot.t_max:g} N, "
                  f"feasible {feas.mean():.1%} of the frame at β = 0, γC vs Qhull {dg:.1e} N"
                  + ("" if ok else "  FAIL") + (" (pulleys: no Qhull check)" if robot.pulleys is not None else ""))
    return bad


def main(argv: list[str]) -> int:
    if len(argv) != 1 or not Path(argv[0]).is_dir():
        print(__doc__.split("\n\n")[1], file=sys.stderr)
        print(f"error: need one existing folder, got {argv!r}", file=sys.stderr)
        return 2
    root = Path(argv[0])
    if root.name == "spatial_manipulators":
        root = root.parent
    failures = [b for name in FOLDERS for b in check(name, root)]
    print("every CASPR SCDM model and cable set:")
    failures += sweep(root)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
