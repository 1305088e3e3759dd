#!/usr/bin/env bash
# Runs every bench/*.py (figures printed and written to bench/results/).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# shellcheck disable=SC1091
source "$ROOT/env.sh"
export ROS_LOG_DIR="$ROOT/catkin_ws/logs/ros"
# Anchor of bench/slam_speed.py: MRPT's own icp-slam / rbpf-slam apps (mrpt-apps) on the Malaga rawlog
# shipped in mrpt-common. Installed once; if that fails the bench only skips its anchor.
anchor_pkgs=()
for p in mrpt-apps mrpt-common; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || anchor_pkgs+=("$p")
done
if [ ${#anchor_pkgs[@]} -gt 0 ]; then
  echo "[bench] installing ${anchor_pkgs[*]} (anchor of slam_speed)"
  SUDO=""; [ "$(id -u)" = 0 ] || SUDO="sudo"
  if ! { $SUDO apt-get update -qq &&
         DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${anchor_pkgs[@]}" \
           >/dev/null; }; then
    echo "[bench] warning: could not install ${anchor_pkgs[*]}; slam_speed skips the MRPT app anchor" >&2
  fi
fi
# Every bench/[a-z]*.py runs, in name order: ... slam_accuracy.py (every SLAM method on the ACES and fr079
# logs: $OFFLOAD_NAV_DATASETS, else catkin_ws/src/offload_nav/data/slam; a few minutes), slam_speed.py.
for b in "$ROOT"/bench/[a-z]*.py; do
  echo "[bench] $(basename "$b")"
  python "$b"
done
