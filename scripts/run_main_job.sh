#!/usr/bin/env bash
# The main job end to end, from a fresh machine (Python 3.11 + pip): sets up .venv, then computes the
# paper's frequency responses (STH, AM, DPMI) with figures into out/ (or the folder given).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
source "$ROOT/scripts/setup_env.sh"
OUT="${1:-$ROOT/out}"
python -m moto_vib_ros frf --out "$OUT/frf" --reference "$ROOT/config/references/paper_text_experimental_points.csv"
echo "main job done: results in $OUT"
