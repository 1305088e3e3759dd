#!/usr/bin/env bash
# Runs every bench/*.py (figures printed and written to bench/results/).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# shellcheck disable=SC1091
source "$ROOT/env.sh"
export ROS_LOG_DIR="$ROOT/catkin_ws/logs/ros"
for b in "$ROOT"/bench/[a-z]*.py; do
  echo "[bench] $(basename "$b")"
  python "$b"
done
