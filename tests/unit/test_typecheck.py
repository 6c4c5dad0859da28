"""The type checker on src/ (mypy with the root mypy.ini: strict on cdpr_model and cdpr_planner).

mypy runs once over the four Python packages of src/. The whole tree is not clean yet (the
other packages' files are being typed on other branches), so this asserts 0 errors for the
files listed in ``CLEAN`` — the lead widens the list to all of src/ as the branches land
(then: assert the whole run is clean). A file of the list that moves or vanishes fails the
test, so the list cannot silently shrink.
"""
from __future__ import annotations

import hashlib
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("cdpr_model", "cdpr_planner", "cdpr_controller_sim", "cdpr_bringup")

#: Files that pass mypy (strict for cdpr_model) with 0 errors, relative to the repository root.
CLEAN = [
    "src/cdpr_model/cdpr_model/__init__.py",
    "src/cdpr_model/cdpr_model/errors.py",
    "src/cdpr_model/cdpr_model/geometry.py",
    "src/cdpr_model/cdpr_model/io/__init__.py",
    "src/cdpr_model/cdpr_model/io/caspr.py",
    "src/cdpr_model/cdpr_model/margins/__init__.py",
    "src/cdpr_model/cdpr_model/margins/batched.py",
    "src/cdpr_model/cdpr_model/margins/fast.py",
    "src/cdpr_model/cdpr_model/margins/jit.py",
    "src/cdpr_model/cdpr_model/margins/reference.py",
    "src/cdpr_model/cdpr_model/node_params.py",
    "src/cdpr_model/cdpr_model/params.py",
    "src/cdpr_model/cdpr_model/paths.py",
    "src/cdpr_model/cdpr_model/poses.py",
    "src/cdpr_model/cdpr_model/pulleys.py",
    "src/cdpr_model/cdpr_model/robot.py",
    "src/cdpr_model/cdpr_model/rotations.py",
    "src/cdpr_model/cdpr_model/trajectory.py",
    "src/cdpr_model/cdpr_model/workspace.py",
    "src/cdpr_model/cdpr_model/workspace_grid.py",
    "src/cdpr_model/cdpr_model/workspace_map.py",
    "src/cdpr_model/cdpr_model/workspace_mesh.py",
    "src/cdpr_model/cdpr_model/wrench_model.py",
    "src/cdpr_controller_sim/cdpr_controller_sim/scene_watch.py",
    "src/cdpr_bringup/cdpr_bringup/review/scene.py",
]

_LINE = re.compile(r"^(?P<path>[^:\s][^:]*\.py):(?P<line>\d+): (?P<kind>error|note): (?P<text>.*)$")


@pytest.fixture(scope="module")
def mypy_run() -> tuple[int, str]:
    # the cache lives outside the tree (keyed by the checkout), so a second run is incremental
    key = hashlib.sha1(str(ROOT).encode()).hexdigest()[:12]
    cache = Path(tempfile.gettempdir()) / f"cdpr-mypy-cache-{key}"
    cmd = [sys.executable, "-m", "mypy", "--config-file", str(ROOT / "mypy.ini"), "--cache-dir", str(cache),
           "--no-error-summary", "--no-pretty", "--show-absolute-path"]
    for pkg in PACKAGES:
        cmd += ["-p", pkg]
    env = dict(os.environ, MYPY_FORCE_COLOR="0")
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=1800, env=env)
    return done.returncode, done.stdout + done.stderr


def _errors(output: str) -> dict[str, list[str]]:
    out: dict[str, list[str]] = {}
    for line in output.splitlines():
        m = _LINE.match(line)
        if m and m["kind"] == "error":
            rel = os.path.relpath(m["path"], ROOT)
            out.setdefault(rel, []).append(f"{rel}:{m['line']}: {m['text']}")
    return out


def test_mypy_ran(mypy_run: tuple[int, str]) -> None:
    """mypy checked the tree (exit 0: clean, 1: type errors; anything else is a crash or a bad
    configuration, e.g. an unused mypy.ini section or a package it cannot find)."""
    code, output = mypy_run
    assert code in (0, 1), output[-3000:]
    assert "error: " not in output or _errors(output), output[-3000:]     # every error line was parsed


def test_the_clean_files_exist() -> None:
    missing = [f for f in CLEAN if not (ROOT / f).is_file()]
    assert not missing


def test_clean_files_have_no_type_errors(mypy_run: tuple[int, str]) -> None:
    found = _errors(mypy_run[1])
    dirty = {f: found[f] for f in CLEAN if f in found}
    assert not dirty, "\n".join(line for lines in dirty.values() for line in lines)


@pytest.mark.parametrize("pkg", ["cdpr_model"])
def test_typed_packages_ship_py_typed(pkg: str) -> None:
    """PEP 561: the marker that tells type checkers of other projects to read our annotations
    (installed with the package: setup.py package_data)."""
    assert (ROOT / "src" / pkg / pkg / "py.typed").is_file()
    assert '"py.typed"' in (ROOT / "src" / pkg / "setup.py").read_text()
