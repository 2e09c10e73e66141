#!/usr/bin/env bash
# The whole test suite: lint, then pytest in two phases.
#   1. the in-process tests (unit, property, offline engine, learning, io): on every core
#      (pytest-xdist, one test file per worker, so a file's module fixtures are built once);
#   2. the tests that start ROS 2 processes over DDS (marker `ros`): one at a time, since
#      their waits and rates are wall-clock ones and they need the machine to themselves.
# With arguments, one plain pytest run with them instead (e.g. a file, -k, -m).
# Run from anywhere; uses the repo's .venv (or DMV_SCHED_VENV). Workers: DMV_TEST_WORKERS
# (default: the number of cores; 0 runs phase 1 in this process).
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="${DMV_SCHED_VENV:-$repo/.venv}"
cd "$repo"
echo "== lint (ruff)"
"$venv/bin/ruff" check .
"$venv/bin/ruff" format --check .
if [ "$#" -gt 0 ]; then
  echo "== tests (pytest $*)"
  exec "$venv/bin/python" -m pytest "$@"
fi
workers="${DMV_TEST_WORKERS:-auto}"
parallel=(-n "$workers" --dist loadfile)
if [ "$workers" = 0 ]; then parallel=(); fi
start=$(date +%s)
status=0
echo "== tests 1/2: in-process (pytest -m 'not ros', workers: $workers)"
"$venv/bin/python" -m pytest -m 'not ros' "${parallel[@]}" || status=$?
mid=$(date +%s)
echo "== tests 2/2: ROS 2 processes over DDS, one at a time (pytest -m ros)"
"$venv/bin/python" -m pytest -m ros || status=$?
end=$(date +%s)
echo "== tests: $((mid - start)) s in-process + $((end - mid)) s over DDS; $([ "$status" = 0 ] && echo passed || echo "FAILED (exit $status)")"
exit "$status"
