"""workspace_map: the CLI writes non-empty PNGs; the map's values are the library's margins."""
from __future__ import annotations

import json

import numpy as np
import pytest

from cdpr_model import CdprError
from cdpr_model.poses import pose_from_xyz_yaw
from cdpr_model.workspace_map import compute_map, main


def test_cli_writes_pngs(tmp_path):
    assert main(["--out", str(tmp_path), "--resolution", "0.25"]) == 0
    for name in ("capacity_xz.png", "dexterity_xz.png", "feasible_xz.png"):
        data = (tmp_path / name).read_bytes()
        assert len(data) > 5000 and data[:8] == b"\x89PNG\r\n\x1a\n"
    summary = json.loads((tmp_path / "map_xz.json").read_text())
    assert summary["offset"] == pytest.approx(2.12) and 0 < summary["feasible_share"] <= 1
    assert main(["--out", str(tmp_path), "--plane", "xy", "--offset", "0.3", "--resolution", "0.3"]) == 0
    assert (tmp_path / "feasible_xy.png").stat().st_size > 5000
    assert main(["--out", str(tmp_path), "--resolution", "-1"]) == 2


def test_map_values_are_library_margins(robot):
    wmap = compute_map(robot, "yz", offset=1.5, resolution=0.4, yaw=0.2)
    j, i = 2, 3
    pose = pose_from_xyz_yaw([1.5, wmap.u[i], wmap.v[j]], 0.2)
    ms = robot.margins(pose)
    assert wmap.capacity[j, i] == pytest.approx(ms.capacity[0], abs=1e-12)
    assert wmap.dexterity[j, i] == pytest.approx(ms.dexterity[0], abs=1e-12)
    assert wmap.capacity.shape == (wmap.v.size, wmap.u.size)
    assert np.array_equal(wmap.feasible, wmap.capacity >= 0)
    with pytest.raises(CdprError):
        compute_map(robot, "ab")
