#!/usr/bin/env python3
"""Check the robot library against CASPR's own model files (issue 15 acceptance, by hand).

CASPR's files are not shipped (read-only public source, not ours to copy), so this is a script,
not a test that would be skipped in `make test`. Point it at the SCDM spatial models folder of a
darwinlau/CASPR checkout:

    scripts/in_env.sh python scripts/check_caspr.py <CASPR>/data/model_config/models/SCDM/spatial_manipulators

For each library robot with a CASPR model (cogiro, ipanema1, caroca) it imports CASPR's
``<Name>_bodies.xml`` + ``<Name>_cables.xml`` with :func:`cdpr_model.io.caspr.read_caspr` and
compares it with our YAML: cable lengths and raw wrench matrices at 100 poses (1e-12), the
characteristic length r (1e-7 relative), t_max; for CoGiRo also mass, t_min, inertia, centre of
mass, and γC of the imported model against the Qhull oracle (tests/unit/model/model_testlib.py).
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

FOLDERS = {"cogiro": "CoGiRo", "ipanema1": "IPAnema_1", "caroca": "CAROCA"}


def check(name: str, root: Path) -> list[str]:
    folder = root / FOLDERS[name]
    ours = load_robot(name)
    robot = read_caspr(folder / f"{FOLDERS[name]}_bodies.xml", frame=(ours.frame_min, ours.frame_max)).robot()
    P = poses(ours, np.random.default_rng(3), 100)
    dl = float(np.max(np.abs(ours.cable_lengths(P) - robot.cable_lengths(P))))
    dW = float(np.max(np.abs(ours.wrench_matrix(P, homogenized=False) - robot.wrench_matrix(P, homogenized=False))))
    dr = abs(robot.characteristic_length / ours.characteristic_length - 1.0)
    bad = [f"lengths {dl:.1e} m"] if dl > 1e-12 else []
    bad += [f"W {dW:.1e}"] if dW > 1e-12 else []
    bad += [f"r {dr:.1e} rel"] if dr > 1e-7 else []
    bad += ["t_max"] if robot.t_max != ours.t_max else []
    line = f"{name:9s} lengths {dl:.1e} m  W {dW:.1e}  r {dr:.1e} rel"
    if name == "cogiro":       # the others' mass / t_min differ on purpose (their YAML files say why)
        bad += ["mass/t_min"] if (robot.mass, robot.t_min) != (ours.mass, ours.t_min) else []
        bad += ["inertia"] if not np.allclose(robot.inertia, ours.inertia, rtol=0, atol=1e-12) else []
        bad += ["centre of mass"] if not np.allclose(robot.center_of_mass, ours.center_of_mass, rtol=0, atol=1e-6) else []
        Q = poses(ours, np.random.default_rng(11), 6, max_angle=0.0)
        W = robot.wrench_matrix(Q)
        tasks = robot.homogenized_task_wrenches()
        oracle = np.array([qhull_capacity(W[i], tasks, robot.t_min, robot.t_max) for i in range(Q.shape[0])])
        dg = float(np.max(np.abs(robot.margins(Q).capacity_raw - oracle)))
        bad += [f"γC vs Qhull {dg:.1e} N"] if dg > 1e-9 * robot.t_max else []
        line += f"  γC vs Qhull {dg:.1e} N"
    print(line + ("  FAIL: " + ", ".join(bad) if bad else "  ok"))
    return bad


def main(argv: list[str]) -> int:
    if len(argv) != 1 or not Path(argv[0]).is_dir():
        print(__doc__.split("\n\n")[1], file=sys.stderr)
        print(f"error: need one existing folder, got {argv!r}", file=sys.stderr)
        return 2
    failures = [b for name in FOLDERS for b in check(name, Path(argv[0]))]
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
