#!/usr/bin/env bash
# make setup: create .venv from requirements/lock.txt, repair the ROS wheels' CMake exports and
# colcon-build the workspace into install/. Idempotent: each step is skipped while the stamp in
# .stamps/ matches the hash of what it depends on, so a warm run costs a few hashes.
#
#   scripts/setup.sh                 set up (or do nothing if up to date)
#   scripts/setup.sh --print-python  only choose the interpreter and print its path
#   PYTHON=/path/to/python3.12 scripts/setup.sh   use that interpreter (3.10-3.13)
#   CDPR_SETUP_FORCE=1 scripts/setup.sh           ignore the stamps
#
# Why stamps and not make's own timestamps: the inputs are a mix of files (lock, package.xml,
# msg/srv, the list of config files) and facts (the interpreter's version), and a fresh clone
# gives every file a new mtime.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="$ROOT/.venv"
STAMPS="$ROOT/.stamps"
LOCK="$ROOT/requirements/lock.txt"
PY_PACKAGES=(cdpr_model cdpr_planner cdpr_controller_sim cdpr_bringup)
MIN_MINOR=10
MAX_MINOR=13
APT_LINE="apt-get install -y cmake make gcc g++ python3-dev python3-venv"

say() { printf '[setup] %s\n' "$*"; }
die() { printf '[setup] ERROR: %s\n' "$*" >&2; exit 1; }
now() { date +%s.%N; }
elapsed() { awk -v a="$1" -v b="$(now)" 'BEGIN { printf "%.1f", b - a }'; }

# --- 1. interpreter ---------------------------------------------------------------------------
# Prints "X.Y" if $1 runs and is CPython 3.10-3.13 (pyenv shims of uninstalled versions exist on
# PATH and fail when run, so existence alone proves nothing).
python_version_ok() {
    local v
    v="$("$1" -c 'import sys; print("%d.%d" % sys.version_info[:2]) if sys.implementation.name == "cpython" else None' 2>/dev/null)" || return 1
    [[ "$v" =~ ^3\.([0-9]+)$ ]] || return 1
    (( BASH_REMATCH[1] >= MIN_MINOR && BASH_REMATCH[1] <= MAX_MINOR )) || return 1
    printf '%s' "$v"
}

choose_python() {
    local cand v
    if [[ -n "${PYTHON:-}" ]]; then
        v="$(python_version_ok "$PYTHON")" || die "PYTHON=$PYTHON is not a working CPython 3.$MIN_MINOR-3.$MAX_MINOR"
        "$PYTHON" -c 'import sys; print(sys.executable)'
        return
    fi
    for cand in python3 python3.13 python3.12 python3.11 python3.10; do
        if command -v "$cand" >/dev/null 2>&1 && v="$(python_version_ok "$cand")"; then
            # Resolve through pyenv-style shims to the real interpreter so .venv keeps working
            # when the shim's selection changes.
            "$cand" -c 'import sys; print(sys.executable)'
            return
        fi
    done
    die "no supported Python found: need CPython 3.$MIN_MINOR-3.$MAX_MINOR as python3 or python3.1x on PATH, or set PYTHON=/path/to/python3.x (Debian/Ubuntu: apt-get install python3 python3-venv python3-dev)"
}

if [[ "${1:-}" == "--print-python" ]]; then
    choose_python
    exit 0
fi

cd "$ROOT"
T0="$(now)"
mkdir -p "$STAMPS"
PY="$(choose_python)"
PYVER="$(python_version_ok "$PY")"

# --- 2. build tools ---------------------------------------------------------------------------
missing=()
for tool in cmake make gcc g++; do
    command -v "$tool" >/dev/null 2>&1 || missing+=("$tool")
