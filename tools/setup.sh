#!/usr/bin/env bash
# One-shot, idempotent set-up of offload_nav on Debian 12 (bookworm) or 13 (trixie):
# Debian packages (ROS 1, MRPT, pybind11), a venv on the Debian interpreter, the catkin build.
# Seconds when everything is already in place.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="$ROOT/.venv"
WS="$ROOT/catkin_ws"
say() { printf '[setup] %s\n' "$*"; }

APT_PACKAGES=(
  ros-core-dev python3-rospy python3-rostest python3-tf2-ros python3-actionlib python3-move-base-msgs
  catkin rosbash ros-message-generation python3-nav-msgs python3-sensor-msgs python3-geometry-msgs
  python3-std-srvs python3-visualization-msgs python3-tf2-msgs python3-rosgraph-msgs python3-interactive-markers
  ros-nav-msgs ros-sensor-msgs ros-visualization-msgs ros-std-srvs ros-move-base-msgs
  libmrpt-slam-dev libmrpt-graphslam-dev pybind11-dev python3-dev python3-venv cmake g++ make
  ccache catkin-lint xvfb
)
# rviz is for people looking at the robot, and the tests check it opens usable (headless, under xvfb);
# OFFLOAD_NAV_NO_RVIZ=1 leaves it out on a machine that only runs missions (those tests are then skipped).
[ "${OFFLOAD_NAV_NO_RVIZ:-0}" = 1 ] || APT_PACKAGES+=(rviz)

if [ ! -r /etc/debian_version ]; then
  echo "[setup] error: this set-up needs Debian 12 or 13 (apt and Debian's ROS 1 packages)." >&2; exit 1
fi
missing=()
for p in "${APT_PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  say "installing Debian packages: ${missing[*]}"
  SUDO=""; [ "$(id -u)" = 0 ] || SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
else
  say "Debian packages present"
fi

REQ="$ROOT/requirements.txt"
STAMP="$VENV/.requirements.sha"
want="$(sha256sum "$REQ" | cut -d' ' -f1)"
if [ ! -x "$VENV/bin/python" ]; then
  say "creating venv $VENV (Debian python3, system site packages for rospy)"
  /usr/bin/python3 -m venv --system-site-packages "$VENV"
fi
if [ "$(cat "$STAMP" 2>/dev/null)" != "$want" ]; then
  say "installing Python requirements (torch CPU wheel pinned) into the venv"
  pyver="$("$VENV/bin/python" -c 'import sys; print(f"{sys.version_info[0]}{sys.version_info[1]}")')"
  if [ "$pyver" != 311 ]; then
    # Debian 13's Python 3.13: PyPI has no pybullet 3.2.7 wheel for it, and its torch 2.13.0 for it is
    # the CUDA build (the CPU wheel is not on PyPI): pip takes longer and downloads more, but works.
    say "note: Python ${pyver:0:1}.${pyver:1}: pip compiles pybullet 3.2.7 from source (about 15 min on 2 cores)"
    compgen -G "/opt/wheels/torch-*+cpu-cp${pyver}-*.whl" > /dev/null \
      || say "note: no torch CPU wheel for cp${pyver} in /opt/wheels: pip takes PyPI's torch 2.13.0 (the CUDA build, several GB)"
  fi
  FIND_LINKS=(); [ -d /opt/wheels ] && FIND_LINKS=(--find-links /opt/wheels)
  # (a pip config may name local index folders that do not exist: hide those warnings)
  "$VENV/bin/pip" install -q --disable-pip-version-check "${FIND_LINKS[@]}" -r "$REQ" 2>&1 \
    | grep -v "is ignored: it is neither a file nor a directory" || true
  "$VENV/bin/python" -c "import torch, pybullet, gymnasium, yaml, defusedxml" 2>/dev/null \
    || { echo "[setup] error: Python requirements did not install (see pip's output above)" >&2; exit 1; }
  echo "$want" > "$STAMP"
else
  say "venv up to date"
fi

export PATH="$VENV/bin:$PATH"
say "building catkin workspace $WS"
cd "$WS"
mkdir -p "$WS/logs"
# ccache: the install-space test builds the package again in a fresh build directory; cached, that
# takes seconds instead of minutes
if ! catkin_make -DPYTHON_EXECUTABLE="$VENV/bin/python" -DCMAKE_BUILD_TYPE=Release \
    -DCMAKE_CXX_COMPILER_LAUNCHER=ccache > "$WS/logs/build.log" 2>&1; then
  tail -n 60 "$WS/logs/build.log" >&2
  echo "[setup] error: catkin_make failed; full log in $WS/logs/build.log" >&2
  exit 1
fi
say "build ok (log: catkin_ws/logs/build.log); use it in your shell with: source $ROOT/env.sh"
