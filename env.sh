# Put offload_nav in your shell:  source env.sh   (after `make setup`, `make test` or `make demo`)
# Then `rosrun offload_nav ...` and `roslaunch offload_nav ...` work.
_offload_nav_root="$(cd "$(dirname "${BASH_SOURCE[0]:-$0}")" && pwd)"
export PATH="$_offload_nav_root/.venv/bin:$PATH"
if [ -f "$_offload_nav_root/catkin_ws/devel/setup.bash" ]; then
  # catkin's setup scripts read unset variables: relax `set -u` while sourcing them
  case $- in *u*) _offload_nav_u=1; set +u ;; *) _offload_nav_u= ;; esac
  # shellcheck disable=SC1091
  source "$_offload_nav_root/catkin_ws/devel/setup.bash"
  [ -n "$_offload_nav_u" ] && set -u
  unset _offload_nav_u
else
  echo "offload_nav: workspace not built yet; run 'make setup' in $_offload_nav_root" >&2
fi
# A ROS 1 master has no authentication: bind to loopback unless you deliberately expose it (see docs/deployment.md).
export ROS_MASTER_URI="${ROS_MASTER_URI:-http://127.0.0.1:11311}"
export ROS_IP="${ROS_IP:-127.0.0.1}"
unset _offload_nav_root