done
if ((${#missing[@]})); then
    die "missing build tools: ${missing[*]}. Install them (Debian/Ubuntu, as root): $APT_LINE"
fi
if ! "$PY" -c 'import sysconfig, os, sys; sys.exit(0 if os.path.isfile(os.path.join(sysconfig.get_paths()["include"], "Python.h")) else 1)'; then
    die "Python.h not found for $PY (Python $PYVER): install its development headers (Debian/Ubuntu: apt-get install python$PYVER-dev or python3-dev)"
fi

hash_of() { # sha256 of stdin
    sha256sum | cut -c1-64
}

# --- 3. virtual environment -------------------------------------------------------------------
# A venv built for another Python minor version (PYTHON changed) is rebuilt from scratch, and so
# is everything colcon built against it.
if [[ -x "$VENV/bin/python" ]]; then
    have="$(python_version_ok "$VENV/bin/python" || true)"
    if [[ "$have" != "$PYVER" ]]; then
        say "existing .venv is Python ${have:-broken}, want $PYVER: recreating it (and build/, install/)"
        rm -rf "$VENV" "$ROOT/build" "$ROOT/install" "$STAMPS"
        mkdir -p "$STAMPS"
    fi
fi
if [[ ! -x "$VENV/bin/python" ]]; then
    say "creating .venv with $PY (Python $PYVER)"
    if ! "$PY" -m venv "$VENV" >"$STAMPS/venv.log" 2>&1; then
        cat "$STAMPS/venv.log" >&2
        rm -rf "$VENV"
        die "could not create a venv with $PY (Debian/Ubuntu: apt-get install python$PYVER-venv or python3-venv)"
    fi
    rm -f "$STAMPS/deps" "$STAMPS/build"
fi
VPY="$VENV/bin/python"
# The ROS wheels put package.xml files under .venv/share: a plain `colcon build` at the root
# (the real-Jazzy workflow) must not mistake them for workspace packages.
[[ -f "$VENV/COLCON_IGNORE" ]] || : >"$VENV/COLCON_IGNORE"
# The ROS wheels' bootstrapper re-executes Python with the venv's library path; a flag or a
# library path inherited from another ROS environment would make it load foreign libraries.
unset _ROS_WHEELS_BOOTSTRAP_COMPLETE LD_LIBRARY_PATH AMENT_PREFIX_PATH CMAKE_PREFIX_PATH \
      COLCON_PREFIX_PATH PYTHONPATH ROS_DISTRO ROS_VERSION ROS_PYTHON_VERSION PYTHONHOME || true

deps_key="$( { echo "python $PYVER"; cat "$LOCK"; cat "$ROOT/scripts/repair_cmake_exports.py"; } | hash_of)"
if [[ "${CDPR_SETUP_FORCE:-0}" != 1 && -f "$STAMPS/deps" && "$(cat "$STAMPS/deps")" == "$deps_key" ]]; then
    :
else
    t="$(now)"
    say "installing pinned dependencies (requirements/lock.txt) into .venv — first time takes a minute"
    if ! "$VPY" -m pip install --disable-pip-version-check --no-input -r "$LOCK" >"$STAMPS/pip.log" 2>&1; then
        grep -v '^Ignoring ' "$STAMPS/pip.log" | tail -n 25 >&2
        # Every pin exists on PyPI, so "(from versions: none)" means the index was not reachable
        # (pip reports unreachable index pages only in verbose mode).
        if grep -qiE 'from versions: none|connection|timed? ?out|network is|resolve host|temporary failure|name or service|proxy|ssl' "$STAMPS/pip.log"; then
            die "pip could not download packages: no network access to the package index (PyPI)? Check the network, proxy and PIP_INDEX_URL, then run 'make setup' again. Full log: .stamps/pip.log"
        fi
        die "pip install -r requirements/lock.txt failed. Full log: .stamps/pip.log"
    fi
    "$VPY" scripts/repair_cmake_exports.py --prefix "$VENV" || die "repairing the ROS wheels' CMake exports failed (see above)"
    echo "$deps_key" >"$STAMPS/deps"
    rm -f "$STAMPS/build"
    say "dependencies ready ($(elapsed "$t") s)"
fi

# --- 4. colcon build --------------------------------------------------------------------------
# A package whose module directory another change has not created yet must still build.
for pkg in "${PY_PACKAGES[@]}"; do
    if [[ ! -d "src/$pkg/$pkg" ]]; then
        mkdir -p "src/$pkg/$pkg"
        printf '"""%s (module being written)."""\n' "$pkg" >"src/$pkg/$pkg/__init__.py"
        say "note: created placeholder src/$pkg/$pkg/__init__.py"
    fi
done

build_inputs() {
    echo "deps $deps_key"
    cat colcon.meta
    # Files whose change needs a rebuild. Python sources do not: --symlink-install links them.
    find src -type f \( -name package.xml -o -name setup.py -o -name setup.cfg -o -name CMakeLists.txt \
        -o -name '*.msg' -o -name '*.srv' -o -name '*.action' -o -path '*/resource/*' \) \
        -not -path '*/__pycache__/*' | LC_ALL=C sort | xargs sha256sum
    # setup.py of cdpr_model globs config/ at build time: its file list matters, not the contents
    # (symlinked).
    find config -type f -not -name '.*' | LC_ALL=C sort
    # Top-level Python packages (find_packages runs at build time).
    find src -mindepth 3 -maxdepth 3 -name __init__.py | LC_ALL=C sort
}
build_key="$(build_inputs | hash_of)"
if [[ "${CDPR_SETUP_FORCE:-0}" != 1 && -f "$STAMPS/build" && "$(cat "$STAMPS/build")" == "$build_key" \
      && -f install/setup.bash ]]; then
    say "up to date ($(elapsed "$T0") s): .venv (Python $PYVER) and install/"
    exit 0
fi
# colcon cannot switch an existing build directory between copy and symlink installs; anything
# not built by this script is rebuilt from scratch.
if [[ -d build && ! -f "$STAMPS/build-mode" ]]; then
    say "build/ was not made by make setup: removing build/ and install/ first"
    rm -rf build install
fi

t="$(now)"
say "building the workspace with colcon (symlink install)"
export VIRTUAL_ENV="$VENV"
export PATH="$VENV/bin:$PATH"
export AMENT_PREFIX_PATH="$VENV"
export CMAKE_PREFIX_PATH="$VENV"
export PYTHONDONTWRITEBYTECODE=1
echo symlink >"$STAMPS/build-mode"
if ! "$VENV/bin/colcon" --log-base log build --base-paths src --symlink-install \
        --metas colcon.meta --event-handlers console_cohesion+ status- >"$STAMPS/colcon.log" 2>&1; then
    tail -n 60 "$STAMPS/colcon.log" >&2
    die "colcon build failed. Full output: .stamps/colcon.log, per-package logs: log/latest_build/"
fi
echo "$build_key" >"$STAMPS/build"
# compile the numba margins, collision, planner and simulator-step kernels once into their on-disk cache, so that no node
# or test pays the compilation (a few seconds; the simulator step ~15 s of CPU) at its first call; a failure here only costs that later
t="$(now)"
if "$ROOT/scripts/in_env.sh" python -c "from cdpr_model import RobotModel, Scene; from cdpr_planner import warm_up; r = RobotModel.default(); warm_up(r, Scene.load('icra2021', r)); from cdpr_controller_sim import stepjit; stepjit.warm_up()" \
        >"$STAMPS/jit.log" 2>&1; then
    say "margins, collision, planner and simulator-step kernels compiled ($(elapsed "$t") s)"
else
    say "WARNING: the numba kernels did not compile (see .stamps/jit.log); the numpy kernels serve"
fi
say "workspace built ($(elapsed "$t") s); total $(elapsed "$T0") s"
