# navigator ~params: the DWA local planner (dwa_local_planner's names, Jackal values)
# Defaults of offload_nav.nav.dwa.DWAConfig; a test checks that this file and the dataclass agree.

# Maximum forward velocity, m/s (Jackal: 0.5 in jackal_navigation, up to 2.0) [> 0.0; <= 10.0]
max_vel_x: 0.5
# Minimum x velocity, m/s (negative allows driving backwards) [>= -10.0; <= 10.0]
min_vel_x: 0.0
# Maximum translational speed |v|, m/s (caps max_vel_x) [> 0.0; <= 10.0]
max_vel_trans: 0.5
# Slower trajectories must turn at least min_vel_theta to be valid, m/s [>= 0.0; <= 10.0]
min_vel_trans: 0.1
# Maximum rotational speed |vth|, rad/s [> 0.0; <= 20.0]
max_vel_theta: 1.57
# Minimum |vth| of an in-place rotation, rad/s [>= 0.0; <= 20.0]
min_vel_theta: 0.3
# Linear acceleration limit, m/s^2 (dynamic window) [> 0.0; <= 100.0]
acc_lim_x: 2.5
# Angular acceleration limit, rad/s^2 (dynamic window) [> 0.0; <= 200.0]
acc_lim_theta: 3.2
# Control cycles per second, Hz (move_base's name): one cycle is the dynamic window's period and the node's cmd_vel rate [>= 1.0; <= 200.0]
controller_frequency: 20.0
# Forward simulation horizon, s (Jackal: 1.7 - 2.0) [>= 0.1; <= 10.0]
sim_time: 1.7
# Step between simulated poses, m [>= 0.001; <= 1.0]
sim_granularity: 0.025
# Step between simulated poses, rad [>= 0.001; <= 1.0]
angular_sim_granularity: 0.1
# Linear velocity samples [>= 1; <= 200]
vx_samples: 20
# Rotational velocity samples (a vth = 0 sample is added) [>= 1; <= 400]
vth_samples: 20
# Weight of staying close to the global plan (per m) [>= 0.0; <= 10000.0]
path_distance_bias: 32.0
# Weight of getting closer to the goal along the plan (per m) [>= 0.0; <= 10000.0]
goal_distance_bias: 24.0
# Weight of the highest costmap cost (0..252) along a trajectory [>= 0.0; <= 1000.0]
occdist_scale: 0.01
# Weight of |vth|, rad/s (penalises spinning) [>= 0.0; <= 1000.0]
twirling_scale: 0.0
# Weight of (1 - vx / max_vel_x): the classic DWA velocity term (not in dwa_local_planner) [>= 0.0; <= 1000.0]
speed_bias: 1.0
# Distance ahead of a trajectory's end of the point scored for alignment, m [>= 0.0; <= 10.0]
forward_point_distance: 0.325
# A trajectory must stay collision-free this long beyond sim_time, s [>= 0.0; <= 10.0]
stop_time_buffer: 0.2
# Goal reached within this distance, m (Jackal: 0.2) [> 0.0; <= 10.0]
xy_goal_tolerance: 0.2
# Goal yaw reached within this angle, rad (when the goal has a yaw) [> 0.0; <= 3.141592653589793]
yaw_goal_tolerance: 0.1
# Once within xy_goal_tolerance, only rotate (even if the robot drifts out while braking)
latch_xy_goal_tolerance: false
# Below this |vx|, m/s, the robot counts as stopped [>= 0.0; <= 10.0]
trans_stopped_vel: 0.1
# Below this |vth|, rad/s, the robot counts as stopped [>= 0.0; <= 20.0]
theta_stopped_vel: 0.1
