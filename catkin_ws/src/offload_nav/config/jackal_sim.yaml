# jackal_sim node ~params: the pybullet Jackal, its lidar and odometry
# Defaults of offload_nav.sim.jackal_sim.SimConfig; a test checks that this file and the dataclass agree.

# World file (.yaml or .sdf); relative names are looked up in worlds/
world: dead_end.yaml
# Robot description; relative paths are from the package directory
urdf: urdf/jackal.urdf
# Simulation and odometry rate, Hz (the physics step is 1/update_rate) [>= 5.0; <= 1000.0]
update_rate: 50.0
# Node only: 1 real time, >1 faster, 0 as fast as the CPU allows [>= 0.0; <= 1000.0]
real_time_factor: 1.0
# Linear speed limit, m/s (Jackal: 2.0) [> 0.0; <= 10.0]
max_vel_x: 2.0
# Angular speed limit, rad/s (Jackal: 4.0) [> 0.0; <= 20.0]
max_vel_theta: 4.0
# Linear acceleration limit, m/s^2 [> 0.0; <= 100.0]
acc_lim_x: 10.0
# Angular acceleration limit, rad/s^2 [> 0.0; <= 200.0]
acc_lim_theta: 20.0
# A command older than this (sim s) is dropped and the robot stops [> 0.0; <= 60.0]
cmd_vel_timeout: 0.5
# Lidar revolutions per second, Hz (RPLidar A2: 10) [>= 0.1; <= 100.0]
scan_rate: 10.0
# Beams per 360-degree revolution [>= 8; <= 100000]
beams: 720
# Closest measurable range, m (closer reads -inf, REP 117) [>= 0.0; <= 5.0]
range_min: 0.15
# Farthest measurable range, m (beyond reads +inf, REP 117) [> 0.0; <= 100.0]
range_max: 12.0
# Std of Gaussian range noise on each hit, m [>= 0.0; <= 1.0]
range_noise_std: 0.01
# Probability that a beam returns nothing (+inf) [>= 0.0; <= 1.0]
dropout_prob: 0.0
# How beams are cast: 'planar' against the world mesh's cross-section at the lidar's height (C++, fast), or 'bullet' with pybullet's 3D rayTestBatch (the two agree within 1 cm) [one of planar, bullet]
lidar_caster: planar
# Odometry: relative std of each step's travelled distance [>= 0.0; <= 1.0]
odom_noise_linear: 0.01
# Odometry: relative std of each step's rotation [>= 0.0; <= 1.0]
odom_noise_angular: 0.02
# Odometry: yaw random walk, rad per sqrt(m) travelled [>= 0.0; <= 1.0]
odom_yaw_drift: 0.002
# Seed of the noise generators; -1 draws a fresh one [>= -1]
seed: 0
# Node only: start pose [x, y, yaw] replacing the world's; [] keeps the world's
start: []
# Node only: prefix of the robot's frame ids (e.g. 'robot1/'), for several robots
frame_prefix: ''
# Node only: publish world->map (static, at the start pose) so rviz can show the world's obstacles; a real robot has no world frame
publish_world_tf: true
# Node only: publish /clock (this simulator owns sim time); false: follow /clock from another jackal_sim (a second robot), stepping to its time
publish_clock: true
