#!/usr/bin/env bash
# The main job: the simulator headless in the default world with a scripted drive, then a report.
set -uo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# shellcheck disable=SC1091
source "$ROOT/env.sh"
export ROS_LOG_DIR="$ROOT/catkin_ws/logs/ros"
PORT="${OFFLOAD_NAV_DEMO_PORT:-11411}"
export ROS_MASTER_URI="http://127.0.0.1:$PORT"
echo "[demo] roslaunch offload_nav demo_drive.launch (master on port $PORT, headless) $*"
exec roslaunch -p "$PORT" offload_nav demo_drive.launch "$@"
