#!/usr/bin/env python3
"""Point the ROS wheels' exported CMake targets at this interpreter's headers.

The ``ros-jazzy-*`` wheels are built in manylinux containers, and the exported targets of
each message package's Python typesupport (``share/<pkg>/cmake/*Export.cmake``) name that
build machine's include directories::

    /opt/python/cp311-cp311/include/python3.11
    /opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include

CMake's generate step rejects a target whose include directory does not exist, so building
any interface package against the wheels fails until those are rewritten to the running
Python's ``sysconfig`` include directory and ``numpy.get_include()``. Nothing here assumes a
Python version: the patterns match any ``cpXY``, and the replacements come from the
interpreter that runs this script (run it with the venv's Python).

Usage: ``python scripts/repair_cmake_exports.py [--prefix PREFIX] [--check]``
Exit status: 0 done (or nothing to do), 1 ``--check`` found unrepaired files, 2 bad setup.
"""
from __future__ import annotations

import argparse
import re
import sys
import sysconfig
from pathlib import Path

# numpy first: its path also starts with the interpreter prefix.
_NUMPY_INCLUDE = re.compile(
    r"/opt/python/cp3\d+-cp3\d+t?/lib/python3\.\d+t?/site-packages/numpy/(?:_core|core)/include")
_PYTHON_INCLUDE = re.compile(r"/opt/python/cp3\d+-cp3\d+t?/include/python3\.\d+t?")
_ANY_BUILD_PATH = re.compile(r"/opt/python/cp3\d+-cp3\d+t?/(?:include|lib)/")


def repair_text(text: str, python_include: str, numpy_include: str) -> tuple[str, int]:
    """Return ``text`` with build-machine include paths replaced, and how many were replaced."""
    text, n_numpy = _NUMPY_INCLUDE.subn(numpy_include.replace("\\", "/"), text)
    text, n_python = _PYTHON_INCLUDE.subn(python_include.replace("\\", "/"), text)
    return text, n_numpy + n_python


def candidate_files(prefix: Path) -> list[Path]:
    """CMake files under ``prefix/share`` that still name a build-machine include path."""
    share = prefix / "share"
    if not share.is_dir():
        return []
    hits = []
    for path in sorted(share.glob("*/cmake/*.cmake")):
        try:
            text = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError):
            continue
        if _ANY_BUILD_PATH.search(text):
            hits.append(path)
    return hits


def repair_prefix(prefix: Path, python_include: str, numpy_include: str) -> list[Path]:
    """Rewrite every affected file under ``prefix`` in place; return the files changed.

    Raises ``RuntimeError`` if a file names a build-machine path this script does not know
    how to map (a new wheel layout), so the failure is reported here and not as an obscure
    CMake generate error later.
    """
    changed = []
    for path in candidate_files(prefix):
        text = path.read_text(encoding="utf-8")
        new, count = repair_text(text, python_include, numpy_include)
        leftover = _ANY_BUILD_PATH.search(new)
        if leftover:
            raise RuntimeError(f"{path}: unknown build-machine path near {new[leftover.start():leftover.start() + 90]!r}")
        if count:
            tmp = path.with_suffix(path.suffix + ".tmp")
            tmp.write_text(new, encoding="utf-8")
            tmp.replace(path)
            changed.append(path)
    return changed


def this_python_includes() -> tuple[str, str]:
    """(Python include dir, numpy include dir) of the running interpreter, both checked to exist."""
    python_include = sysconfig.get_paths()["include"]
    if not (Path(python_include) / "Python.h").is_file():
        raise FileNotFoundError(
            f"Python.h not found in {python_include}: install the Python development headers "
            f"(Debian/Ubuntu: apt-get install python{sys.version_info[0]}.{sys.version_info[1]}-dev "
            "or python3-dev)")
    try:
        import numpy
    except ImportError as exc:  # pragma: no cover - setup installs numpy before calling us
        raise FileNotFoundError(f"numpy is not installed in {sys.prefix}: {exc}") from exc
    numpy_include = numpy.get_include()
    if not (Path(numpy_include) / "numpy" / "arrayobject.h").is_file():
        raise FileNotFoundError(f"numpy headers not found in {numpy_include}")
    return python_include, numpy_include


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--prefix", type=Path, default=Path(sys.prefix),
                        help="install prefix holding share/<pkg>/cmake (default: this venv)")
    parser.add_argument("--check", action="store_true", help="only report; exit 1 if files need repair")
    args = parser.parse_args(argv)

    if args.check:
        pending = candidate_files(args.prefix)
        for path in pending:
            print(f"needs repair: {path}")
        return 1 if pending else 0
    try:
        python_include, numpy_include = this_python_includes()
        changed = repair_prefix(args.prefix, python_include, numpy_include)
    except (FileNotFoundError, RuntimeError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"repaired {len(changed)} CMake export file(s) -> {python_include}, {numpy_include}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
