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
# Every test but the ROS nodes' is independent and needs one core: two workers share them. The ROS
# nodes' tests and the README's quick start (the node in the background, replay at the recorded rate,
# SIGKILL during a replay) run after them, away from that load, on two workers again: each test has a DDS
# domain of its own, and the quick start, the longest, goes first. Each part prints its slowest 15 tests.
QUICK_START=test/test_readme.py::test_quick_start_runs_as_a_script
status=0
python -m pytest -q --durations=15 -n 2 --dist worksteal test --ignore=test/ros --deselect "$QUICK_START" \
  || status=$?
python -m pytest -q --durations=15 -n 2 --dist worksteal "$QUICK_START" test/ros || status=$?
exit "$status"
