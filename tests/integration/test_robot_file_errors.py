"""A robot file that cannot be loaded stops every node at start with ``error [BAD_CONFIG]``, the
file and the reason, exit code 2 (issue 26, item 6): random bytes used to end in a
UnicodeDecodeError traceback and a directory in IsADirectoryError (exit 1), and a 1e308 kg
platform was accepted by model_node and the planner (EvaluatePose then answered SUCCESS with a
NaN capacity)."""
from __future__ import annotations

import subprocess

import numpy as np
import pytest
import yaml

from cdpr_model.paths import config_path

NODES = (("cdpr_planner", "planner_node"), ("cdpr_model", "model_node"), ("cdpr_controller_sim", "controller_node"))


@pytest.fixture
def bad_robots(tmp_path):
    random_file = tmp_path / "random.yaml"
    random_file.write_bytes(np.random.default_rng(26).integers(0, 256, 8192, dtype=np.uint8).tobytes())
    directory = tmp_path / "a_directory"
    directory.mkdir()
    doc = yaml.safe_load(config_path("robot", "icra2021_8cable.yaml").read_text())
    doc["platform"]["mass"] = 1e308
    heavy = tmp_path / "heavy.yaml"
    heavy.write_text(yaml.safe_dump(doc))
    return {"random": (random_file, "not UTF-8 text"), "directory": (directory, "is a directory"),
            "mass": (heavy, "'platform.mass' is physically implausible")}


@pytest.mark.parametrize("package,node", NODES, ids=[n for _, n in NODES])
def test_bad_robot_files_stop_the_node_with_bad_config(ros_env, node_cmd, bad_robots, package, node):
    for kind, (path, reason) in bad_robots.items():
        proc = subprocess.run(node_cmd(package, node) + ["--ros-args", "-p", f"robot_file:={path}"],
                              env=ros_env, capture_output=True, text=True, timeout=120)
        out = proc.stdout + proc.stderr
        assert proc.returncode == 2, (kind, out)
        assert f"{node}: error [BAD_CONFIG]" in out and str(path) in out and reason in out, (kind, out)
        assert "Traceback" not in out and f"{node} ready" not in out, (kind, out)
