"""make setup's pieces without running them for real: CMake export repair, lock file, interpreter choice."""
from __future__ import annotations

import importlib.util
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from packaging.markers import Marker
from packaging.requirements import Requirement

REPO = Path(__file__).resolve().parents[2]
SCRIPTS = REPO / "scripts"


def _load(name: str):
    spec = importlib.util.spec_from_file_location(name, SCRIPTS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


repair = _load("repair_cmake_exports")

EXPORT_TEMPLATE = (
    'set_target_properties(std_msgs::std_msgs__rosidl_generator_py PROPERTIES\n'
    '  INTERFACE_INCLUDE_DIRECTORIES "/opt/python/{tag}/include/python{ver};'
    '/opt/python/{tag}/lib/python{ver}/site-packages/numpy/{core}/include"\n'
    '  INTERFACE_LINK_LIBRARIES "std_msgs::std_msgs__rosidl_generator_c"\n)\n'
)


@pytest.mark.parametrize("tag, ver, core", [("cp310-cp310", "3.10", "core"), ("cp311-cp311", "3.11", "_core"),
                                            ("cp312-cp312", "3.12", "_core"), ("cp313-cp313", "3.13", "_core"),
                                            ("cp313-cp313t", "3.13t", "_core")])
def test_repair_text_any_python_version(tag, ver, core):
    text = EXPORT_TEMPLATE.format(tag=tag, ver=ver, core=core)
    new, count = repair.repair_text(text, "/venv/include/python3.x", "/venv/np/include")
    assert count == 2
    assert 'INTERFACE_INCLUDE_DIRECTORIES "/venv/include/python3.x;/venv/np/include"' in new
    assert "/opt/python" not in new
    assert 'INTERFACE_LINK_LIBRARIES "std_msgs::std_msgs__rosidl_generator_c"' in new  # rest untouched
    again, count2 = repair.repair_text(new, "/venv/include/python3.x", "/venv/np/include")
    assert (again, count2) == (new, 0)


def _fake_prefix(root: Path, files: dict[str, str]) -> Path:
    for rel, text in files.items():
        path = root / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    return root


def test_repair_prefix_rewrites_only_affected_files(tmp_path):
    broken = EXPORT_TEMPLATE.format(tag="cp312-cp312", ver="3.12", core="_core")
    clean = 'set(foo_INCLUDE_DIRS "${_IMPORT_PREFIX}/include")\n'
    prefix = _fake_prefix(tmp_path, {
        "share/std_msgs/cmake/export_std_msgs__rosidl_generator_pyExport.cmake": broken,
        "share/geometry_msgs/cmake/export_geometry_msgs__rosidl_generator_pyExport.cmake": broken,
        "share/rclpy/cmake/rclpyConfig.cmake": clean,
        # Not CMake: parent_prefix_path files name the wheel builder's prefix and stay as they are.
        "share/ament_index/resource_index/parent_prefix_path/std_msgs": "/opt/python/cp312-cp312",
    })
    assert len(repair.candidate_files(prefix)) == 2
    changed = repair.repair_prefix(prefix, "/py/include", "/np/include")
    assert sorted(p.parent.parent.name for p in changed) == ["geometry_msgs", "std_msgs"]
    assert repair.candidate_files(prefix) == []
    assert (prefix / "share/rclpy/cmake/rclpyConfig.cmake").read_text() == clean
    assert repair.repair_prefix(prefix, "/py/include", "/np/include") == []
    assert repair.main(["--prefix", str(prefix), "--check"]) == 0


def test_repair_refuses_unknown_build_paths(tmp_path):
    prefix = _fake_prefix(tmp_path, {
        "share/odd/cmake/oddExport.cmake": 'IMPORTED_LOCATION "/opt/python/cp311-cp311/lib/libpython3.11.so"\n'})
    assert repair.main(["--prefix", str(prefix), "--check"]) == 1
    with pytest.raises(RuntimeError, match="unknown build-machine path"):
        repair.repair_prefix(prefix, "/py/include", "/np/include")


# --------------------------------------------------------------------------------------------
def _lock_requirements() -> list[Requirement]:
    reqs = []
    for line in (REPO / "requirements" / "lock.txt").read_text().splitlines():
        line = line.strip()
        if line and not line.startswith("#"):
            reqs.append(Requirement(line))
    return reqs


def _base_names() -> set[str]:
    names = set()
    for line in (REPO / "requirements" / "base.in").read_text().splitlines():
        line = line.split("#")[0].strip()
        if line:
            names.add(Requirement(line).name.lower().replace("_", "-"))
    return names


@pytest.mark.parametrize("python", ["3.10", "3.11", "3.12", "3.13"])
def test_lock_pins_everything_once_per_python(python):
    env = {"python_version": python, "python_full_version": python + ".0", "sys_platform": "linux",
           "platform_system": "Linux", "platform_machine": "x86_64", "implementation_name": "cpython",
           "platform_python_implementation": "CPython", "os_name": "posix"}
    active: dict[str, str] = {}
    for req in _lock_requirements():
        specs = list(req.specifier)
        assert len(specs) == 1 and specs[0].operator == "==", f"{req} is not an exact pin"
        assert "+" not in specs[0].version, f"{req}: local version labels do not exist on PyPI"
        if req.marker is None or req.marker.evaluate(env):
            name = req.name.lower().replace("_", "-")
            assert name not in active, f"{name} pinned twice for Python {python}"
            active[name] = specs[0].version
    missing = _base_names() - set(active)
    assert not missing, f"base.in packages without a pin for Python {python}: {sorted(missing)}"
    # The pins the house relies on (numpy 2 API, scipy >= 1.15, python-fcl).
    assert int(active["numpy"].split(".")[0]) == 2
    assert "python-fcl" in active and "ros-jazzy-rclpy" in active


def test_lock_markers_only_name_supported_pythons():
    for req in _lock_requirements():
        if req.marker is not None:
            text = str(req.marker)
            assert "python_version" in text
            assert Marker(text).evaluate({"python_version": "3.9", "sys_platform": "linux"}) is False


# --------------------------------------------------------------------------------------------
def _fake_python(bindir: Path, name: str, version: str) -> None:
    # Answers the two questions setup.sh asks an interpreter: its version and its path.
    script = bindir / name
    script.write_text(f'#!/bin/bash\nif [[ "$*" == *executable* ]]; then echo "{bindir}/{name}"; '
                      f'else echo "{version}"; fi\n')
    script.chmod(0o755)


def _sandbox(tmp_path: Path, pythons: dict[str, str], tools: tuple[str, ...] = ()) -> tuple[Path, dict[str, str]]:
    """A copy of scripts/setup.sh under tmp_path with a PATH holding only fakes and basics."""
    (tmp_path / "scripts").mkdir()
    shutil.copy(SCRIPTS / "setup.sh", tmp_path / "scripts" / "setup.sh")
    bindir = tmp_path / "bin"
    bindir.mkdir()
    for tool in ("dirname", "date", "awk", "mkdir", "cat") + tools:
        real = shutil.which(tool)
        assert real, tool
        (bindir / tool).symlink_to(real)
    for name, version in pythons.items():
        _fake_python(bindir, name, version)
    env = {"PATH": str(bindir), "HOME": str(tmp_path)}
    return tmp_path / "scripts" / "setup.sh", env


def _run(script: Path, env: dict[str, str], *args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["/bin/bash", str(script), *args], env=env, capture_output=True, text=True, timeout=30)


def test_prefers_python3_when_supported(tmp_path):
    script, env = _sandbox(tmp_path, {"python3": "3.11", "python3.13": "3.13"})
    out = _run(script, env, "--print-python")
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == str(tmp_path / "bin" / "python3")


def test_falls_back_to_newest_supported_versioned_python(tmp_path):
    script, env = _sandbox(tmp_path, {"python3": "3.9", "python3.13": "3.14", "python3.12": "3.12",
                                      "python3.10": "3.10"})
    out = _run(script, env, "--print-python")
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == str(tmp_path / "bin" / "python3.12")


def test_no_supported_python_is_a_clear_error(tmp_path):
    script, env = _sandbox(tmp_path, {"python3": "3.9", "python3.13": "3.14"})
    out = _run(script, env, "--print-python")
    assert out.returncode != 0
    assert "no supported Python found" in out.stderr and "3.10-3.13" in out.stderr


def test_python_override_is_checked(tmp_path):
    script, env = _sandbox(tmp_path, {"python3": "3.11", "py314": "3.14"})
    out = _run(script, {**env, "PYTHON": str(tmp_path / "bin" / "py314")}, "--print-python")
    assert out.returncode != 0 and "is not a working CPython 3.10-3.13" in out.stderr
    out = _run(script, {**env, "PYTHON": str(tmp_path / "bin" / "python3")}, "--print-python")
    assert out.returncode == 0 and out.stdout.strip() == str(tmp_path / "bin" / "python3")


def test_missing_compilers_name_the_apt_packages(tmp_path):
    script, env = _sandbox(tmp_path, {"python3": "3.12"}, tools=("cmake",))
    out = _run(script, env)
    assert out.returncode != 0
    assert "missing build tools: make gcc g++" in out.stderr
    assert "apt-get install -y cmake make gcc g++" in out.stderr
    assert not (tmp_path / ".venv").exists()  # failed before touching anything
