#!/usr/bin/env bash
# Run a command inside the project environment (env.sh) without sourcing it by hand:
#   scripts/in_env.sh python -m pytest tests
set -eo pipefail  # not -u: colcon's setup.bash reads unset variables
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# shellcheck disable=SC1091
source "$ROOT/env.sh"
exec "$@"
