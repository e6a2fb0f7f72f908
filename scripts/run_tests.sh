#!/usr/bin/env bash
# The whole test suite, from a fresh machine (Python 3.11 + pip): sets up .venv, lints, runs pytest.
# With arguments, pytest runs them as given (bash scripts/run_tests.sh test/model -k gravity).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
source "$ROOT/scripts/setup_env.sh"
cd "$ROOT"
python -m ruff check moto_vib_ros test benchmarks examples launch
if [ "$#" -gt 0 ]; then
  exec python -m pytest -q --durations=15 "$@"
fi
# The analysis tests are CPU-bound, one core each and independent: two workers share them. The rest
# (ROS nodes, recorders, signals, replay at the recorded rate) run alone, as their timing assumes.
# Each part prints its slowest 15 tests.
status=0
python -m pytest -q --durations=15 -n 2 --dist worksteal test/analysis || status=$?
python -m pytest -q --durations=15 test --ignore=test/analysis || status=$?
exit "$status"
