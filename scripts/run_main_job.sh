#!/usr/bin/env bash
# The main job end to end, from a fresh machine (Python 3.11 + pip): sets up .venv, then
#   1. the paper's frequency responses (STH, AM, DPMI) with figures,
#   2. replay of a bundled SYNTHETIC bag -> the live node -> recorded MCAP bag,
#   3. the session report (predicted vs measured, running STH/AM vs the analytic curves) and the
#      rider's ISO 2631-1 exposure.
# Usage: scripts/run_main_job.sh [OUT_DIR] [BAG] ; RATE=2 speeds the replay up.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
source "$ROOT/scripts/setup_env.sh"
OUT="${1:-$ROOT/out}"
BAG="${2:-$ROOT/bags/iso8608_class_c}"
RATE="${RATE:-1}"
mkdir -p "$OUT"
# DDS discovery on this machine only, in a domain of its own.
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( (RANDOM % 100) + 100 ))}"

echo "== 1/3 frequency responses"
python -m moto_vib_ros frf --out "$OUT/frf" --reference "$ROOT/config/references/paper_text_experimental_points.csv"

echo "== 2/3 replay $BAG -> node -> $OUT/session_bag"
rm -rf "$OUT/session_bag"
python -m moto_vib_ros.ros.node --ros-args --params-file "$ROOT/config/moto_vib_node.yaml" \
  -p record_dir:="$OUT/session_bag" -p use_sim_time:=true > "$OUT/node.log" 2>&1 &
NODE=$!
trap 'kill -INT $NODE 2>/dev/null || true' EXIT
python -m moto_vib_ros replay "$BAG" --rate "$RATE" --wait-for-subscribers 30
sleep 1
kill -INT $NODE
wait $NODE || true
trap - EXIT
tail -n 1 "$OUT/node.log"

echo "== 3/3 report"
python -m moto_vib_ros report "$OUT/session_bag" --out "$OUT/report"
python -m moto_vib_ros exposure "$OUT/session_bag" --out "$OUT/exposure"
echo "main job done: $OUT/frf (frequency responses), $OUT/session_bag (recording), $OUT/report/report.md," \
  "$OUT/exposure/report.md (ISO 2631-1)"
