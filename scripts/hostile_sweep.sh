#!/usr/bin/env bash
# The hostile-input sweep (scripts/hostile_sweep.py): every offline command against families of bad inputs.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
exec .venv/bin/python scripts/hostile_sweep.py "$@"
