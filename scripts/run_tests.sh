#!/usr/bin/env bash
# The whole test suite, from a fresh machine (Python 3.11 + pip): sets up .venv, lints, runs pytest.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
source "$ROOT/scripts/setup_env.sh"
cd "$ROOT"
python -m ruff check moto_vib_ros test benchmarks examples launch
python -m pytest -q --durations=15 test "$@"  # the slowest 15 tests printed at the end
