#!/usr/bin/env bash
# make bench: install the optional bench extras (requirements/bench.txt: OMPL, Ray) once, run the
# bench's own checks (pytest bench/tests), then every bench/bench_*.py in the project environment. BENCH_ARGS (e.g. --quick) go to each
# script. Results: bench/results/<name>.json. Exit status 1 if any script failed.
set -uo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
STAMPS="$ROOT/.stamps"
mkdir -p "$STAMPS" bench/results

key="$( { cat requirements/lock.txt requirements/bench.txt; } | sha256sum | cut -c1-64)"
if [[ ! -f "$STAMPS/bench-deps" || "$(cat "$STAMPS/bench-deps")" != "$key" ]]; then
    echo "[bench] installing requirements/bench.txt (optional extras)"
    if .venv/bin/python -m pip install --disable-pip-version-check --no-input -c requirements/lock.txt \
            -r requirements/bench.txt >"$STAMPS/pip-bench.log" 2>&1; then
        echo "$key" >"$STAMPS/bench-deps"
    else
        tail -n 10 "$STAMPS/pip-bench.log" >&2
        echo "[bench] WARNING: could not install the bench extras; comparisons that need OMPL will report it" >&2
    fi
fi

failed=()
# the bench's own checks first (bench/tests: the sweep runner on Ray); they need the extras above
echo "[bench] === pytest bench/tests"
if ! scripts/in_env.sh python -m pytest bench/tests -q -p no:cacheprovider --timeout=1800; then
    failed+=("bench/tests")
fi

shopt -s nullglob
scripts=(bench/bench_*.py)
if ((${#scripts[@]} == 0)); then
    echo "[bench] no bench/bench_*.py scripts yet"
    exit 0
fi
for script in "${scripts[@]}"; do
    echo "[bench] === $script ${BENCH_ARGS:-}"
    # shellcheck disable=SC2086
    if ! scripts/in_env.sh python "$script" ${BENCH_ARGS:-}; then
        failed+=("$script")
    fi
done
if ((${#failed[@]})); then
    echo "[bench] FAILED: ${failed[*]}" >&2
    exit 1
fi
echo "[bench] all ${#scripts[@]} bench scripts finished; results in bench/results/"
