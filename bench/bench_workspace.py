"""3-D workspaces (cdpr_model.workspace): time to the volume and the watertight mesh, against the
plain grid of the same resolution.

    python bench/bench_workspace.py [--quick] [--no-plain]

Cases (issue 25): the default robot's wrench-feasible workspace at 2 cm over its frame, and
CoGiRo's at 5 cm, each with volume, error estimate and mesh (the STL written), goal ≤ 10 s on
this 2-core machine; also the 6-cable NIST RoboCrane at 2 cm. Each case: one warm-up call (the
compiled kernel loaded), then one timed run (wall and CPU time). The pair it is compared with,
in the same run: the plain grid — every node's γC, the same compiled kernel in the same batch
sizes (``--no-plain`` skips it and extrapolates from the workspace's own margin rate). Load
(1-minute average) before and after each case is printed: the machine is shared. ``--quick``:
4 cm and 10 cm. Writes bench/results/bench_workspace{,_quick}.{json,md}.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src" / "cdpr_model"))

from cdpr_model.robot_files import load_robot  # noqa: E402
from cdpr_model.workspace import WorkspaceSpec, brute_force_field, compute_workspace  # noqa: E402
from cdpr_model.workspace_mesh import export_mesh  # noqa: E402

CASES = [("icra2021_8cable", 0.02), ("cogiro", 0.05), ("nist_robocrane", 0.02)]
QUICK = [("icra2021_8cable", 0.04), ("cogiro", 0.10), ("nist_robocrane", 0.04)]
GOAL_S = 10.0


def cpu() -> float:
    t = os.times()
    return t.user + t.system


def case(name: str, h: float, plain: bool) -> dict:
    robot = load_robot(name)
    compute_workspace(robot, WorkspaceSpec(resolution=max(h * 4, 0.1)))      # warm-up: kernel loaded
    load0 = os.getloadavg()[0]
    t0, c0 = time.perf_counter(), cpu()
    ws = compute_workspace(robot, WorkspaceSpec(resolution=h))
    with tempfile.TemporaryDirectory() as tmp:
        export_mesh(ws.mesh, str(Path(tmp) / "workspace.stl"))
    wall, cpu_s = time.perf_counter() - t0, cpu() - c0
    load1 = os.getloadavg()[0]
    row = {"robot": name, "resolution_m": h, "wall_s": wall, "cpu_s": cpu_s, "load_before": load0, "load_after": load1,
           "volume_m3": ws.volume, "volume_error_m3": ws.volume_error,
           "certified_bounds_m3": list(ws.certified_bounds), "poses": ws.evaluations,
           "plain_grid_poses": ws.grid.nodes, "share_of_plain_grid": ws.evaluations / ws.grid.nodes,
           "margins_s": ws.timings["margins"], "timings_s": ws.timings, "faces": int(ws.mesh.faces.shape[0]),
           "watertight": ws.watertight, "goal_s": GOAL_S if (name, h) in CASES[:2] else None}
    rate = ws.evaluations / max(ws.timings["margins"], 1e-9)
    if plain:
        t0, c0 = time.perf_counter(), cpu()
        brute_force_field(robot, WorkspaceSpec(resolution=h))
        row["plain_wall_s"], row["plain_cpu_s"] = time.perf_counter() - t0, cpu() - c0
        row["plain_measured"] = True
    else:
        row["plain_wall_s"] = ws.grid.nodes / rate
        row["plain_measured"] = False
    row["speedup_wall"] = row["plain_wall_s"] / wall
    return row


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--no-plain", action="store_true", help="extrapolate the plain grid instead of running it")
    args = ap.parse_args(argv)
    rows = [case(n, h, not args.no_plain) for n, h in (QUICK if args.quick else CASES)]
    out = {"python": platform.python_version(), "cpus": os.cpu_count(), "rows": rows}
    lines = ["| robot | cell [m] | wall [s] (goal) | CPU [s] | load | V ± err [m³] | poses (share of plain) | "
             "plain grid wall [s] | ratio | faces, watertight |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        goal = f" (≤ {r['goal_s']:g})" if r["goal_s"] else ""
        plain = f"{r['plain_wall_s']:.1f}" + ("" if r["plain_measured"] else " (extrapolated)")
        lines.append(f"| {r['robot']} | {r['resolution_m']:g} | {r['wall_s']:.1f}{goal} | {r['cpu_s']:.1f} | "
                     f"{r['load_before']:.1f}–{r['load_after']:.1f} | {r['volume_m3']:.4f} ± {r['volume_error_m3']:.4f} | "
                     f"{r['poses']:,} ({r['share_of_plain_grid']:.1%}) | {plain} | {r['speedup_wall']:.1f}× | "
                     f"{r['faces']:,}, {r['watertight']} |")
    text = "\n".join(lines)
    print(text)
    res = ROOT / "bench" / "results"
    res.mkdir(parents=True, exist_ok=True)
    stem = "bench_workspace_quick" if args.quick else "bench_workspace"
    (res / f"{stem}.json").write_text(json.dumps(out, indent=2) + "\n")
    (res / f"{stem}.md").write_text(text + "\n")
    ok = all(r["watertight"] for r in rows)
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
