#!/usr/bin/env python3
"""Generate config/scenarios/meshes/machine_part.stl: the mesh obstacle of scenario machine_part.

A clamping fixture: a U-channel (two side walls on a base plate, filleted inner corners) extruded
along x, with a chamfered top edge on each wall. Non-convex on purpose (the channel), closed and
consistently oriented, 0.8 m wide (y) x 0.6 m tall (z) x 1.4 m long (x), its frame's origin at the
centre of the bottom face. Deterministic: the same file every run (the test
tests/unit/collision/test_mesh.py::test_shipped_machine_part_is_the_script_output checks it).

    python scripts/make_machine_part.py [--out PATH] [--check]
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "config" / "scenarios" / "meshes" / "machine_part.stl"

WIDTH, HEIGHT, LENGTH = 0.8, 0.6, 1.4       # y, z, x [m]
WALL, BASE, FILLET, CHAMFER = 0.12, 0.12, 0.06, 0.03
ARC_SEGMENTS = 6


def profile() -> np.ndarray:
    """The U profile in the (y, z) plane, counter-clockwise, (n, 2) [m]."""
    w, h = WIDTH / 2, HEIGHT
    pts = [(-w, 0.0), (w, 0.0), (w, h - CHAMFER), (w - CHAMFER, h), (w - WALL, h)]
    # inner right corner (fillet), going down the inner right wall then along the floor
    cy, cz = w - WALL - FILLET, BASE + FILLET
    for k in range(ARC_SEGMENTS + 1):
        a = -0.5 * math.pi * k / ARC_SEGMENTS                 # 0 .. -90 deg
        pts.append((cy + FILLET * math.cos(a), cz + FILLET * math.sin(a)))
    cy = -w + WALL + FILLET
    for k in range(ARC_SEGMENTS + 1):
        a = -0.5 * math.pi - 0.5 * math.pi * k / ARC_SEGMENTS  # -90 .. -180 deg
        pts.append((cy + FILLET * math.cos(a), cz + FILLET * math.sin(a)))
    pts += [(-w + WALL, h), (-w + CHAMFER, h), (-w, h - CHAMFER)]
    return np.array(pts, dtype=np.float64)


def ear_clip(poly: np.ndarray) -> list[tuple[int, int, int]]:
    """Triangles (counter-clockwise) of a simple counter-clockwise polygon by ear clipping."""
    idx = list(range(len(poly)))
    out: list[tuple[int, int, int]] = []

    def cross(o: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
        return float((a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]))

    while len(idx) > 3:
        for k in range(len(idx)):
            i0, i1, i2 = idx[k - 1], idx[k], idx[(k + 1) % len(idx)]
            a, b, c = poly[i0], poly[i1], poly[i2]
            if cross(a, b, c) <= 1e-12:
                continue                                        # reflex or flat corner
            inside = any(cross(a, b, poly[j]) >= 0 and cross(b, c, poly[j]) >= 0 and cross(c, a, poly[j]) >= 0
                         for j in idx if j not in (i0, i1, i2))
            if not inside:
                out.append((i0, i1, i2))
                idx.pop(k)
                break
        else:
            raise RuntimeError("ear clipping failed: the polygon is not simple")
    out.append((idx[0], idx[1], idx[2]))
    return out


def machine_part() -> tuple[np.ndarray, np.ndarray]:
    """Vertices (V, 3) and triangles (F, 3), outward-wound."""
    prof = profile()
    n = len(prof)
    x0, x1 = -LENGTH / 2, LENGTH / 2
    verts = np.concatenate([np.column_stack([np.full(n, x0), prof]), np.column_stack([np.full(n, x1), prof])])
    tris = []
    for i, j, k in ear_clip(prof):
        # the profile is counter-clockwise seen from +x: the cap at x1 faces +x, the one at x0 faces -x
        tris.append((n + i, n + j, n + k))
        tris.append((i, k, j))
    for i in range(n):
        j = (i + 1) % n
        tris.append((i, j, n + j))
        tris.append((i, n + j, n + i))
    return verts, np.array(tris, dtype=np.int64)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=OUT)
    ap.add_argument("--check", action="store_true", help="only check that the file is up to date (exit 1 if not)")
    args = ap.parse_args(argv)
    import trimesh

    verts, tris = machine_part()
    mesh = trimesh.Trimesh(verts, tris, process=False)
    if not (mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0):
        print("machine_part: not a closed outward-wound mesh", file=sys.stderr)
        return 1
    data = trimesh.exchange.stl.export_stl(mesh)
    if args.check:
        same = args.out.is_file() and args.out.read_bytes() == data
        print(f"{args.out}: {'up to date' if same else 'differs from the script output'}")
        return 0 if same else 1
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_bytes(data)
    print(f"wrote {args.out} ({len(tris)} triangles, {len(data)} bytes, volume {mesh.volume:.4f} m^3)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
