#!/usr/bin/env bash
# Runs every test: pytest units (no master) and the rostest graph tests (each starts its own master).
set -uo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# shellcheck disable=SC1091
source "$ROOT/env.sh"
PKG="$ROOT/catkin_ws/src/offload_nav"
export PYTHONDONTWRITEBYTECODE=1
cd "$PKG"
echo "[test] pytest units and rostest graph tests (see catkin_ws/logs/ for node logs)"
export ROS_LOG_DIR="$ROOT/catkin_ws/logs/ros"
python -m pytest -p no:cacheprovider -q test "$@"
rc=$?
if [ $rc -eq 5 ]; then echo "[test] error: no tests were collected" >&2; exit 1; fi
exit $rc
