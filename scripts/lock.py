#!/usr/bin/env python3
"""Regenerate ``requirements/lock.txt`` (exact pins) from ``requirements/base.in``.

Run by a maintainer when a dependency changes, never by ``make setup``::

    python3 scripts/lock.py [--pythons /path/python3.10 /path/python3.11 ...]

For each supported interpreter (CPython 3.10-3.13) it asks pip for a full resolution of
``base.in`` without installing anything (``pip install --dry-run --ignore-installed --report``).
The primary interpreter (the first one, 3.11 by default) is resolved freely; the others are
resolved *constrained to the primary's pins* where they can install them, so one version of
each package serves every Python where possible. Pins that still differ get
``python_version`` markers. The result installs from plain PyPI on a fresh machine.

The resolve reads pip's ordinary configuration; a machine-local constraints file or index
only changes which versions are chosen, and every chosen version comes from a real resolve.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
BASE_IN = REPO / "requirements" / "base.in"
LOCK = REPO / "requirements" / "lock.txt"
SUPPORTED = ("3.11", "3.10", "3.12", "3.13")  # first = primary


def _canonical(name: str) -> str:
    return name.lower().replace("_", "-").replace(".", "-")


def _find_python(version: str) -> str | None:
    """Return a working interpreter for ``version`` (pyenv shims that refuse to run are skipped)."""
    candidates = [f"python{version}"]
    pyenv_root = Path(os.environ.get("PYENV_ROOT", Path.home() / ".pyenv")) / "versions"
    if pyenv_root.is_dir():
        candidates += sorted(str(p / "bin" / f"python{version}") for p in pyenv_root.glob(f"{version}.*"))
    for cand in candidates:
        exe = shutil.which(cand) or (cand if Path(cand).is_file() else None)
        if not exe:
            continue
        try:
            out = subprocess.run([exe, "-c", "import sys; print('%d.%d' % sys.version_info[:2])"],
                                 capture_output=True, text=True, timeout=30)
        except (OSError, subprocess.TimeoutExpired):
            continue
        if out.returncode == 0 and out.stdout.strip() == version:
            return exe
    return None


def _resolve(python: str, workdir: Path, constraints: Path | None) -> dict[str, str]:
    """Full resolution of base.in for one interpreter -> {canonical name: version}."""
    venv = workdir / f"venv-{Path(python).name}"
    if not venv.exists():
        subprocess.run([python, "-m", "venv", str(venv)], check=True)
    report = workdir / f"report-{Path(python).name}.json"
    cmd = [str(venv / "bin" / "python"), "-m", "pip", "install", "--dry-run", "--ignore-installed",
           "--quiet", "--report", str(report), "-r", str(BASE_IN)]
    if constraints is not None:
        cmd += ["-c", str(constraints)]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(proc.stderr[-3000:])
    data = json.loads(report.read_text())
    return {_canonical(item["metadata"]["name"]): item["metadata"]["version"] for item in data["install"]}


def _marker(versions: list[str]) -> str:
    return " or ".join(f'python_version == "{v}"' for v in sorted(versions, key=lambda s: tuple(map(int, s.split(".")))))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--pythons", nargs="*", help="interpreters to resolve for (default: find 3.10-3.13)")
    args = parser.parse_args()

    if args.pythons:
        pythons = {}
        for exe in args.pythons:
            ver = subprocess.run([exe, "-c", "import sys; print('%d.%d' % sys.version_info[:2])"],
                                 capture_output=True, text=True, check=True).stdout.strip()
            pythons[ver] = exe
    else:
        pythons = {v: p for v in SUPPORTED if (p := _find_python(v))}
    missing = [v for v in SUPPORTED if v not in pythons]
    if missing:
        print(f"warning: no interpreter for Python {', '.join(missing)}; those lines get no pins", file=sys.stderr)
    order = [v for v in SUPPORTED if v in pythons]
    if not order:
        print("error: no supported Python (3.10-3.13) found", file=sys.stderr)
        return 2

    pins: dict[str, dict[str, str]] = {}  # python version -> {name: version}
    with tempfile.TemporaryDirectory(prefix="cdpr-lock-") as tmp:
        work = Path(tmp)
        primary = order[0]
        pins[primary] = _resolve(pythons[primary], work, None)
        constraints = work / "primary-constraints.txt"
        constraints.write_text("".join(f"{n}=={v}\n" for n, v in sorted(pins[primary].items())))
        for ver in order[1:]:
            try:
                pins[ver] = _resolve(pythons[ver], work, constraints)
                how = "constrained to the primary pins"
            except RuntimeError:
                # Some primary pin does not exist for this Python (e.g. numpy 2.3+ needs >= 3.11).
                pins[ver] = _resolve(pythons[ver], work, None)
                how = "resolved on its own"
            print(f"Python {ver}: {len(pins[ver])} packages, {how}", file=sys.stderr)

    names = sorted(set().union(*(p.keys() for p in pins.values())))
    lines = [
        "# Exact pins for the cdpr-afg workspace, generated by scripts/lock.py from requirements/base.in.",
        f"# Resolved for CPython {', '.join(sorted(pins))} on Linux x86_64. Do not edit by hand.",
        "",
    ]
    for name in names:
        by_version: dict[str, list[str]] = {}
        for pyver, table in pins.items():
            if name in table:
                by_version.setdefault(table[name], []).append(pyver)
        if len(by_version) == 1 and len(next(iter(by_version.values()))) == len(pins):
            lines.append(f"{name}=={next(iter(by_version))}")
            continue
        for version, pyvers in sorted(by_version.items()):
            lines.append(f"{name}=={version} ; {_marker(pyvers)}")
    LOCK.write_text("\n".join(lines) + "\n")
    print(f"wrote {LOCK.relative_to(REPO)} ({len(names)} packages)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
