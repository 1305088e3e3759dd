#!/usr/bin/env bash
# The main job: the full offloading system headless in the dead-end world with the shipped policy.
# The mission node sends the world's goal, waits for the result, prints the report and writes
# results/demo/{report.txt,report.json,map.png}. Extra args go to roslaunch (e.g. policy:=heuristic).
set -uo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# shellcheck disable=SC1091
source "$ROOT/env.sh"
export ROS_LOG_DIR="$ROOT/catkin_ws/logs/ros"
PORT="${OFFLOAD_NAV_DEMO_PORT:-11411}"
export ROS_MASTER_URI="http://127.0.0.1:$PORT"
OUT="$ROOT/results/demo"
echo "[demo] roslaunch offload_nav offload_nav.launch world:=dead_end.yaml policy:=offload_ddqn.pt mission:=true"
echo "[demo] (master on port $PORT, headless, 2x real time; report and map go to $OUT)"
rm -f "$OUT/report.json" "$OUT/report.txt" "$OUT/map.png"   # a report left by an earlier run must not pass for this one
roslaunch -p "$PORT" offload_nav offload_nav.launch world:=dead_end.yaml policy:=offload_ddqn.pt \
  mission:=true real_time_factor:=2.0 out_dir:="$OUT" "$@"
test -s "$OUT/report.json" || { echo "[demo] error: no report written (see $ROS_LOG_DIR)" >&2; exit 1; }
python3 -c "import json,sys; sys.exit(0 if json.load(open('$OUT/report.json'))['reached'] else 2)"
