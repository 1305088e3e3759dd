#!/usr/bin/env bash
# Runs every test: pytest units (no master) and the rostest graph tests (each starts its own master),
# then prints the reliability suite's figures (what its tests recorded). Arguments go to pytest
# (`make reliability` passes -m reliability, `make perf` -m perf). With no arguments the perf tests,
# which hold only on a fast and otherwise idle host, are left out.
set -uo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# shellcheck disable=SC1091
source "$ROOT/env.sh"
PKG="$ROOT/catkin_ws/src/offload_nav"
export PYTHONDONTWRITEBYTECODE=1
cd "$PKG"
echo "[test] pytest units and rostest graph tests (see catkin_ws/logs/ for node logs)"
export ROS_LOG_DIR="$ROOT/catkin_ws/logs/ros"
mkdir -p "$ROOT/catkin_ws/logs"
export OFFLOAD_NAV_RELIABILITY_LOG="$ROOT/catkin_ws/logs/reliability.jsonl"
rm -f "$OFFLOAD_NAV_RELIABILITY_LOG"
PYTEST=(python -m pytest -p no:cacheprovider -q --durations=25)
if [ $# -gt 0 ]; then
  "${PYTEST[@]}" test "$@"          # a selection (make reliability): as given, one at a time
  rc=$?
else
  # the units two at a time (2 cores), then the tests that start ROS graphs or rviz alone: their nodes
  # keep sim time against the wall clock and must not share the cores (conftest.py marks them serial)
  echo "[test] units (parallel)"
  "${PYTEST[@]}" -n 2 --dist loadfile -m "not serial and not perf" test
  rc=$?
  echo "[test] ROS graphs, install space, rviz (one at a time)"
  "${PYTEST[@]}" -m "serial and not perf" test
  rc2=$?
  if [ $rc -eq 0 ]; then rc=$rc2; elif [ $rc2 -eq 5 ]; then rc=5; fi
fi
if [ $rc -eq 5 ]; then echo "[test] error: no tests were collected" >&2; exit 1; fi
echo "[test] reliability figures (also in catkin_ws/logs/reliability.txt):"
python "$ROOT/tools/reliability_summary.py" "$OFFLOAD_NAV_RELIABILITY_LOG" "$ROOT/catkin_ws/logs/reliability.txt"
rel=$?
if [ $rc -eq 0 ] && [ $rel -ne 0 ]; then rc=$rel; fi
exit $rc
