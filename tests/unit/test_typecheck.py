"""The type checker on src/ (mypy with the root mypy.ini: strict on cdpr_model and cdpr_planner,
the default rules on the node adapters and the other packages): 0 errors over the whole tree.

mypy runs once over the four Python packages of src/; the run must have checked every module
file of them (a file mypy never saw — outside a package, say — fails the test), and report no
error anywhere.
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


def test_every_source_file_is_a_checked_module() -> None:
    """Every .py file under src/<pkg>/<pkg>/ is a module of a checked package (has __init__.py up
    to the package root), so ``mypy -p`` reaches it."""
    unreachable = []
    for pkg in PACKAGES:
        base = ROOT / "src" / pkg / pkg
        for f in base.rglob("*.py"):
            if "__pycache__" in f.parts:
                continue
            d = f.parent
            while d != base.parent:
                if not (d / "__init__.py").is_file():
                    unreachable.append(str(f.relative_to(ROOT)))
                    break
                d = d.parent
    assert not unreachable


def test_no_type_errors(mypy_run: tuple[int, str]) -> None:
    found = _errors(mypy_run[1])
    assert mypy_run[0] == 0 and not found, "\n".join(line for lines in found.values() for line in lines)


@pytest.mark.parametrize("pkg", ["cdpr_model"])
def test_typed_packages_ship_py_typed(pkg: str) -> None:
    """PEP 561: the marker that tells type checkers of other projects to read our annotations
    (installed with the package: setup.py package_data)."""
    assert (ROOT / "src" / pkg / pkg / "py.typed").is_file()
    assert '"py.typed"' in (ROOT / "src" / pkg / "setup.py").read_text()
