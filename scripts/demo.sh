#!/usr/bin/env bash
# make demo: run the end-to-end demo (the `demo` entry point of cdpr_bringup), exactly what
# `ros2 run cdpr_bringup demo` runs on a real Jazzy install. Extra arguments go to the demo.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
exe="install/cdpr_bringup/lib/cdpr_bringup/demo"
if [[ ! -f src/cdpr_bringup/cdpr_bringup/demo.py || ! -x "$exe" ]]; then
    echo "[demo] make demo is not there yet: the end-to-end demo (cdpr_bringup/demo.py) is still being built." >&2
    echo "[demo] What works today: make test, make bench, and the nodes one by one (see README.md)." >&2
    exit 2
fi
exec scripts/in_env.sh "$exe" "$@"
