#!/usr/bin/env bash
# The whole test suite: lint, then pytest (unit, property, ROS end-to-end).
# Extra arguments go to pytest. Run from anywhere; uses the repo's .venv.
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="${DMV_SCHED_VENV:-$repo/.venv}"
cd "$repo"
echo "== lint (ruff)"
"$venv/bin/ruff" check .
"$venv/bin/ruff" format --check .
echo "== tests (pytest)"
exec "$venv/bin/python" -m pytest "$@"
